"""``mapmgr eval``: trajectory evaluation (the Kuemmerle relations metric) and evaluation suites."""
from __future__ import annotations

import json
import sys
from pathlib import Path

import click

from cli.eval_eapd import PIPELINES
from cli.eval_table import LiveTable, final_table
from cli.params import number
from exporters.eval_report import refuse_overwrite, suite_to_dict, write_json, write_junit, write_sweep_plot
from exporters.trajectory import read_tum
from mapmgr.evaluation.suite import run_suite, run_suite_on_dask
from mapmgr.evaluation.suite_compare import compare_reports
from mapmgr.evaluation.suite_schema import load_suite
from mapmgr.evaluation.suite_sweep import sweep_tables
from mapmgr.evaluation.relations import evaluate_relations, load_relations
from mapmgr.evaluation.trajectory import Trajectory2D
from readers.core.errors import MapmgrError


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
@click.option("--offset", "offset_s", type=number(), default=0.0, show_default=True,
              help="Seconds added to trajectory times to get relation times (ACES: 70.18).")
@click.option("--tolerance", "tolerance_s", type=number(ge=0.0), default=0.01, show_default=True,
              help="metricEvaluator variant (>= 0 s): max distance of a relation time to a trajectory stamp.")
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


def _compare(old_path: str, report: dict) -> None:
    try:
        old = json.loads(Path(old_path).read_text())
    except (OSError, ValueError) as e:
        raise MapmgrError(f"--compare {old_path}: not a suite JSON report ({e}); pass the --json of an earlier run") from None
    changes = compare_reports(old, report)
    worse = sum(c.verdict == "worse" for c in changes)
    better = sum(c.verdict == "better" for c in changes)
    click.echo(f"against {old_path}: {better} better, {worse} worse, "
               f"{len(changes) - better - worse} other changes")
    for c in changes:
        click.echo("  " + c.line())


def _sweeps(result, plot_dir: str | None) -> None:
    for t in sweep_tables(result):
        click.echo(f"sweep {t.group}: {t.key}")
        click.echo(f"  {'value':>10s} {t.x:>28s} {t.y:>28s}  status")
        for r in t.rows:
            click.echo(f"  {str(r.value):>10s} {r.x:28.6g} {r.y:28.6g}  {r.status}")
        if plot_dir:
            Path(plot_dir).mkdir(parents=True, exist_ok=True)
            safe = "".join(ch if ch.isalnum() or ch in "-_" else "_" for ch in t.group)
            click.echo(f"  plot: {write_sweep_plot(t, Path(plot_dir) / f'sweep-{safe}.png', overwrite=True)}")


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
@click.option("--compare", "compare_path", type=click.Path(exists=True, dir_okay=False),
              help="An earlier --json report: print what got better or worse per case and figure.")
@click.option("--plot-dir", type=click.Path(file_okay=False),
              help="Write a PNG per sweep here (precision against recall, error against speed).")
@click.option("--live/--no-live", default=None,
              help="Redraw a table of the cases on stderr as they run (default: when stderr is a terminal).")
@click.option("--report", "report_dir", type=click.Path(file_okay=False, path_type=Path),
              help="Keep each replay case's workspace in this folder and write its HTML report beside it.")
def suite(suite_file, workers, scheduler, json_path, junit_path, compare_path, plot_dir, live, report_dir):
    """Run the evaluation suite SUITE_FILE (YAML; see mapmgr.evaluation.suite_schema): every
    case's pipeline (slam, replay, detect, eapd build, eapd explore), its metrics against its
    truth, its thresholds. Exit 1 when a threshold fails or a case crashes, 2 on bad input
    (checked before anything runs), 130 on Ctrl-C (the finished cases are still reported).

    \b
    Example:
      mapmgr eval suite sample_logs/suite.yml --workers 2 --json eval.json --junit eval.xml
      mapmgr eval suite sample_logs/suite.yml --compare eval.json --json eval2.json
      mapmgr eval suite sample_logs/suite.yml --scheduler tcp://10.0.0.5:8786 --junit eval.xml
    """
    s = load_suite(suite_file, PIPELINES)
    for p in (json_path, junit_path):
        if p is not None:
            refuse_overwrite(Path(p))
    if report_dir is not None:
        from cli.report import keep_workspaces
        s = keep_workspaces(s, report_dir)
    click.echo(f"suite {s.name}: {len(s.cases)} cases on "
               f"{'Dask scheduler ' + scheduler if scheduler else str(workers) + ' worker(s)'}", err=True)
    table = LiveTable([c.name for c in s.cases], sys.stderr, live)
    table.start()
    run = run_suite_on_dask if scheduler else run_suite
    result = run(s, scheduler if scheduler else workers, on_result=table.result, on_state=table.state)
    click.echo(final_table(result.cases))
    report = suite_to_dict(result)
    if json_path:
        write_json(result, json_path)
    if junit_path:
        write_junit(result, junit_path)
    _sweeps(result, plot_dir)
    if compare_path:
        _compare(compare_path, report)
    if report_dir is not None:
        from cli.report import write_case_reports
        for line in write_case_reports(s, result):
            click.echo(line)
    click.echo(f"{len(result.cases)}/{len(s.cases)} cases finished in {result.wall_s:.1f} s; "
               f"{result.n_failed_thresholds} failed thresholds, {result.n_errors} crashed cases")
    if result.interrupted:
        click.echo(f"mapmgr: interrupted; {len(result.cases)} finished case(s) kept in the reports", err=True)
        sys.exit(130)
    if result.n_failed_thresholds or result.n_errors:
        sys.exit(1)
