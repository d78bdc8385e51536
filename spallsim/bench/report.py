"""The leaderboard table and the report (``report.md`` with the metric-vs-condition curves as PNGs)."""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from spallsim import plotting
from spallsim.bench import scoring
from spallsim.bench.tasks import BASELINES, Task, load_task, stored_baselines
from spallsim.datasets import markdown_table, write_text_atomic

#: Axis labels of the curves, with units.
AXES = {"snr_db": "SNR [dB]", "rpm": "shaft speed [rev/min]", "load_n": "radial load [N]",
        "defect_length_mm": "defect length [mm]"}


def leaderboard(task: str | Task, scores: dict | None, stored: dict | None = None,
                name: str = "predictions") -> pd.DataFrame:
    """The task's leaderboard: ``name`` (the scored predictions, if given) and each stored baseline.

    A stored baseline that could not be computed (its module missing) shows as ``missing`` with the reason.
    """

    task = load_task(task)
    columns = scoring.leaderboard_columns(task)
    stored = stored_baselines(task.version) if stored is None else stored
    rows = [] if scores is None else [{"model": name, **{c: scores["metrics"].get(c) for c in columns}}]
    results = stored.get("full", {}).get(task.name, {})
    for baseline in BASELINES.get(task.name, ()):
        result = results.get(baseline, {"status": "missing", "reason": "not computed yet (spallsim bench baselines)"})
        if result["status"] == "ok":
            rows.append({"model": f"{baseline} ({result['class']})", **{c: result["metrics"].get(c) for c in columns}})
        else:
            rows.append({"model": f"{baseline}: missing ({result['reason']})", **{c: None for c in columns}})
    return pd.DataFrame(rows, columns=["model", *columns])


def _cells(frame: pd.DataFrame) -> pd.DataFrame:
    return frame.map(lambda v: "-" if v is None or (isinstance(v, float) and math.isnan(v)) else v)


def leaderboard_lines(task: str | Task, scores: dict | None, stored: dict | None = None,
                      name: str = "predictions") -> list[str]:
    """The leaderboard as printed lines: a heading and a Markdown table (NaN and missing values as ``-``)."""
    task = load_task(task)
    n = f"{scores['n']} test windows; " if scores else ""
    lower = " (lower is better)" if task.metric in scoring.LOWER_IS_BETTER else ""
    head = f"{task.name} ({task.version}): {n}headline {task.metric}{lower}"
    return [head, *markdown_table(_cells(leaderboard(task, scores, stored, name))).splitlines()]


def _training_range(task: Task, by: str) -> tuple[tuple[float, float] | None, tuple[Any, ...]]:
    """(low, high) of ``by`` in the training corpus and the discrete training values, if any."""
    spec = task.specs["train"]
    dist = {"rpm": spec.operating.rpm, "load_n": spec.operating.load_n, "snr_db": spec.sensor.get("snr_db"),
            "defect_length_mm": spec.defect.length_mm if spec.defect else None}.get(by)
    if dist is None:
        return None, ()
    return dist.support(), tuple(getattr(dist, "values", ()))


def _plot_curve(task: Task, by: str, curves: dict[str, list[dict]], out: Path) -> str:

    metric = scoring.CURVE_METRIC[task.name]
    fig = plotting.new_figure(figsize=(5.5, 3.6))
    ax = fig.subplots()
    (support, values) = _training_range(task, by)
    if support is not None:
        ax.axvspan(*support, color="0.9", label="training range")
    for k, v in enumerate(values):
        ax.axvline(v, color="0.6", lw=0.6, ls=":", label="training values" if k == 0 else None)
    for k, (label, rows) in enumerate(curves.items()):
        x = [0.5 * (r["lo"] + r["hi"]) for r in rows]
        y = [np.nan if r.get(metric) is None else r[metric] for r in rows]
        ax.plot(x, y, "o-" if k == 0 else "s--", lw=2 if k == 0 else 1, label=label)
    ax.set(xlabel=AXES.get(by, by), ylabel=metric, title=f"{task.name}: {metric} by {by}")
    ax.legend(fontsize=7)
    name = f"curve_{by}.png"
    plotting.save_figure(fig, out / name)
    return name


def _plot_errors(errors_ms: Sequence[float], tolerance_ms: float, out: Path) -> str:

    fig = plotting.new_figure(figsize=(5, 3.4))
    ax = fig.subplots()
    ax.hist(errors_ms, bins=np.linspace(-tolerance_ms, tolerance_ms, 41))
    ax.set(xlabel="detected - true time [ms]", ylabel="matched events", title="timing errors")
    plotting.save_figure(fig, out / "timing_errors.png")
    return "timing_errors.png"


def write_report(task: str | Task, scores: dict, out_dir: str | os.PathLike[str], title: str = "predictions",
                 stored: dict | None = None) -> Path:
    """Write ``report.md`` (leaderboard, details, curve tables) and the curve PNGs into ``out_dir``.

    Parameters
    ----------
    task : str or Task
    scores : dict
        From :func:`spallsim.bench.score`.
    out_dir : str or os.PathLike
        Report folder (created; its parent must exist).
    title : str
        The scored model's name in the tables and plots.
    stored : dict, optional
        Stored baselines (default the package's).

    Returns
    -------
    pathlib.Path
        The report file.
    """

    plotting.check_plotting()
    task = load_task(task)
    out = plotting.check_out_dir(out_dir)
    out.mkdir(exist_ok=True)
    stored = stored_baselines(task.version) if stored is None else stored
    baselines = {f"{n} (baseline)": r["curves"] for n, r in stored.get("full", {}).get(task.name, {}).items()
                 if not n.startswith("_") and r.get("status") == "ok"}
    sections = [f"# {task.name} ({task.version}): {title}\n\n{task.summary}. {scores['n']} test windows.",
                "## Leaderboard\n\n" + markdown_table(_cells(leaderboard(task, scores, stored, title)))]
    sections += [f"## {key.replace('_', ' ')}\n\n" + markdown_table(_cells(pd.DataFrame(rows)))
                 for key, rows in scores["details"].items() if key != "timing"]
    for by, rows in scores["curves"].items():
        curves = {title: rows, **{n: c[by] for n, c in baselines.items() if by in c}}
        png = _plot_curve(task, by, curves, out)
        table = pd.DataFrame(rows).drop(columns=["lo", "hi"])
        sections.append(f"## {scoring.CURVE_METRIC[task.name]} by {by}\n\n{markdown_table(_cells(table))}\n\n"
                        f"![{by}]({png})")
    if "timing" in scores["details"]:
        png = _plot_errors(scores["details"]["timing"]["errors_ms"], scores["metrics"]["tolerance_ms"], out)
        sections.append(f"## Timing errors of the matched events\n\n![timing errors]({png})")
    path = out / "report.md"
    write_text_atomic(path, "\n\n".join(sections) + "\n")
    return path
