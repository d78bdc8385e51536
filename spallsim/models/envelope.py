"""Envelope-analysis baselines on corpus rows (scikit-learn): features, classifier, regressor, BPFO score.

The signal processing they rest on (kurtogram, squared envelope and order spectra) is in ``spectra.py``. Here
sit :class:`EnvelopeFeatures` (a scikit-learn transformer of corpus rows), :class:`EnvelopeClassifier`,
:class:`EnvelopeRegressor` and the training-free :class:`EnvelopeLineRule` (fault type) and :func:`bpfo_score`.
"""

from __future__ import annotations

from typing import Any, Self

import numpy as np
import numpy.typing as npt
import pandas as pd
from sklearn.base import BaseEstimator, ClassifierMixin, RegressorMixin, TransformerMixin, clone
from sklearn.ensemble import RandomForestRegressor
from sklearn.linear_model import LogisticRegression
from sklearn.model_selection import KFold, cross_val_predict
from sklearn.pipeline import Pipeline
from sklearn.preprocessing import StandardScaler
from sklearn.utils.validation import check_is_fitted
from tqdm.auto import tqdm

from spallsim._validate import check_choice, check_positive
from spallsim.models import augment as _augment
from spallsim.models.domain import ROW_COLUMNS, check_domain, check_rows, row_bearing, training_domain
from spallsim.models.spectra import _as_signal, line_to_background_db, squared_envelope_spectrum

# --------------------------------------------------------------------------------------------------------------
# Features
# --------------------------------------------------------------------------------------------------------------

def _targets(orders: dict, n_harmonics: int) -> list[tuple[str, float, float | None]]:
    """(name, carrier order, sideband spacing [orders] or None) for each line feature."""
    out: list[tuple[str, float, float | None]] = []
    for h in range(1, n_harmonics + 1):
        out.append((f"bpfo_h{h}", h * orders["bpfo"], None))
    for h in range(1, n_harmonics + 1):
        out.append((f"bpfi_h{h}", h * orders["bpfi"], 1.0))  # inner race turns through the load zone: +-1x
    for h in range(1, n_harmonics + 1):
        out.append((f"bsf2_h{h}", h * 2 * orders["bsf"], orders["ftf"]))  # the ball travels with the cage
    for h in range(1, n_harmonics + 1):
        out.append((f"ftf_h{h}", h * orders["ftf"], None))
    return out


#: The time-domain statistics' names by :class:`EnvelopeFeatures`' ``statistics``.
STATISTICS = {"linear": ("rms", "kurtosis", "crest_factor"), "db": ("rms_db", "kurtosis_db", "crest_factor_db")}


def _feature_names(n_harmonics: int, statistics: str = "linear") -> list[str]:
    dummy = {"bpfo": 1.0, "bpfi": 1.0, "bsf": 1.0, "ftf": 1.0}
    names = []
    for name, _, sb in _targets(dummy, n_harmonics):
        names.append(f"{name}_db")
        if sb is not None:
            names.append(f"{name}_sb_db")
    return [*names, *STATISTICS[statistics]]


def statistics_db(stats: np.ndarray) -> np.ndarray:
    """RMS, kurtosis and crest factor (columns of ``stats``) in dB: 20 log10 RMS [dB re 1 signal unit],
    10 log10 kurtosis (a ratio of powers: <x^4> over <x^2>^2) and 20 log10 crest factor (of amplitudes) [dB].

    Impacts make kurtosis and crest factor heavy-tailed (a clear fault reads tens, a rig's shaft lines push them
    below 3): on a log scale, as the line ratios are, a window out of the training range moves a linear model's
    logit by what its ratio to the range is, not by its difference.
    """
    tiny = np.finfo(float).tiny  # an all-zero window: a finite floor, not -inf
    stats = np.maximum(np.asarray(stats, dtype=float), tiny)
    return np.column_stack([20.0 * np.log10(stats[:, 0]), 10.0 * np.log10(stats[:, 1]), 20.0 * np.log10(stats[:, 2])])


#: Averaged-burst SNR above which the timing rule's length is trusted (one of the regressor's two groups) [-].
CLEAR_IMPACT_SNR = 5.0
#: Fewest training rows for a group's own model and interval.
MIN_GROUP_ROWS = 20
#: Features :class:`EnvelopeFeatures` adds with ``timing=True``: the timing rule's measurements of the window.
TIMING_FEATURES = ("timing_log_length_mm", "timing_impact_snr", "timing_coherence", "timing_slip")


def timing_features(X: pd.DataFrame, impact_snr: float = 2.0) -> np.ndarray:
    """The timing rule's measurements per row [rows, len(TIMING_FEATURES)] (see :class:`EnvelopeFeatures`).

    The detection threshold is low on purpose: a learner that also sees the burst's ``impact_snr`` can weigh a
    doubtful timing itself, where the rule alone must refuse it.
    """
    from spallsim.models.timing_rule import TimingRuleEstimator

    rule = TimingRuleEstimator(correction="engine", impact_snr=impact_snr, min_coherence=0.0).fit(X)
    timing = rule.transform(X)
    length = rule.lengths(X, timing)
    kinematic = np.array([_row_orders(r)["bpfo"] * r.rpm / 60.0 for r in X.itertuples(index=False)])
    return np.column_stack([
        np.nan_to_num(np.log(length), nan=0.0),  # 0 = log(1 mm) marks "no timing", with impact_snr 0 beside it
        np.nan_to_num(np.where(np.isfinite(length), timing["impact_snr"], 0.0)),
        np.nan_to_num(timing["coherence"].to_numpy(float)),
        np.nan_to_num(1.0 - timing["pass_rate_hz"].to_numpy(float) / kinematic),
    ])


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
    f_r = check_positive("rpm", rpm) / 60.0
    out: list[float] = []
    for _, order, sb in _targets(orders, n_harmonics):
        w = tolerance * order * f_r  # slip scales the carrier; the sidebands move with it
        out.append(line_to_background_db(f, s, order * f_r, w, background))
        if sb is not None:
            out.append(float(np.mean([line_to_background_db(f, s, (order + k * sb) * f_r, w, background)
                                for k in (-1, 1)])))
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
    progress : bool
        Show a progress bar over the rows.
    timing : bool
        Add the timing rule's measurements (:data:`TIMING_FEATURES`): the engine-corrected entry-to-impact
        length on the signal (log mm), the averaged burst's SNR, the passes' coherence and the measured cage
        slip. The envelope spectrum says a defect is there; the time between entry and impact says how long it
        is (paper eq. 17), so size models want both.
    statistics : {"linear", "db"}
        The time-domain statistics as they are (``rms``, ``kurtosis``, ``crest_factor``) or in dB
        (``rms_db``, ``kurtosis_db``, ``crest_factor_db``: :func:`statistics_db`).

    Notes
    -----
    Per row (a window of the shard schema; windows may differ in length and rate), with the fault orders
    computed from the row's geometry by :meth:`spallsim.gen.Bearing.fault_frequencies`, for h = 1..n_harmonics:

    - ``bpfo_h{h}_db``: line-to-background ratio (:func:`line_to_background_db`) at h BPFO;
    - ``bpfi_h{h}_db`` and ``bpfi_h{h}_sb_db`` (the mean of the ratios at h BPFI +- 1 shaft order);
    - ``bsf2_h{h}_db`` and ``bsf2_h{h}_sb_db`` (at h 2 BSF +- FTF);
    - ``ftf_h{h}_db``;

    then ``rms`` [signal unit], ``kurtosis`` and ``crest_factor`` [-] (or their dB, ``statistics="db"``). Noise
    reads a few dB (a maximum over a few bins against a median); a fault line tens of dB.
    """

    def __init__(self, band_hz: tuple[float, float] | None = None, n_levels: int = 6, n_harmonics: int = 3,
                 tolerance: float = 0.02, background: float = 0.10, progress: bool = False,
                 timing: bool = False, statistics: str = "linear") -> None:
        self.band_hz = band_hz
        self.n_levels = n_levels
        self.n_harmonics = n_harmonics
        self.tolerance = tolerance
        self.background = background
        self.progress = progress
        self.timing = timing
        self.statistics = statistics

    def fit(self, X: pd.DataFrame, y: npt.ArrayLike | None = None) -> Self:
        """Check the columns and record the feature names; the features need no training. Returns self."""
        check_choice("statistics", self.statistics, STATISTICS)
        check_rows(X, ROW_COLUMNS, type(self).__name__)
        self.feature_names_out_ = self.get_feature_names_out()
        self.n_features_out_ = self.feature_names_out_.size
        return self

    def transform(self, X: pd.DataFrame) -> np.ndarray:
        """Features [rows, features] of the rows of ``X`` (a DataFrame in the shard schema)."""
        check_is_fitted(self, "feature_names_out_")
        check_rows(X, ROW_COLUMNS, type(self).__name__)
        rows = [envelope_row_features(r.signal, r.fs_hz, r.rpm, _row_orders(r), self.band_hz, self.n_levels,
                                      self.n_harmonics, self.tolerance, self.background)
                for r in tqdm(X.itertuples(index=False), total=len(X), desc="envelope features", unit="window",
                              disable=not self.progress)]
        if not rows:
            return np.empty((0, len(self.feature_names_out_)))
        out = np.vstack(rows)
        if self._statistics() == "db":
            out[:, -3:] = statistics_db(out[:, -3:])
        return np.hstack([out, timing_features(X)]) if self.timing else out

    def get_feature_names_out(self, input_features: npt.ArrayLike | None = None) -> np.ndarray:
        """Names of the output columns."""
        names = _feature_names(self.n_harmonics, self._statistics()) + list(TIMING_FEATURES if self.timing else ())
        return np.array(names, dtype=object)

    def _statistics(self) -> str:
        return getattr(self, "statistics", "linear")  # models saved before it existed had linear statistics


def bpfo_score(X: pd.DataFrame, band_hz: tuple[float, float] | None = None, n_levels: int = 6,
               tolerance: float = 0.02, background: float = 0.10) -> np.ndarray:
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
    check_rows(X, ROW_COLUMNS, "bpfo_score")
    out = []
    for r in X.itertuples(index=False):
        x = _as_signal(r.signal)
        f, s = squared_envelope_spectrum(x, r.fs_hz, band_hz, n_levels)
        f_bpfo = _row_orders(r)["bpfo"] * check_positive("rpm", r.rpm) / 60.0
        out.append(line_to_background_db(f, s, f_bpfo, tolerance * f_bpfo, background))
    return np.array(out)


# --------------------------------------------------------------------------------------------------------------
# Estimators
# --------------------------------------------------------------------------------------------------------------

def _features(est, statistics: str = "linear") -> EnvelopeFeatures:
    return EnvelopeFeatures(band_hz=est.band_hz, n_levels=est.n_levels, n_harmonics=est.n_harmonics,
                            progress=est.progress, timing=getattr(est, "timing", False), statistics=statistics)


class EnvelopeClassifier(ClassifierMixin, BaseEstimator):
    """Fault type (``healthy``, ``outer_race``, ...) from envelope features: features, scaler, classifier.

    Parameters
    ----------
    band_hz, n_levels, n_harmonics, progress
        As in :class:`EnvelopeFeatures`.
    classifier : sklearn classifier, optional
        Final estimator (cloned); None: multinomial logistic regression (C = 1), which suits line ratios in dB
        (a line is present or not, roughly linearly in dB) and the small corpora of a baseline. The time-domain
        statistics enter in dB too (:func:`statistics_db`).
    augment : bool or dict
        Training-time augmentation that a real sensor would explain (:mod:`spallsim.models.augment`: a random
        gain, band-limited noise, a time stretch within the cage-slip range and a random band-pass): the model
        is fitted on the rows and ``copies`` augmented copies of each, seeded per row (its ``sample_id``).
        False (default) off, True its defaults, a dict some settings (:func:`spallsim.models.augment.settings`).
        The training domain is that of the rows themselves.
    """

    def __init__(self, band_hz: tuple[float, float] | None = None, n_levels: int = 6, n_harmonics: int = 3,
                 classifier: Any = None, progress: bool = False, augment: bool | dict[str, Any] = False) -> None:
        self.band_hz = band_hz
        self.n_levels = n_levels
        self.n_harmonics = n_harmonics
        self.classifier = classifier
        self.progress = progress
        self.augment = augment

    def fit(self, X: pd.DataFrame, y: npt.ArrayLike) -> Self:
        """Fit on rows ``X`` (shard schema) and labels ``y`` (and their augmented copies). Returns self."""
        settings = _augment.settings(self.augment)
        check_rows(X, ROW_COLUMNS, type(self).__name__)
        clf = LogisticRegression(C=1.0, max_iter=2000) if self.classifier is None else clone(self.classifier)
        self.pipeline_ = Pipeline([("features", _features(self, "db")), ("scale", StandardScaler()), ("model", clf)])
        self.pipeline_.fit(*_augment.with_copies(X, y, settings))
        self.pipeline_.set_params(features__progress=False)  # the bar is for fitting; predictions stay quiet
        self.classes_ = self.pipeline_.classes_
        self.domain_ = training_domain(X)
        return self

    def predict(self, X: pd.DataFrame) -> np.ndarray:
        """Predicted label of each row."""
        return self._checked(X).predict(X)

    def predict_proba(self, X: pd.DataFrame) -> np.ndarray:
        """Class probabilities [rows, classes], columns in ``classes_`` order."""
        return self._checked(X).predict_proba(X)

    def _checked(self, X: pd.DataFrame) -> Pipeline:
        # the line ratios are normalised by each row's own geometry, so any bearing is fair game
        return _checked(self, X, bearings=False)


#: The classes :class:`EnvelopeLineRule` names, and the envelope lines (feature stems of
#: :class:`EnvelopeFeatures`) that speak for each damaged part.
LINE_RULE_CLASSES = ("healthy", "outer_race", "inner_race", "ball")
_RULE_LINES = {"outer_race": "bpfo", "inner_race": "bpfi", "ball": "bsf2"}


class EnvelopeLineRule(ClassifierMixin, BaseEstimator):
    """Training-free fault type: the part whose squared-envelope line stands highest over its background.

    Per row, from :class:`EnvelopeFeatures` (each row's own geometry and kurtogram band), a height per damaged
    part [dB]: the line-to-background ratio at the first harmonic of its fault order, BPFO (outer race), BPFI
    (inner race) or 2 x BSF (ball), for the inner race and the ball averaged with the mean of their sidebands
    (BPFI +- 1 shaft order: the defect turns through the load zone; 2 BSF +- FTF: the ball travels with the cage).
    The row is the part with the highest height, or ``healthy`` when none reaches ``threshold_db``.

    Parameters
    ----------
    threshold_db : float
        Height a line must reach to name a fault [dB]. Noise alone reads a few dB (a maximum over a few bins
        against a median), a clear fault line tens of dB; 7 dB gave the highest macro-F1 on the training windows
        of the benchmark's fault-type task (v1; 0.89, thresholds 3-12 dB tried; carrier alone, or the larger of
        carrier and sidebands, 0.79).
    band_hz, n_levels, tolerance, background
        As in :class:`EnvelopeFeatures`.

    Notes
    -----
    ``fit`` learns nothing (it records the classes and the training domain); the rule is the baseline that
    envelope analysis by hand would give, against which the learnt classifiers show what training adds.
    """

    def __init__(self, threshold_db: float = 7.0, band_hz: tuple[float, float] | None = None, n_levels: int = 6,
                 tolerance: float = 0.02, background: float = 0.10) -> None:
        self.threshold_db = threshold_db
        self.band_hz = band_hz
        self.n_levels = n_levels
        self.tolerance = tolerance
        self.background = background

    def fit(self, X: pd.DataFrame | None = None, y: npt.ArrayLike | None = None) -> Self:
        """Nothing to learn: check the columns (if rows are given) and record the classes. Returns self."""
        if X is not None:
            check_rows(X, ROW_COLUMNS, type(self).__name__)
        self.classes_ = np.array(LINE_RULE_CLASSES, dtype=object)
        return self

    def line_heights(self, X: pd.DataFrame) -> np.ndarray:
        """Height of each damaged part's line [dB], shape [rows, 3]: outer race, inner race, ball."""
        check_is_fitted(self, "classes_")
        features = EnvelopeFeatures(band_hz=self.band_hz, n_levels=self.n_levels, n_harmonics=1,
                                    tolerance=self.tolerance, background=self.background)
        F = features.fit(X).transform(X)
        col = {n: i for i, n in enumerate(features.get_feature_names_out())}
        out = []
        for stem in _RULE_LINES.values():
            carrier = F[:, col[f"{stem}_h1_db"]]
            sb = col.get(f"{stem}_h1_sb_db")
            out.append(carrier if sb is None else 0.5 * (carrier + F[:, sb]))
        return np.column_stack(out)

    def decision_function(self, X: pd.DataFrame) -> np.ndarray:
        """Per row and class (``classes_`` order) a score [dB]: ``threshold_db`` for healthy, each part's line
        height for the others; :meth:`predict` is its argmax."""
        h = self.line_heights(X)
        return np.column_stack([np.full(len(h), float(self.threshold_db)), h])

    def predict(self, X: pd.DataFrame) -> np.ndarray:
        """The part whose line stands highest, ``healthy`` where none reaches ``threshold_db``."""
        check_is_fitted(self, "classes_")
        return self.classes_[np.argmax(self.decision_function(X), axis=1)]


class EnvelopeRegressor(RegressorMixin, BaseEstimator):
    """Defect length [mm] from envelope and timing features: features, scaler, random forest on log length.

    Parameters
    ----------
    band_hz, n_levels, n_harmonics, progress, timing
        As in :class:`EnvelopeFeatures`. ``timing`` is on by default: the envelope lines say a defect is there
        but little about its length, the entry-to-impact time says it directly.
    regressor : sklearn regressor, optional
        Final estimator (cloned); None: a random forest (300 trees, leaves of >= 2 rows, seed 0).
    interval_alpha : float, optional
        Miscoverage of :meth:`predict_interval` (0.1: 90 % intervals); None: no interval.
    random_state : int
        Seed of the default model and of the cross-validation folds.

    Notes
    -----
    The target is log(length): lengths span decades and errors are relative. With ``timing`` the model learns the
    residual log(length) - log(l_t) from the timing rule's engine-corrected length l_t (0 where the rule found no
    impact). Trees cannot extrapolate, so a length range held out of training would otherwise be predicted as its
    neighbours; the residual is small and nearly constant across lengths, so it carries over.

    Two models, Mondrian by whether the rule saw a clear impact (``timing_impact_snr`` >= 5): with one, the
    clear windows' near-zero residuals share leaves with the others' large ones and inherit their noise. Each
    group's interval is split-conformal on its 5-fold cross-validated residuals (Lei et al. 2018): their errors
    differ tenfold, and one width for both would over-cover one group and under-cover the other. A group with
    fewer than ``MIN_GROUP_ROWS`` training rows is served by a model of all rows.
    """

    def __init__(self, band_hz: tuple[float, float] | None = None, n_levels: int = 6, n_harmonics: int = 3,
                 regressor: Any = None, interval_alpha: float | None = 0.1, random_state: int = 0,
                 progress: bool = False, timing: bool = True) -> None:
        self.band_hz = band_hz
        self.n_levels = n_levels
        self.n_harmonics = n_harmonics
        self.regressor = regressor
        self.interval_alpha = interval_alpha
        self.random_state = random_state
        self.progress = progress
        self.timing = timing

    def fit(self, X: pd.DataFrame, y: npt.ArrayLike) -> Self:
        """Fit on rows ``X`` (shard schema) and defect lengths ``y`` [mm]. Returns self."""
        y = np.asarray(y, dtype=float)
        if not np.all(y > 0):
            raise ValueError("y must be > 0 [mm]: healthy rows have no defect length")
        self.domain_ = training_domain(X)
        features = _features(self).fit(X)
        F = features.transform(X)  # computed once, for the models and their cross-validation
        features.set_params(progress=False)  # the bar is for fitting; predictions stay quiet
        scale = StandardScaler().fit(F)
        Z, residual, groups = scale.transform(F), np.log(y) - self._offset(F), self._groups(F)
        self.models_, self.interval_halfwidth_ = {}, {}
        for g in (0, 1):
            rows = groups == g if np.sum(groups == g) >= MIN_GROUP_ROWS else np.ones(len(F), bool)
            self.models_[g] = self._new_model().fit(Z[rows], residual[rows])
            if self.interval_alpha is not None:
                folds = KFold(5, shuffle=True, random_state=self.random_state)
                cv = cross_val_predict(self._new_model(), Z[rows], residual[rows], cv=folds)
                self.interval_halfwidth_[g] = _conformal_quantile(np.abs(residual[rows] - cv),
                                                                  float(self.interval_alpha))
        self.pipeline_ = Pipeline([("features", features), ("scale", scale)])
        return self

    def _new_model(self):
        return (RandomForestRegressor(n_estimators=300, min_samples_leaf=2, random_state=self.random_state)
                if self.regressor is None else clone(self.regressor))

    def _offset(self, F) -> np.ndarray:
        return F[:, -len(TIMING_FEATURES)] if self.timing else np.zeros(len(F))

    def _groups(self, F) -> np.ndarray:
        clear = F[:, -len(TIMING_FEATURES) + 1] >= CLEAR_IMPACT_SNR if self.timing else np.zeros(len(F), bool)
        return clear.astype(int)

    def _log_predict(self, X):
        pipe = self._checked(X)
        F = pipe.named_steps["features"].transform(X)
        Z, groups = pipe.named_steps["scale"].transform(F), self._groups(F)
        t = self._offset(F).copy()  # a column view of F otherwise
        for g, model in self.models_.items():
            if np.any(groups == g):
                t[groups == g] += model.predict(Z[groups == g])
        return t, groups

    def predict(self, X: pd.DataFrame) -> np.ndarray:
        """Predicted defect length [mm] of each row."""
        return np.exp(self._log_predict(X)[0])

    def _checked(self, X: pd.DataFrame) -> Pipeline:
        # lengths are learnt relative to the training bearings' balls: another geometry would be extrapolation
        return _checked(self, X, bearings=True)

    def predict_interval(self, X: pd.DataFrame, alpha: float | None = None) -> np.ndarray:
        """Prediction interval [mm], shape [rows, 2], of coverage 1 - alpha (see Notes).

        ``alpha`` (None: ``interval_alpha``) must be the one the model was fitted with.
        """
        check_is_fitted(self, "pipeline_")
        if not self.interval_halfwidth_:
            raise ValueError("interval_alpha=None: refit with interval_alpha in (0, 1) for prediction intervals")
        fitted = self.interval_alpha
        if alpha is not None and (fitted is None or not np.isclose(alpha, fitted)):
            raise ValueError(f"alpha={alpha!r} differs from the fitted interval_alpha={self.interval_alpha!r}; "
                             "set_params(interval_alpha=...) and refit")
        t, groups = self._log_predict(X)
        w = np.array([self.interval_halfwidth_[int(g)] for g in groups])
        return np.exp(np.column_stack([t - w, t + w]))


def _conformal_quantile(abs_residual: np.ndarray, alpha: float) -> float:
    """The split-conformal half-width: the ceil((n + 1)(1 - alpha))-th smallest of the n |residuals|."""
    k = min(len(abs_residual), int(np.ceil((len(abs_residual) + 1) * (1 - alpha))))
    return float(np.sort(abs_residual)[k - 1])


# --------------------------------------------------------------------------------------------------------------
# Checks
# --------------------------------------------------------------------------------------------------------------

def _checked(est, X, bearings: bool) -> Pipeline:
    """The fitted pipeline of ``est``, once ``X`` holds the columns and lies in the training domain."""
    check_is_fitted(est, "pipeline_")
    check_rows(X, ROW_COLUMNS, type(est).__name__)
    check_domain(est.domain_, X, type(est).__name__, bearings=bearings)
    return est.pipeline_


def _row_orders(r) -> dict:
    return row_bearing(r).fault_frequencies(1000.0).orders()  # orders are ratios: any speed gives them
