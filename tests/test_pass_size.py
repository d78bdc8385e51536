"""Defect length from the per-pass detector's T_i (:mod:`spallsim.models.pass_size`): engine windows of known
lengths inside and beyond the training sizes, the gate's choice, no label read at prediction, input checks."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

pytest.importorskip("sklearn")

from scipy.stats import spearmanr  # noqa: E402

from spallsim.datasets import load  # noqa: E402
from spallsim.gen import generate  # noqa: E402
from spallsim.gen.spec import CorpusSpec  # noqa: E402
from spallsim.models.event_detector import EventDetector  # noqa: E402
from spallsim.models.pass_size import PassSizeRegressor  # noqa: E402

TRAIN_MM = (0.6, 0.85, 1.2, 1.7)
SMALL = dict(detector=EventDetector(n_estimators=60, n_subsets=2), n_folds=4, n_estimators=100)


def _corpus(folder, seed: int, n: int, length_mm) -> pd.DataFrame:
    """``n`` outer-race windows of 0.25 s of the 6205, 0.3 mm deep (its break length lies beyond 4.5 mm), at
    1200-1500 rpm, 1 kN and 10-30 dB (where the rule's reading of the burst onset often strays)."""
    spec = CorpusSpec.from_dict({
        "name": f"pass-size-{seed}", "root_seed": seed, "n_samples": n, "shard_size": n,
        "window": {"duration_s": 0.25, "fs_hz": 48000}, "bearings": {"names": ["6205"]},
        "faults": {"outer_race": 1.0}, "defect": {"length_mm": length_mm, "depth_mm": 0.3, "angle_deg": 0},
        "operating": {"rpm": {"dist": "uniform", "low": 1200, "high": 1500}, "load_n": 1000},
        "sensor": {"snr_db": {"dist": "uniform", "low": 10, "high": 30}},
        "splits": {"method": "random", "train": 1.0, "validation": 0.0, "test": 0.0}})
    generate(spec, folder, workers=1, progress=False)
    return load(folder)


@pytest.fixture(scope="module")
def engine(tmp_path_factory):
    """A fit on four training sizes, and test windows between them (0.7-1.6 mm) and beyond them (2.0-2.4 mm)."""
    root = tmp_path_factory.mktemp("pass_size")
    train = _corpus(root / "train", 11, 40, {"dist": "choice", "values": list(TRAIN_MM)})
    between = _corpus(root / "between", 12, 8, {"dist": "uniform", "low": 0.7, "high": 1.6})
    beyond = _corpus(root / "beyond", 13, 8, {"dist": "uniform", "low": 2.0, "high": 2.4})
    est = PassSizeRegressor(**SMALL).fit(train, train["defect_length_mm"])
    return est, train, between, beyond


def _inputs(frame: pd.DataFrame) -> pd.DataFrame:
    from spallsim.bench.baselines import input_rows

    return input_rows(frame)


def test_lengths_between_the_training_sizes_are_recovered(engine):
    est, _, between, _ = engine
    pred = est.predict(_inputs(between))
    err = np.abs(pred - between["defect_length_mm"].to_numpy())
    assert np.mean(err) < 0.08, err


def test_beyond_the_longest_training_size_the_measured_rule_carries_the_length(engine):
    # the trees answer T_i they were shown, so the learnt length stays short of a 2.0-2.4 mm defect; the rule's
    # burst onset is a measurement, and the gate, taught by the held-out longest block, takes it
    est, _, _, beyond = engine
    t = est.transform(_inputs(beyond))
    true = beyond["defect_length_mm"].to_numpy()
    pred = est.predict(_inputs(beyond))
    assert np.mean(true - t["length_learnt_mm"]) > 0.15
    assert np.mean(np.abs(pred - true)) < 0.1, (pred, true)
    assert (t["p_rule"] > 0.5).mean() >= 0.75


def test_lengths_grow_with_the_defect_across_both_sets(engine):
    est, _, between, beyond = engine
    both = pd.concat([between, beyond], ignore_index=True)
    assert spearmanr(est.predict(_inputs(both)), both["defect_length_mm"]).statistic > 0.9


def test_prediction_reads_no_label(engine):
    est, _, between, _ = engine
    X = _inputs(between)
    hidden = X.assign(defect_length_mm=5.0, defect_depth_mm=0.1, events=[[] for _ in range(len(X))])
    np.testing.assert_array_equal(est.predict(hidden), est.predict(X))


def test_without_the_gate_the_length_is_the_learnt_t_i_s(engine):
    _, train, between, _ = engine
    est = PassSizeRegressor(**{**SMALL, "gate": False}).fit(train, train["defect_length_mm"])
    t = est.transform(_inputs(between))
    assert est.gate_ is None and (t["p_rule"] == 0).all()
    np.testing.assert_array_equal(est.predict(_inputs(between)), t["length_learnt_mm"])
    # the learnt length grows with the learnt T_i at one speed band: L f(L) = v T_i is monotone
    assert spearmanr(t["t_i_s"] * t["pass_rate_hz"], t["length_learnt_mm"]).statistic > 0.9


def test_the_training_depth_is_the_median_of_the_training_defects(engine):
    est, train, _, _ = engine
    assert est.depth_mm_ == pytest.approx(float(np.median(train["defect_depth_mm"])))


def test_bad_inputs_are_refused_in_one_line(engine):
    _, train, _, _ = engine
    few = train.iloc[:4]
    cases = [
        (lambda: PassSizeRegressor(n_folds=1).fit(few, few["defect_length_mm"]), r"n_folds=1 is out of range"),
        (lambda: PassSizeRegressor().fit(few.drop(columns="events"), few["defect_length_mm"]),
         "lacks the column events"),
        (lambda: PassSizeRegressor().fit(few, few["defect_length_mm"][:3]), "y holds 3 lengths and X 4 rows"),
        (lambda: PassSizeRegressor().fit(few.assign(events=[[] for _ in range(4)]), few["defect_length_mm"]),
         "needs training rows with a defect's events"),
        (lambda: PassSizeRegressor(detector="trees").fit(few, few["defect_length_mm"]), "is not an EventDetector"),
    ]
    for call, match in cases:
        with pytest.raises(ValueError, match=match) as info:
            call()
        assert "\n" not in str(info.value)
