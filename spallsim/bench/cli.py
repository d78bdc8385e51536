"""``spallsim bench list | prepare | score | baselines | freeze``: the benchmark on the command line.

:func:`add_parser` adds the ``bench`` sub-command to the ``spallsim`` parser; :func:`run` runs it and returns
the lines to print. Bad input raises a one-line ValueError before any work (``spallsim.cli`` prints it).
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

from spallsim.bench.tasks import TASK_NAMES, all_tasks, load_task
from spallsim.datasets import markdown_table


def add_parser(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Add ``bench`` and its sub-commands to ``subparsers`` (the ``spallsim`` parser's)."""
    bench = subparsers.add_parser("bench", help="the benchmark suite: list, prepare, score, baselines")
    sub = bench.add_subparsers(dest="bench_command", required=True)
    sub.add_parser("list", help="the tasks: what, size, metric, best baseline")
    prep = sub.add_parser("prepare", help="generate a task's corpus and verify it against the frozen manifest")
    prep.add_argument("task", help=", ".join(TASK_NAMES))
    prep.add_argument("--out", type=Path, required=True, help="task folder (train/ and test/ corpora)")
    prep.add_argument("--workers", type=int, help="generation workers (default: all cores)")
    prep.add_argument("--overwrite", action="store_true", help="replace whatever the folder holds")
    prep.add_argument("--cwru", type=Path, help="CWRU recordings for the sim2real tasks (default shared/data/cwru)")
    prep.add_argument("--no-progress", action="store_true", help="no progress bars")
    sc = sub.add_parser("score", help="score a predictions file against the stored baselines")
    sc.add_argument("task", help=", ".join(TASK_NAMES))
    sc.add_argument("--predictions", type=Path, required=True, help=".parquet or .csv: sample_id and the "
                                                                    "task's prediction columns")
    sc.add_argument("--out", type=Path, help="report folder: report.md and the curves as PNGs")
    sc.add_argument("--name", default="predictions", help="the model's name in the tables (default predictions)")
    base = sub.add_parser("baselines", help="recompute the baseline scores from scratch")
    base.add_argument("--tasks", nargs="+", metavar="TASK", help="tasks (default: every available one)")
    base.add_argument("--work", type=Path, help="folder for the task corpora (default: a temporary one)")
    base.add_argument("--small-only", action="store_true", help="only the small version the tests check")
    base.add_argument("--store", action="store_true", help="maintainers: write the package's baselines.json")
    base.add_argument("--out", type=Path, help="also write the result as JSON to this file")
    base.add_argument("--workers", type=int, help="generation workers (default: all cores)")
    base.add_argument("--no-progress", action="store_true", help="no progress bars")
    fr = sub.add_parser("freeze", help="maintainers: regenerate a task and rewrite its frozen manifest")
    fr.add_argument("task", help=", ".join(TASK_NAMES))
    fr.add_argument("--out", type=Path, required=True, help="task folder to generate into")
    fr.add_argument("--workers", type=int, help="generation workers (default: all cores)")
    fr.add_argument("--cwru", type=Path, help="CWRU recordings for the sim2real tasks")
    fr.add_argument("--no-progress", action="store_true", help="no progress bars")


def run(args: argparse.Namespace) -> list[str]:
    """Run a parsed ``bench`` command; returns the lines to print."""
    commands = {"list": _list, "prepare": _prepare, "score": _score, "baselines": _baselines, "freeze": _freeze}
    return commands[args.bench_command](args)


def _check_workers(workers: int | None) -> None:
    if workers is not None and workers < 1:
        raise ValueError(f"workers={workers!r} is out of range; valid range is integers >= 1")


def _list(args: argparse.Namespace) -> list[str]:
    import pandas as pd

    from spallsim.bench.baselines import best_baseline

    rows = []
    for task in all_tasks():
        best = None if task.unavailable else best_baseline(task)
        rows.append({"task": task.name, "what": task.summary if not task.unavailable else
                     f"{task.summary}: NOT YET AVAILABLE ({task.unavailable})", "size": task.size_text(),
                     "metric": task.metric,
                     "best baseline": "-" if best is None else f"{best[0]} {best[1]:.3f}"})
    return [f"spallsim benchmark {all_tasks()[0].version}", *markdown_table(pd.DataFrame(rows)).splitlines()]


def _prepare(args: argparse.Namespace) -> list[str]:
    from spallsim.bench.corpus import prepare

    _check_workers(args.workers)
    task = load_task(args.task)
    info = prepare(task, args.out, workers=args.workers, progress=not args.no_progress, overwrite=args.overwrite,
                   cwru_dir=args.cwru)
    lines = [f"{args.out}: {task.name} ({task.version}) prepared and verified against its frozen manifest"]
    for part, v in info["verification"].items():
        lines.append(f"{part}: {v['windows']} windows, labels exact, block RMS within {v['max_deviation']:.2g} "
                     f"(median {v['median_deviation']:.2g}), event times within {1e3 * v['max_event_dt_s']:.3g} ms"
                     + (f"; chaotic, dynamics not compared: sample_id {', '.join(map(str, v['chaotic']))}"
                        if v.get("chaotic") else ""))
    lines.append(f"read it with spallsim.bench.load_split({str(args.out)!r}, 'train' | 'validation' | 'test')")
    return lines


def _score(args: argparse.Namespace) -> list[str]:
    from spallsim.bench.report import leaderboard_lines, write_report
    from spallsim.bench.scoring import score

    task = load_task(args.task)
    task.check_available()
    if args.out is not None:
        from spallsim import plotting

        plotting.check_plotting()
        plotting.check_out_dir(args.out)
    scores = score(task, args.predictions)
    lines = leaderboard_lines(task, scores, name=args.name)
    if args.out is not None:
        lines.append(f"report: {write_report(task, scores, args.out, title=args.name)}")
    return lines


def _baselines(args: argparse.Namespace) -> list[str]:
    from spallsim.bench.baselines import compare_results, run_baselines, stored_baselines

    _check_workers(args.workers)
    for name in args.tasks or ():
        load_task(name).check_available()
    if args.store and args.small_only:
        raise ValueError("--store needs the full and the small version computed together; drop --small-only")
    stored = stored_baselines()
    result = run_baselines(args.tasks, args.work, full=not args.small_only, workers=args.workers,
                           progress=not args.no_progress, store=args.store)
    if args.out is not None:
        from spallsim.datasets import write_text_atomic

        write_text_atomic(args.out, json.dumps(result, indent=1))
    lines = []
    for version in ("small", "full"):
        for name, results in result.get(version, {}).items():
            lines += _baseline_lines(name, version, results)
        if version in result:
            problems = compare_results(stored.get(version, {}), result[version])
            lines += [f"{version}: the previously stored scores agree with these"] if not problems else [
                f"{version}: differs from the previously stored scores: {p}" for p in problems]
    lines.append(f"{result['seconds']:.0f} s in all" + ("; stored in the package's baselines.json" if args.store
                                                        else ""))
    return lines


def _baseline_lines(name: str, version: str, results: dict) -> list[str]:
    import pandas as pd

    from spallsim.bench.scoring import leaderboard_columns

    columns = leaderboard_columns(name)
    rows = []
    for baseline, r in results.items():
        if baseline.startswith("_"):
            continue
        metrics = r.get("metrics", {})
        rows.append({"baseline": baseline if r["status"] == "ok" else f"{baseline}: missing ({r['reason']})",
                     **{c: _text(metrics.get(c)) for c in columns}, "seconds": r.get("seconds", "-")})
    head = f"{name} ({version}): prepared in {results['_prepare_seconds']:.0f} s"
    return [head, *markdown_table(pd.DataFrame(rows)).splitlines()]


def _text(v: float | None) -> str:
    return "-" if v is None or (isinstance(v, float) and math.isnan(v)) else f"{v:.4g}"


def _freeze(args: argparse.Namespace) -> list[str]:
    from spallsim.bench.corpus import freeze, prepare

    _check_workers(args.workers)
    task = load_task(args.task)
    prepare(task, args.out, workers=args.workers, progress=not args.no_progress, cwru_dir=args.cwru, verify=False)
    return [f"froze {task.name} ({task.version}) from {args.out}: {freeze(task, args.out)}",
            "the stored baseline scores now belong to another corpus: rerun spallsim bench baselines --store"]
