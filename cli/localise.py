"""``mapmgr localise``: where a log starts in a workspace's stored maps (global localisation)."""
from __future__ import annotations

import json
import math

import click


@click.command("localise")
@click.argument("logs", nargs=-1, required=True, type=click.Path(exists=True))
@click.option("-w", "--workspace", required=True, type=click.Path(exists=True),
              help="Workspace folder (its map_<id>.db files) or one map database (map.db of `mapmgr slam`).")
@click.option("--on-map", "map_ids", type=int, multiple=True, help="Search only this map (repeatable).")
@click.option("--start", "start_s", type=click.FloatRange(min=0), default=0.0, show_default=True,
              help="Seconds into the log where the query starts.")
@click.option("--window", "window_s", type=click.FloatRange(min=0.5, max=120), default=6.0, show_default=True,
              help="Seconds of scans stitched into the query.")
@click.option("--max-window", "max_window_s", type=click.FloatRange(min=0.5, max=600), default=24.0,
              show_default=True, help="An ambiguous or weak answer retries with twice the window, up to this.")
@click.option("--min-score", type=click.FloatRange(0, 1), default=0.45, show_default=True,
              help="Lowest score (share of points on the map's walls) accepted.")
@click.option("--max-ambiguity", type=click.FloatRange(0, 1), default=0.85, show_default=True,
              help="Runner-up/winner score ratio above which the answer is refused as ambiguous.")
@click.option("--profile", type=click.Choice(["indoor", "outdoor"]), default="indoor", show_default=True,
              help="SLAM profile that stitches the query.")
@click.option("--scan-topic", default=None, help="LaserScan topic (default: the log's one).")
@click.option("--json", "as_json", is_flag=True, help="Print the result as JSON.")
def localise_cmd(logs, workspace, map_ids, start_s, window_s, max_window_s, min_score, max_ambiguity, profile, scan_topic, as_json):
    """Find where LOGS start in the stored maps of a workspace: a whole-map branch-and-bound
    search of the first seconds of scans (every cell, every heading), refined by Gauss-Newton.

    A place is accepted only when it scores at least --min-score and no other place (in any
    map) comes within --max-ambiguity of it; otherwise the answer is "not localised", with the
    scores. Exit 0 either way; 2 on bad input.

    \b
    Examples:
      mapmgr localise tuesday.mcap -w ws/building
      mapmgr localise tuesday.mcap -w ws/building --on-map 2 --start 30 --json
      mapmgr localise second_half.log.gz -w out_slam/map.db
    """
    from mapmgr.config import RelocaliseConfig
    from mapmgr.relocalise.locate import locate_log
    from mapmgr.slam.config import profile_config
    from readers.open import open_log

    cfg = RelocaliseConfig(window_s=window_s, max_window_s=max(window_s, max_window_s), min_score=min_score,
                           max_ambiguity=max_ambiguity)
    with open_log(list(logs)) as src:
        res = locate_log(src, workspace, profile_config(profile), cfg, start_s=start_s, scan_topic=scan_topic,
                         map_ids=list(map_ids) or None)
    if as_json:
        click.echo(json.dumps(res.to_dict(), indent=2))
        return
    loc = res.localisation
    q = res.query
    click.echo(f"query: {q.n_scans} scans of {res.scan_topic} over {(q.last_ns - q.first_ns) * 1e-9:.1f} s, "
               f"{q.travelled_m:.1f} m travelled, odometry {res.odometry_topic or 'none (scan-only)'}")
    for m in loc.per_map:
        click.echo(f"  map {m.map_id}: best score {m.score:.2f}")
    if loc.localised:
        x, y, yaw = loc.pose
        click.echo(f"localised in map {loc.map_id} at x={x:.3f} m y={y:.3f} m yaw={math.degrees(math.atan2(math.sin(yaw), math.cos(yaw))):.2f} deg "
                   f"({loc.reason}; {loc.elapsed_s:.2f} s)")
    else:
        click.echo(f"not localised: {loc.reason}; try a later --start or a longer --max-window, or map it as a new area")
