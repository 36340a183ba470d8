"""The report's page: sections assembled into one HTML file with its style and script inlined and
every image a data URI, so that it opens from disk with nothing fetched."""
from __future__ import annotations

import json
from importlib import resources

from exporters.report import svg
from exporters.report.collect import ReportData
from exporters.report.mapview import map_drawing
from exporters.report.places import candidate_table, link_point_detail, link_point_table
from exporters.report.timeline import entries, strip
from exporters.report.worldview import world_drawing


def _asset(name: str) -> str:
    return resources.files("exporters.report").joinpath(name).read_text(encoding="utf-8")


def _header(data: ReportData) -> str:
    runs = "".join(f"<tr><td>{r.run_id}</td><td>{svg.esc(r.source)}</td><td>{r.mode}</td>"
                   f"<td>{'-' if r.on_map is None else r.on_map}</td><td>{r.started_seq}</td></tr>" for r in data.runs)
    span = (data.events[-1].log_time_ns - data.events[0].log_time_ns) / 1e9 if data.events else 0.0
    cfg = data.runs[-1].config_yaml if data.runs else ""
    return (f"<h1>mapmgr report: {svg.esc(data.folder.name)}</h1><p>workspace <code>{svg.esc(data.folder)}</code>: "
            f"{len(data.maps)} maps, {len(data.link_points)} link points, "
            f"{sum(c.promoted_to is None for c in data.candidates)} open candidates, {len(data.events)} events over "
            f"{span:.1f} s of log time. Drag to pan, wheel to zoom, double click to reset; hover for values; click a "
            f"link point for its images.</p>"
            f"<table><tr><th>run</th><th>logs</th><th>mode</th><th>on map</th><th>first event</th></tr>{runs}</table>"
            f"<details><summary>effective configuration of the last run</summary><pre>{svg.esc(cfg)}</pre></details>")


def _number(v) -> str:
    return f"{v:.4g}" if isinstance(v, (int, float)) else svg.esc(v)


def _map_config(m) -> str:
    cfg = dict(m.config)
    lead = ""
    if "criterion" in cfg:
        lead = (f"<p>profile <b>{svg.esc(m.profile)}</b>, chosen by {svg.esc(cfg.get('criterion'))}: "
                f"{_number(cfg.get('value'))} vs threshold {_number(cfg.get('threshold'))}</p>")
    return f"{lead}<details><summary>configuration</summary><pre>{svg.esc(json.dumps(cfg, indent=1))}</pre></details>"


def _maps(data: ReportData, t0_ns: int, truth) -> str:
    cards = []
    doors = None if truth is None else truth.doors
    for m in data.maps:
        origin = next((g["origin"] for g in data.graph.maps if g["map_id"] == m.map_id), None)
        problem = data.grid_problems.get(m.map_id)
        cards.append(f'<div class="card" id="map-{m.map_id}"><h3>map {m.map_id} ({svg.esc(m.profile)})</h3>'
                     f"<p>started t = {(m.created_log_time_ns - t0_ns) / 1e9:.2f} s; origin in the world "
                     f"{svg.fmt_pose(origin)}{' (optimised)' if m.origin_optimised else ''}</p>"
                     + (f'<p class="note">no grid: {svg.esc(problem)}</p>' if problem else "")
                     + map_drawing(data, m.map_id, truth_doors=doors)
                     + f'<div class="readout" data-readout-for="map-svg-{m.map_id}"></div>{_map_config(m)}</div>')
    legend = ("<p>grey: occupancy grid; blue: the robot's trajectory while the map was current; circles: link "
              "points; triangles: candidates (dashed when promoted); dashed ellipses: 3σ"
              + ("; green: the true doors" if truth is not None else "") + "</p>")
    return f'<h2 id="maps">Maps</h2>{legend}<div class="cards">{"".join(cards)}</div>'


def _world(data: ReportData, truth) -> str:
    o = data.graph.optimisation
    opt = "" if o is None else (f"<p>last graph optimisation: error {o.error_before:.4g} → {o.error_after:.4g}, "
                                f"largest link-point gap {o.discrepancy_before_m:.3f} → "
                                f"{o.discrepancy_after_m:.3f} m ({o.iterations} iterations)</p>")
    return (f'<h2 id="graph">Topological graph in the world frame (origin of map {data.graph.world_map_id})</h2>{opt}'
            + world_drawing(data, truth)
            + '<div class="readout" data-readout-for="world-svg"></div>'
            + ("<p>black dashed: the true trajectory; green: the true doors</p>" if truth is not None else ""))


def _timeline(data: ReportData) -> str:
    items = entries(data)
    groups = sorted({it.group for it in items})
    boxes = "".join(f'<label class="g-{g}"><input type="checkbox" class="group-filter" value="{g}" checked> {g}'
                    f'</label> ' for g in groups)
    lis = []
    for it in items:
        where = ""
        if it.map_id is not None and it.local_xy_m is not None:
            attrs = svg.attrs(data_map=it.map_id, data_x=svg.num(it.local_xy_m[0]), data_y=svg.num(it.local_xy_m[1]),
                              data_wx=None if it.world_xy_m is None else svg.num(it.world_xy_m[0]),
                              data_wy=None if it.world_xy_m is None else svg.num(it.world_xy_m[1]))
            where = (f' <a class="where" href="#map-{it.map_id}">map {it.map_id} ({it.local_xy_m[0]:.2f}, '
                     f'{it.local_xy_m[1]:.2f})</a>')
        else:
            attrs = ""
        lis.append(f'<li class="event g-{it.group}" id="ev-{it.seq}" value="{it.seq}" {attrs}>'
                   f'<span class="t">{it.t_s:9.3f} s</span> <span class="kind">{svg.esc(it.kind)}</span> '
                   f'{svg.esc(it.summary)}{where}<details><summary>payload</summary>{svg.esc(it.details)}</details></li>')
    return (f'<h2 id="timeline">Event timeline ({len(items)} events)</h2><p>groups: {boxes}</p>{strip(items)}'
            f'<ol class="timeline">{"".join(lis)}</ol>')


def _figure_rows(fig) -> list[tuple[str, str, bool]]:
    return [("maps: one per area, the right profile", f"{len(fig.maps)} maps for {len(fig.areas_driven)} areas",
             fig.maps_ok),
            ("link points: one per door crossed", f"{len(fig.link_points)} for {len(fig.doors_crossed)} doors",
             fig.link_points_ok),
            ("loop recognised", f"{fig.loop_recognised} ({fig.maps_after_loop} maps after it)", fig.loop_recognised),
            ("link-point global error, max", f"{fig.lp_error_max_m:.3f} m", fig.lp_error_ok),
            ("tracker inside 3σ", f"{100 * fig.tracker_inside_3sigma:.1f} % of {fig.tracker_samples}", fig.tracker_ok)]


def _evaluation(truth) -> str:
    if truth is None:
        return ""
    fig = truth.figures
    rows = "".join(f"<tr><td>{svg.esc(n)}</td><td>{svg.esc(v)}</td><td class=\"{'ok' if ok else 'bad'}\">"
                   f"{'pass' if ok else 'fail'}</td></tr>" for n, v, ok in _figure_rows(fig))
    lps = "".join(f"<tr><td>L{r['lp_id']}</td><td>{r['maps'][0]} ↔ {r['maps'][1]}</td><td>{svg.esc(r['door'])}</td>"
                  f"<td>{'-' if r['global_error_m'] is None else format(r['global_error_m'], '.3f')}</td></tr>"
                  for r in fig.link_points)
    maps = "".join(f"<tr><td>{m['map_id']}</td><td>{svg.esc(m['profile'])}</td><td>{svg.esc(m['area'])}</td>"
                   f"<td>{svg.esc(m['kind'])}</td></tr>" for m in fig.maps)
    errs = [r["global_error_m"] for r in fig.link_points if r["global_error_m"] is not None]
    bars = _error_bars(errs, [f"L{r['lp_id']}" for r in fig.link_points if r["global_error_m"] is not None])
    return (f'<h2 id="evaluation">Evaluation against the truth ({svg.esc(truth.path.name)})</h2>'
            f"<table><tr><th>figure</th><th>value</th><th></th></tr>{rows}</table>{bars}"
            f"<table><tr><th>link point</th><th>maps</th><th>door (truth)</th><th>global error [m]</th></tr>{lps}</table>"
            f"<table><tr><th>map</th><th>profile</th><th>area (truth)</th><th>kind (truth)</th></tr>{maps}</table>")


def _error_bars(errs: list[float], names: list[str]) -> str:
    """The link points' global errors as bars (a figure the eye reads faster than a table)."""
    if not errs:
        return ""
    top = max(max(errs), 0.3) * 1.1
    w = 60 * len(errs) + 40
    bars = "".join(f'<rect x="{30 + 60 * i}" y="{150 - 140 * e / top:.1f}" width="40" height="{140 * e / top:.1f}" '
                   f'fill="#1f77b4" data-tip="{n}: {e:.3f} m"/><text x="{50 + 60 * i}" y="165" font-size="11" '
                   f'text-anchor="middle">{n}</text>' for i, (e, n) in enumerate(zip(errs, names)))
    tol = 150 - 140 * 0.3 / top
    return (f'<svg class="bars" width="{w}" height="172" xmlns="http://www.w3.org/2000/svg">{bars}'
            f'<line x1="20" x2="{w}" y1="{tol:.1f}" y2="{tol:.1f}" stroke="#d62728" stroke-dasharray="4 3"/>'
            f'<text x="22" y="{tol - 3:.1f}" font-size="10" fill="#d62728">0.3 m</text></svg>')


def render_page(data: ReportData, confs, truth=None) -> str:
    t0 = data.events[0].log_time_ns if data.events else 0
    details = "".join(link_point_detail(data, lp, confs, t0) for lp in data.link_points)
    body = "".join([_header(data), _maps(data, t0, truth), _world(data, truth),
                    f'<h2 id="link-points">Link points</h2>{link_point_table(data, t0)}',
                    f'<h2 id="candidates">Candidates</h2>{candidate_table(data, t0)}',
                    _timeline(data), _evaluation(truth)])
    panel = (f'<aside id="lp-panel" hidden><button id="lp-close" type="button">close</button>{details}</aside>')
    return ("<!DOCTYPE html><html lang=\"en\"><head><meta charset=\"utf-8\">"
            f"<title>mapmgr report {svg.esc(data.folder.name)}</title><link rel=\"icon\" href=\"data:,\">"
            f"<style>{_asset('report.css')}</style></head><body>{body}{panel}<div id=\"tip\"></div>"
            f"<script>{_asset('report.js')}</script></body></html>")

