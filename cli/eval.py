"""``mapmgr eval``: trajectory evaluation (the Kuemmerle relations metric)."""
from __future__ import annotations

import json

import click

from exporters.trajectory import read_tum
from mapmgr.evaluation.relations import evaluate_relations, load_relations
from mapmgr.evaluation.trajectory import Trajectory2D


@click.group("eval")
def eval_group():
    """Evaluate trajectories.

    \b
    Examples:
      mapmgr eval relations out/csail/trajectory.tum ../shared/data/carmen/mit-csail.relations
      mapmgr eval relations out/aces/trajectory.tum ../shared/data/carmen/aces.relations --offset 70.18
    """


@eval_group.command("relations")
@click.argument("traj", type=click.Path(exists=True, dir_okay=False))
@click.argument("relations", type=click.Path(exists=True, dir_okay=False))
@click.option("--offset", "offset_s", type=float, default=0.0, show_default=True,
              help="Seconds added to trajectory times to get relation times (ACES: 70.18).")
@click.option("--tolerance", "tolerance_s", type=float, default=0.01, show_default=True,
              help="metricEvaluator variant: max distance of a relation time to a trajectory stamp.")
@click.option("--json", "as_json", is_flag=True, help="Print the result as JSON.")
def relations(traj, relations, offset_s, tolerance_s, as_json):
    """Relations metric of TRAJ (TUM file) against RELATIONS (t1 t2 x y z roll pitch yaw), in the
    metricEvaluator variant (difference of relative poses, nearest stamps) and the Cartographer
    variant (E = (P1^-1 P2) G^-1, interpolated poses): absolute and squared errors, mean and std.

    \b
    Example:
      mapmgr eval relations out/csail/trajectory.tum ../shared/data/carmen/mit-csail.relations --json
    """
    t_s, poses = read_tum(traj)
    res = evaluate_relations(Trajectory2D(t_s, poses), load_relations(relations), offset_s, tolerance_s)
    if as_json:
        click.echo(json.dumps(res.to_dict(), indent=2))
        return
    click.echo(f"relations: {res.n_relations}; used by metric_evaluator {res.metric_evaluator.n_used} "
               f"(stamps within {tolerance_s} s), by cartographer {res.cartographer.n_used} (interpolated)")
    click.echo(f"{'variant':18s} {'trans m (mean ± std)':>24s} {'rot deg (mean ± std)':>22s} "
               f"{'trans² m²':>20s} {'rot² deg²':>20s}")
    for name in ("metric_evaluator", "cartographer"):
        e = getattr(res, name)
        click.echo(f"{name:18s} {e.trans_mean_m:11.4f} ± {e.trans_std_m:<10.4f} {e.rot_mean_deg:9.3f} ± "
                   f"{e.rot_std_deg:<9.3f} {e.trans_sq_mean_m2:9.4f} ± {e.trans_sq_std_m2:<8.4f} "
                   f"{e.rot_sq_mean_deg2:9.3f} ± {e.rot_sq_std_deg2:<8.3f}")
