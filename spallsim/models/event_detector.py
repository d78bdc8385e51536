"""Per-pass impact events: the entry and exit-impact time of every ball pass in a window, at low SNR.

The timing rule (:func:`~spallsim.models.detect_pass_timing`) finds and aligns the passes of a window and times
their coherent average; it reports events only where the averaged burst stands out of the noise, so at low SNR
it reports none (the ``events`` task's recall 0.13). :class:`EventDetector` keeps its phase-locked part and
replaces the thresholds and the hand-set onset rules by what the training corpus's ground truth teaches:

1. **Passes, phase-locked** (:func:`pass_template`): the pass rate is searched around the kinematic BPFO (slip
   included), each pass is cut one period long around its energy peak and aligned on the others by
   cross-correlation of the low-frequency band (sub-sample); the passes the window cuts off at its ends are
   placed one period out and aligned on the part inside. The alignment needs no impact to stand out: the
   de-stressing response of every pass is the same waveform, so it locks within microseconds even at 0 dB.
2. **Average and entry onset**: the aligned passes are averaged (noise falls as 1/sqrt(passes)) and the entry
   onset of the average is found as the timing rule finds it (:func:`~spallsim.models.timing.time_pass`), but
   sought only in the 3 ms before the average's strongest low-frequency swing (at low SNR the noise elsewhere in
   the period crosses the onset threshold first).
3. **Learnt timing**: from the average's low-frequency waveform and high-frequency envelope on a grid around
   that onset, the landmarks of its low-frequency response (strongest swing, zero crossings), the window's speed,
   burst SNR and coherence, three extra-trees models fitted on the training corpus give the probability that the
   window holds a defect's passes, the entry time's correction, and the entry-to-exit-impact time T_i (a
   constant of the window: the defect, speed and load are the same for every pass; in the engine's ground truth
   it varies by a few microseconds between passes). Fit augments each window by averages of random halves of its
   passes (noisier averages of the same pass).
4. **Every pass**: each aligned pass's origin plus the window's entry offset and T_i; nothing where the defect
   probability is below ``threshold`` (a healthy window).

An average over passes gives the events of every pass because the ball passes of one defect are copies of one
waveform shifted in time; a defect whose response changes from pass to pass (a ball defect turning in and out of
the load zone, a multiple defect) is outside what this detector models.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Self

import numpy as np
import numpy.typing as npt
import pandas as pd
from sklearn.base import BaseEstimator
from sklearn.ensemble import ExtraTreesClassifier, ExtraTreesRegressor
from sklearn.utils.validation import check_is_fitted

from spallsim._validate import check_positive, check_range
from spallsim.models.domain import ROW_COLUMNS, check_rows, row_bearing
from spallsim.models.pass_detection import (
    _alignment,
    _band,
    _entry_onset,
    _impact_time,
    _pass_rate_and_phase,
    _pass_starts,
    _shifted,
    _signal,
    _smooth,
    _upsampled,
)

#: Columns the detector reads from a corpus row.
REQUIRED_COLUMNS = ROW_COLUMNS
#: The event kinds it reports, as the ``events`` task's prediction columns.
EVENT_COLUMNS = ("t_entry", "t_exit_impact")
_T_I_FLOOR_MS = 0.05  # T_i is learnt as log(T_i + this) [ms]: no-delay passes (the floor) have T_i ~ 0


@dataclass(frozen=True)
class PassTemplate:
    """The aligned passes of one window (:func:`pass_template`).

    Attributes
    ----------
    origins_s : ndarray
        Per pass, the start of its aligned one-period window [s from the window's start]; passes the window cuts
        off at its ends may start before 0 or end after its last sample.
    waveform : ndarray
        The coherent average of the complete passes [signal unit], one period long.
    fs_hz : float
        Sampling rate [Hz].
    pass_rate_hz : float
        Measured pass rate [Hz].
    coherence : float
        Share of the passes' low-frequency energy their aligned average keeps [-].
    n_complete : int
        Passes inside the window (averaged); ``origins_s`` holds these and the cut-off ones.
    """

    origins_s: np.ndarray
    waveform: np.ndarray
    fs_hz: float
    pass_rate_hz: float
    coherence: float
    n_complete: int


@dataclass(frozen=True)
class TrainingAverages:
    """The averaged passes :meth:`EventDetector.fit` learns from (:meth:`EventDetector.training_averages`), one
    entry per average.

    Attributes
    ----------
    features : ndarray, shape (n, k)
        :func:`template_features` of each average.
    faulty : ndarray of bool
        Whether its row's ground truth holds events.
    entry_correction_s, t_i_s : ndarray
        Its true entry correction and entry-to-exit-impact time [s]; NaN where the truth holds no such pass.
    row : ndarray of int
        Position of its row in the training X.
    full : ndarray of bool
        The average of all the row's passes (False: of a random subset).
    pass_rate_hz : ndarray
        Measured pass rate of its row [Hz].
    fs_hz : float
        Sampling rate of the rows [Hz].
    """

    features: np.ndarray
    faulty: np.ndarray
    entry_correction_s: np.ndarray
    t_i_s: np.ndarray
    row: np.ndarray
    full: np.ndarray
    pass_rate_hz: np.ndarray
    fs_hz: float

    def rows(self, keep: npt.ArrayLike) -> TrainingAverages:
        """The averages of the rows whose positions ``keep`` holds (a fold of a cross-validation)."""
        m = np.isin(self.row, np.asarray(keep))
        return TrainingAverages(self.features[m], self.faulty[m], self.entry_correction_s[m], self.t_i_s[m],
                                self.row[m], self.full[m], self.pass_rate_hz[m], self.fs_hz)


def pass_template(signal: npt.ArrayLike, fs_hz: float, bpfo_hz: float, max_slip: float = 0.05,
                  edges: bool = True) -> PassTemplate | None:
    """Find, align and average the ball passes of one window.

    Parameters
    ----------
    signal : array_like
        One window of acceleration [any unit], 1-D, finite.
    fs_hz : float
        Sampling rate [Hz].
    bpfo_hz : float
        Kinematic ball-pass frequency [Hz], the prior of the pass rate.
    max_slip : float
        Largest cage slip searched: rates from bpfo (1 - max_slip) to 1.01 bpfo [-], in [0, 0.5).
    edges : bool
        Also place the passes the window cuts off at its ends (aligned on the part inside).

    Returns
    -------
    PassTemplate or None
        None when the window holds fewer than two complete passes.
    """
    x = _signal(signal)
    fs = check_positive("fs_hz", fs_hz)
    bpfo = check_positive("bpfo_hz", bpfo_hz)
    check_range("max_slip", max_slip, 0.0, 0.5, low_open=False)
    period0 = fs / bpfo
    if x.size < 3 * period0:
        return None
    x = x - x.mean()
    lf = _band(x, fs, (fs / 240, fs / 10))
    energy = _smooth(lf * lf, int(period0 / 5))
    rate, phase = _pass_rate_and_phase(energy, fs, bpfo, max_slip)
    n = int(fs / rate)
    starts = _pass_starts(energy, fs / rate, phase)
    if len(starts) < 2:
        return None
    idx = starts[:, None] + np.arange(n)
    shifts = _alignment(lf[idx], int(0.15 * fs / rate))
    low = _shifted(lf[idx], shifts)
    mean_low = low.mean(axis=0)
    coherence = float(np.mean(mean_low ** 2) / max(np.mean(low ** 2), 1e-300))
    origins = starts + shifts
    if edges:
        origins = _with_edge_passes(origins, lf, mean_low, fs / rate, int(0.15 * fs / rate))
    return PassTemplate(origins_s=origins / fs, waveform=_shifted(x[idx], shifts).mean(axis=0), fs_hz=fs,
                        pass_rate_hz=float(rate), coherence=coherence, n_complete=len(starts))


def _with_edge_passes(origins: np.ndarray, lf: np.ndarray, template: np.ndarray, period: float,
                      max_lag: int) -> np.ndarray:
    """``origins`` [samples] with a pass one period before the first and after the last, each aligned on the
    template over the part of it inside the window (kept when at least a quarter of the pass is inside)."""
    n, out = template.size, [origins]
    for guess in (origins[0] - period, origins[-1] + period):
        base = int(round(guess))
        lags = np.arange(-max_lag, max_lag + 1)
        cc = np.full(lags.size, -np.inf)
        for j, lag in enumerate(lags):
            k = base + lag + np.arange(n)
            inside = (k >= 0) & (k < lf.size)
            if inside.sum() >= n // 4:
                cc[j] = float(np.dot(lf[k[inside]], template[inside]))
        if not np.isfinite(cc).any():
            continue
        j = int(np.argmax(cc))
        frac = 0.0
        if 0 < j < lags.size - 1 and np.isfinite(cc[j - 1]) and np.isfinite(cc[j + 1]):
            den = cc[j - 1] - 2 * cc[j] + cc[j + 1]
            frac = 0.5 * (cc[j - 1] - cc[j + 1]) / den if den < 0 else 0.0
        out.append(np.array([base + lags[j] + frac]))
    return np.sort(np.concatenate(out))


def template_features(template: PassTemplate, rpm: float, window_ms: tuple[float, float] = (-0.3, 3.0),
                      upsample: int = 4) -> tuple[np.ndarray, float]:
    """The features the learnt timing reads from an averaged pass, and the average's entry onset.

    Parameters
    ----------
    template : PassTemplate
        From :func:`pass_template`.
    rpm : float
        Shaft speed [rev/min].
    window_ms : (float, float)
        Grid around the entry onset [ms]: from ``window_ms[0]`` to ``window_ms[1]`` at the sampling interval.
    upsample : int
        The average is interpolated to upsample x fs before its onset is found and the grid is read.

    Returns
    -------
    features : ndarray
        The low-frequency waveform and the high-frequency envelope on the grid (each scaled to unit RMS), the
        speed [1000 rev/min], the timing rule's T_i of the average [ms], log(1 + burst SNR), the coherence, and
        the low-frequency response's landmarks after the entry: its strongest swing and first
        :data:`N_CROSSINGS` zero crossings [ms].
    t_entry_s : float
        Entry onset of the average [s from the pass window's start].
    """
    fs = template.fs_hz
    fsu = fs * upsample
    a = _upsampled(template.waveform, upsample)
    lf = _band(a, fsu, (fs / 240, fs / 10))
    k_en, k_im, snr = _onsets(a, lf, fs, upsample)
    t_en, t_im = k_en / fsu, k_im / fsu
    hf = np.abs(_band(a, fsu, (fs / 8, 0.45 * fs), analytic=True))
    grid = (t_en + np.arange(window_ms[0] * 1e-3, window_ms[1] * 1e-3, 1.0 / fs)) * fsu
    samples = np.arange(a.size)
    parts = []
    for y in (lf, hf):
        g = np.interp(grid, samples, y)
        parts.append(g / max(math.sqrt(float(np.mean(g ** 2))), 1e-300))
    snr = float(np.clip(np.nan_to_num(snr, nan=0.0, posinf=1e3), 0.0, 1e3))
    # landmarks of the low-frequency response after the entry [ms]: its first zero crossings and its peak
    k0 = int(k_en) + 1
    after = lf[k0:k0 + int(window_ms[1] * 1e-3 * fsu)]
    crossings = np.flatnonzero(np.signbit(after[1:]) != np.signbit(after[:-1]))[:N_CROSSINGS] / fsu * 1e3
    crossings = np.concatenate([crossings, np.full(N_CROSSINGS - crossings.size, window_ms[1])])
    peak = float(np.argmax(np.abs(after))) / fsu * 1e3 if after.size else window_ms[1]
    extra = [rpm / 1000.0, 1e3 * (t_im - t_en), math.log1p(snr), template.coherence, peak, *crossings]
    return np.concatenate([*parts, extra]), float(t_en)


#: Zero crossings of the low-frequency response after the entry that :func:`template_features` lists.
N_CROSSINGS = 6
# where template_features puts the timing rule's T_i [ms], log(1 + burst SNR) and the coherence: from the row's end
_READINGS_AT = {"t_i_rule_s": -(N_CROSSINGS + 4), "burst_snr": -(N_CROSSINGS + 3), "coherence": -(N_CROSSINGS + 2)}


def template_readings(features: np.ndarray) -> dict[str, np.ndarray]:
    """The timing rule's reading of averaged passes and their coherence, from their :func:`template_features`.

    Parameters
    ----------
    features : ndarray, shape (n, k) or (k,)

    Returns
    -------
    dict of ndarray
        ``t_i_rule_s``: the entry-to-exit-impact time as :func:`~spallsim.models.timing.time_pass` finds it on
        the average [s] (the burst's onset at the sensor: the ``signal`` basis of
        :func:`~spallsim.models.timing.corrected_length_mm`); ``burst_snr``: the averaged burst's amplitude over
        its noise [-]; ``coherence`` [-] (:class:`PassTemplate`).
    """
    F = np.atleast_2d(features)
    return {"t_i_rule_s": 1e-3 * F[:, _READINGS_AT["t_i_rule_s"]],
            "burst_snr": np.expm1(F[:, _READINGS_AT["burst_snr"]]), "coherence": F[:, _READINGS_AT["coherence"]]}


_ONSET_SEARCH_S = 3e-3  # the entry is sought this long before the strongest low-frequency swing [s]


def _onsets(a: np.ndarray, lf: np.ndarray, fs_hz: float, upsample: int) -> tuple[float, float, float]:
    """Entry and impact of an (upsampled) average [upsampled samples] and the burst's SNR, as
    :func:`~spallsim.models.timing.time_pass` finds them, the entry sought only in the _ONSET_SEARCH_S before the
    strongest low-frequency swing: at low SNR the noise of the rest of the period would cross its threshold."""
    fsu = fs_hz * upsample
    env = _smooth(lf * lf, int(0.2e-3 * fsu))
    kp = int(np.argmax(env))
    lo = max(kp - int(_ONSET_SEARCH_S * fsu), 0)
    masked = np.zeros_like(lf)
    masked[lo:kp + 1] = lf[lo:kp + 1]
    t_en, lead = _entry_onset(a, masked, int(0.25e-3 * fsu))
    t_en = float(np.clip(t_en, 0.0, a.size - 2))
    t_im, snr = _impact_time(a, fsu, (fs_hz / 8, 0.45 * fs_hz), t_en, lead, 2 * upsample)
    return t_en, t_im, snr


def truth_times(events: Any, duration_s: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Entry and exit-impact times of a window's ground-truth events [s].

    Parameters
    ----------
    events : sequence of mappings, or mapping of sequences
        A corpus row's ``events`` (records with ``t_entry`` and ``t_exit_impact``, None or NaN where absent), or
        a mapping ``{"t_entry": [...], "t_exit_impact": [...]}``.
    duration_s : float, optional
        Keep the times in [0, duration_s) (the ``events`` task's truth) [s].

    Returns
    -------
    t_entry, t_exit_impact : ndarray
        Sorted finite times [s].
    """
    if isinstance(events, dict):
        cols = [np.asarray(events.get(c, []), dtype=float).ravel() for c in EVENT_COLUMNS]
    else:
        records = list(events) if events is not None else []
        cols = [np.array([_time(r, c) for r in records], dtype=float) for c in EVENT_COLUMNS]
    out = []
    for t in cols:
        t = t[np.isfinite(t)]
        if duration_s is not None:
            t = t[(t >= 0.0) & (t < duration_s)]
        out.append(np.sort(t))
    return out[0], out[1]


def _time(record: Any, key: str) -> float:
    try:
        v = record[key]
    except (KeyError, TypeError, IndexError):
        raise ValueError(f"an event record {record!r} lacks {key!r}; events need t_entry and t_exit_impact [s]") \
            from None
    return math.nan if v is None else float(v)


def _window_truth(t_entry: np.ndarray, t_exit: np.ndarray, origins_s: np.ndarray, t_en_s: float,
                  period_s: float) -> tuple[float, float]:
    """The window's true entry correction (truth - detected entry, median over passes) and its true T_i
    (median exit impact - preceding entry) [s]; NaN where the truth holds no such pass."""
    c = math.nan
    if t_entry.size and origins_s.size:
        detected = origins_s + t_en_s
        j = np.clip(np.searchsorted(detected, t_entry), 1, detected.size) - 1
        j = np.where(np.abs(detected[np.minimum(j + 1, detected.size - 1)] - t_entry)
                     < np.abs(detected[j] - t_entry), np.minimum(j + 1, detected.size - 1), j)
        d = t_entry - detected[j]
        d = d[np.abs(d) < 0.5 * period_s]
        c = float(np.median(d)) if d.size else math.nan
    t_i = math.nan
    if t_entry.size and t_exit.size:
        j = np.searchsorted(t_entry, t_exit, side="right") - 1  # an exit at its entry (the floor) is that pass's
        ok = j >= 0
        d = t_exit[ok] - t_entry[j[ok]]
        d = d[d < 0.5 * period_s]
        t_i = float(np.median(d)) if d.size else math.nan
    return c, t_i


class EventDetector(BaseEstimator):
    """Entry and exit-impact time of every ball pass in a window, learnt from ground-truth events.

    A scikit-learn estimator on corpus rows (a DataFrame in the shard schema, :data:`REQUIRED_COLUMNS`) for the
    benchmark's ``events`` task; the module docstring says how it works. ``fit(X, y)`` takes the rows and their
    ground-truth events (the corpus's ``events`` column); :meth:`predict` gives per row the lists ``t_entry`` and
    ``t_exit_impact`` [s from the window's start]; :meth:`transform` the per-window quantities behind them.

    Parameters
    ----------
    max_slip : float
        Largest cage slip searched around the kinematic BPFO [-], in [0, 0.5).
    window_ms : (float, float)
        Grid of the averaged pass the models read, around its entry onset [ms]; must hold the longest T_i.
    n_estimators : int
        Trees of each extra-trees model.
    min_samples_leaf : int
        Smallest leaf of the trees.
    n_subsets : int
        Extra training averages per window, each of a random ``subset_fraction`` of its passes.
    subset_fraction : float
        Share of the passes in each extra average [-], in (0, 1].
    threshold : float
        Smallest defect probability at which a window's passes are reported [-], in [0, 1].
    edges : bool
        Also report the passes the window cuts off at its ends.
    random_state : int
        Seed of the subsets and the trees.
    """

    def __init__(self, max_slip: float = 0.05, window_ms: tuple[float, float] = (-0.3, 3.0),
                 n_estimators: int = 300, min_samples_leaf: int = 2, n_subsets: int = 3,
                 subset_fraction: float = 0.5, threshold: float = 0.5, edges: bool = True,
                 random_state: int = 0) -> None:
        self.max_slip = max_slip
        self.window_ms = window_ms
        self.n_estimators = n_estimators
        self.min_samples_leaf = min_samples_leaf
        self.n_subsets = n_subsets
        self.subset_fraction = subset_fraction
        self.threshold = threshold
        self.edges = edges
        self.random_state = random_state

    # ----------------------------------------------------------------------------------------------------------
    def _check_params(self) -> None:
        check_range("max_slip", self.max_slip, 0.0, 0.5, low_open=False)
        lo, hi = (float(v) for v in self.window_ms)
        if not -5.0 <= lo < 0.0 < hi <= 20.0:
            raise ValueError(f"window_ms={self.window_ms!r} is out of range; need -5 <= low < 0 < high <= 20 ms")
        check_range("n_estimators", self.n_estimators, 1, 100000, low_open=False)
        check_range("min_samples_leaf", self.min_samples_leaf, 1, 100000, low_open=False)
        check_range("n_subsets", self.n_subsets, 0, 1000, low_open=False)
        check_range("subset_fraction", self.subset_fraction, 0.0, 1.0, high_open=False)
        check_range("threshold", self.threshold, 0.0, 1.0, low_open=False, high_open=False)

    def _template(self, r, x: np.ndarray | None = None) -> PassTemplate | None:
        bpfo = row_bearing(r).fault_frequencies(float(r.rpm)).bpfo_hz
        return pass_template(r.signal if x is None else x, float(r.fs_hz), bpfo, self.max_slip, bool(self.edges))

    def _features(self, t: PassTemplate, rpm: float) -> tuple[np.ndarray, float]:
        lo, hi = self.window_ms
        return template_features(t, rpm, (float(lo), float(hi)))

    def fit(self, X: pd.DataFrame, y: Sequence[Any] | pd.Series | np.ndarray, *, defects_only: bool = False) -> Self:
        """Learn the defect probability, the entry correction and T_i from the rows' ground-truth events.

        Parameters
        ----------
        X : pandas.DataFrame
            Corpus rows (:data:`REQUIRED_COLUMNS`).
        y : sequence
            Per row its events: the corpus's ``events`` records (``t_entry``, ``t_exit_impact`` [s]), or a mapping
            of the two lists; empty for a healthy window.
        defects_only : bool
            Every training window holds a defect (a size corpus): no defect probability is learnt and every window
            with passes counts as defective (``p_defect`` 1). Without it, healthy windows are required.

        Returns
        -------
        EventDetector
            self.
        """
        # training_averages checks the parameters, the rows and y before any work
        return self.fit_averages(self.training_averages(X, y), defects_only=defects_only)

    def training_averages(self, X: pd.DataFrame, y: Sequence[Any] | pd.Series | np.ndarray) -> TrainingAverages:
        """The averaged passes :meth:`fit` learns from, with their ground truth: per row its full average and
        ``n_subsets`` averages of random subsets of its passes (rows with fewer than two passes give none).

        Parameters
        ----------
        X, y
            As :meth:`fit`.

        Returns
        -------
        TrainingAverages
        """
        self._check_params()
        check_rows(X, REQUIRED_COLUMNS, "EventDetector")
        if y is None:
            raise ValueError("y=None: EventDetector learns from the ground-truth events; pass the corpus's events")
        y = list(y)
        if len(y) != len(X):
            raise ValueError(f"y holds {len(y)} windows' events and X {len(X)} rows; give one entry per row")
        rates = sorted({float(f) for f in X["fs_hz"]})
        if len(rates) != 1:
            raise ValueError(f"X holds windows at {len(rates)} sampling rates ({', '.join(f'{f:g}' for f in rates)} "
                             "Hz); EventDetector learns one rate's pass waveform: fit one per rate")
        rng = np.random.default_rng(self.random_state)
        cols: dict[str, list] = {k: [] for k in ("features", "faulty", "entry_correction_s", "t_i_s", "row", "full",
                                                 "pass_rate_hz")}
        for i, (r, events) in enumerate(zip(X.itertuples(index=False), y, strict=True)):
            t_entry, t_exit = truth_times(events)
            full = self._template(r)
            if full is None:
                continue
            variants = [full, *(_subset(r, full, float(self.subset_fraction), rng) for _ in range(int(self.n_subsets)))]
            for k, t in enumerate(variants):
                f, t_en = self._features(t, float(r.rpm))
                c, ti = _window_truth(t_entry, t_exit, t.origins_s, t_en, 1.0 / t.pass_rate_hz)
                for key, v in zip(cols, (f, bool(t_entry.size or t_exit.size), c, ti, i, k == 0, t.pass_rate_hz),
                                  strict=True):
                    cols[key].append(v)
        arrays = {k: np.asarray(v, dtype=float if k in ("entry_correction_s", "t_i_s", "pass_rate_hz") else None)
                  for k, v in cols.items()}
        return TrainingAverages(**arrays, fs_hz=rates[0])

    def fit_averages(self, averages: TrainingAverages, defects_only: bool = False) -> Self:
        """Fit the models on :meth:`training_averages` (or a :meth:`TrainingAverages.rows` selection of them).

        Parameters
        ----------
        averages : TrainingAverages
        defects_only : bool
            As :meth:`fit`.

        Returns
        -------
        EventDetector
            self.
        """
        self._check_params()
        F, faulty_a = averages.features, averages.faulty.astype(bool)
        _check_training_windows(faulty_a, averages.row, defects_only)
        corr_a, t_i_a = averages.entry_correction_s, averages.t_i_s
        for name, target in (("entry", corr_a), ("entry-to-exit-impact", t_i_a)):
            if not np.isfinite(target[faulty_a]).any():
                raise ValueError(f"no training window's {name} time could be matched to its passes; the events must "
                                 "be those of the rows' signals (times [s] from each window's start)")
        seed = int(self.random_state)
        trees = dict(n_estimators=int(self.n_estimators), min_samples_leaf=int(self.min_samples_leaf),
                     random_state=seed, n_jobs=1)
        self.classifier_ = None if defects_only else ExtraTreesClassifier(**trees).fit(F, faulty_a)
        ok = faulty_a & np.isfinite(corr_a)
        self.entry_model_ = ExtraTreesRegressor(**trees).fit(F[ok], 1e3 * corr_a[ok])
        ok = faulty_a & np.isfinite(t_i_a)
        self.t_i_model_ = ExtraTreesRegressor(**trees).fit(F[ok], np.log(1e3 * np.maximum(t_i_a[ok], 0.0)
                                                                          + _T_I_FLOOR_MS))
        self.n_training_averages_ = int(F.shape[0])
        self.fs_hz_ = averages.fs_hz
        return self

    def predict_t_i(self, features: np.ndarray) -> np.ndarray:
        """The learnt entry-to-exit-impact time T_i [s] of averages' :func:`template_features` rows."""
        check_is_fitted(self, "t_i_model_")
        return 1e-3 * np.maximum(np.exp(self.t_i_model_.predict(np.atleast_2d(features))) - _T_I_FLOOR_MS, 0.0)

    def _check(self, X: pd.DataFrame) -> None:
        check_is_fitted(self, "t_i_model_")
        check_rows(X, REQUIRED_COLUMNS, "EventDetector")
        bad = ~np.isclose(X["fs_hz"].to_numpy(float), self.fs_hz_, rtol=1e-6)
        if bad.any():
            raise ValueError(f"row {int(np.argmax(bad))}: fs_hz={float(X['fs_hz'].to_numpy(float)[bad][0]):g} is not "
                             f"the rate EventDetector was trained on; valid value is {self.fs_hz_:g} (resample the "
                             "window first)")

    def transform(self, X: pd.DataFrame) -> pd.DataFrame:
        """Per row: ``p_defect`` [-], ``t_i_s`` and ``entry_offset_s`` (entry within the pass window) [s],
        ``pass_rate_hz`` [Hz], ``n_passes`` (reported passes, edges included), ``coherence`` [-], and the timing
        rule's reading of the average (:func:`template_readings`): ``t_i_rule_s`` [s] and ``burst_snr`` [-]; NaN and 0
        where the window holds too few passes."""
        self._check(X)
        return pd.DataFrame(self._windows(X)[0], index=X.index)

    def predict(self, X: pd.DataFrame) -> pd.DataFrame:
        """``t_entry`` and ``t_exit_impact``: per row, the list of event times inside the window [s]; empty lists
        where the window holds no defect's passes."""
        self._check(X)
        infos, origins = self._windows(X)
        rows = []
        for r, info, o in zip(X.itertuples(index=False), infos, origins, strict=True):
            duration = np.asarray(r.signal).size / float(r.fs_hz)
            out: dict[str, list[float]] = {c: [] for c in EVENT_COLUMNS}
            if info["p_defect"] >= self.threshold and o.size:
                entry = o + info["entry_offset_s"]
                for c, times in (("t_entry", entry), ("t_exit_impact", entry + info["t_i_s"])):
                    out[c] = [float(t) for t in times if 0.0 <= t < duration]
            rows.append(out)
        return pd.DataFrame(rows, index=X.index, columns=list(EVENT_COLUMNS))

    def _p_defect(self, F: np.ndarray) -> np.ndarray:
        """The defect probability of feature rows; 1 where the detector was fitted on defects only."""
        return np.ones(len(F)) if self.classifier_ is None else probability_true(self.classifier_, F)

    def _windows(self, X: pd.DataFrame) -> tuple[list[dict[str, Any]], list[np.ndarray]]:
        """Per row the quantities of :meth:`transform` and the pass origins [s]; the models predict all rows at
        once (a tree ensemble's per-call overhead dwarfs one row's work)."""
        infos: list[dict[str, Any]] = []
        origins: list[np.ndarray] = []
        feats, t_ens, where = [], [], []
        for i, r in enumerate(X.itertuples(index=False)):
            t = self._template(r)
            if t is None:
                infos.append({"p_defect": 0.0, "t_i_s": math.nan, "entry_offset_s": math.nan,
                              "pass_rate_hz": math.nan, "n_passes": 0, "coherence": math.nan,
                              "t_i_rule_s": math.nan, "burst_snr": math.nan})
                origins.append(np.empty(0))
                continue
            f, t_en = self._features(t, float(r.rpm))
            feats.append(f)
            t_ens.append(t_en)
            where.append(i)
            rule = template_readings(f)
            infos.append({"p_defect": 0.0, "t_i_s": math.nan, "entry_offset_s": math.nan,
                          "pass_rate_hz": t.pass_rate_hz, "n_passes": int(t.origins_s.size),
                          "coherence": t.coherence, "t_i_rule_s": float(rule["t_i_rule_s"][0]),
                          "burst_snr": float(rule["burst_snr"][0])})
            origins.append(t.origins_s)
        if feats:
            F = np.asarray(feats)
            p = self._p_defect(F)
            entry = np.asarray(t_ens) + 1e-3 * self.entry_model_.predict(F)
            t_i = self.predict_t_i(F)
            for k, i in enumerate(where):
                infos[i].update(p_defect=float(p[k]), t_i_s=float(t_i[k]), entry_offset_s=float(entry[k]))
        return infos, origins


def probability_true(classifier: Any, F: np.ndarray) -> np.ndarray:
    """A fitted binary classifier's probability of the class True per row [-]; 0 where it was shown only False
    (and 1 where only True)."""
    classes = list(classifier.classes_)
    return classifier.predict_proba(F)[:, classes.index(True)] if True in classes else np.zeros(len(F))


def _check_training_windows(faulty: np.ndarray, row: np.ndarray, defects_only: bool) -> None:
    """Refuse, in one line, a training set the defect probability cannot be learnt from (or, ``defects_only``, one
    that holds healthy windows it would ignore); ``faulty`` and ``row`` per average, the counts per window."""
    n_with, n_without = np.unique(row[faulty]).size, np.unique(row[~faulty]).size
    if defects_only and (n_without or not n_with):
        raise ValueError(f"defects_only=True needs every training window to hold events; got {n_with} with and "
                         f"{n_without} without")
    if not defects_only and not (n_with and n_without):
        raise ValueError("EventDetector needs training windows with and without events (healthy ones); got "
                         f"{n_with} with and {n_without} without (fit(..., defects_only=True) for a corpus of "
                         "defects only)")


def _subset(r, full: PassTemplate, fraction: float, rng: np.random.Generator) -> PassTemplate:
    """The average of a random ``fraction`` of ``full``'s complete passes (a noisier average of the same pass)."""
    fs = full.fs_hz
    x = _signal(r.signal)
    x = x - x.mean()
    n = full.waveform.size
    complete = full.origins_s * fs
    complete = complete[(complete >= 0) & (complete + n <= x.size)]
    keep = np.sort(rng.choice(complete.size, size=min(max(round(fraction * complete.size), 2), complete.size),
                              replace=False))
    complete = complete[keep]
    base = np.floor(complete).astype(int)
    W = _shifted(x[base[:, None] + np.arange(n)], complete - base)
    return PassTemplate(origins_s=full.origins_s, waveform=W.mean(axis=0), fs_hz=fs,
                        pass_rate_hz=full.pass_rate_hz, coherence=full.coherence, n_complete=len(keep))
