"""The timing study: eq. 17, its engine correction and any length regressor against the true defect length.

:func:`run_timing_study` (``spallsim evaluate timing --out DIR``) sweeps the defect length over the four
regimes of the ball's path (:mod:`spallsim.models.timing`) at several speeds and loads, simulates one
measured window per point (engine, then the sensor chain at :data:`SNR_DB`), builds corpus rows in the shard
schema, and applies

- eq. 17 and its engine correction to the windows' ground-truth events (what the rule can do at best),
- :class:`~spallsim.models.timing_rule.TimingRuleEstimator` without and with the correction, on the signal,
- every regressor passed in (anything whose ``predict`` takes corpus rows and returns mm).

It measures the regime boundaries in the engine (the floor, the lift-off onset, the break length: the first
bottom strike) by bisection and sets them against their geometric estimates, and writes ``timing.md`` (error
per regime and estimator), ``timing_sweep.csv`` and two figures.
"""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np
import pandas as pd

from spallsim.datasets import markdown_table, write_text_atomic
from spallsim.gen import Bearing, Case, Operating, OuterRaceDefect, SensorParams, measure, simulate_batch
from spallsim.gen.corpus import shard_row
from spallsim.gen.simulation import EVENT_COLUMNS
from spallsim.models import timing, timing_rule

BEARING = "6205"
LENGTHS_MM = tuple(float(v) for v in np.round(np.geomspace(0.2, 8.0, 24), 4))
RPMS = (600.0, 1200.0, 1800.0)
LOADS_N = (500.0, 2000.0)
DEPTH_MM = 0.25
DURATION_S = 1.0
FS_HZ = 48000.0
SNR_DB = 20.0
CAGE_SLIP = 0.01  # real cages slip 1-2 %: the estimators must measure the pass rate, not assume it
SEED = 2016
#: The paper's operating point, where the break length of the study's last line is measured.
PAPER_RPM, PAPER_LOAD_N = 1200.0, 1000.0
REGIMES = ("no impact", "rolling over", "lift-off", "bottom strike")
NO_DELAY_S = 1e-6  # an exit contact sooner than this after the entry is no impact delay (the floor) [s]
#: Estimator columns of the sweep: name -> what it is.
RULES = {
    "eq17_events": "eq. 17 on the ground-truth events",
    "corrected_events": "engine correction on the ground-truth events",
    "eq17_signal": "TimingRuleEstimator() on the signal",
    "corrected_signal": "TimingRuleEstimator(correction='engine') on the signal",
}


# --------------------------------------------------------------------------------------------------------------
# The sweep: corpus rows
# --------------------------------------------------------------------------------------------------------------

def sweep_rows(lengths_mm=LENGTHS_MM, rpms=RPMS, loads_n=LOADS_N, depth_mm=DEPTH_MM, duration_s=DURATION_S,
               fs_hz=FS_HZ, snr_db=SNR_DB, cage_slip=CAGE_SLIP, seed=SEED, bearing=BEARING) -> pd.DataFrame:
    """One measured window per (length, speed, load), as corpus rows in the shard schema.

    Parameters
    ----------
    lengths_mm, rpms, loads_n : sequence of float
        Defect lengths [mm], shaft speeds [rev/min], radial loads [N]; every combination.
    depth_mm : float
        Defect depth [mm].
    duration_s, fs_hz : float
        Window length [s] and sampling rate [Hz].
    snr_db : float
        Broadband SNR of the sensor chain [dB] (:class:`~spallsim.gen.SensorParams`, its other defaults).
    cage_slip : float
        Cage slip [-]; each ball also gets an offset of up to the slip times its spacing, as in a corpus.
    seed : int
        Root of the cage phases, ball offsets and noise.
    bearing : str
        Catalog name.

    Returns
    -------
    pandas.DataFrame
        The shard schema's label columns, ``signal`` (g, float32), ``events`` (list of dicts per pass) and
        the sensor parameters.
    """
    b = Bearing.from_catalog(bearing)
    params = SensorParams(snr_db=snr_db)
    grid = [(L, r, w) for r in rpms for w in loads_n for L in lengths_mm]
    rngs = [np.random.default_rng(s) for s in np.random.SeedSequence(seed).spawn(len(grid))]
    cases = [Case(b, OuterRaceDefect(L, depth_mm), Operating(r, w), ball0_angle_deg=g.uniform(-180.0, 180.0),
                  cage_slip=cage_slip,
                  ball_offsets_deg=tuple(g.uniform(-1.0, 1.0, b.n_balls) * cage_slip * 360.0 / b.n_balls))
             for (L, r, w), g in zip(grid, rngs, strict=True)]
    rows = []
    for i, (case, res, g) in enumerate(zip(cases, simulate_batch(cases, duration_s, fs_hz), rngs, strict=True)):
        signal, _ = measure(res.acceleration, fs_hz, b.fault_frequencies(case.operating.rpm).shaft_hz, params, g)
        rows.append(shard_row(res, signal, duration_s, params, params.as_dict(), sample_id=i, split="test"))
    return pd.DataFrame(rows)


def _passes(row) -> pd.DataFrame:
    """The row's complete ground-truth passes (entry and exit inside the window)."""
    ev = pd.DataFrame(row["events"], columns=EVENT_COLUMNS).astype(float)
    return ev.dropna(subset=["t_entry", "t_exit"])


def regime(row) -> str:
    """The row's regime from its own ground truth: no impact delay, rolling over, lift-off, bottom strike."""
    ev = _passes(row)
    if ev["t_bottom"].notna().any():
        return "bottom strike"
    if ev["t_liftoff"].notna().any():
        return "lift-off"
    return "rolling over" if (ev["t_exit_impact"] - ev["t_entry"]).mean() > NO_DELAY_S else "no impact"


def event_t_i_s(row) -> float:
    """Mean ground-truth entry-to-first-exit-contact time of the row's complete passes [s]."""
    ev = _passes(row)
    return float((ev["t_exit_impact"] - ev["t_entry"]).mean())


# --------------------------------------------------------------------------------------------------------------
# Regime boundaries in the engine
# --------------------------------------------------------------------------------------------------------------

def _first_pass_events(bearing, lengths_mm, rpm, load_n, depth_mm) -> list[pd.Series]:
    bpfo = bearing.fault_frequencies(rpm).bpfo_hz
    cases = [Case(bearing, OuterRaceDefect(L, depth_mm), Operating(rpm, load_n)) for L in lengths_mm]
    return [r.events.dropna(subset=["t_entry", "t_exit"]).iloc[0] for r in simulate_batch(cases, 1.6 / bpfo, FS_HZ)]


_BOUNDARY_TESTS = {
    "floor": lambda e: e["t_exit_impact"] - e["t_entry"] > NO_DELAY_S,
    "liftoff": lambda e: math.isfinite(e["t_liftoff"]),
    "break": lambda e: math.isfinite(e["t_bottom"]),
}


def engine_boundary_mm(kind, bearing, rpm, load_n, depth_mm=DEPTH_MM, lo_mm=0.05, hi_mm=10.0, tol_mm=0.005) -> float:
    """Where a regime starts in the engine: the shortest defect that shows it, by bisection [mm].

    Parameters
    ----------
    kind : {"floor", "liftoff", "break"}
        ``floor``: the first exit contact comes after the entry (an impact delay); ``liftoff``: the ball
        loses both contacts; ``break``: it strikes the defect bottom.
    bearing : spallsim.gen.Bearing
    rpm, load_n, depth_mm : float
        Shaft speed [rev/min], radial load [N], defect depth [mm].
    lo_mm, hi_mm, tol_mm : float
        Bracket and resolution [mm]; bisected in log length, eight lengths per engine batch.

    Returns
    -------
    float
        The boundary [mm], to ``tol_mm``.
    """
    shows = _BOUNDARY_TESTS[kind]
    lo, hi = lo_mm, hi_mm
    while hi - lo > tol_mm:
        probe = np.geomspace(lo, hi, 10)[1:-1]
        hits = [shows(e) for e in _first_pass_events(bearing, probe, rpm, load_n, depth_mm)]
        first = hits.index(True) if True in hits else len(probe)
        lo = probe[first - 1] if first > 0 else lo
        hi = probe[first] if first < len(probe) else hi
    return 0.5 * (lo + hi)


def boundaries(bearing, rpms=RPMS, loads_n=LOADS_N, depth_mm=DEPTH_MM) -> pd.DataFrame:
    """Engine-measured floor, lift-off onset and break length per (speed, load), with their geometric estimates."""
    out = []
    for rpm in rpms:
        for w in loads_n:
            out.append({
                "rpm": rpm, "load_n": w,
                "floor_mm": engine_boundary_mm("floor", bearing, rpm, w, depth_mm),
                "floor_geometric_mm": timing.floor_length_mm(bearing, w),
                "liftoff_mm": engine_boundary_mm("liftoff", bearing, rpm, w, depth_mm),
                "liftoff_geometric_mm": timing.liftoff_length_mm(bearing, w),
                "break_mm": engine_boundary_mm("break", bearing, rpm, w, depth_mm),
                "break_flight_mm": timing.break_length_mm(bearing, rpm, w, depth_mm),
                "bottom_contact_static_mm": timing.bottom_contact_length_mm(bearing, depth_mm),
            })
    return pd.DataFrame(out)


# --------------------------------------------------------------------------------------------------------------
# Estimates and their errors
# --------------------------------------------------------------------------------------------------------------

def estimates(rows: pd.DataFrame, models=()) -> pd.DataFrame:
    """Every estimator's length per row [mm], with the row's regime and its true and event times.

    Parameters
    ----------
    rows : pandas.DataFrame
        Corpus rows with ``events`` (:func:`sweep_rows`).
    models : sequence of (str, regressor)
        Fitted regressors whose ``predict(rows)`` returns lengths [mm].

    Returns
    -------
    pandas.DataFrame
        ``rpm, load_n, length_mm, regime, t_i_events_s, t_i_signal_s, impact_snr``, one column per
        :data:`RULES` entry and one per model.
    """
    first = rows.iloc[0]
    b = Bearing(n_balls=int(first["n_balls"]), ball_diameter_mm=float(first["ball_diameter_mm"]),
                pitch_diameter_mm=float(first["pitch_diameter_mm"]),
                contact_angle_deg=float(first["contact_angle_deg"]))
    rule = timing_rule.TimingRuleEstimator().fit(rows)
    detected = rule.transform(rows)
    t_ev = np.array([event_t_i_s(r) for _, r in rows.iterrows()])
    # the engine's speed is the nominal one; slip only lowers the cage speed: (1 - slip) in both times
    rpm_ev = rows["rpm"].to_numpy() * (1.0 - rows["cage_slip"].to_numpy())
    out = pd.DataFrame({
        "rpm": rows["rpm"], "load_n": rows["load_n"], "length_mm": rows["defect_length_mm"],
        "regime": [regime(r) for _, r in rows.iterrows()], "t_i_events_s": t_ev,
        "t_i_signal_s": detected["t_i_s"], "impact_snr": detected["impact_snr"],
        "eq17_events": [timing.defect_length_from_events(0.0, t, b, r) for t, r in zip(t_ev, rpm_ev, strict=True)],
        "corrected_events": timing.corrected_length_mm(t_ev, rpm_ev, rows["load_n"], rows["defect_depth_mm"], b),
        "eq17_signal": rule.lengths(rows, detected),
        "corrected_signal": rule.set_params(correction="engine").lengths(rows, detected),
    })
    for name, model in models:
        out[name] = np.asarray(model.predict(rows), dtype=float)
    return out


def error_table(est: pd.DataFrame, columns) -> pd.DataFrame:
    """Per estimator and regime: windows, share estimated, MAE [mm], mean absolute and signed error [%]."""
    rows = []
    for name in columns:
        for reg in (*REGIMES, "floor to break"):
            sel = est[est["regime"].isin(("rolling over", "lift-off"))] if reg == "floor to break" \
                else est[est["regime"] == reg]
            err = sel[name] - sel["length_mm"]
            ok = err.notna()
            pct = 100.0 * err[ok] / sel["length_mm"][ok]
            rows.append({"estimator": name, "regime": reg, "windows": len(sel),
                         "estimated_pct": 100.0 * ok.mean() if len(sel) else math.nan,
                         "mae_mm": err[ok].abs().mean(), "mae_pct": pct.abs().mean(), "bias_pct": pct.mean()})
    return pd.DataFrame(rows)


# --------------------------------------------------------------------------------------------------------------
# Figures
# --------------------------------------------------------------------------------------------------------------

def _length_axis(ax) -> None:
    from spallsim.plotting import null_formatter

    ax.set_xscale("log")
    ticks = [0.2, 0.5, 1.0, 2.0, 5.0]
    ax.set_xticks(ticks, [f"{t:g}" for t in ticks])
    ax.xaxis.set_minor_formatter(null_formatter())
    ax.set_xlabel("true length [mm]")


def _mark_boundaries(ax, bnd: pd.Series) -> None:
    for key, colour in (("floor", "tab:gray"), ("liftoff", "tab:olive"), ("break", "tab:purple")):
        geo = {"floor": "floor_geometric_mm", "liftoff": "liftoff_geometric_mm", "break": "break_flight_mm"}[key]
        ax.axvline(bnd[f"{key}_mm"], color=colour, lw=1.2)
        ax.axvline(bnd[geo], color=colour, lw=1.0, ls="--")


def plot_estimates(est: pd.DataFrame, bnd: pd.DataFrame, columns, path) -> None:
    """Estimate over true length against the true length, one panel per (load, speed)."""
    from spallsim.plotting import new_figure, save_figure

    loads, rpms = sorted(est["load_n"].unique()), sorted(est["rpm"].unique())
    fig = new_figure(figsize=(5.2 * len(rpms), 3.8 * len(loads)))
    axes = fig.subplots(len(loads), len(rpms), squeeze=False, sharex=True, sharey=True)
    markers = dict(zip(columns, "o^sDvP*XhH", strict=False))
    for i, w in enumerate(loads):
        for j, r in enumerate(rpms):
            ax, sel = axes[i, j], est[(est["load_n"] == w) & (est["rpm"] == r)]
            for name in columns:
                ax.plot(sel["length_mm"], sel[name] / sel["length_mm"], marker=markers[name], ms=4, lw=0.8,
                        label=name)
            _mark_boundaries(ax, bnd[(bnd["load_n"] == w) & (bnd["rpm"] == r)].iloc[0])
            ax.axhline(1.0, color="k", lw=0.6)
            ax.axhspan(0.95, 1.05, color="tab:green", alpha=0.12)
            _length_axis(ax)
            ax.set_ylim(0.0, 2.5)
            ax.set_title(f"{r:g} rpm, {w:g} N")
            ax.set_ylabel("estimate / true")
    axes[0, 0].legend(fontsize=7, loc="upper left")
    fig.suptitle("Timing rule vs true length: floor, lift-off, break (engine solid, geometric dashed); "
                 f"{SNR_DB:g} dB, slip {CAGE_SLIP:g}")
    save_figure(fig, path)


def plot_impact_fraction(est: pd.DataFrame, bnd: pd.DataFrame, path, bearing) -> None:
    """The exit impact's position x_i / L in the engine (events), the path model and the table, per speed."""
    from spallsim.plotting import new_figure, save_figure

    loads, rpms = sorted(est["load_n"].unique()), sorted(est["rpm"].unique())
    fig = new_figure(figsize=(5.2 * len(rpms), 3.8 * len(loads)))
    axes = fig.subplots(len(loads), len(rpms), squeeze=False, sharex=True, sharey=True)
    lengths = np.geomspace(est["length_mm"].min(), est["length_mm"].max(), 300)
    for i, w in enumerate(loads):
        for j, r in enumerate(rpms):
            ax, sel = axes[i, j], est[(est["load_n"] == w) & (est["rpm"] == r)]
            v = timing.contact_speed_m_s(r, bearing.pitch_diameter_mm, bearing.ball_diameter_mm)
            ax.plot(sel["length_mm"], 1e3 * v * sel["t_i_events_s"] / sel["length_mm"], "o", ms=4,
                    label="engine, first exit contact")
            ax.plot(sel["length_mm"], 1e3 * v * sel["t_i_signal_s"] / sel["length_mm"], "s", ms=4, mfc="none",
                    label="detected on the signal")
            ax.plot(lengths, timing.path_impact_fraction(lengths, timing.ball_path(bearing, r, w)), "--",
                    label="path model (arc, then flight)")
            for basis in timing.BASES:
                ax.plot(lengths, timing.impact_fraction(lengths, r, w, DEPTH_MM, bearing, basis), lw=0.9,
                        label=f"engine table ({basis})")
            _mark_boundaries(ax, bnd[(bnd["load_n"] == w) & (bnd["rpm"] == r)].iloc[0])
            ax.axhline(0.5, color="k", lw=0.6)
            _length_axis(ax)
            ax.set_ylim(0.0, 1.05)
            ax.set_title(f"{r:g} rpm, {w:g} N")
            ax.set_ylabel("impact position x_i / L")
    axes[0, 0].legend(fontsize=7, loc="lower right")
    fig.suptitle("Where the exit impact falls (eq. 17 assumes 0.5)")
    save_figure(fig, path)


# --------------------------------------------------------------------------------------------------------------
# The study
# --------------------------------------------------------------------------------------------------------------

def _report(errors: pd.DataFrame, bnd: pd.DataFrame, paper_break: float, columns, seconds: float) -> str:
    return "\n".join([
        "# Timing study: eq. 17, its engine correction and the regressors vs the true length", "",
        f"Bearing {BEARING}, depth {DEPTH_MM:g} mm, {len(LENGTHS_MM)} lengths {LENGTHS_MM[0]:g}-{LENGTHS_MM[-1]:g} mm "
        f"(log-spaced), speeds {', '.join(f'{r:g}' for r in RPMS)} rpm, loads {', '.join(f'{w:g}' for w in LOADS_N)} "
        f"N; one {DURATION_S:g} s window at {FS_HZ / 1e3:g} kHz per point, cage slip {CAGE_SLIP:g} with per-ball "
        f"offsets, the default sensor chain at {SNR_DB:g} dB. Regimes from each window's own ground truth. "
        f"{seconds:.0f} s.", "",
        "Estimators: " + "; ".join(f"`{k}`: {RULES.get(k, 'a regressor passed in')}" for k in columns) + ".", "",
        "## Error per regime", "",
        "`estimated_pct`: share of windows with an estimate (the signal rules give none where no impact stands out "
        "of the noise); errors over those.", "",
        markdown_table(errors), "",
        "## Regime boundaries [mm]: engine (bisection) and geometric estimates", "",
        "floor: first exit contact after the entry; lift-off: the ball loses both contacts; break: first bottom "
        "strike. Geometric: floor sqrt(2 r_b delta_out r_o / rho_0); lift-off 2 sqrt(2 r_b delta r_o / rho_0) "
        "(docs/model.md's sag criterion); break: arc over the entry corner, then free flight to the depth "
        "(`break_length_mm`); static: a ball on both corners touches the bottom.", "",
        markdown_table(bnd), "",
        f"Break length at the paper's {PAPER_RPM:g} rpm, {PAPER_LOAD_N:g} N, {DEPTH_MM:g} mm (engine): "
        f"{paper_break:.3f} mm.", "",
    ])


def run_timing_study(out_dir, models=(), progress=True) -> list[str]:
    """Run the timing study and write its table, sweep and figures (``spallsim evaluate timing``).

    Parameters
    ----------
    out_dir : str or os.PathLike
        Output folder (created): ``timing.md``, ``timing_sweep.csv``, ``timing_boundaries.csv``,
        ``timing_estimates.png``, ``timing_fraction.png``.
    models : sequence of (str, regressor)
        Fitted length regressors on corpus rows, compared on the same windows.
    progress : bool
        Print each stage as it starts.

    Returns
    -------
    list of str
        Summary lines; the last is ``corrected_mae_pct=<x> eq17_mae_pct=<z> break_length_mm=<y>``: x and z the
        mean absolute percentage errors between the floor and the break length of the engine-corrected and the
        raw rule, both on the signal (windows with an estimate), y the engine's break length at the paper's
        operating point.
    """
    from spallsim.plotting import check_out_dir, check_plotting

    check_plotting()
    out = check_out_dir(out_dir)
    out.mkdir(exist_ok=True)
    t0 = time.perf_counter()
    say = print if progress else (lambda *_: None)
    b = Bearing.from_catalog(BEARING)
    say(f"timing study: simulating {len(LENGTHS_MM) * len(RPMS) * len(LOADS_N)} windows")
    rows = sweep_rows()
    say("timing study: estimating")
    est = estimates(rows, models)
    say("timing study: regime boundaries in the engine")
    bnd = boundaries(b)
    paper_break = engine_boundary_mm("break", b, PAPER_RPM, PAPER_LOAD_N, DEPTH_MM)
    columns = [*RULES, *(name for name, _ in models)]
    errors = error_table(est, columns)
    plot_estimates(est, bnd, columns, Path(out) / "timing_estimates.png")
    plot_impact_fraction(est, bnd, Path(out) / "timing_fraction.png", b)
    seconds = time.perf_counter() - t0
    write_text_atomic(Path(out) / "timing_sweep.csv", est.to_csv(index=False))
    write_text_atomic(Path(out) / "timing_boundaries.csv", bnd.to_csv(index=False))
    write_text_atomic(Path(out) / "timing.md", _report(errors, bnd, paper_break, columns, seconds))
    band = errors[errors["regime"] == "floor to break"].set_index("estimator")
    lines = [f"{name}: floor-to-break MAE {band.loc[name, 'mae_pct']:.1f} %, bias {band.loc[name, 'bias_pct']:+.1f} %,"
             f" estimated {band.loc[name, 'estimated_pct']:.0f} % of {band.loc[name, 'windows']} windows"
             for name in columns]
    lines.append(f"wrote {out}/timing.md, timing_sweep.csv, timing_boundaries.csv, timing_estimates.png, "
                 f"timing_fraction.png in {seconds:.0f} s")
    lines.append(f"corrected_mae_pct={band.loc['corrected_signal', 'mae_pct']:.2f} "
                 f"eq17_mae_pct={band.loc['eq17_signal', 'mae_pct']:.2f} break_length_mm={paper_break:.3f}")
    return lines
