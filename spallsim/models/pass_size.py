"""Defect length from the per-pass detector's entry-to-exit-impact time: the corrected timing rule L f(L) = v T_i.

:class:`PassSizeRegressor` reads two times of each window's aligned average (:class:`EventDetector`) and turns
each into a length with the engine's impact position (:func:`~spallsim.models.timing.corrected_length_mm`,
eq. 17 with x_i / L = f(L) instead of one half):

- the **learnt T_i** (``EventDetector.transform``'s ``t_i_s``, trained on the rows' ground-truth events), on the
  ``events`` basis. Accurate inside the training lengths (0.01-0.02 ms), but a tree ensemble answers only T_i it
  was shown: past the longest training defect, and past the break length, where the bottom strike changes the
  waveform, it stays near the longest training T_i;
- the **timing rule's T_i** of the same average (the impact burst's onset at the sensor, ``t_i_rule_s``), on the
  ``signal`` basis. A measurement, so it extrapolates: 0.01-0.02 mm median error above 1.2 mm. But on short
  defects, whose burst merges into the entry's, and at low SNR it often takes a late rattle for the impact.

A *gate* (an extra-trees classifier, :attr:`PassSizeRegressor.gate_`) decides, where the rule's length is the
longer, whether to take it. Only there: the trees' failure is to stay below the longest T_i they were shown, and
no defect's T_i lies below theirs' shortest, which is the floor's zero (the training sizes reach it at high
load); a rule's reading shorter than the learnt one is a burst taken for the impact too early (the entry's, a
bottom strike), no sign of extrapolation. The gate learns from out-of-fold estimates in which each block of
neighbouring training lengths is held out in turn, so the detector there is asked about lengths it has not seen:
the held-out longest block shows it what extrapolation looks like (the learnt length short of the rule's, with a
clean burst), the other blocks what the rule's stray late detections look like (a much longer reading, a weak
burst). It reads how the two estimates compare, the learnt length, the burst's SNR, the passes' coherence and the
speed; its sample weights are the difference the choice makes [mm], so the windows where it matters count most.

The depth matters beyond the break length only: it is not an input (a monitor does not know it), so the lengths
are read at the training defects' median depth.
"""

from __future__ import annotations

import math
from typing import Any, Self

import numpy as np
import numpy.typing as npt
import pandas as pd
from sklearn.base import BaseEstimator, RegressorMixin, clone
from sklearn.ensemble import ExtraTreesClassifier
from sklearn.utils.validation import check_is_fitted

from spallsim._validate import check_positive, check_range
from spallsim.models.domain import ROW_COLUMNS, check_rows, row_bearing
from spallsim.models.event_detector import (
    EventDetector,
    TrainingAverages,
    probability_true,
    template_readings,
    truth_times,
)
from spallsim.models.timing import corrected_length_mm
from spallsim.models.timing_rule import _effective_rpm, _finite_or

#: Columns read from a corpus row; ``load_n`` where present. Fit also reads ``events`` (the ground truth).
REQUIRED_COLUMNS = ROW_COLUMNS


class PassSizeRegressor(RegressorMixin, BaseEstimator):
    """Outer-race defect length [mm] from the per-pass detector's T_i, by the corrected timing rule.

    A scikit-learn regressor on corpus rows (the shard schema, :data:`REQUIRED_COLUMNS`); the module docstring
    says how it works. ``fit(X, y)`` needs the rows' ground-truth ``events`` column besides the lengths ``y``
    [mm]: the detector learns T_i from it (rows without events, healthy ones, are left out). :meth:`predict`
    reads only the signal, its rate, the speed, the load and the bearing.

    Parameters
    ----------
    detector : EventDetector, optional
        The per-pass detector (fitted on a clone, ``defects_only``); ``EventDetector(random_state=random_state)``
        by default.
    gate : bool
        Choose per window between the learnt and the rule's length (False: the learnt T_i's length only).
    n_folds : int
        Blocks of neighbouring training lengths held out in turn for the gate's out-of-fold estimates.
    n_estimators : int
        Trees of the gate.
    default_load_n : float
        Load [N] of rows that lack it or hold NaN.
    default_depth_mm : float
        Depth [mm] the lengths are read at where the training rows carry no ``defect_depth_mm`` (else their median).
    random_state : int
        Seed of the default detector and of the gate.
    """

    def __init__(self, detector: EventDetector | None = None, gate: bool = True, n_folds: int = 7,
                 n_estimators: int = 300, default_load_n: float = 1000.0, default_depth_mm: float = 0.25,
                 random_state: int = 0) -> None:
        self.detector = detector
        self.gate = gate
        self.n_folds = n_folds
        self.n_estimators = n_estimators
        self.default_load_n = default_load_n
        self.default_depth_mm = default_depth_mm
        self.random_state = random_state

    def _check_params(self) -> None:
        check_range("n_folds", self.n_folds, 2, 1000, low_open=False)
        check_range("n_estimators", self.n_estimators, 1, 100000, low_open=False)
        check_positive("default_load_n", self.default_load_n)
        check_positive("default_depth_mm", self.default_depth_mm)
        if self.detector is not None and not isinstance(self.detector, EventDetector):
            raise ValueError(f"detector={self.detector!r} is not an EventDetector")

    def fit(self, X: pd.DataFrame, y: npt.ArrayLike) -> Self:
        """Fit the detector on the rows' events and the gate on out-of-fold lengths.

        Parameters
        ----------
        X : pandas.DataFrame
            Corpus rows (:data:`REQUIRED_COLUMNS` and ``events``).
        y : array_like
            Defect lengths [mm].

        Returns
        -------
        PassSizeRegressor
            self.
        """
        self._check_params()
        check_rows(X, (*REQUIRED_COLUMNS, "events"), "PassSizeRegressor")
        lengths = np.asarray(y, dtype=float)
        if lengths.shape != (len(X),):
            raise ValueError(f"y holds {lengths.size} lengths and X {len(X)} rows; give one length [mm] per row")
        events = list(X["events"])
        defect = np.array([_has_events(e) for e in events], dtype=bool) & np.isfinite(lengths)
        if not defect.any():
            raise ValueError("PassSizeRegressor needs training rows with a defect's events and a finite length")
        X, lengths = X[defect], lengths[defect]
        det = clone(self.detector) if self.detector is not None else EventDetector(random_state=self.random_state)
        averages = det.training_averages(X, [e for e, d in zip(events, defect, strict=True) if d])
        self.detector_ = det.fit_averages(averages, defects_only=True)
        self.depth_mm_ = self._training_depth_mm(X)
        self.gate_ = self._fit_gate(X, lengths, averages) if self.gate else None
        return self

    def _training_depth_mm(self, X: pd.DataFrame) -> float:
        """The depth the lengths are read at [mm]: it is not an input, and beyond the break the training defects'
        median depth is the best guess; ``default_depth_mm`` where the rows carry none."""
        depths = X["defect_depth_mm"].to_numpy(float) if "defect_depth_mm" in X else np.array([])
        depths = depths[np.isfinite(depths)]
        return float(np.median(depths)) if depths.size else float(self.default_depth_mm)

    def _fit_gate(self, X: pd.DataFrame, y: np.ndarray, averages: TrainingAverages) -> ExtraTreesClassifier | None:
        """The gate, fitted on out-of-fold estimates (held-out blocks of lengths); None where the training rows
        hold fewer than two lengths or no out-of-fold rule length is the longer."""
        blocks = _length_blocks(y, int(self.n_folds))
        if blocks.max() < 1:
            return None
        timing = self._out_of_fold_timing(averages, blocks, X.index)
        est = self._estimates(X, timing)
        err_learnt, err_rule = np.abs(est[:, 0] - y), np.abs(est[:, 1] - y)
        ok = _rule_longer(est) & (err_learnt != err_rule)
        if not ok.any():
            return None
        target = err_rule[ok] < err_learnt[ok]  # one class (the rule always or never the closer) is a valid answer
        gate = ExtraTreesClassifier(n_estimators=int(self.n_estimators), min_samples_leaf=2,
                                    random_state=int(self.random_state), n_jobs=1)
        return gate.fit(self._gate_features(X, timing, est)[ok], target,
                        sample_weight=np.abs(err_rule[ok] - err_learnt[ok]))

    def _out_of_fold_timing(self, averages: TrainingAverages, blocks: np.ndarray, index: pd.Index) -> pd.DataFrame:
        """Per training row, what :meth:`EventDetector.transform` would give with the row's block of lengths held
        out of the detector's fit: the learnt ``t_i_s``, and the rule's reading of its full average (no fit)."""
        full = averages.full.astype(bool)
        rows, features = averages.row[full], averages.features[full]
        timing = pd.DataFrame(np.nan, index=index, columns=["t_i_s", "t_i_rule_s", "burst_snr", "coherence",
                                                            "pass_rate_hz"])
        for b in range(blocks.max() + 1):
            train = averages.rows(np.flatnonzero(blocks != b))
            if np.isfinite(train.t_i_s).any():
                at = np.isin(rows, np.flatnonzero(blocks == b))
                det = clone(self.detector_).fit_averages(train, defects_only=True)
                timing.iloc[rows[at], 0] = det.predict_t_i(features[at])
        for k, v in {**template_readings(features), "pass_rate_hz": averages.pass_rate_hz[full]}.items():
            timing.iloc[rows, timing.columns.get_loc(k)] = v
        return timing

    def _estimates(self, X: pd.DataFrame, timing: pd.DataFrame) -> np.ndarray:
        """Per row the learnt and the rule's length [mm], columns 0 and 1 (eq. 17 with the engine's impact
        position, on the ``events`` and ``signal`` basis); NaN where a time is missing or beyond the table."""
        out = np.full((len(X), 2), np.nan)
        for i, (r, t) in enumerate(zip(X.itertuples(index=False), timing.itertuples(index=False), strict=True)):
            b = row_bearing(r)
            rpm = _effective_rpm(r, t.pass_rate_hz)  # a slipping cage: the speed the measured pass rate implies
            load = _finite_or(getattr(r, "load_n", math.nan), self.default_load_n)
            for j, (t_i, basis) in enumerate(((t.t_i_s, "events"), (t.t_i_rule_s, "signal"))):
                if np.isfinite(t_i) and np.isfinite(rpm):
                    out[i, j] = corrected_length_mm(t_i, rpm, load, self.depth_mm_, b, basis=basis)
        return out

    @staticmethod
    def _gate_features(X: pd.DataFrame, timing: pd.DataFrame, est: np.ndarray) -> np.ndarray:
        """What the gate reads per row: log rule / learnt length, log learnt length, log(1 + burst SNR), the
        passes' coherence and the speed [1000 rev/min]."""
        learnt, rule = (np.log(np.maximum(np.nan_to_num(e, nan=1e-3), 1e-3)) for e in est.T)
        return np.column_stack([rule - learnt, learnt, np.log1p(timing["burst_snr"].to_numpy(float)),
                                timing["coherence"].to_numpy(float), X["rpm"].to_numpy(float) / 1000.0])

    def transform(self, X: pd.DataFrame) -> pd.DataFrame:
        """Per row: ``length_learnt_mm`` and ``length_rule_mm`` (the two estimates [mm]), ``p_rule`` (the gate's
        probability that the rule's is the closer; 0 where it is not the longer) [-], and the detector's
        :meth:`EventDetector.transform`."""
        check_is_fitted(self, "detector_")
        check_rows(X, REQUIRED_COLUMNS, "PassSizeRegressor")
        timing = self.detector_.transform(X)
        est = self._estimates(X, timing)
        p = np.zeros(len(X))
        if self.gate_ is not None and len(X):
            p = probability_true(self.gate_, self._gate_features(X, timing, est))
        p = np.where(_rule_longer(est), p, 0.0)
        return timing.assign(length_learnt_mm=est[:, 0], length_rule_mm=est[:, 1], p_rule=p)

    def predict(self, X: pd.DataFrame) -> np.ndarray:
        """Defect length per row [mm]: the rule's where the gate trusts it, else the learnt; NaN where the window
        holds too few passes."""
        t = self.transform(X)
        return np.where(t["p_rule"].to_numpy() > 0.5, t["length_rule_mm"], t["length_learnt_mm"])


def _rule_longer(est: np.ndarray) -> np.ndarray:
    """Rows whose rule length (column 1) is finite and longer than the learnt one (column 0): the only rows the
    gate decides (module docstring)."""
    return np.isfinite(est[:, 0]) & np.isfinite(est[:, 1]) & (est[:, 1] > est[:, 0])


def _length_blocks(y: np.ndarray, n_blocks: int) -> np.ndarray:
    """Per row its block of neighbouring lengths: the sorted distinct lengths cut into ``n_blocks`` runs of about
    equal count (a length's rows stay together), numbered from the shortest."""
    values, inverse = np.unique(y, return_inverse=True)
    n = min(n_blocks, values.size)
    return (np.arange(values.size) * n // values.size)[inverse]


def _has_events(events: Any) -> bool:
    return any(t.size for t in truth_times(events))
