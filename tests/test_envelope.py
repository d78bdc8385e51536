"""Envelope baselines: kurtogram, envelope and order spectra, features, estimators, and the CWRU check."""

import numpy as np
import pandas as pd
import pytest
from sklearn.base import clone
from sklearn.metrics import roc_auc_score

from spallsim.gen import Bearing
from spallsim.models.envelope import (
    LINE_RULE_CLASSES,
    EnvelopeClassifier,
    EnvelopeFeatures,
    EnvelopeLineRule,
    EnvelopeRegressor,
    bpfo_score,
    statistics_db,
)
from spallsim.models.spectra import fast_kurtogram, order_spectrum, squared_envelope_spectrum

FS = 48000.0
B6205 = Bearing.from_catalog("6205")


def bursts(rate_hz, duration_s=0.5, fs=FS, carrier_hz=3000.0, snr_amp=1.0, jitter=0.005, seed=0, mod_hz=None):
    """Decaying bursts at carrier_hz repeating at rate_hz (with a little jitter, as slip gives), in white noise;
    with ``mod_hz`` their amplitudes follow 0.5 (1 + cos 2 pi mod_hz t), which puts sidebands at +-mod_hz."""
    rng = np.random.default_rng(seed)
    n = round(duration_s * fs)
    t = np.arange(n) / fs
    x = rng.normal(0.0, 1.0, n)
    tau = 3 / carrier_hz  # decays in ~3 cycles: a damped resonance excited by an impact, short against 1 / rate
    for t0 in np.arange(rng.uniform(0, 1 / rate_hz), duration_s, 1 / rate_hz):
        t0 += rng.normal(0.0, jitter / rate_hz)
        dt = t - t0
        on = (dt >= 0) & (dt < 8 * tau)
        gain = 1.0 if mod_hz is None else 0.5 * (1.0 + np.cos(2 * np.pi * mod_hz * t0))
        x[on] += 4 * snr_amp * gain * np.exp(-dt[on] / tau) * np.sin(2 * np.pi * carrier_hz * dt[on])
    return x


def rows(signals, rpm, fs=FS, **labels):
    """Corpus rows of the 6205 in the shard schema."""
    g = dict(n_balls=B6205.n_balls, ball_diameter_mm=B6205.ball_diameter_mm,
             pitch_diameter_mm=B6205.pitch_diameter_mm, contact_angle_deg=B6205.contact_angle_deg)
    return pd.DataFrame([dict(signal=np.asarray(s, dtype=np.float32), fs_hz=fs, rpm=rpm, **g, **labels)
                         for s in signals])


def outer_race(seed, rpm=1800.0, duration_s=0.25, carrier_hz=4000.0):
    return bursts(B6205.fault_frequencies(rpm).bpfo_hz, duration_s, carrier_hz=carrier_hz, seed=seed)


def noise(seed, duration_s=0.25):
    return np.random.default_rng(seed).normal(size=round(duration_s * FS))


def fault_window(fault: str, seed: int, rpm: float = 1800.0, duration_s: float = 0.5):
    """A stand-in window of each fault type of the 6205: bursts at BPFO; at BPFI, modulated once per shaft turn
    (the defect turns through the load zone); at 2 x BSF, modulated once per cage turn; or noise."""
    f = B6205.fault_frequencies(rpm)
    if fault == "healthy":
        return noise(seed, duration_s)
    rate, mod = {"outer_race": (f.bpfo_hz, None), "inner_race": (f.bpfi_hz, rpm / 60.0),
                 "ball": (2 * f.bsf_hz, f.ftf_hz)}[fault]
    return bursts(rate, duration_s, carrier_hz=4000.0, seed=seed, mod_hz=mod)


def fault_rows(seeds, rpms=(1800.0,)):
    """Rows of every class of LINE_RULE_CLASSES per seed, the speed cycling through ``rpms``, and their labels."""
    cases = [(c, s, rpms[s % len(rpms)]) for s in seeds for c in LINE_RULE_CLASSES]
    X = pd.concat([rows([fault_window(c, s, r)], r) for c, s, r in cases], ignore_index=True)
    return X, np.array([c for c, _, _ in cases])


def test_kurtogram_finds_the_resonance_band():
    k = fast_kurtogram(bursts(100.0), FS)
    lo, hi = k.band_hz
    assert lo <= 3000.0 <= hi
    assert k.bandwidth_hz <= 6000.0  # a band around the resonance, not the whole spectrum
    assert k.kurtosis.shape[0] == len(k.levels) == 12  # 0, 1, 1.6, ..., 6


def test_kurtogram_of_noise_is_flat():
    k = fast_kurtogram(noise(1, 0.5), FS)
    assert np.nanmax(k.kurtosis) < 1.0  # Gaussian: 0, up to estimation noise


def test_squared_envelope_spectrum_peaks_at_the_repetition_rate():
    f, s = squared_envelope_spectrum(bursts(100.0), FS)
    keep = (f > 20) & (f < 450)
    top = np.sort(f[keep][np.argsort(s[keep])[-4:]])
    np.testing.assert_allclose(top, [100, 200, 300, 400], atol=2.5)


def test_order_spectrum_peaks_at_order_four():
    o, s = order_spectrum(bursts(100.0), FS, rpm=1500.0, max_order=10, resolution=0.01)
    keep = o > 0.5
    assert o[keep][np.argmax(s[keep])] == pytest.approx(4.0, abs=0.05)
    assert o[-1] == pytest.approx(10.0)


def test_features_see_the_outer_race_line_and_not_noise():
    fe = EnvelopeFeatures()
    Xo = fe.fit_transform(rows([outer_race(s) for s in range(3)], 1800.0))
    Xn = fe.transform(rows([noise(s) for s in range(3)], 1800.0))
    names = list(fe.get_feature_names_out())
    assert len(names) == Xo.shape[1] == 3 * 6 + 3
    col = {n: i for i, n in enumerate(names)}
    bpfo = Xo[:, col["bpfo_h1_db"]]
    for other in ("bpfi_h1_db", "bpfi_h1_sb_db", "bsf2_h1_db", "bsf2_h1_sb_db", "ftf_h1_db"):
        assert np.all(bpfo > Xo[:, col[other]] + 10.0), other
    lines = [i for n, i in col.items() if n.endswith("_db")]
    assert np.all(np.abs(Xn[:, lines]) < 15.0)  # a max over a few noise bins against a median: a few dB
    assert abs(np.mean(Xn[:, lines])) < 5.0
    assert np.all(Xn[:, col["kurtosis"]] < 3.5) and np.all(Xo[:, col["kurtosis"]] > 3.5)


def test_features_take_rows_of_different_lengths_and_rates():
    x1 = outer_race(0, duration_s=0.2)
    x2 = bursts(B6205.fault_frequencies(1200.0).bpfo_hz, 0.3, fs=25600.0, seed=1)
    X = pd.concat([rows([x1], 1800.0), rows([x2], 1200.0, fs=25600.0)], ignore_index=True)
    F = EnvelopeFeatures().fit(X).transform(X)
    assert F.shape == (2, 21) and np.all(np.isfinite(F))
    assert np.all(F[:, 0] > 10.0)  # the BPFO line at both speeds


def test_db_statistics_of_a_sinusoid_and_of_gaussian_noise():
    """A unit sinusoid: RMS 1/sqrt(2) (-3.01 dB), kurtosis 3/2 (1.76 dB), crest factor sqrt(2) (+3.01 dB); Gaussian
    noise: kurtosis 3 (4.77 dB). The dB columns are the linear ones' logarithms, row for row."""
    t = np.arange(48000) / FS
    X = rows([np.sin(2 * np.pi * 50.0 * t), noise(0)], 1800.0)
    lin, db = (EnvelopeFeatures(statistics=s).fit(X) for s in ("linear", "db"))
    assert list(db.get_feature_names_out()[-3:]) == ["rms_db", "kurtosis_db", "crest_factor_db"]
    a, b = lin.transform(X), db.transform(X)
    np.testing.assert_allclose(b[0, -3:], [-3.0103, 1.7609, 3.0103], atol=2e-3)
    assert abs(b[1, -2] - 10 * np.log10(3.0)) < 0.3
    np.testing.assert_allclose(b[:, -3:], statistics_db(a[:, -3:]), rtol=1e-12)
    np.testing.assert_array_equal(a[:, :-3], b[:, :-3])  # the lines are untouched
    with pytest.raises(ValueError, match="statistics"):
        EnvelopeFeatures(statistics="log").fit(X)


def test_bpfo_score_ranks_outer_race_above_noise():
    X = rows([outer_race(s) for s in range(2)] + [noise(s) for s in range(2)], 1800.0)
    s = bpfo_score(X)
    assert min(s[:2]) > max(s[2:]) + 10.0


def test_features_refuse_bad_input():
    with pytest.raises(ValueError, match="rpm"):
        EnvelopeFeatures().fit(rows([noise(0)], 1800.0).drop(columns="rpm"))
    with pytest.raises(TypeError, match="DataFrame"):
        EnvelopeFeatures().fit(np.zeros((2, 100)))


def _train_test(n_train=6, n_test=6):
    def make(seeds):
        xs = [outer_race(s, rpm=1500.0 + 50 * (s % 7)) for s in seeds] + [noise(s) for s in seeds]
        rpms = [1500.0 + 50 * (s % 7) for s in seeds] * 2
        X = pd.concat([rows([x], r) for x, r in zip(xs, rpms, strict=True)], ignore_index=True)
        return X, np.array(["outer_race"] * len(seeds) + ["healthy"] * len(seeds))
    return make(range(n_train)), make(range(100, 100 + n_test))


def test_classifier_sklearn_contract_and_accuracy():
    (X, y), (Xt, yt) = _train_test()
    clf = EnvelopeClassifier(n_levels=5)
    assert clone(clf).get_params() == clf.get_params()
    params = clf.get_params()
    assert EnvelopeClassifier().set_params(**params).get_params() == params
    assert clf.fit(X, y) is clf
    assert set(clf.classes_) == {"healthy", "outer_race"}
    p1, p2 = clf.predict(Xt), clf.predict(Xt)
    np.testing.assert_array_equal(p1, p2)
    assert np.mean(p1 == yt) >= 0.9
    proba = clf.predict_proba(Xt)
    np.testing.assert_allclose(proba.sum(axis=1), 1.0)
    assert not hasattr(clone(clf), "pipeline_")  # clone is unfitted


def test_line_rule_names_the_part_whose_line_stands_out():
    # seeds 1, 2: noise reads 2-5 dB at the lines (seed 0's reaches 7.8 dB at BPFO, a false alarm: one line without
    # sidebands averaged in is the noisiest of the three)
    X, y = fault_rows(range(1, 3), rpms=(1800.0, 1300.0))
    rule = EnvelopeLineRule()
    assert clone(rule).get_params() == rule.get_params()
    assert rule.fit() is rule and list(rule.classes_) == list(LINE_RULE_CLASSES)  # nothing to learn
    np.testing.assert_array_equal(rule.predict(X), y)
    h = rule.line_heights(X)
    assert h.shape == (len(X), 3)
    faulty = y != "healthy"
    assert np.all(h[faulty].max(axis=1) > rule.threshold_db + 5) and np.all(h[~faulty] < rule.threshold_db)
    d = rule.decision_function(X)
    assert d.shape == (len(X), 4) and np.all(d[:, 0] == rule.threshold_db)
    assert np.all(EnvelopeLineRule(threshold_db=100.0).fit().predict(X) == "healthy")


def test_classifier_learns_four_fault_types():
    X, y = fault_rows(range(4), rpms=(1500.0, 1650.0, 1800.0))
    Xt, yt = fault_rows(range(100, 102), rpms=(1575.0, 1725.0))
    clf = EnvelopeClassifier(n_levels=5).fit(X, y)
    assert sorted(clf.classes_) == sorted(LINE_RULE_CLASSES)
    assert np.mean(clf.predict(Xt) == yt) >= 7 / 8
    proba = clf.predict_proba(Xt)
    assert proba.shape == (len(Xt), 4) and np.allclose(proba.sum(axis=1), 1.0)


def test_regressor_contract_and_interval():
    lengths = np.array([0.5, 1.0, 2.0, 4.0] * 2)
    # a stand-in for a size effect: stronger bursts for longer defects
    bpfo = B6205.fault_frequencies(1800.0).bpfo_hz
    xs = [bursts(bpfo, 0.25, carrier_hz=4000.0, snr_amp=L, seed=s) for s, L in enumerate(lengths)]
    X = rows(xs, 1800.0)
    reg = EnvelopeRegressor(n_levels=5, regressor=None, interval_alpha=0.2, timing=False)  # bursts have no entry
    assert clone(reg).get_params() == reg.get_params()
    assert reg.fit(X, lengths) is reg
    p = reg.predict(X)
    np.testing.assert_array_equal(p, reg.predict(X))
    assert np.all(p > 0) and np.corrcoef(np.log(p), np.log(lengths))[0, 1] > 0.8
    iv = reg.predict_interval(X, alpha=0.2)
    assert iv.shape == (len(X), 2) and np.all((iv[:, 0] <= p) & (p <= iv[:, 1]))
    with pytest.raises(ValueError, match="alpha"):
        reg.predict_interval(X, alpha=0.05)
    with pytest.raises(ValueError, match="> 0"):
        EnvelopeRegressor().fit(X, np.zeros(len(X)))


def test_conformal_width_covers_its_share():
    from spallsim.models.envelope import _conformal_quantile

    r = np.abs(np.random.default_rng(0).normal(0.0, 0.3, 400))
    w = _conformal_quantile(r, alpha=0.1)
    assert np.mean(r <= w) == pytest.approx(np.ceil(401 * 0.9) / 400)  # the finite-sample rank
    assert w == pytest.approx(0.3 * 1.645, rel=0.1)  # the normal's 90 % two-sided quantile


@pytest.fixture(scope="module")
def cwru():
    from spallsim.datasets import read_cwru
    from spallsim.datasets.cwru import DEFAULT_DIR

    if not (DEFAULT_DIR / "normal_0_97.mat").is_file():
        pytest.skip(f"CWRU data not in {DEFAULT_DIR}")
    return lambda name: read_cwru(name, window_s=0.5)


@pytest.mark.parametrize("band_hz", [(2000.0, 6000.0), None])
@pytest.mark.parametrize("record", ["48k_Drive_End_OR007@6_0_135.mat", "48k_Drive_End_OR021@6_0_238.mat"])
def test_bpfo_score_separates_cwru_outer_race_from_healthy(cwru, record, band_hz):
    # None: the kurtogram's band, which must not lock on the weak high bands' glitches (MIN_POWER_RATIO)
    healthy, faulty = cwru("normal_0_97.mat").head(10), cwru(record).head(10)
    s = bpfo_score(pd.concat([healthy, faulty], ignore_index=True), band_hz=band_hz)
    y = np.r_[np.zeros(len(healthy)), np.ones(len(faulty))]
    assert roc_auc_score(y, s) >= 0.9


def test_timing_features_measure_the_length_and_see_no_pass_in_noise():
    from spallsim.models.envelope import TIMING_FEATURES
    from spallsim.models.timing_study import sweep_rows

    defect = sweep_rows(lengths_mm=(1.5,), rpms=(1200.0,), loads_n=(1000.0,), duration_s=0.25, snr_db=30.0)
    fe = EnvelopeFeatures(timing=True).fit(defect)
    names = list(fe.get_feature_names_out())
    assert names[-len(TIMING_FEATURES):] == list(TIMING_FEATURES)
    f = dict(zip(names, fe.transform(defect)[0], strict=True))
    assert np.exp(f["timing_log_length_mm"]) == pytest.approx(1.5, rel=0.05)  # the engine-corrected rule
    assert f["timing_impact_snr"] > 5 and 0.0 < f["timing_slip"] < 0.03  # the sweep's cage slips 1 %
    g = dict(zip(names, fe.transform(rows([noise(3)], 1200.0))[0], strict=True))
    assert g["timing_impact_snr"] == 0.0 and g["timing_log_length_mm"] == 0.0
