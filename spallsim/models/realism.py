"""The realism report (``spallsim realism``): synthetic windows beside real ones of the same fault class.

Per window, on windows of one length and rate: octave band powers, RMS, kurtosis and crest factor, the fast
kurtogram's band, the squared-envelope line heights at the fault orders and how their harmonics decay (all from
:class:`~spallsim.models.envelope.EnvelopeFeatures`), and the pass-to-pass variation of the impacts' amplitude and
timing at the class's fault period. Per class, the medians of each side, and a domain classifier's AUROC: how well
these features tell a synthetic window from a real one (0.5: indistinguishable, 1: always told apart).
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
import pandas as pd
from sklearn.base import clone
from sklearn.impute import SimpleImputer
from sklearn.linear_model import LogisticRegression
from sklearn.metrics import roc_auc_score
from sklearn.model_selection import StratifiedKFold
from sklearn.pipeline import Pipeline
from sklearn.preprocessing import StandardScaler

from spallsim._validate import check_choice, check_range
from spallsim.datasets import load, markdown_table, write_text_atomic
from spallsim.datasets.cwru import BEARING, FS_HZ
from spallsim.gen import Bearing
from spallsim.models.domain import GEOMETRY, row_bearing
from spallsim.models.envelope import LINE_RULE_CLASSES, EnvelopeClassifier, EnvelopeFeatures, EnvelopeLineRule
from spallsim.models.evaluation import cwru_windows, plot_functions
from spallsim.models.metrics import detection_metrics
from spallsim.models.spectra import _as_signal, fast_kurtogram, squared_envelope

#: The fault classes compared, in report order.
CLASSES = LINE_RULE_CLASSES
#: The envelope line (feature stem of EnvelopeFeatures) whose period each class's impacts follow; a healthy window
#: is read at BPFO, as the reference of what the pass-to-pass statistics give without impacts.
CLASS_LINE = {"healthy": "bpfo", "outer_race": "bpfo", "inner_race": "bpfi", "ball": "bsf2"}
#: Feature stems of the envelope lines and their harmonics.
LINE_STEMS, HARMONICS = ("bpfo", "bpfi", "bsf2", "ftf"), (1, 2, 3)
#: Octaves below Nyquist with a band of their own; everything below the lowest is one more band.
N_OCTAVES = 8
#: Shortest window the report takes [s]: envelope lines need a resolution of 10 Hz or finer.
MIN_WINDOW_S = 0.1
#: Phase bins of the synchronous average that places the first impact.
_PHASE_BINS = 64
#: Zero-padding factor of the envelope spectrum that measures the impact rate (its resolution 1 / (8 T_window)).
_RATE_PADDING = 8
_FLOOR_DB = -200.0
_SIDES = ("synthetic", "real")


# --------------------------------------------------------------------------------------------------------------
# Per window
# --------------------------------------------------------------------------------------------------------------

def octave_bands(fs_hz: float, n_octaves: int = N_OCTAVES) -> list[tuple[float, float]]:
    """Octave bands [Hz] below Nyquist f_N, lowest first: [0, f_N / 2^n], [f_N / 2^n, f_N / 2^(n-1)], ... f_N.

    Parameters
    ----------
    fs_hz : float
        Sampling rate [Hz]; f_N = fs / 2.
    n_octaves : int
        Octave bands below Nyquist; one band more holds everything below them.
    """
    edges = [fs_hz / 2 / 2 ** k for k in range(n_octaves, -1, -1)]
    return [(0.0, edges[0]), *zip(edges[:-1], edges[1:], strict=True)]


def band_powers_db(x: npt.ArrayLike, fs_hz: float, bands: Sequence[tuple[float, float]]) -> np.ndarray:
    """Power in each band relative to the total [dB], from the rFFT of the mean-removed signal.

    Parameters
    ----------
    x : array_like
        1-D signal [u].
    fs_hz : float
        Sampling rate [Hz].
    bands : sequence of (float, float)
        Band edges [Hz], each band [low, high) (the last band also holds its upper edge).

    Returns
    -------
    numpy.ndarray
        10 log10(P_band / P_total) per band [dB]; -200 dB for an empty band.
    """
    x = _as_signal(x)
    p = np.abs(np.fft.rfft(x - x.mean())) ** 2
    f = np.fft.rfftfreq(x.size, 1.0 / fs_hz)
    total = max(float(p.sum()), 1e-300)
    top = bands[-1][1]
    inside = [p[(f >= lo) & ((f < hi) | ((hi == top) & (f <= hi)))].sum() for lo, hi in bands]
    return np.array([10 * np.log10(v / total) if v > 0 else _FLOOR_DB for v in inside])


def fault_line_hz(row: Any, fault: str) -> float:
    """Kinematic frequency [Hz] of the envelope line whose period a ``fault`` window's impacts follow
    (:data:`CLASS_LINE`), from the row's geometry and ``rpm``."""
    line = CLASS_LINE[check_choice("fault", fault, CLASSES)]
    ff = row_bearing(row).fault_frequencies(row.rpm)
    return {"bpfo": ff.bpfo_hz, "bpfi": ff.bpfi_hz, "bsf2": 2 * ff.bsf_hz}[line]


def impact_rate_hz(e: npt.ArrayLike, fs_hz: float, line_hz: float, tolerance: float = 0.02) -> float:
    """The impact rate [Hz]: the squared envelope's strongest line within +-tolerance of ``line_hz`` (slip).

    Parameters
    ----------
    e : array_like
        Squared envelope [u^2] (:func:`~spallsim.models.spectra.squared_envelope`).
    fs_hz : float
        Sampling rate [Hz].
    line_hz : float
        Kinematic line frequency [Hz].
    tolerance : float
        Relative search half-width [-].

    Notes
    -----
    The spectrum is zero-padded 8-fold: over a window of n periods the rate must be known to better than
    1 / n of itself for the expected impact times not to drift by a period.
    """
    e = _as_signal(e)
    n = _RATE_PADDING * e.size
    s = np.abs(np.fft.rfft(e - e.mean(), n))
    f = np.fft.rfftfreq(n, 1.0 / fs_hz)
    near = np.abs(f - line_hz) <= tolerance * line_hz
    return float(f[near][np.argmax(s[near])]) if near.any() else float(line_hz)


def impact_variation(e: npt.ArrayLike, fs_hz: float, period_s: float) -> dict[str, float]:
    """Pass-to-pass variation of the impacts in a squared envelope with a known impact period.

    Parameters
    ----------
    e : array_like
        Squared envelope of the band-passed window [u^2].
    fs_hz : float
        Sampling rate [Hz].
    period_s : float
        Impact period T [s] (:func:`impact_rate_hz`).

    Returns
    -------
    dict
        ``amplitude_cv`` (std / mean of the impacts' envelope peaks sqrt(e) [-]), ``interval_jitter`` (std of the
        intervals between consecutive impacts / T [-]) and ``n_impacts``; NaN for both with fewer than 3 impacts.

    Notes
    -----
    The synchronous average of e over the phase t mod T places the first impact at phase t_0; the k-th impact
    is the peak of e in [t_0 + kT - T/2, t_0 + kT + T/2), for every such window wholly inside the signal.
    """
    e = _as_signal(e)
    per = check_range("period_s", period_s, 0.0, None) * fs_hz  # [samples]
    phase = (np.arange(e.size) / per) % 1.0
    bins = np.minimum((phase * _PHASE_BINS).astype(int), _PHASE_BINS - 1)
    mean = np.bincount(bins, e, _PHASE_BINS) / np.maximum(np.bincount(bins, minlength=_PHASE_BINS), 1)
    t0 = (np.argmax(mean) + 0.5) / _PHASE_BINS * per
    starts = t0 - per / 2 + per * np.arange(-1, int(e.size / per) + 1)
    starts = starts[(starts >= 0) & (starts + per <= e.size)]
    peaks = np.array([int(a) + int(np.argmax(e[int(a):int(a + per)])) for a in starts], dtype=int)
    if peaks.size < 3:
        return {"amplitude_cv": math.nan, "interval_jitter": math.nan, "n_impacts": int(peaks.size)}
    amp = np.sqrt(e[peaks])
    return {"amplitude_cv": float(np.std(amp) / max(np.mean(amp), 1e-300)),
            "interval_jitter": float(np.std(np.diff(peaks)) / per), "n_impacts": int(peaks.size)}


def pass_to_pass(x: npt.ArrayLike, fs_hz: float, line_hz: float, band_hz: tuple[float, float] | None = None,
                 n_levels: int = 6, tolerance: float = 0.02) -> dict[str, float]:
    """:func:`impact_variation` of a window at the rate measured near ``line_hz`` [Hz], in ``band_hz`` [Hz]
    (None: the kurtogram's band); adds ``rate_hz``, the measured impact rate [Hz]."""
    x = _as_signal(x)
    band = fast_kurtogram(x, fs_hz, n_levels).band_hz if band_hz is None else band_hz
    e = squared_envelope(x, fs_hz, band)
    rate = impact_rate_hz(e, fs_hz, line_hz, tolerance)
    return {**impact_variation(e, fs_hz, 1.0 / rate), "rate_hz": rate}


def harmonic_decay_db(heights: npt.ArrayLike) -> float:
    """Least-squares slope of line heights [dB] over harmonics 1, 2, 3, ... [dB per harmonic]."""
    h = np.asarray(heights, float)
    return float(np.polyfit(np.arange(1, h.size + 1), h, 1)[0])


def realism_features(rows: pd.DataFrame, n_levels: int = 6, n_octaves: int = N_OCTAVES) -> pd.DataFrame:
    """The realism features of every window (rows in the shard schema with a ``fault`` column of :data:`CLASSES`).

    Returns
    -------
    pandas.DataFrame
        One row per window: ``band_<lo>_<hi>_db`` (:func:`band_powers_db` over :func:`octave_bands` [dB]),
        ``rms_db`` (20 log10 RMS [dB re 1 signal unit]), ``kurtosis``, ``crest_factor`` [-], ``kurtogram_centre_hz``
        [Hz], ``kurtogram_level`` and ``kurtogram_max`` (the best band's spectral kurtosis [-]), the line heights
        of :class:`EnvelopeFeatures` with 3 harmonics [dB], ``<stem>_decay_db`` (:func:`harmonic_decay_db` of each
        line's harmonics 1-3 [dB per harmonic]), ``amplitude_cv`` and ``interval_jitter`` (:func:`pass_to_pass` at
        the class's line, :data:`CLASS_LINE`) [-].
    """
    lines = EnvelopeFeatures(n_levels=n_levels, n_harmonics=len(HARMONICS)).fit(rows)
    table = pd.DataFrame(lines.transform(rows), columns=lines.get_feature_names_out())
    rms = table.pop("rms").to_numpy(float)
    table.insert(0, "rms_db", 20 * np.log10(np.maximum(rms, 1e-300)))
    for stem in LINE_STEMS:
        table[f"{stem}_decay_db"] = [harmonic_decay_db(v) for v in table[[f"{stem}_h{h}_db" for h in HARMONICS]]
                                     .to_numpy()]
    fs = float(rows["fs_hz"].iloc[0])
    bands = octave_bands(fs, n_octaves)
    per_window = [_window_features(r, bands, n_levels) for r in rows.itertuples(index=False)]
    names = [f"band_{lo:g}_{hi:g}_db" for lo, hi in bands]
    return pd.concat([pd.DataFrame([w[0] for w in per_window], columns=names), table,
                      pd.DataFrame([w[1] for w in per_window])], axis=1)


def _window_features(r: Any, bands: Sequence[tuple[float, float]], n_levels: int) -> tuple[np.ndarray, dict]:
    """Band powers [dB] and a dict of the kurtogram and pass-to-pass features of one row."""
    x = _as_signal(r.signal)
    k = fast_kurtogram(x, r.fs_hz, n_levels)
    p2p = pass_to_pass(x, r.fs_hz, fault_line_hz(r, r.fault), k.band_hz)
    return band_powers_db(x, r.fs_hz, bands), {
        "kurtogram_centre_hz": k.centre_hz, "kurtogram_level": k.level, "kurtogram_max": float(np.nanmax(k.kurtosis)),
        "amplitude_cv": p2p["amplitude_cv"], "interval_jitter": p2p["interval_jitter"]}


# --------------------------------------------------------------------------------------------------------------
# Synthetic against real
# --------------------------------------------------------------------------------------------------------------

def domain_auroc(features: npt.ArrayLike, is_real: npt.ArrayLike, groups: npt.ArrayLike | None = None,
                 classifier: Any = None, n_splits: int = 5, n_repeats: int = 5, random_state: int = 0) -> float:
    """Out-of-fold AUROC of a classifier telling real windows from synthetic ones [-].

    Parameters
    ----------
    features : array_like
        Features [windows, features] (NaN allowed: imputed by the training folds' medians).
    is_real : array_like of bool
        Which windows are real.
    groups : array_like, optional
        Class of each window: sample weights give every (side, class) cell the same total weight, so that both
        sides weigh equally and count the classes alike; the folds are stratified on the cells. None: one class.
    classifier : sklearn classifier, optional
        Cloned per fold after a median imputer and a standard scaler; None: logistic regression (C = 1).
    n_splits : int
        Folds (at most the smallest cell's size).
    n_repeats : int
        Cross-validations, each with other shuffled folds; the result is the mean of their AUROCs.
    random_state : int
        Seed of the shuffled folds.

    Returns
    -------
    float
        The weighted AUROC of the out-of-fold probabilities of "real" (0.5: indistinguishable), averaged over the
        repeats; NaN when a cell has fewer than 2 windows or a side none.

    Notes
    -----
    With a few dozen windows per side and some 45 features one cross-validation's AUROC of two halves of one
    corpus scatters by +-0.15 about 0.5 with the folds drawn; the repeats narrow the part the folds add.
    """
    F, y = np.asarray(features, float), np.asarray(is_real, bool)
    groups = np.zeros(y.size, int) if groups is None else np.asarray(groups)
    cells = np.array([f"{side}|{g}" for side, g in zip(y, groups, strict=True)])
    names, counts = np.unique(cells, return_counts=True)
    k = min(int(n_splits), int(counts.min()))
    if k < 2 or y.all() or not y.any():
        return math.nan
    w = 1.0 / counts[np.searchsorted(names, cells)]
    model = Pipeline([("impute", SimpleImputer(strategy="median", keep_empty_features=True)),
                      ("scale", StandardScaler()),
                      ("model", LogisticRegression(C=1.0, max_iter=5000) if classifier is None else clone(classifier))])
    seeds = np.random.SeedSequence(random_state).generate_state(int(n_repeats))
    return float(np.mean([roc_auc_score(y, _out_of_fold(model, F, y, w, StratifiedKFold(k, shuffle=True,
                                                                                         random_state=int(seed)),
                                                        cells), sample_weight=w) for seed in seeds]))


def _out_of_fold(model, F, y, w, folds, strata) -> np.ndarray:
    """Out-of-fold probabilities of class 1 of ``model`` fitted with sample weights ``w`` on each fold's rest."""
    scores = np.empty(y.size)
    for train, test in folds.split(F, strata):
        scores[test] = clone(model).fit(F[train], y[train], model__sample_weight=w[train]).predict_proba(F[test])[:, 1]
    return scores


def class_medians(table: pd.DataFrame, features: Iterable[str], classes: Iterable[str]) -> pd.DataFrame:
    """Median of each feature per class and side: rows (class, side) in ``classes`` order, synthetic before real,
    columns ``features``."""
    medians = table.groupby(["fault", "side"])[list(features)].median()
    return medians.reindex(pd.MultiIndex.from_product([list(classes), _SIDES]))


#: Percentiles of the synthetic distribution outside which a real median counts as not covered by the corpus.
COVERAGE_PERCENTILES = (1.0, 99.0)


def real_percentiles(table: pd.DataFrame, features: Sequence[str], classes: Iterable[str]) -> pd.DataFrame:
    """Where the real windows sit in the synthetic ones: per class (rows) and feature (columns), the share [%] of the
    class's synthetic windows below the real windows' median (ties count half; NaN where a side has no finite
    value). Domain randomisation covers the records where this lies inside :data:`COVERAGE_PERCENTILES`; near 0 or
    100 the corpus never shows what the machine does, whatever a classifier makes of it."""
    rows = {}
    for c in classes:
        side = table[table["fault"] == c]
        syn, real = side[side["side"] == "synthetic"], side[side["side"] == "real"]
        row = {}
        for f in features:
            s, r = syn[f].to_numpy(float), real[f].to_numpy(float)
            s, r = s[np.isfinite(s)], r[np.isfinite(r)]
            m = np.median(r) if r.size else math.nan
            row[f] = 100.0 * (np.mean(s < m) + 0.5 * np.mean(s == m)) if s.size and r.size else math.nan
        rows[c] = row
    return pd.DataFrame.from_dict(rows, orient="index", columns=list(features))


def uncovered(percentiles: pd.DataFrame) -> dict[str, dict[str, float]]:
    """Per class, the features whose real median lies outside :data:`COVERAGE_PERCENTILES` of the synthetic
    windows, as {feature: percentile}, the most extreme first."""
    lo, hi = COVERAGE_PERCENTILES
    out = {}
    for c, row in percentiles.iterrows():
        bad = row[(row < lo) | (row > hi)]
        out[c] = {f: float(v) for f, v in sorted(bad.items(), key=lambda kv: min(kv[1], 100.0 - kv[1]))}
    return out


def compared_classes(synthetic: pd.DataFrame, real: pd.DataFrame, classes: Iterable[str] | None = None,
                     real_name: str = "real", data_name: str = "data") -> tuple[list[str], list[str]]:
    """The classes present on both sides, and one line per class skipped for lacking windows on a side.

    ``classes`` (None: :data:`CLASSES`) are those asked for; a class asked for by name that a side lacks is refused
    with a one-line ValueError (``real='...' has no windows of class ball``).
    """
    asked = list(CLASSES) if classes is None else [check_choice("classes", c, CLASSES) for c in classes]
    out, skipped = [], []
    for c in asked:
        lacking = [f"{name}={where!r}" for name, where, rows in (("data", data_name, synthetic),
                                                                 ("real", real_name, real))
                   if not (rows["fault"] == c).any()]
        if lacking and classes is not None:
            raise ValueError(f"{lacking[0]} has no windows of class {c}")
        if lacking:
            skipped.append(f"skipped class {c}: {lacking[0]} has no windows of it")
        else:
            out.append(c)
    if not out:
        raise ValueError(f"no class has windows on both sides; classes={asked}")
    return out, skipped


def macro_f1_on_real(train: pd.DataFrame, real: pd.DataFrame, classes: Sequence[str]) -> dict[str, Any]:
    """Macro-F1 over ``classes`` on the real windows of an :class:`EnvelopeClassifier` fitted on ``train`` (its
    rows of ``classes``) and of the training-free :class:`EnvelopeLineRule`: ``fault_type_macro_f1``,
    ``line_rule_macro_f1`` [-] and their confusion matrices (rows true, columns predicted, ``classes`` order)."""
    train = train[train["fault"].isin(classes)].reset_index(drop=True)
    y = real["fault"].to_numpy()
    clf = EnvelopeClassifier().fit(train, train["fault"])
    m_clf = detection_metrics(y, clf.predict(real), classes)
    m_rule = detection_metrics(y, EnvelopeLineRule().fit().predict(real), classes)
    return {"fault_type_macro_f1": m_clf["macro_f1"], "line_rule_macro_f1": m_rule["macro_f1"],
            "fault_type_confusion": m_clf["confusion"], "line_rule_confusion": m_rule["confusion"],
            "train_windows": len(train)}


# --------------------------------------------------------------------------------------------------------------
# Inputs
# --------------------------------------------------------------------------------------------------------------

def corpus_window(data_dir: str | os.PathLike[str]) -> tuple[float, float]:
    """The window length [s] and rate [Hz] of a corpus, refusing a folder that is not one or that mixes them."""
    if not (Path(data_dir) / "data").is_dir() or not (Path(data_dir) / "manifest.json").is_file():
        raise ValueError(f"data={str(data_dir)!r} is not a spallsim corpus (no data/ folder or manifest.json); give "
                         "a folder written by spallsim generate")
    labels = load(data_dir, columns=["fs_hz", "duration_s"])
    fs, dur = np.unique(labels["fs_hz"]), np.unique(labels["duration_s"])
    if fs.size != 1 or dur.size != 1:
        raise ValueError(f"data={str(data_dir)!r} mixes window rates {fs.tolist()} Hz or lengths {dur.tolist()} s; "
                         "the report compares windows of one length and rate")
    if fs[0] > FS_HZ * (1 + 1e-9):
        raise ValueError(f"fs_hz={fs[0]:g} of data={str(data_dir)!r} is out of range; valid range is (0, {FS_HZ:g}] "
                         "Hz (the real recordings' rate: resampling them up adds no content above their Nyquist)")
    return float(dur[0]), float(fs[0])


def synthetic_windows(data_dir: str | os.PathLike[str], window_s: float, fs_hz: float) -> pd.DataFrame:
    """The corpus' windows of the real bearing's geometry and of :data:`CLASSES`, cut to their first ``window_s``."""
    rows = load(data_dir)
    ref = Bearing.from_catalog(BEARING)
    ref_geometry = [ref.n_balls, ref.ball_diameter_mm, ref.pitch_diameter_mm, ref.contact_angle_deg]
    same = np.all(np.isclose(rows[list(GEOMETRY)].to_numpy(float), ref_geometry, rtol=1e-9), axis=1)
    rows = rows[same & rows["fault"].isin(CLASSES).to_numpy()].reset_index(drop=True)
    if rows.empty:
        raise ValueError(f"data={str(data_dir)!r} has no windows of the real bearing ({BEARING}) of classes "
                         f"{list(CLASSES)}")
    n = round(window_s * fs_hz)
    rows["signal"] = [s[:n] for s in rows["signal"]]
    return rows


def check_window(window_s: float | None, corpus_window_s: float) -> float:
    """``window_s`` (None: the corpus' window) within [MIN_WINDOW_S, the corpus' window] [s]."""
    if window_s is None:
        window_s = corpus_window_s
    return check_range("window_s", window_s, MIN_WINDOW_S, corpus_window_s, low_open=False, high_open=False)


# --------------------------------------------------------------------------------------------------------------
# The report
# --------------------------------------------------------------------------------------------------------------

def realism_report(data_dir: str | os.PathLike[str], real_dir: str | os.PathLike[str],
                   out_dir: str | os.PathLike[str], window_s: float | None = None,
                   classes: Sequence[str] | None = None, random_state: int = 0) -> list[str]:
    """Write the realism report of a corpus against the CWRU recordings and return its printed lines.

    Parameters
    ----------
    data_dir : str or os.PathLike
        A corpus from ``spallsim generate``: its windows of the real bearing (6205) are compared, every split.
    real_dir : str or os.PathLike
        Folder of the CWRU ``.mat`` files (48 kHz): cut into windows of ``window_s`` and resampled to the
        corpus' rate.
    out_dir : str or os.PathLike
        Report folder (created): ``realism.md``, ``realism.json`` and the PNGs.
    window_s : float, optional
        Window length [s] of both sides, in [0.1, the corpus' window]; synthetic windows are cut to their first
        ``window_s``. None: the corpus' window.
    classes : list of str, optional
        Classes to compare; a class asked for that a side lacks is refused. None: every class of
        :data:`CLASSES` present on both sides (the others reported as skipped).
    random_state : int
        Seed of the domain classifier's folds.

    Returns
    -------
    list of str
        Printed lines; the last ``domain_auroc=<x> fault_type_macro_f1=<y> line_rule_macro_f1=<z>``.
    """
    corpus_s, fs = corpus_window(data_dir)
    window_s = check_window(window_s, corpus_s)
    for c in classes or ():
        check_choice("classes", c, CLASSES)
    new_figure, save_figure = plot_functions()
    synthetic = synthetic_windows(data_dir, window_s, fs)
    real = cwru_windows(real_dir, window_s, fs)
    used, skipped = compared_classes(synthetic, real, classes, str(real_dir), str(data_dir))
    synthetic = synthetic[synthetic["fault"].isin(used)].reset_index(drop=True)
    real = real[real["fault"].isin(used)].reset_index(drop=True)
    table = pd.concat([realism_features(synthetic).assign(side="synthetic", fault=synthetic["fault"]),
                       realism_features(real).assign(side="real", fault=real["fault"])], ignore_index=True)
    features = [c for c in table.columns if c not in ("side", "fault")]
    auroc = _aurocs(table, features, used, random_state)
    f1 = macro_f1_on_real(synthetic[synthetic["split"] == "train"].reset_index(drop=True), real, used)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    medians = class_medians(table, features, used)
    counts = table.groupby(["fault", "side"]).size()
    summary = dict(data=str(data_dir), real=str(real_dir), window_s=window_s, fs_hz=fs, classes=used, skipped=skipped,
                   windows={c: {s: int(counts.get((c, s), 0)) for s in _SIDES} for c in used},
                   domain_auroc=auroc, **f1, medians=_medians_json(medians),
                   uncovered=uncovered(real_percentiles(table, features, used)))
    pngs = _plot_all(table, used, auroc, out, new_figure, save_figure)
    write_text_atomic(out / "realism.json", json.dumps(_json_safe(summary), indent=2, allow_nan=False) + "\n")
    write_text_atomic(out / "realism.md", _markdown(summary, medians, pngs))
    lines = [f"report: {out / 'realism.md'}", *skipped]
    lines += [f"{c}: {summary['windows'][c]['synthetic']} synthetic, {summary['windows'][c]['real']} real windows, "
              f"domain_auroc={auroc[c]:.4f}, {len(summary['uncovered'][c])} of {len(features)} features outside the "
              "corpus' range" for c in used]
    return [*lines, f"domain_auroc={auroc['overall']:.4f} fault_type_macro_f1={f1['fault_type_macro_f1']:.4f} "
                    f"line_rule_macro_f1={f1['line_rule_macro_f1']:.4f}"]


def _aurocs(table: pd.DataFrame, features: list[str], classes: Iterable[str], random_state: int) -> dict[str, float]:
    """Domain AUROC over every compared window (``overall``, classes balanced) and within each class."""
    F, real, fault = table[features].to_numpy(float), (table["side"] == "real").to_numpy(), table["fault"].to_numpy()
    out = {"overall": domain_auroc(F, real, fault, random_state=random_state)}
    for c in classes:
        m = fault == c
        out[c] = domain_auroc(F[m], real[m], random_state=random_state)
    return out


def _medians_json(medians: pd.DataFrame) -> dict:
    return {c: {s: medians.loc[(c, s)].to_dict() for s in _SIDES if (c, s) in medians.index}
            for c in dict.fromkeys(medians.index.get_level_values(0))}


def _json_safe(v):
    """NaN and infinities to null, numpy scalars to Python numbers, recursively."""
    if isinstance(v, dict):
        return {str(k): _json_safe(x) for k, x in v.items()}
    if isinstance(v, list | tuple):
        return [_json_safe(x) for x in v]
    if hasattr(v, "item"):
        v = v.item()
    return None if isinstance(v, float) and not math.isfinite(v) else v


def _markdown(summary: dict, medians: pd.DataFrame, pngs: list[str]) -> str:
    auroc = summary["domain_auroc"]
    head = pd.DataFrame([{"class": c, "synthetic windows": w["synthetic"], "real windows": w["real"],
                          "domain AUROC": auroc[c]} for c, w in summary["windows"].items()]
                        + [{"class": "overall (classes balanced)", "synthetic windows": sum(
                            w["synthetic"] for w in summary["windows"].values()), "real windows": sum(
                            w["real"] for w in summary["windows"].values()), "domain AUROC": auroc["overall"]}])
    per_class = medians.T.reset_index().rename(columns={"index": "feature"})
    per_class.columns = ["feature", *[f"{c} {s}" for c, s in medians.index]]
    f1 = pd.DataFrame([{"model": "EnvelopeClassifier (trained on the corpus' train split)",
                        "macro-F1 on the real windows": summary["fault_type_macro_f1"],
                        "confusion (rows true, columns predicted)": summary["fault_type_confusion"]},
                       {"model": "EnvelopeLineRule (training-free)",
                        "macro-F1 on the real windows": summary["line_rule_macro_f1"],
                        "confusion (rows true, columns predicted)": summary["line_rule_confusion"]}])
    parts = [
        "# Realism report: synthetic against real windows",
        f"Corpus `{summary['data']}` (windows of the {BEARING}, every split) against the CWRU recordings "
        f"`{summary['real']}`, windows of {summary['window_s']:g} s at {summary['fs_hz']:g} Hz. Classes: "
        f"{', '.join(summary['classes'])}." + "".join(f" {s}." for s in summary["skipped"]),
        "## Domain classifier\n\nOut-of-fold AUROC of a logistic regression on the standardized features below "
        "telling real windows from synthetic ones (stratified 5-fold cross-validation, sample weights balancing the "
        "sides and, overall, the classes): 0.5 means indistinguishable, 1 always told apart. Real windows of one "
        "record are alike, and a fold trains on the others of the same record.\n\n" + markdown_table(head),
        "## Fault type on the real windows\n\nClasses in order: " + ", ".join(summary["classes"]) + ".\n\n"
        + markdown_table(f1),
        "## Where the corpus does not cover the records\n\nPer class, the features whose real median lies outside "
        f"percentiles {COVERAGE_PERCENTILES[0]:g}-{COVERAGE_PERCENTILES[1]:g} of the class's synthetic windows (its "
        "percentile in brackets, the most extreme first): ranges the corpus' randomisation does not reach.\n\n"
        + "\n".join(f"- {c}: " + (", ".join(f"`{f}` ({v:.3g})" for f, v in bad.items()) or "none")
                                  for c, bad in summary["uncovered"].items()),
        "## Medians per class\n\nBand powers relative to the total [dB]; `rms_db` [dB re 1 g]; line heights over "
        "their local background [dB] at harmonics h of BPFO, BPFI (`_sb`: mean of its +-1x sidebands), 2 BSF "
        "(`_sb`: +-FTF) and FTF, `_decay_db` their slope over h = 1..3 [dB per harmonic]; pass-to-pass variation at "
        "the class's period (BPFO for healthy windows, BPFO, BPFI, 2 BSF): `amplitude_cv` the impacts' envelope "
        "peaks std / mean, `interval_jitter` the intervals' std / period.\n\n" + markdown_table(per_class),
        "## Plots\n\n" + "\n\n".join(f"![{Path(p).stem}]({p})" for p in pngs)]
    return "\n\n".join(parts) + "\n"


# --------------------------------------------------------------------------------------------------------------
# Plots
# --------------------------------------------------------------------------------------------------------------

def _plot_all(table, classes, auroc, out, new_figure, save_figure) -> list[str]:
    """Every PNG of the report; their file names."""
    band_cols = [c for c in table.columns if c.startswith("band_")]
    line_rows = {stem: [f"{stem}_h{h}_db" for h in HARMONICS] for stem in LINE_STEMS}
    plots = {
        "band_powers.png": lambda: _profiles(table, classes, {"band power [dB re total]": band_cols},
                                             [c.split("_")[2] for c in band_cols], "band top [Hz]", new_figure),
        "envelope_lines.png": lambda: _profiles(table, classes, {f"{s} line [dB]": v for s, v in line_rows.items()},
                                                [str(h) for h in HARMONICS], "harmonic", new_figure),
        "statistics.png": lambda: _boxes(table, classes, ["rms_db", "kurtosis", "crest_factor", "kurtogram_centre_hz",
                                                          "kurtogram_level", "kurtogram_max"], new_figure),
        "pass_to_pass.png": lambda: _boxes(table, classes, ["amplitude_cv", "interval_jitter"], new_figure),
        "domain_auroc.png": lambda: _auroc_bars(auroc, new_figure),
    }
    for name, draw in plots.items():
        save_figure(draw(), out / name)
    return list(plots)


def _profiles(table, classes, rows: dict, ticks, xlabel: str, new_figure):
    """Grid (row per entry of ``rows``, column per class): the sides' medians over the row's columns, with
    their interquartile ranges shaded."""
    fig = new_figure(figsize=(3.4 * len(classes), 2.6 * len(rows)))
    axes = np.atleast_2d(fig.subplots(len(rows), len(classes), squeeze=False))
    x = np.arange(len(ticks))
    for i, (label, cols) in enumerate(rows.items()):
        for j, c in enumerate(classes):
            ax = axes[i, j]
            for side in _SIDES:
                v = table.loc[(table["fault"] == c) & (table["side"] == side), cols].to_numpy(float)
                q = np.nanpercentile(v, [25, 50, 75], axis=0)
                (line,) = ax.plot(x, q[1], "o-", ms=3, label=side)
                ax.fill_between(x, q[0], q[2], color=line.get_color(), alpha=0.2)
            ax.set_xticks(x, ticks, fontsize=6, rotation=45)
            ax.set(title=c if i == 0 else "", ylabel=label if j == 0 else "", xlabel=xlabel if i == len(rows) - 1
                   else "")
    axes[0, 0].legend(fontsize=7)
    return fig


def _boxes(table, classes, features, new_figure):
    """Grid (row per feature, column per class) of box plots, synthetic beside real."""
    fig = new_figure(figsize=(2.8 * len(classes), 2.2 * len(features)))
    axes = np.atleast_2d(fig.subplots(len(features), len(classes), squeeze=False))
    for i, name in enumerate(features):
        for j, c in enumerate(classes):
            data = [table.loc[(table["fault"] == c) & (table["side"] == s), name].dropna().to_numpy(float)
                    for s in _SIDES]
            axes[i, j].boxplot(data, tick_labels=list(_SIDES))
            axes[i, j].set(title=c if i == 0 else "", ylabel=name if j == 0 else "")
    return fig


def _auroc_bars(auroc: dict, new_figure):
    fig = new_figure(figsize=(4.5, 3.2))
    ax = fig.subplots()
    names = list(auroc)
    ax.bar(names, [auroc[n] for n in names])
    ax.axhline(0.5, color="k", lw=0.8, ls="--")
    ax.set(ylim=(0, 1.05), ylabel="domain AUROC (0.5: indistinguishable)")
    ax.tick_params(axis="x", labelsize=7, rotation=20)
    return fig
