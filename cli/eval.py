"""``mapmgr eval``: trajectory evaluation (the Kuemmerle relations metric) and evaluation suites."""
from __future__ import annotations

import json
import sys
from pathlib import Path

import click

from exporters.eval_report import refuse_overwrite, write_json, write_junit
from exporters.trajectory import read_tum
from mapmgr.evaluation.suite import CaseResult, load_suite, run_suite, run_suite_on_dask
from mapmgr.evaluation.relations import evaluate_relations, load_relations
from mapmgr.evaluation.trajectory import Trajectory2D


@click.group("eval")
def eval_group():
    """Evaluate trajectories, or run an evaluation suite.

    \b
    Examples:
      mapmgr eval suite sample_logs/suite.yml --workers 2 --json out/eval.json --junit out/eval.xml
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


def _case_line(c: CaseResult) -> str:
    failed = [t.label + f" (got {v:.4g})" for t, v, ok in c.checks if not ok]
    what = c.error if c.error else ("; ".join(failed) if failed else f"{len(c.checks)} thresholds met")
    return f"{c.status.upper():7s} {c.name:28s} {c.wall_s:7.1f} s  {what}"


@eval_group.command("suite")
@click.argument("suite_file", type=click.Path(dir_okay=False))
@click.option("--workers", type=click.IntRange(min=1), default=1, show_default=True,
              help="Cases run in parallel on this many local processes.")
@click.option("--scheduler", metavar="ADDRESS",
              help="Run the cases on this existing Dask distributed scheduler (e.g. tcp://host:8786) "
                   "instead of local processes; its workers must see the suite's files at the same paths.")
@click.option("--json", "json_path", type=click.Path(dir_okay=False), help="Write every figure here (JSON).")
@click.option("--junit", "junit_path", type=click.Path(dir_okay=False),
              help="Write JUnit XML here: one test case per case and threshold.")
def suite(suite_file, workers, scheduler, json_path, junit_path):
    """Run the evaluation suite SUITE_FILE (YAML; see mapmgr.evaluation.suite): every case's
    pipeline, its metrics against its truth, its thresholds. Exit 1 when a threshold fails or a
    case crashes, 2 on bad input (checked before anything runs).

    \b
    Example:
      mapmgr eval suite sample_logs/suite.yml --workers 2 --json eval.json --junit eval.xml
      mapmgr eval suite sample_logs/suite.yml --scheduler tcp://10.0.0.5:8786 --junit eval.xml
    """
    s = load_suite(suite_file)
    for p in (json_path, junit_path):
        if p is not None:
            refuse_overwrite(Path(p))

    def progress(c: CaseResult) -> None:
        click.echo(_case_line(c), err=True)

    click.echo(f"suite {s.name}: {len(s.cases)} cases on "
               f"{'Dask scheduler ' + scheduler if scheduler else str(workers) + ' worker(s)'}", err=True)
    result = (run_suite_on_dask(s, scheduler, on_result=progress) if scheduler else
              run_suite(s, workers, on_result=progress))
    click.echo(f"{'status':7s} {'case':28s} {'time':>9s}  thresholds")
    for c in result.cases:
        click.echo(_case_line(c))
    if json_path:
        write_json(result, json_path)
    if junit_path:
        write_junit(result, junit_path)
    click.echo(f"{len(result.cases)}/{len(s.cases)} cases finished in {result.wall_s:.1f} s; "
               f"{result.n_failed_thresholds} failed thresholds, {result.n_errors} crashed cases")
    if result.interrupted:
        raise KeyboardInterrupt
    if result.n_failed_thresholds or result.n_errors:
        sys.exit(1)
