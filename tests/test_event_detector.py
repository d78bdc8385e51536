"""The per-pass event detector (:mod:`spallsim.models.event_detector`): passes found, aligned and timed at low
SNR on synthetic trains of known events, on engine windows against their ground truth, and its input checks."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

pytest.importorskip("sklearn")

from spallsim.bench.scoring import match_events  # noqa: E402
from spallsim.gen import Bearing  # noqa: E402
from spallsim.models.event_detector import EventDetector, pass_template, truth_times  # noqa: E402

FS = 48000.0
RPM = 1500.0
B6205 = Bearing.from_catalog("6205")
BPFO = B6205.fault_frequencies(RPM).bpfo_hz
TOL_S = 0.25e-3  # the events task's tolerance
SMALL = dict(n_estimators=60, n_subsets=2)


def _pass(t: np.ndarray, t_i_s: float) -> np.ndarray:
    """One pass from its entry at t = 0 [s]: a weak de-stressing dip (a 1.7 kHz mode driven by a load that falls
    as t^2) and, T_i later, the exit impact (a strong 4 and 9 kHz ring-down)."""
    out = np.zeros_like(t)
    on = t >= 0
    u = t[on]
    out[on] = -0.5 * (1 - np.exp(-(u / 0.2e-3) ** 2)) * np.exp(-u / 1.5e-3) * np.cos(2 * np.pi * 1700 * u)
    dt = t - t_i_s
    hit = dt >= 0
    v = dt[hit]
    out[hit] += np.exp(-v / 0.4e-3) * (np.sin(2 * np.pi * 4000 * v) + 0.5 * np.sin(2 * np.pi * 9000 * v))
    return out


def synthetic_window(seed: int, snr_db: float, faulty: bool = True, duration_s: float = 0.25):
    """A window of passes at the 6205's BPFO with slip-like jitter of +-0.1 ms, in white noise at ``snr_db``
    (the passes' mean square over the noise's), and its events ``{"t_entry": [...], "t_exit_impact": [...]}``."""
    rng = np.random.default_rng(seed)
    n = round(duration_s * FS)
    t = np.arange(n) / FS
    x = np.zeros(n)
    entries, exits = [], []
    if faulty:
        t_i = rng.uniform(0.15e-3, 1.2e-3)
        period = 1 / (BPFO * (1 - rng.uniform(0.01, 0.02)))
        for t0 in np.arange(rng.uniform(-period, 0), duration_s, period):
            t0 = t0 + rng.normal(0.0, 0.1e-3)
            x += _pass(t - t0, t_i)
            entries.append(t0)
            exits.append(t0 + t_i)
        noise_rms = np.sqrt(np.mean(x ** 2) / 10 ** (snr_db / 10))
    else:
        noise_rms = 0.05
    x += rng.normal(0.0, noise_rms, n)
    return x.astype(np.float32), {"t_entry": entries, "t_exit_impact": exits}


def _rows(specs) -> tuple[pd.DataFrame, list]:
    rows, events = [], []
    for seed, snr, faulty in specs:
        x, ev = synthetic_window(seed, snr, faulty)
        rows.append(dict(sample_id=seed, signal=x, fs_hz=FS, rpm=RPM, n_balls=B6205.n_balls,
                         ball_diameter_mm=B6205.ball_diameter_mm, pitch_diameter_mm=B6205.pitch_diameter_mm,
                         contact_angle_deg=B6205.contact_angle_deg))
        events.append(ev)
    return pd.DataFrame(rows), events


def _scores(pred: pd.DataFrame, events: list, duration_s: float = 0.25) -> dict:
    n_true = n_pred = n_match = 0
    errors = []
    for (_, p), ev in zip(pred.iterrows(), events, strict=True):
        for kind, true in zip(("t_entry", "t_exit_impact"), truth_times(ev, duration_s), strict=True):
            err = match_events(true, p[kind], TOL_S)
            n_true, n_pred, n_match = n_true + true.size, n_pred + len(p[kind]), n_match + err.size
            errors.append(err)
    err = np.abs(np.concatenate(errors))
    return {"recall": n_match / max(n_true, 1), "precision": n_match / max(n_pred, 1), "n_pred": n_pred,
            "median_ms": 1e3 * float(np.median(err)) if err.size else np.inf}


@pytest.fixture(scope="module")
def synthetic_fit():
    # training windows across 0-20 dB, a quarter healthy
    specs = [(i, float(s), i % 4 != 0) for i, s in zip(range(48), np.tile([0, 5, 10, 20], 12), strict=True)]
    X, y = _rows(specs)
    return EventDetector(**SMALL).fit(X, y)


def test_pass_template_locks_every_pass_at_0_db():
    x, ev = synthetic_window(101, 0.0)
    t = pass_template(x, FS, BPFO)
    assert t is not None and t.n_complete >= 18
    entries = np.asarray(ev["t_entry"])
    entries = entries[(entries >= 0) & (entries < 0.25)]
    # one offset (the entry's place in the pass window) maps every aligned origin onto its pass's entry
    offset = np.median([e - t.origins_s[np.argmin(np.abs(t.origins_s - e + 0.3 * (1 / BPFO)))] for e in entries])
    err = match_events(entries, t.origins_s + offset, TOL_S)
    assert err.size >= entries.size - 1
    assert np.quantile(np.abs(err - np.median(err)), 0.9) < 0.03e-3


@pytest.mark.parametrize(("snr_db", "min_recall"), [(0.0, 0.95), (10.0, 0.95)])
def test_recall_and_timing_on_synthetic_trains(synthetic_fit, snr_db, min_recall):
    X, y = _rows([(1000 + i, snr_db, True) for i in range(8)])
    s = _scores(synthetic_fit.predict(X), y)
    assert s["recall"] >= min_recall, s
    assert s["precision"] >= 0.85, s
    assert s["median_ms"] <= 0.05, s


def test_healthy_windows_give_no_events(synthetic_fit):
    X, y = _rows([(2000 + i, 0.0, False) for i in range(6)])
    pred = synthetic_fit.predict(X)
    assert sum(len(v) for v in pred["t_entry"]) + sum(len(v) for v in pred["t_exit_impact"]) <= 2 * 30
    assert (synthetic_fit.transform(X)["p_defect"] < 0.5).sum() >= 5


def test_transform_gives_the_window_quantities(synthetic_fit):
    X, y = _rows([(3000, 10.0, True)])
    info = synthetic_fit.transform(X).iloc[0]
    true_t_i = y[0]["t_exit_impact"][0] - y[0]["t_entry"][0]
    assert info["p_defect"] > 0.5
    assert abs(info["t_i_s"] - true_t_i) < 0.1e-3
    assert info["pass_rate_hz"] == pytest.approx(BPFO, rel=0.05)
    assert info["n_passes"] >= 20


def test_engine_windows_entry_and_exit_within_tolerance(quick_corpus):
    from spallsim.datasets import load

    frame = load(quick_corpus)
    train = frame[frame["split"] == "train"]
    held = frame[frame["split"] != "train"]
    est = EventDetector(**SMALL).fit(train, train["events"].to_numpy())
    s = _scores(est.predict(held), list(held["events"]))
    assert s["recall"] >= 0.8 and s["precision"] >= 0.8, s
    assert s["median_ms"] <= 0.05, s


@pytest.mark.parametrize(("params", "match"), [
    (dict(max_slip=0.7), r"max_slip=0.7 is out of range; valid range is \[0, 0.5\)"),
    (dict(threshold=1.5), r"threshold=1.5 is out of range; valid range is \[0, 1\]"),
    (dict(subset_fraction=0.0), r"subset_fraction=0.0 is out of range; valid range is \(0, 1\]"),
    (dict(window_ms=(0.5, 3.0)), r"window_ms=\(0.5, 3.0\) is out of range"),
    (dict(n_estimators=0), r"n_estimators=0 is out of range"),
])
def test_bad_parameters_are_refused_in_one_line(params, match):
    X, y = _rows([(1, 10.0, True), (2, 10.0, False)])
    with pytest.raises(ValueError, match=match) as info:
        EventDetector(**params).fit(X, y)
    assert "\n" not in str(info.value)


def test_bad_inputs_are_refused_in_one_line():
    X, y = _rows([(1, 10.0, True), (2, 10.0, True)])
    with pytest.raises(ValueError, match="y=None"):
        EventDetector().fit(X, None)
    with pytest.raises(ValueError, match="y holds 1 windows' events and X 2 rows"):
        EventDetector().fit(X, y[:1])
    with pytest.raises(ValueError, match="with and without events"):
        EventDetector(**SMALL).fit(X, y)
    with pytest.raises(ValueError, match="lacks the column rpm"):
        EventDetector().fit(X.drop(columns="rpm"), y)
    with pytest.raises(ValueError, match="lacks 't_exit_impact'"):
        truth_times([{"t_entry": 0.1}])
    with pytest.raises(ValueError, match="fs_hz=-1 is out of range"):
        pass_template(np.zeros(1000), -1, 100.0)
    assert pass_template(np.zeros(100), FS, BPFO) is None  # shorter than three passes


def test_rows_at_another_rate_are_refused(synthetic_fit):
    X, y = _rows([(1, 10.0, True), (2, 10.0, False)])
    with pytest.raises(ValueError, match=r"row 1: fs_hz=24000 is not the rate EventDetector was trained on; valid "
                                         r"value is 48000"):
        synthetic_fit.predict(X.assign(fs_hz=[FS, FS / 2]))
    with pytest.raises(ValueError, match="2 sampling rates"):
        EventDetector().fit(X.assign(fs_hz=[FS, FS / 2]), y)


def test_truth_times_reads_records_and_mappings():
    records = [{"t_entry": -0.001, "t_exit_impact": 0.0005}, {"t_entry": 0.01, "t_exit_impact": None},
               {"t_entry": 0.3, "t_exit_impact": 0.3003}]
    entry, exit_ = truth_times(records, 0.25)
    np.testing.assert_array_equal(entry, [0.01])
    np.testing.assert_array_equal(exit_, [0.0005])
    entry, exit_ = truth_times({"t_entry": [0.02, 0.01], "t_exit_impact": []})
    np.testing.assert_array_equal(entry, [0.01, 0.02]) and np.testing.assert_array_equal(exit_, [])


def test_a_fit_on_defects_only_times_the_passes_and_reports_every_window(synthetic_fit):
    # a size corpus holds no healthy window: no defect probability is learnt, the timing is
    X, y = _rows([(4000 + i, float(s), True) for i, s in zip(range(16), np.tile([0, 10, 20], 6), strict=False)])
    est = EventDetector(**SMALL).fit(X, y, defects_only=True)
    assert est.classifier_ is None
    held, truth = _rows([(1000 + i, 10.0, True) for i in range(4)])
    s = _scores(est.predict(held), truth)
    assert s["recall"] >= 0.9 and s["median_ms"] <= 0.05, s
    assert (est.transform(held)["p_defect"] == 1.0).all()
    mixed_X, mixed_y = _rows([(1, 10.0, True), (2, 10.0, False)])
    with pytest.raises(ValueError, match="defects_only=True needs every training window to hold events; got 1 "
                                         "with and 1 without"):
        EventDetector(**SMALL).fit(mixed_X, mixed_y, defects_only=True)


def test_fit_is_training_averages_then_fit_averages(synthetic_fit):
    X, y = _rows([(i, float(s), i % 4 != 0) for i, s in zip(range(48), np.tile([0, 5, 10, 20], 12), strict=True)])
    est = EventDetector(**SMALL)
    averages = est.training_averages(X, y)
    assert averages.features.shape[0] == averages.row.size == averages.t_i_s.size
    assert averages.full.sum() == len(X)  # one full average per row, SMALL's n_subsets subsets beside it
    assert set(np.bincount(averages.row)) == {1 + SMALL["n_subsets"]}
    held, _ = _rows([(5000 + i, 10.0, True) for i in range(3)])
    pd.testing.assert_frame_equal(est.fit_averages(averages).transform(held), synthetic_fit.transform(held))
    # a fold of rows keeps their averages only
    fold = averages.rows(np.arange(10))
    assert set(fold.row) == set(range(10)) and fold.features.shape[0] == 10 * (1 + SMALL["n_subsets"])


def test_transform_reads_the_timing_rule_on_the_average(synthetic_fit):
    X, y = _rows([(3000, 20.0, True)])
    info = synthetic_fit.transform(X).iloc[0]
    true_t_i = y[0]["t_exit_impact"][0] - y[0]["t_entry"][0]
    # the synthetic impact is a sharp onset, so the rule's burst onset lands on it (as no engine burst does)
    assert abs(info["t_i_rule_s"] - true_t_i) < 0.1e-3
    assert info["burst_snr"] > 5
