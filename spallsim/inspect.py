"""A first look at a corpus (``spallsim inspect``): a label summary and one figure per fault class.

A command module above :mod:`spallsim.models`, whose squared envelope spectrum the figures show: README, "Layout".
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from spallsim.datasets.readers import load_arrays
from spallsim.models.spectra import squared_envelope_spectrum


def label_summary(corpus_dir) -> pd.DataFrame:
    """Windows per split and class, with the ranges of the main labels."""
    _, labels = load_arrays(corpus_dir, columns=["split", "fault", "rpm", "load_n", "defect_length_mm", "snr_db"])
    g = labels.groupby(["split", "fault"])
    return pd.DataFrame({
        "windows": g.size(),
        "rpm": g["rpm"].agg(lambda x: f"{x.min():.0f}-{x.max():.0f}"),
        "load_n": g["load_n"].agg(lambda x: f"{x.min():.0f}-{x.max():.0f}"),
        "length_mm": g["defect_length_mm"].agg(lambda x: "-" if x.isna().all() else f"{x.min():.2f}-{x.max():.2f}"),
        "snr_db": g["snr_db"].agg(lambda x: f"{x.min():.0f}-{x.max():.0f}"),
    })


def plot_classes(corpus_dir, out_dir) -> list[Path]:
    """One PNG per fault class: a window with its true events, and its squared envelope spectrum."""
    from spallsim.plotting import new_figure, save_figure  # matplotlib, the optional plot extra

    X, labels = load_arrays(corpus_dir, columns=["fault", "fs_hz", "events", "bpfo_hz", "bpfi_hz", "bsf_hz",
                                                  "shaft_hz", "sample_id", "rpm"])
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    for fault, rows in labels.groupby("fault"):
        i = rows.index[0]
        r = labels.loc[i]
        fig = new_figure(figsize=(9, 6))
        ax_t, ax_f = fig.subplots(2, 1)
        t = np.arange(X.shape[1]) / r.fs_hz
        ax_t.plot(t * 1e3, X[i], lw=0.5, color="k")
        for e in r.events:
            for key, color in (("t_entry", "tab:green"), ("t_exit_impact", "tab:red")):
                if e[key] is not None and np.isfinite(e[key]):
                    ax_t.axvline(e[key] * 1e3, color=color, lw=0.8, ls="--")
        ax_t.set(xlabel="time [ms] (green: entry, red: exit impact)", ylabel="signal [g]",
                 title=f"{fault}: sample {r.sample_id}, {r.rpm:.0f} rpm")
        f, s = squared_envelope_spectrum(X[i].astype(float), r.fs_hz, band_hz=(2000.0, 10000.0))
        keep = f < 8 * r.bpfi_hz
        ax_f.plot(f[keep], s[keep], lw=0.7, color="k")
        for name, freq, color in (("BPFO", r.bpfo_hz, "tab:red"), ("BPFI", r.bpfi_hz, "tab:blue"),
                                  ("2xBSF", 2 * r.bsf_hz, "tab:purple"), ("shaft", r.shaft_hz, "tab:gray")):
            for k in range(1, 4):
                ax_f.axvline(k * freq, color=color, lw=0.6, ls=":", label=name if k == 1 else None)
        ax_f.set(xlabel="frequency [Hz]", ylabel="squared envelope spectrum")
        ax_f.legend(fontsize=7, loc="upper right")
        path = out / f"{fault}.png"
        save_figure(fig, path)
        paths.append(path)
    return paths
