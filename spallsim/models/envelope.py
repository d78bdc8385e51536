"""Envelope-analysis baselines: fast kurtogram, squared envelope and order spectra, features and estimators.

The classical diagnostic chain (Randall & Antoni 2011): find the band where the impacts ring (the kurtogram),
demodulate it (the squared Hilbert envelope) and look for lines at the kinematic fault orders. On top of it sit
:class:`EnvelopeFeatures` (a scikit-learn transformer of corpus rows), :class:`EnvelopeClassifier`,
:class:`EnvelopeRegressor` and the training-free :func:`bpfo_score`.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np
import pandas as pd
from sklearn.base import BaseEstimator, ClassifierMixin, RegressorMixin, TransformerMixin, clone
from sklearn.ensemble import GradientBoostingRegressor, RandomForestRegressor
from sklearn.linear_model import LogisticRegression
from sklearn.pipeline import Pipeline
from sklearn.preprocessing import StandardScaler
from sklearn.utils.validation import check_is_fitted

from spallsim.gen import Bearing

#: Columns :class:`EnvelopeFeatures` reads from a corpus row.
REQUIRED_COLUMNS = ("signal", "fs_hz", "rpm", "n_balls", "ball_diameter_mm", "pitch_diameter_mm",
                    "contact_angle_deg")

_MIN_BAND_SAMPLES = 16  # fewer envelope samples than this make a kurtosis estimate meaningless
_MIN_BACKGROUND_BINS = 5  # the median needs a few bins even where +-10 % of an order is under one bin
_TINY = 1e-300


# --------------------------------------------------------------------------------------------------------------
# Signal processing
# --------------------------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class Kurtogram:
    """Result of :func:`fast_kurtogram`.

    Attributes
    ----------
    centre_hz, bandwidth_hz : float
        Centre frequency and width [Hz] of the band of largest spectral kurtosis.
    level : float
        Its level in the 1/3-binary tree (bandwidth = fs / 2^(level + 1)).
    kurtosis : numpy.ndarray
        Kurtosis map [levels, bands]: row i holds the ``len`` bands of level ``levels[i]``, the rest NaN
        (also NaN: bands too narrow for the signal's length).
    levels : numpy.ndarray
        Levels of the rows: 0, 1, 1.6, 2, 2.6, ..., n_levels.
    fs_hz : float
        Sampling rate [Hz].
    """

    centre_hz: float
    bandwidth_hz: float
    level: float
    kurtosis: np.ndarray
    levels: np.ndarray
    fs_hz: float

    @property
    def band_hz(self) -> tuple[float, float]:
        """(low, high) edges [Hz] of the best band."""
        return self.centre_hz - self.bandwidth_hz / 2, self.centre_hz + self.bandwidth_hz / 2


def _tree(n_levels: int) -> list[tuple[float, int]]:
    """(level, number of bands) of the 1/3-binary tree: 0, 1, 1.6, 2, 2.6, ..., n_levels."""
    rows = [(0.0, 1)]
    for k in range(1, n_levels + 1):
        rows.append((float(k), 2 ** k))
        if k < n_levels:
            rows.append((k + np.log2(3) - 1, 3 * 2 ** (k - 1)))
    return rows


def _complex_envelope_kurtosis(spec: np.ndarray) -> float:
    """Kurtosis of the complex envelope whose spectrum is ``spec`` (one band's rFFT bins)."""
    c = np.fft.ifft(spec)  # the band's bins alone: demodulated to baseband and decimated in one step
    p = np.abs(c) ** 2
    m2 = p.mean()
    return float((p ** 2).mean() / m2 ** 2 - 2.0) if m2 > 0 else np.nan


#: Bands weaker than this fraction of their level's strongest band are left out of the kurtogram.
MIN_POWER_RATIO = 1e-2


def fast_kurtogram(x, fs_hz: float, n_levels: int = 6) -> Kurtogram:
    """Fast kurtogram (Antoni 2007) of ``x``: the spectral kurtosis over a 1/3-binary tree of bands.

    Parameters
    ----------
    x : array_like
        1-D signal [any unit].
    fs_hz : float
        Sampling rate [Hz].
    n_levels : int
        Depth of the tree; the narrowest bands are fs / 2^(n_levels + 1) wide [Hz].

    Returns
    -------
    Kurtogram
        The best band (centre and bandwidth [Hz]) and the kurtosis map.

    Notes
    -----
    Level k splits [0, fs/2] into 2^k bands of width fs / 2^(k+1); the intermediate levels k + log2(3) - 1
    split it into 3 * 2^(k-1) bands, as in Antoni's 1/3-binary tree. The filter bank is ideal (brick-wall)
    and applied in the frequency domain: with X the rFFT of x, the complex envelope of band [f_a, f_b) is
    c = IFFT(X[f_a <= f < f_b]), already demodulated and decimated, and its spectral kurtosis is

        K = <|c|^4> / <|c|^2>^2 - 2,

    which is 0 for Gaussian noise and large for a band where sparse impacts ring. Antoni's quasi-analytic
    FIR tree gives the same map up to the filters' roll-off; this version costs one FFT per level. Bands with
    fewer than 16 bins are left NaN (kurtosis estimates from so few samples are noise), and so are bands whose
    mean power is below MIN_POWER_RATIO of the strongest band of their level: on real records (CWRU) such
    bands, ~50 dB down, hold isolated electrical glitches whose kurtosis is the highest of the map but whose
    envelope carries no fault line (measured: BPFO-score AUROC vs healthy record 97 rises from 0.61 / 0.71 to
    1.00 / 0.99 for records 135 / 238).
    """
    x = _as_signal(x)
    X = np.fft.rfft(x - x.mean())
    X[0] = 0.0
    n_bins = X.size - 1  # bins 0 .. n_bins-1 tile [0, fs/2); the Nyquist bin is dropped
    tree = _tree(int(n_levels))
    K = np.full((len(tree), max(n for _, n in tree)), np.nan)
    power = np.abs(X[:n_bins]) ** 2
    for i, (_, n_bands) in enumerate(tree):
        edges = np.round(np.linspace(0, n_bins, n_bands + 1)).astype(int)
        band_power = np.array([power[a:b].mean() if b > a else 0.0 for a, b in zip(edges[:-1], edges[1:],
                                                                                   strict=True)])
        for j in range(n_bands):
            # a band far below the strongest of its level holds the record's glitches, not its machine: its
            # kurtosis is high but its envelope carries no fault line
            if edges[j + 1] - edges[j] >= _MIN_BAND_SAMPLES and band_power[j] >= MIN_POWER_RATIO * band_power.max():
                K[i, j] = _complex_envelope_kurtosis(X[edges[j]:edges[j + 1]])
    if np.all(np.isnan(K)):
        raise ValueError(f"x has {x.size} samples; too few for a kurtogram (need >= {2 * _MIN_BAND_SAMPLES})")
    i, j = np.unravel_index(np.nanargmax(K), K.shape)
    level, n_bands = tree[i]
    width = fs_hz / 2 / n_bands
    return Kurtogram(centre_hz=(j + 0.5) * width, bandwidth_hz=width, level=level, kurtosis=K,
                     levels=np.array([lv for lv, _ in tree]), fs_hz=float(fs_hz))


def squared_envelope_spectrum(x, fs_hz: float, band_hz=None, n_levels: int = 6):
    """Squared envelope spectrum of ``x`` in a band [Hz]: (frequencies [Hz], amplitude).

    Parameters
    ----------
    x : array_like
        1-D signal [u].
    fs_hz : float
        Sampling rate [Hz].
    band_hz : (float, float), optional
        Band-pass edges [Hz]; None: the best band of :func:`fast_kurtogram`.
    n_levels : int
        Kurtogram depth when ``band_hz`` is None.

    Returns
    -------
    freqs_hz : numpy.ndarray
        Frequencies [Hz] of the rFFT bins, spaced fs / n.
    amplitude : numpy.ndarray
        One-sided amplitude of the squared envelope [u^2] per bin (a line of amplitude A in the squared
        envelope reads A).

    Notes
    -----
    With a(t) the analytic signal of the ideally band-passed x (its positive-frequency bins in the band,
    doubled), the squared envelope is e(t) = |a(t)|^2 and

        SES(f) = 2 |FFT(e - <e>)|(f) / n,

    (Randall & Antoni 2011): impacts that excite the band show as lines at their repetition frequency.
    """
    x = _as_signal(x)
    if band_hz is None:
        band_hz = fast_kurtogram(x, fs_hz, n_levels).band_hz
    lo, hi = _check_band(band_hz, fs_hz)
    n = x.size
    X = np.fft.rfft(x - x.mean())
    f = np.fft.rfftfreq(n, 1.0 / fs_hz)
    A = np.zeros(n, dtype=complex)
    keep = (f >= lo) & (f <= hi) & (f > 0) & (f < fs_hz / 2)
    A[:X.size][keep] = 2.0 * X[keep]  # one-sided spectrum, doubled: band-pass and Hilbert transform at once
    e = np.abs(np.fft.ifft(A)) ** 2
    return f, 2.0 * np.abs(np.fft.rfft(e - e.mean())) / n


def order_spectrum(x, fs_hz: float, rpm: float, band_hz=None, max_order: float = 20.0, resolution: float = 0.01,
                   n_levels: int = 6):
    """Squared envelope spectrum on a grid of shaft orders f / f_r, so that spectra at different speeds pool.

    Parameters
    ----------
    x : array_like
        1-D signal [u].
    fs_hz : float
        Sampling rate [Hz].
    rpm : float
        Shaft speed [rev/min]; f_r = rpm / 60 [Hz].
    band_hz : (float, float), optional
        Band-pass edges [Hz]; None: the kurtogram's best band.
    max_order, resolution : float
        The grid 0, resolution, ..., max_order [orders].
    n_levels : int
        Kurtogram depth when ``band_hz`` is None.

    Returns
    -------
    orders : numpy.ndarray
        The order grid [-].
    amplitude : numpy.ndarray
        SES amplitude [u^2] at each order.

    Notes
    -----
    Order o is frequency o f_r. Where several SES bins fall in one grid cell [o - r/2, o + r/2) f_r the
    cell takes their maximum (a line is not averaged away); where none does (a grid finer than fs / n) the
    SES is linearly interpolated at o f_r.
    """
    f_r = _check_positive("rpm", rpm) / 60.0
    f, s = squared_envelope_spectrum(x, fs_hz, band_hz, n_levels)
    orders = np.arange(0.0, max_order + resolution / 2, resolution)
    out = np.interp(orders * f_r, f, s)
    cell = np.round(f / f_r / resolution).astype(np.int64)
    inside = cell < orders.size
    pooled = np.full(orders.size, -np.inf)
    np.maximum.at(pooled, cell[inside], s[inside])
    hit = np.isfinite(pooled)
    out[hit] = pooled[hit]
    return orders, out


def line_to_background_db(f_hz, ses, centre_hz: float, half_width_hz: float, background: float = 0.10) -> float:
    """Height of a spectral line over the local background [dB].

    Parameters
    ----------
    f_hz, ses : numpy.ndarray
        A spectrum: bin frequencies [Hz] and amplitudes.
    centre_hz : float
        Expected line frequency [Hz].
    half_width_hz : float
        The line is the largest bin within +-half_width_hz [Hz] (slip); at least the nearest bin.
    background : float
        The background is the median over +-background * centre_hz (at least +-5 bins).

    Notes
    -----
    R = 20 log10(max_{|f - f_c| <= w} SES / median_{|f - f_c| <= b f_c} SES) [dB].
    """
    df = f_hz[1] - f_hz[0]
    d = np.abs(f_hz - centre_hz)
    valid = f_hz > 0  # the DC bin of a mean-removed envelope is 0 by construction
    peak = ses[valid & (d <= max(half_width_hz, df / 2))]
    if peak.size == 0:
        return 0.0  # the line is beyond the spectrum
    bg = ses[valid & (d <= max(background * centre_hz, _MIN_BACKGROUND_BINS * df))]
    return float(20 * np.log10(max(peak.max(), _TINY) / max(np.median(bg), _TINY)))


# --------------------------------------------------------------------------------------------------------------
# Features
# --------------------------------------------------------------------------------------------------------------

@functools.lru_cache(maxsize=64)
def _fault_orders(n_balls: int, ball_diameter_mm: float, pitch_diameter_mm: float, contact_angle_deg: float):
    # orders are ratios, independent of speed: 1000 rpm is any valid speed
    b = Bearing(n_balls=n_balls, ball_diameter_mm=ball_diameter_mm, pitch_diameter_mm=pitch_diameter_mm,
                contact_angle_deg=contact_angle_deg)
    return b.fault_frequencies(1000.0).orders()


def _targets(orders: dict, n_harmonics: int):
    """(name, carrier order, sideband spacing [orders] or None) for each line feature."""
    out = []
    for h in range(1, n_harmonics + 1):
        out.append((f"bpfo_h{h}", h * orders["bpfo"], None))
    for h in range(1, n_harmonics + 1):
        out.append((f"bpfi_h{h}", h * orders["bpfi"], 1.0))  # inner race turns through the load zone: +-1x
    for h in range(1, n_harmonics + 1):
        out.append((f"bsf2_h{h}", h * 2 * orders["bsf"], orders["ftf"]))  # the ball travels with the cage
    for h in range(1, n_harmonics + 1):
        out.append((f"ftf_h{h}", h * orders["ftf"], None))
    return out


def _feature_names(n_harmonics: int) -> list[str]:
    dummy = {"bpfo": 1.0, "bpfi": 1.0, "bsf": 1.0, "ftf": 1.0}
    names = []
    for name, _, sb in _targets(dummy, n_harmonics):
        names.append(f"{name}_db")
        if sb is not None:
            names.append(f"{name}_sb_db")
    return [*names, "rms", "kurtosis", "crest_factor"]


def _time_features(x: np.ndarray) -> list[float]:
    """RMS [u], kurtosis <(x - m)^4> / <(x - m)^2>^2 [-] (3 for Gaussian), crest factor max|x| / RMS [-]."""
    xc = x - x.mean()
    var = np.mean(xc ** 2)
    rms = float(np.sqrt(np.mean(x ** 2)))
    kurt = float(np.mean(xc ** 4) / var ** 2) if var > 0 else 0.0
    return [rms, kurt, float(np.max(np.abs(x)) / rms) if rms > 0 else 0.0]


def envelope_row_features(x, fs_hz: float, rpm: float, orders: dict, band_hz=None, n_levels: int = 6,
                          n_harmonics: int = 3, tolerance: float = 0.02, background: float = 0.10) -> np.ndarray:
    """The features of :class:`EnvelopeFeatures` for one window (names from ``_feature_names``)."""
    x = _as_signal(x)
    f, s = squared_envelope_spectrum(x, fs_hz, band_hz, n_levels)
    f_r = _check_positive("rpm", rpm) / 60.0
    out = []
    for _, order, sb in _targets(orders, n_harmonics):
        w = tolerance * order * f_r  # slip scales the carrier; the sidebands move with it
        out.append(line_to_background_db(f, s, order * f_r, w, background))
        if sb is not None:
            out.append(np.mean([line_to_background_db(f, s, (order + k * sb) * f_r, w, background)
                                for k in (-1, 1)]))
    return np.array(out + _time_features(x))


class EnvelopeFeatures(TransformerMixin, BaseEstimator):
    """Squared-envelope line features at the kinematic fault orders, plus time-domain statistics.

    Parameters
    ----------
    band_hz : (float, float), optional
        Band-pass edges [Hz] for every row; None: each row's kurtogram band.
    n_levels : int
        Kurtogram depth.
    n_harmonics : int
        Harmonics of each fault order.
    tolerance : float
        A line is the SES maximum within +-tolerance of its order (slip) [-].
    background : float
        The background is the SES median within +-background of the order [-].

    Notes
    -----
    Per row (a window of the shard schema; windows may differ in length and rate), with the fault orders
    computed from the row's geometry by :meth:`spallsim.gen.Bearing.fault_frequencies`, for h = 1..n_harmonics:

    - ``bpfo_h{h}_db``: line-to-background ratio (:func:`line_to_background_db`) at h BPFO;
    - ``bpfi_h{h}_db`` and ``bpfi_h{h}_sb_db`` (the mean of the ratios at h BPFI +- 1 shaft order);
    - ``bsf2_h{h}_db`` and ``bsf2_h{h}_sb_db`` (at h 2 BSF +- FTF);
    - ``ftf_h{h}_db``;

    then ``rms`` [signal unit], ``kurtosis`` and ``crest_factor``. Noise reads a few dB (a maximum over a
    few bins against a median); a fault line tens of dB.
    """

    def __init__(self, band_hz=None, n_levels=6, n_harmonics=3, tolerance=0.02, background=0.10):
        self.band_hz = band_hz
        self.n_levels = n_levels
        self.n_harmonics = n_harmonics
        self.tolerance = tolerance
        self.background = background

    def fit(self, X, y=None):
        """Check the columns and record the feature names; the features need no training. Returns self."""
        _check_frame(X)
        self.feature_names_out_ = np.array(_feature_names(self.n_harmonics), dtype=object)
        self.n_features_out_ = self.feature_names_out_.size
        return self

    def transform(self, X) -> np.ndarray:
        """Features [rows, features] of the rows of ``X`` (a DataFrame in the shard schema)."""
        check_is_fitted(self, "feature_names_out_")
        _check_frame(X)
        rows = [envelope_row_features(r.signal, r.fs_hz, r.rpm, _row_orders(r), self.band_hz, self.n_levels,
                                      self.n_harmonics, self.tolerance, self.background)
                for r in X.itertuples(index=False)]
        return np.vstack(rows) if rows else np.empty((0, len(self.feature_names_out_)))

    def get_feature_names_out(self, input_features=None) -> np.ndarray:
        """Names of the output columns."""
        return np.array(_feature_names(self.n_harmonics), dtype=object)


def bpfo_score(X, band_hz=None, n_levels: int = 6, tolerance: float = 0.02, background: float = 0.10) -> np.ndarray:
    """Training-free outer-race score per row: the squared-envelope BPFO line-to-background ratio [dB].

    Parameters
    ----------
    X : pandas.DataFrame
        Rows in the shard schema (see :class:`EnvelopeFeatures`).
    band_hz : (float, float), optional
        Band-pass edges [Hz]; None: each row's kurtogram band.
    n_levels, tolerance, background
        As in :class:`EnvelopeFeatures`.

    Returns
    -------
    numpy.ndarray
        ``bpfo_h1_db`` of each row [dB]; larger means a clearer outer-race line.
    """
    _check_frame(X)
    out = []
    for r in X.itertuples(index=False):
        x = _as_signal(r.signal)
        f, s = squared_envelope_spectrum(x, r.fs_hz, band_hz, n_levels)
        f_bpfo = _row_orders(r)["bpfo"] * _check_positive("rpm", r.rpm) / 60.0
        out.append(line_to_background_db(f, s, f_bpfo, tolerance * f_bpfo, background))
    return np.array(out)


# --------------------------------------------------------------------------------------------------------------
# Estimators
# --------------------------------------------------------------------------------------------------------------

def _features(est) -> EnvelopeFeatures:
    return EnvelopeFeatures(band_hz=est.band_hz, n_levels=est.n_levels, n_harmonics=est.n_harmonics)


class EnvelopeClassifier(ClassifierMixin, BaseEstimator):
    """Fault type (``healthy``, ``outer_race``, ...) from envelope features: features, scaler, classifier.

    Parameters
    ----------
    band_hz, n_levels, n_harmonics
        As in :class:`EnvelopeFeatures`.
    classifier : sklearn classifier, optional
        Final estimator (cloned); None: multinomial logistic regression (C = 1), which suits line ratios in dB
        (a line is present or not, roughly linearly in dB) and the small corpora of a baseline.
    """

    def __init__(self, band_hz=None, n_levels=6, n_harmonics=3, classifier=None):
        self.band_hz = band_hz
        self.n_levels = n_levels
        self.n_harmonics = n_harmonics
        self.classifier = classifier

    def fit(self, X, y):
        """Fit on rows ``X`` (shard schema) and labels ``y``. Returns self."""
        clf = LogisticRegression(C=1.0, max_iter=2000) if self.classifier is None else clone(self.classifier)
        self.pipeline_ = Pipeline([("features", _features(self)), ("scale", StandardScaler()), ("model", clf)])
        self.pipeline_.fit(X, np.asarray(y))
        self.classes_ = self.pipeline_.classes_
        return self

    def predict(self, X) -> np.ndarray:
        """Predicted label of each row."""
        check_is_fitted(self, "pipeline_")
        return self.pipeline_.predict(X)

    def predict_proba(self, X) -> np.ndarray:
        """Class probabilities [rows, classes], columns in ``classes_`` order."""
        check_is_fitted(self, "pipeline_")
        return self.pipeline_.predict_proba(X)


class EnvelopeRegressor(RegressorMixin, BaseEstimator):
    """Defect length [mm] from envelope features: features, scaler, random forest (on log length).

    Parameters
    ----------
    band_hz, n_levels, n_harmonics
        As in :class:`EnvelopeFeatures`.
    regressor : sklearn regressor, optional
        Final estimator (cloned); None: a random forest (300 trees, leaves of >= 2 rows, seed 0).
    log_target : bool
        Fit log(length): lengths span decades (the ``size_regression`` corpus is log-uniform 0.2-7 mm) and
        errors are relative.
    interval_alpha : float, optional
        Miscoverage of :meth:`predict_interval`: quantile gradient boosting at alpha / 2 and 1 - alpha / 2 is
        fitted with the model; None: no interval.
    random_state : int
        Seed of the default models.
    """

    def __init__(self, band_hz=None, n_levels=6, n_harmonics=3, regressor=None, log_target=True,
                 interval_alpha=0.1, random_state=0):
        self.band_hz = band_hz
        self.n_levels = n_levels
        self.n_harmonics = n_harmonics
        self.regressor = regressor
        self.log_target = log_target
        self.interval_alpha = interval_alpha
        self.random_state = random_state

    def _to_target(self, y):
        y = np.asarray(y, dtype=float)
        if self.log_target and np.any(y <= 0):
            raise ValueError("y must be > 0 [mm] with log_target=True (healthy rows have no length)")
        return np.log(y) if self.log_target else y

    def _from_target(self, t):
        return np.exp(t) if self.log_target else t

    def fit(self, X, y):
        """Fit on rows ``X`` (shard schema) and defect lengths ``y`` [mm]. Returns self."""
        t = self._to_target(y)
        reg = (RandomForestRegressor(n_estimators=300, min_samples_leaf=2, random_state=self.random_state)
               if self.regressor is None else clone(self.regressor))
        self.pipeline_ = Pipeline([("features", _features(self)), ("scale", StandardScaler()), ("model", reg)])
        # the features are computed once and shared by the point and the quantile models
        pre = Pipeline(self.pipeline_.steps[:2])
        Z = pre.fit_transform(X)
        reg.fit(Z, t)
        self.quantile_models_ = {}
        if self.interval_alpha is not None:
            a = float(self.interval_alpha)
            self.quantile_models_ = {q: GradientBoostingRegressor(loss="quantile", alpha=q, n_estimators=200,
                                                                  max_depth=3, learning_rate=0.05,
                                                                  random_state=self.random_state).fit(Z, t)
                                     for q in (a / 2, 1 - a / 2)}
        return self

    def predict(self, X) -> np.ndarray:
        """Predicted defect length [mm] of each row."""
        check_is_fitted(self, "pipeline_")
        return self._from_target(self.pipeline_.predict(X))

    def predict_interval(self, X, alpha=None) -> np.ndarray:
        """Prediction interval [mm], shape [rows, 2]: the quantiles alpha / 2 and 1 - alpha / 2.

        ``alpha`` (None: ``interval_alpha``) must be the one the quantile models were fitted with.
        """
        check_is_fitted(self, "pipeline_")
        if not self.quantile_models_:
            raise ValueError("interval_alpha=None: refit with interval_alpha in (0, 1) for prediction intervals")
        if alpha is not None and not np.isclose(alpha, self.interval_alpha):
            raise ValueError(f"alpha={alpha!r} differs from the fitted interval_alpha={self.interval_alpha!r}; "
                             "set_params(interval_alpha=...) and refit")
        Z = Pipeline(self.pipeline_.steps[:2]).transform(X)
        lo, hi = (self._from_target(m.predict(Z)) for _, m in sorted(self.quantile_models_.items()))
        return np.column_stack([np.minimum(lo, hi), np.maximum(lo, hi)])  # quantile models may cross


# --------------------------------------------------------------------------------------------------------------
# Checks
# --------------------------------------------------------------------------------------------------------------

def _as_signal(x) -> np.ndarray:
    x = np.asarray(x, dtype=float)
    if x.ndim != 1 or x.size < 4:
        raise ValueError(f"signal must be a 1-D array of >= 4 samples; got shape {x.shape}")
    return x


def _check_positive(name: str, value) -> float:
    v = float(value)
    if not np.isfinite(v) or v <= 0:
        raise ValueError(f"{name}={value!r} is out of range; valid range is (0, inf)")
    return v


def _check_band(band_hz, fs_hz: float) -> tuple[float, float]:
    lo, hi = (float(b) for b in band_hz)
    if not 0 <= lo < hi or lo >= fs_hz / 2:
        raise ValueError(f"band_hz={tuple(band_hz)!r} is out of range; need 0 <= low < high, low < {fs_hz / 2:g} Hz")
    return lo, hi


def _check_frame(X) -> None:
    if not isinstance(X, pd.DataFrame):
        raise TypeError(f"X must be a pandas DataFrame of corpus rows; got {type(X).__name__}")
    missing = [c for c in REQUIRED_COLUMNS if c not in X.columns]
    if missing:
        raise ValueError(f"X lacks the columns {missing}; it needs {list(REQUIRED_COLUMNS)}")


def _row_orders(r) -> dict:
    return _fault_orders(int(r.n_balls), float(r.ball_diameter_mm), float(r.pitch_diameter_mm),
                         float(r.contact_angle_deg))
