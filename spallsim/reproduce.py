"""Reproduce the paper's Figures 5 and 7 and its eq. 17 numbers (Moazen-Ahmadi & Howard 2013), and show
each fault type's signature.

:func:`reproduce_paper` simulates the paper's two defects, zooms on the first complete ball pass of
each, draws the figures and writes a Markdown table of the key numbers. :func:`reproduce_faults`
draws one figure per fault type (waveform, squared envelope spectrum with the fault orders). The figure code needs
matplotlib (the optional ``plot`` extra) through :mod:`spallsim.plotting`: imported when a figure is made and
always drawn on the Agg canvas, so nothing here touches pyplot's global state or needs a display.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd

from spallsim.datasets import markdown_table, write_text_atomic
from spallsim.gen import BallDefect, Bearing, Case, InnerRaceDefect, Operating, OuterRaceDefect, simulate_batch
from spallsim.models import eq17_length_mm
from spallsim.models.spectra import line_to_background_db, squared_envelope_spectrum
from spallsim.plotting import (  # noqa: F401  (the first two kept importable from here)
    PLOT_HINT,
    PlotExtraMissing,
    check_out_dir,
    check_plotting,
    new_figure,
    save_figure,
)

PAPER_BEARING = "6205"
PAPER_OPERATING = Operating(rpm=1200.0, load_n=1000.0)
PAPER_FS_HZ = 48000.0
# The paper's 30 kHz resonance lies above a 48 kHz sensor's Nyquist frequency: the anti-aliased
# signal keeps only its low-frequency skirt, so panel (a) also shows the full-band response.
WIDEBAND_FS_HZ = 192000.0
PAPER_DEFECTS = {"case1": OuterRaceDefect(1.1, 0.25), "case2": OuterRaceDefect(6.93, 0.25)}
PAPER_T_I_SAMPLES, PAPER_LENGTH_MM = 23, 1.11  # printed for Fig. 5
PAPER_BOTTOM_CONTACT_SAMPLES = 10  # Fig. 7(b): bottom contact from 1870 to 1880 samples
DURATION_S = 0.03  # long enough for one complete pass of the 6.93 mm defect after the window opens

# docs/model.md's ground-truth event names ("Ground-truth events"), with the paper's numbered Fig. 7 characteristics.
EVENTS = {
    "entry": ("entry", "1 rolling element entry", "tab:green"),
    "liftoff": ("lift-off", "2 loses contact; neighbours take the load", "tab:olive"),
    "bottom": ("bottom strike", "3 B-OR impact", "tab:purple"),
    "inner_impact": ("inner-race impact", "4 B-IR impact", "tab:brown"),
    "exit_impact": ("exit impact", "5 exit, re-stressing", "tab:red"),
    "exit": ("exit", "-", "tab:gray"),
}
FORCES = {"q_inner": "inner race", "q_surface": "outer surface / bottom", "q_entry_edge": "entry edge",
          "q_exit_edge": "exit edge"}


# --- analysis of one ball pass -------------------------------------------------------------------
def first_complete_pass(events):
    """The first ball pass with both entry and exit inside the window.

    Parameters
    ----------
    events : pandas.DataFrame
        ``SimulationResult.events``.

    Returns
    -------
    pandas.Series
        Its row.
    """
    full = events[events["t_entry"].notna() & events["t_exit"].notna()]
    if full.empty:
        raise ValueError("events has no complete ball pass; simulate a longer duration_s")
    return full.iloc[0]


def contact_onsets(t, q, t_from, t_to) -> np.ndarray:
    """Grid times [s] in [t_from, t_to] at which a contact force goes from zero to positive.

    Parameters
    ----------
    t : ndarray
        Trace grid [s].
    q : ndarray
        One ball's contact force on that grid [N].
    t_from, t_to : float
        Interval [s].

    Returns
    -------
    ndarray
        First positive sample of each contact [s]; separations shorter than a grid step are not seen.
    """
    on = t[np.flatnonzero((q[1:] > 0.0) & (q[:-1] <= 0.0)) + 1]
    return on[(on >= t_from) & (on <= t_to)]


def _first_after(t, mask, t_from) -> float:
    """First grid time >= t_from where ``mask`` holds [s]; NaN if none, or if t_from is NaN."""
    idx = np.flatnonzero(mask & (t >= t_from))
    return float(t[idx[0]]) if idx.size else math.nan


def inner_race_impact(traces, ball: int, t_liftoff: float) -> float:
    """First time after lift-off at which the ball's inner-race force is positive again [s].

    Parameters
    ----------
    traces : dict
        ``SimulationResult.traces``.
    ball : int
        Ball index.
    t_liftoff : float
        Lift-off time [s]; NaN gives NaN.

    Returns
    -------
    float
        NaN when the ball never lifts off or never touches the inner race again in the window.
    """
    t, q = traces["t"], traces["q_inner"][ball]
    # Start from the first unloaded grid sample: the event's interpolated lift-off time may fall
    # just before the last loaded sample.
    return _first_after(t, q > 0.0, _first_after(t, q <= 0.0, t_liftoff))


def neighbour_loads(traces, ball: int, t_entry: float, t_from: float, t_to: float) -> list[dict]:
    """Inner-race forces of balls j - 1 and j + 1 before entry and while ball j is unloaded.

    Parameters
    ----------
    traces : dict
        ``SimulationResult.traces``.
    ball : int
        Index j of the ball in the defect.
    t_entry : float
        Its entry time [s]; the neighbours' reference is the last grid sample before it.
    t_from, t_to : float
        The interval in which ball j carries no inner-race load (lift-off to inner-race impact) [s].

    Returns
    -------
    list of dict
        Per neighbour: ``ball``, ``role`` (j - 1 lags, j + 1 leads in the rolling direction),
        ``before_entry_n`` and ``max_unloaded_n`` [N], and ``rose``. NaN and False for an empty interval.
    """
    t, q_in = traces["t"], traces["q_inner"]
    before = max(int(np.searchsorted(t, t_entry)) - 1, 0)
    during = (t >= t_from) & (t <= t_to)
    out = []
    for role, k in (("lagging, j-1", (ball - 1) % len(q_in)), ("leading, j+1", (ball + 1) % len(q_in))):
        peak = float(q_in[k, during].max()) if during.any() else math.nan
        ref = float(q_in[k, before])
        out.append({"ball": k, "role": role, "before_entry_n": ref, "max_unloaded_n": peak, "rose": bool(peak > ref)})
    return out


def analyse_pass(result) -> dict:
    """Events, eq. 17 and load sharing of the first complete ball pass of a simulation with traces.

    Parameters
    ----------
    result : spallsim.gen.SimulationResult
        Simulated with ``traces=True`` and an outer-race defect.

    Returns
    -------
    dict
        ``ball``; ``times_s`` (entry, liftoff, bottom, inner_impact, exit_impact, exit [s from the
        window start], NaN where absent); ``exit_edge_contacts_s`` (onsets of every exit-edge contact,
        the first being the exit impact); ``t_i_samples`` (entry to exit impact at fs);
        ``eq17_length_mm``, ``true_length_mm``, ``impact_fraction`` (of the defect span at the exit
        impact); ``bottom_contact_samples``; ``neighbours`` (see :func:`neighbour_loads`).
    """
    tr, fs, case = result.traces, result.fs_hz, result.case
    if tr is None or case.defect is None:
        raise ValueError("result must come from a defective bearing simulated with traces=True")
    row = first_complete_pass(result.events)
    j = int(row["ball"])
    times = {"entry": row["t_entry"], "liftoff": row["t_liftoff"], "bottom": row["t_bottom"],
             "inner_impact": inner_race_impact(tr, j, row["t_liftoff"]), "exit_impact": row["t_exit_impact"],
             "exit": row["t_exit"]}
    times = {k: float(v) for k, v in times.items()}
    t_i = (times["exit_impact"] - times["entry"]) * fs
    bottom_end = _first_after(tr["t"], tr["q_surface"][j] <= 0.0, times["bottom"])  # NaN without a strike
    b = case.bearing
    return {
        "ball": j,
        "times_s": times,
        "exit_edge_contacts_s": contact_onsets(tr["t"], tr["q_exit_edge"][j], times["entry"], times["exit"]).tolist(),
        "t_i_samples": t_i,
        "eq17_length_mm": float(eq17_length_mm(t_i, case.operating.rpm, b.pitch_diameter_mm, b.ball_diameter_mm, fs)),
        "true_length_mm": case.defect.length_mm,
        "impact_fraction": (times["exit_impact"] - times["entry"]) / (times["exit"] - times["entry"]),
        "bottom_contact_samples": (bottom_end - times["bottom"]) * fs,
        "neighbours": neighbour_loads(tr, j, times["entry"], times["liftoff"], times["inner_impact"]),
    }


# --- figures -----------------------------------------------------------------------------------
def _mark_events(axes, times: dict, fs: float) -> list:
    """Vertical lines at the finite event times [samples] on every axis; handles for one legend."""
    handles = []
    for key, t in times.items():
        if not np.isfinite(t):
            continue
        name, paper, colour = EVENTS[key]
        label = name if paper == "-" else f"{name} ({paper})"
        for ax in axes:
            line = ax.axvline(t * fs, color=colour, lw=1.0, ls="--", label=label)
        handles.append(line)
    return handles


def plot_pass(result, analysis: dict, path, *, neighbours: bool = False, title: str = "", wideband=None) -> None:
    """Paper Fig. 5 / 7 for one ball pass: sensor signal, ball trace, contact forces [, neighbours].

    Parameters
    ----------
    result : spallsim.gen.SimulationResult
        With traces.
    analysis : dict
        :func:`analyse_pass` of ``result``.
    path : str or os.PathLike
        PNG file, written atomically.
    neighbours : bool
        Add panel (d): inner-race forces of balls j - 1, j, j + 1 (Fig. 7(d)).
    title : str
        Figure title.
    wideband : spallsim.gen.SimulationResult, optional
        The same case sampled faster, drawn under the sensor signal in panel (a).
    """
    tr, fs, b, j = result.traces, result.fs_hz, result.case.bearing, analysis["ball"]
    times = analysis["times_s"]
    span = times["exit"] - times["entry"]
    t0, t1 = times["entry"] - max(0.15 * span, 2e-4), times["exit"] + max(0.15 * span, 2e-4)
    fig = new_figure(figsize=(9, 10 if neighbours else 8))
    axes = fig.subplots(4 if neighbours else 3, 1, sharex=True)
    n = np.arange(result.t.size)
    sel = (result.t >= t0) & (result.t <= t1)
    if wideband is not None:
        w = (wideband.t >= t0) & (wideband.t <= t1)
        axes[0].plot(wideband.t[w] * fs, wideband.acceleration[w], color="tab:blue", lw=0.7,
                     label=f"full band ({wideband.fs_hz / 1e3:g} kHz sampling)")
    axes[0].plot(n[sel], result.acceleration[sel], ".-", color="k", lw=0.8, ms=3,
                 label=f"sensor at {fs / 1e3:g} kHz, anti-aliased")
    axes[0].set_ylabel("(a) resonator accel. [m/s$^2$]")
    axes[0].legend(loc="lower left", fontsize=7)
    g = (tr["t"] >= t0) & (tr["t"] <= t1)
    x = tr["t"][g] * fs
    axes[1].plot(x, (tr["rho_m"][j, g] + b.r_ball_m) * 1e3, color="k", lw=1.0)
    axes[1].axhline(b.r_outer_m * 1e3, color="0.6", lw=0.8, label="raceway $r_o$")
    if np.isfinite(times["bottom"]):
        axes[1].axhline((b.r_outer_m * 1e3 + result.case.defect.depth_mm), color="0.3", lw=0.8, ls=":",
                        label=r"defect bottom $r_o+\Delta$")
    axes[1].set_ylabel(rf"(b) ball {j}: $\rho+r_b$ [mm]")
    axes[1].legend(loc="lower left", fontsize=7)
    for key, label in FORCES.items():
        axes[2].plot(x, tr[key][j, g], lw=1.0, label=label)
    onsets = np.asarray(analysis["exit_edge_contacts_s"])
    axes[2].plot(onsets * fs, np.zeros_like(onsets), "v", color="tab:red", ms=6,
                 label=f"exit-edge contact onsets ({onsets.size})")
    axes[2].set_ylabel(f"(c) ball {j} forces [N]")
    axes[2].legend(loc="upper right", fontsize=7)
    if neighbours:
        for nb in analysis["neighbours"][:1] + [{"ball": j, "role": "in the defect"}] + analysis["neighbours"][1:]:
            axes[3].plot(x, tr["q_inner"][nb["ball"], g], lw=1.0, label=f"ball {nb['ball']} ({nb['role']})")
        axes[3].set_ylabel("(d) inner-race forces [N]")
        axes[3].legend(loc="upper right", fontsize=7)
    handles = _mark_events(axes, times, fs)
    axes[-1].set_xlabel(f"sample at {fs / 1e3:g} kHz (from the window start)")
    fig.legend(handles=handles, loc="outside lower center", ncols=2, fontsize=8)
    fig.suptitle(title, fontsize=10)
    save_figure(fig, path)


def plot_run(result, path) -> None:
    """Sensor acceleration against time with every entry and exit impact marked.

    Parameters
    ----------
    result : spallsim.gen.SimulationResult
    path : str or os.PathLike
        PNG file, written atomically.
    """
    fig = new_figure(figsize=(10, 4))
    ax = fig.subplots()
    ax.plot(result.t * 1e3, result.acceleration, color="k", lw=0.6)
    for key in ("entry", "exit_impact"):
        name, _, colour = EVENTS[key]
        t = result.events[f"t_{key}"].dropna().to_numpy()
        ax.vlines(t * 1e3, 0, 1, transform=ax.get_xaxis_transform(), colors=colour, lw=0.8, ls="--",
                  label=f"{name} ({t.size})")
    ax.set_xlabel("time [ms]")
    ax.set_ylabel("sensor acceleration [m/s$^2$]")
    ax.set_title(result.case.describe(), fontsize=9)
    ax.legend(loc="upper right", fontsize=8)
    save_figure(fig, path)


# --- the paper's table ---------------------------------------------------------------------------
def _rel(t: float, entry: float, fs: float) -> str:
    """'ms | samples' cells of an event time relative to entry; n/a when it does not occur."""
    if not np.isfinite(t):
        return "n/a | n/a"
    return f"{(t - entry) * 1e3:.3f} | {(t - entry) * fs:.1f}"


def _paper_eq17_note(fs: float) -> str:
    paper = Bearing.from_catalog("paper")
    per_sample = float(eq17_length_mm(1.0, PAPER_OPERATING.rpm, paper.pitch_diameter_mm, paper.ball_diameter_mm, 1.0))
    return (f"Eq. 17 on the paper's own T_i = {PAPER_T_I_SAMPLES} samples (D_p = {paper.pitch_diameter_mm:g}, "
            f"D_b = {paper.ball_diameter_mm:g} mm) gives {PAPER_T_I_SAMPLES * per_sample / fs:.3f} mm at "
            f"{fs / 1e3:g} kHz; its {PAPER_LENGTH_MM} mm implies fs = "
            f"{PAPER_T_I_SAMPLES * per_sample / PAPER_LENGTH_MM / 1e3:.1f} kHz.")


def _case1_table(a: dict, fs: float) -> list[str]:
    return [
        f"## Case 1: {a['true_length_mm']:g} mm defect (Fig. 5), eq. 17",
        "",
        f"First complete pass: ball {a['ball']}.",
        "",
        "| quantity | simulated | paper |",
        "|---|---|---|",
        f"| T_i = (t_exit_impact - t_entry) fs [samples] | {a['t_i_samples']:.1f} | {PAPER_T_I_SAMPLES} |",
        f"| eq. 17 length [mm] | {a['eq17_length_mm']:.3f} | {PAPER_LENGTH_MM} |",
        f"| true length [mm] | {a['true_length_mm']:g} | 1.1 |",
        f"| exit impact, fraction of the defect span | {a['impact_fraction']:.2f} | 0.5 (half-way) |",
        "",
        _paper_eq17_note(fs),
    ]


def _case2_table(a: dict, fs: float) -> list[str]:
    t, entry = a["times_s"], a["times_s"]["entry"]
    contacts = a["exit_edge_contacts_s"]
    n_ex = len(contacts)
    rows = [(EVENTS[k][0], EVENTS[k][1], t[k]) for k in ("entry", "liftoff", "bottom", "inner_impact")]
    rows.append((f"exit impact (exit-edge contact 1 of {n_ex})", EVENTS["exit_impact"][1], t["exit_impact"]))
    rows += [(f"exit-edge contact {i} of {n_ex}", "5 multiple exit impacts", c) for i, c in enumerate(contacts[1:], 2)]
    rows.append((EVENTS["exit"][0], EVENTS["exit"][1], t["exit"]))
    err = 100 * (a["eq17_length_mm"] / a["true_length_mm"] - 1)
    lines = [
        f"## Case 2: {a['true_length_mm']:g} mm defect (Fig. 7), event sequence",
        "",
        f"First complete pass: ball j = {a['ball']}. Times relative to its entry.",
        "",
        "| event | paper (Fig. 7) | t - t_entry [ms] | [samples] |",
        "|---|---|---|---|",
        *[f"| {name} | {paper} | {_rel(time, entry, fs)} |" for name, paper, time in rows],
        "",
        f"- Exit-edge contact onsets: {n_ex} ({'multiple exit impacts' if n_ex > 1 else 'a single exit impact'}).",
        f"- Bottom contact lasts {a['bottom_contact_samples']:.1f} samples (paper: {PAPER_BOTTOM_CONTACT_SAMPLES}).",
        f"- Eq. 17: T_i = {a['t_i_samples']:.1f} samples gives {a['eq17_length_mm']:.2f} mm against the true "
        f"{a['true_length_mm']:g} mm ({err:+.0f} %): biased, as the paper says, because the exit impact comes "
        f"at {a['impact_fraction']:.2f} of the span, not half-way.",
        "",
        "Inner-race load of the neighbours while ball j carries none (lift-off to inner-race impact):",
        "",
        "| ball | role | q_inner before entry [N] | max while ball j unloaded [N] | rose |",
        "|---|---|---|---|---|",
    ]
    lines += [f"| {nb['ball']} | {nb['role']} | {nb['before_entry_n']:.0f} | {nb['max_unloaded_n']:.0f} | "
              f"{'yes' if nb['rose'] else 'no'} |" for nb in a["neighbours"]]
    return lines


def paper_table(case1: dict, case2: dict, fs_hz: float) -> str:
    """The Markdown table of ``paper_table.md`` from two :func:`analyse_pass` results."""
    op = PAPER_OPERATING
    head = [
        "# Paper reproduction: Moazen-Ahmadi & Howard (2013), Figs. 5 and 7",
        "",
        f"Bearing {PAPER_BEARING}, {op.rpm:g} rpm, {op.load_n:g} N, outer-race defect 0.25 mm deep centred in the "
        f"load zone, sensor at {fs_hz / 1e3:g} kHz, dynamics preset `paper`. Event times are the simulation's "
        "ground truth (docs/model.md names; ball indices from 0), the inner-race impact and exit-edge contacts come "
        "from the contact-force traces.",
        "",
    ]
    return "\n".join(head + _case1_table(case1, fs_hz) + [""] + _case2_table(case2, fs_hz)) + "\n"


def summary(numbers: dict) -> list[str]:
    """Short printable lines of :func:`reproduce_paper`'s numbers."""
    c1, c2 = numbers["case1"], numbers["case2"]
    entry = c2["times_s"]["entry"]
    seq = ", ".join(f"{EVENTS[k][0]} {(t - entry) * 1e3:.3f} ms" for k, t in c2["times_s"].items() if np.isfinite(t))
    rose = "/".join("yes" if nb["rose"] else "no" for nb in c2["neighbours"])
    return [
        f"case 1: T_i = {c1['t_i_samples']:.1f} samples, eq. 17 length {c1['eq17_length_mm']:.3f} mm "
        f"(true {c1['true_length_mm']:g} mm; paper {PAPER_T_I_SAMPLES} samples, {PAPER_LENGTH_MM} mm)",
        f"case 2: {seq}; {len(c2['exit_edge_contacts_s'])} exit-edge contacts; eq. 17 length "
        f"{c2['eq17_length_mm']:.2f} mm (true {c2['true_length_mm']:g} mm); neighbours' load rose: {rose}",
        "wrote " + ", ".join(numbers["files"]),
    ]


def reproduce_paper(out_dir) -> dict:
    """Simulate the paper's two cases and write ``case1.png``, ``case2.png`` and ``paper_table.md``.

    Parameters
    ----------
    out_dir : str or os.PathLike
        Output folder; created if missing (its parent must exist). Files are written atomically,
        and only after both simulations succeeded.

    Returns
    -------
    dict
        ``case1`` and ``case2``: :func:`analyse_pass` of each; ``files``: the paths written.
    """
    out = check_out_dir(out_dir)
    check_plotting()
    bearing = Bearing.from_catalog(PAPER_BEARING)
    cases = [Case(bearing, d, PAPER_OPERATING) for d in PAPER_DEFECTS.values()]
    res1, res2 = simulate_batch(cases, DURATION_S, PAPER_FS_HZ, traces=True)
    wide1, wide2 = simulate_batch(cases, DURATION_S, WIDEBAND_FS_HZ)
    a1, a2 = analyse_pass(res1), analyse_pass(res2)
    out.mkdir(exist_ok=True)
    files = [out / "case1.png", out / "case2.png", out / "paper_table.md"]
    plot_pass(res1, a1, files[0], title=f"cf. paper Fig. 5: {res1.case.describe()}", wideband=wide1)
    plot_pass(res2, a2, files[1], neighbours=True, title=f"cf. paper Fig. 7: {res2.case.describe()}",
              wideband=wide2)
    write_text_atomic(files[2], paper_table(a1, a2, PAPER_FS_HZ))
    return {"case1": a1, "case2": a2, "files": [str(f) for f in files]}


# --- one figure per fault type ---------------------------------------------------------------------
FAULTS_FS_HZ = 96000.0  # the 30 kHz resonance inside the band
FAULTS_BAND_HZ = (20e3, 40e3)
FAULTS_DURATION_S = 1.0


def fault_cases() -> dict:
    """The fault types beside each other: a 6205 at 1200 rpm and 1 kN, 1 x 0.2 mm defects."""
    b = Bearing.from_catalog(PAPER_BEARING)
    defects = {"outer_race": OuterRaceDefect(1.0, 0.2), "inner_race": InnerRaceDefect(1.0, 0.2),
               "ball": BallDefect(1.0, 0.2), "multiple": (OuterRaceDefect(1.0, 0.2), InnerRaceDefect(0.8, 0.15, 90.0))}
    return {k: Case(b, d, PAPER_OPERATING, ball0_angle_deg=0.0) for k, d in defects.items()}


def fault_lines(bearing, rpm: float) -> dict:
    """The lines each fault type should show in the squared envelope spectrum [Hz]: its fault
    frequency and the sidebands of its modulation."""
    ff = bearing.fault_frequencies(rpm)
    return {"BPFO": ff.bpfo_hz, "BPFI": ff.bpfi_hz, "BPFI - f_r": ff.bpfi_hz - ff.shaft_hz,
            "BPFI + f_r": ff.bpfi_hz + ff.shaft_hz, "2 BSF": 2 * ff.bsf_hz, "2 BSF - FTF": 2 * ff.bsf_hz - ff.ftf_hz,
            "2 BSF + FTF": 2 * ff.bsf_hz + ff.ftf_hz}


def plot_fault(result, f, s, path) -> None:
    """Waveform with the passes marked (exit impacts by race), and the squared envelope spectrum ``f`` [Hz],
    ``s`` against shaft order with the fault orders marked."""
    b, rpm = result.case.bearing, result.case.operating.rpm
    fr = b.fault_frequencies(rpm).shaft_hz
    fig = new_figure(figsize=(10, 6.5))
    ax_t, ax_f = fig.subplots(2, 1)
    show = result.t < 0.1
    ax_t.plot(result.t[show] * 1e3, result.acceleration[show], color="k", lw=0.5)
    for race, colour in (("outer", "tab:red"), ("inner", "tab:blue")):
        t = result.events.loc[result.events["race"] == race, "t_exit_impact"].dropna().to_numpy()
        t = t[t < 0.1]
        ax_t.vlines(t * 1e3, 0, 1, transform=ax_t.get_xaxis_transform(), colors=colour, lw=0.8, ls="--",
                    label=f"exit impact, {race} race ({t.size})")
    ax_t.set_xlabel("time [ms]")
    ax_t.set_ylabel("acceleration [m/s$^2$]")
    ax_t.legend(loc="upper right", fontsize=8)
    ax_t.set_title(result.case.describe(), fontsize=9)
    keep = (f > 0) & (f < 12 * fr)
    ax_f.plot(f[keep] / fr, s[keep], color="k", lw=0.7)
    orders = b.fault_frequencies(rpm).orders()
    for (name, order), colour in zip((("BPFO", orders["bpfo"]), ("BPFI", orders["bpfi"]),
                                      ("2 BSF", 2 * orders["bsf"]), ("FTF", orders["ftf"])),
                                     ("tab:red", "tab:blue", "tab:green", "tab:purple"), strict=True):
        ax_f.axvline(order, color=colour, lw=0.8, ls=":", label=f"{name} {order:.3f}")
    ax_f.set_xlabel(f"order of the shaft speed ({fr:g} Hz)")
    ax_f.set_ylabel(f"squared envelope, {FAULTS_BAND_HZ[0] / 1e3:g}-{FAULTS_BAND_HZ[1] / 1e3:g} kHz")
    ax_f.legend(loc="upper right", fontsize=8)
    save_figure(fig, path)


def reproduce_faults(out_dir) -> dict:
    """Simulate each fault type for 1 s and write ``{fault}.png`` and ``faults_table.md``: the height
    of each expected envelope line over its local background [dB].

    Parameters
    ----------
    out_dir : str or os.PathLike
        Output folder; created if missing (its parent must exist).

    Returns
    -------
    dict
        ``lines``: {fault: {line: dB}}; ``files``: the paths written.
    """
    out = check_out_dir(out_dir)
    check_plotting()
    cases = fault_cases()
    results = dict(zip(cases, simulate_batch(list(cases.values()), FAULTS_DURATION_S, FAULTS_FS_HZ), strict=True))
    out.mkdir(exist_ok=True)
    lines, files = {}, []
    for name, r in results.items():
        f, s = squared_envelope_spectrum(r.acceleration, r.fs_hz, band_hz=FAULTS_BAND_HZ)
        lines[name] = {k: line_to_background_db(f, s, v, 0.6)
                       for k, v in fault_lines(r.case.bearing, r.case.operating.rpm).items()}
        files.append(out / f"{name}.png")
        plot_fault(r, f, s, files[-1])
    table = ["# Squared envelope lines of each fault type", "",
             f"6205, {PAPER_OPERATING.rpm:g} rpm, {PAPER_OPERATING.load_n:g} N, {FAULTS_DURATION_S:g} s at "
             f"{FAULTS_FS_HZ / 1e3:g} kHz, band {FAULTS_BAND_HZ[0] / 1e3:g}-{FAULTS_BAND_HZ[1] / 1e3:g} kHz: "
             "line height over the median of +-10 % around it [dB].", "",
             markdown_table(pd.DataFrame(lines).T.round(1).rename_axis("fault").reset_index())]
    files.append(out / "faults_table.md")
    write_text_atomic(files[-1], "\n".join(table) + "\n")
    return {"lines": lines, "files": [str(p) for p in files]}
