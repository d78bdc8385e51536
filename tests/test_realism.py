"""The realism report: per-window features, pass-to-pass variation, the domain classifier, the command."""

import json
import re
import shutil

import numpy as np
import pytest

from spallsim.cli import main
from spallsim.datasets import load
from spallsim.datasets.cwru import DEFAULT_DIR
from spallsim.gen import Bearing, Operating, OuterRaceDefect, corpus, simulate
from spallsim.gen.spec import load_spec
from spallsim.models import realism

FS = 48000.0
HAVE_CWRU = (DEFAULT_DIR / "normal_0_97.mat").is_file()
needs_cwru = pytest.mark.skipif(not HAVE_CWRU, reason=f"CWRU files not in {DEFAULT_DIR}")
LAST = re.compile(r"^domain_auroc=\d\.\d{4} fault_type_macro_f1=\d\.\d{4} line_rule_macro_f1=\d\.\d{4}$")

SPEC = """
name = "realism_tiny"
root_seed = 11
n_samples = 24
shard_size = 12
[window]
duration_s = 0.25
fs_hz = 48000
[bearings]
names = ["6205"]
[faults]
healthy = 0.25
outer_race = 0.25
inner_race = 0.25
ball = 0.25
[defect]
length_mm = {dist = "loguniform", low = 0.5, high = 1.5}
depth_mm = 0.2
[operating]
rpm = {dist = "uniform", low = 1700, high = 1800}
load_n = {dist = "uniform", low = 500, high = 1500}
[sensor]
snr_db = {dist = "uniform", low = 10, high = 30}
[splits]
method = "random"
train = 0.8
validation = 0.1
test = 0.1
"""


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    out = tmp_path_factory.mktemp("realism") / "tiny"
    corpus.generate(load_spec(SPEC), out, workers=1, progress=False)
    return out


@pytest.fixture(scope="module")
def tiny_rows(tiny):
    return realism.synthetic_windows(tiny, 0.25, FS)


@pytest.fixture(scope="module")
def tiny_features(tiny_rows):
    return realism.realism_features(tiny_rows)


@pytest.fixture(scope="module")
def outer_race_run():
    b = Bearing.from_catalog("6205")
    r = simulate(b, OuterRaceDefect(1.0, 0.2), Operating(1750, 1000), duration_s=0.25, fs_hz=FS)
    return r, b.fault_frequencies(1750).bpfo_hz


def test_octave_bands_tile_the_spectrum_and_band_powers_share_the_total():
    bands = realism.octave_bands(FS, 8)
    assert len(bands) == 9 and bands[0] == (0.0, 93.75) and bands[-1] == (12000.0, 24000.0)
    assert all(a[1] == b[0] for a, b in zip(bands[:-1], bands[1:], strict=True))
    x = np.random.default_rng(0).normal(size=4800)
    assert np.sum(10 ** (realism.band_powers_db(x, FS, bands) / 10)) == pytest.approx(1.0, rel=1e-9)
    tone = np.sin(2 * np.pi * 4000 * np.arange(4800) / FS)
    db = realism.band_powers_db(tone, FS, bands)
    assert db[bands.index((3000.0, 6000.0))] == pytest.approx(0.0, abs=1e-6) and np.max(np.delete(db, 6)) < -100


def test_harmonic_decay_is_the_slope_over_the_harmonics():
    assert realism.harmonic_decay_db([20.0, 14.0, 8.0]) == pytest.approx(-6.0)
    assert realism.harmonic_decay_db([10.0, 10.0, 10.0]) == pytest.approx(0.0, abs=1e-12)


def test_clean_outer_race_impacts_are_regular_and_random_per_impact_gains_raise_the_amplitude_cv(outer_race_run):
    r, bpfo = outer_race_run
    x = r.acceleration
    clean = realism.pass_to_pass(x, FS, bpfo)
    assert clean["rate_hz"] == pytest.approx(bpfo, rel=0.02) and clean["n_impacts"] >= 20
    assert clean["amplitude_cv"] < 0.05 and clean["interval_jitter"] < 0.02
    impacts = r.events["t_exit_impact"].dropna().to_numpy()
    segment = np.searchsorted(0.5 * (impacts[1:] + impacts[:-1]), np.arange(x.size) / FS)  # one gain per pass
    gains = np.random.default_rng(1).uniform(0.2, 1.8, impacts.size)
    varied = realism.pass_to_pass(x * gains[segment], FS, bpfo)
    assert varied["amplitude_cv"] > 0.3 and varied["amplitude_cv"] > 5 * clean["amplitude_cv"]
    assert varied["interval_jitter"] < 0.02  # the gains move no impact


def test_impact_variation_finds_no_variation_without_enough_periods():
    out = realism.impact_variation(np.ones(100), FS, 0.01)  # 100 samples hold no whole 480-sample period
    assert out["n_impacts"] < 3 and np.isnan(out["amplitude_cv"]) and np.isnan(out["interval_jitter"])


def test_features_have_one_row_per_window_and_the_named_columns(tiny_rows, tiny_features):
    assert len(tiny_features) == len(tiny_rows) == 24
    for col in ("band_12000_24000_db", "rms_db", "kurtosis", "crest_factor", "kurtogram_centre_hz", "bpfo_h3_db",
                "bsf2_h1_sb_db", "bpfo_decay_db", "ftf_decay_db", "amplitude_cv", "interval_jitter"):
        assert col in tiny_features
    rms = [np.sqrt(np.mean(np.square(s.astype(float)))) for s in tiny_rows["signal"]]
    np.testing.assert_allclose(tiny_features["rms_db"], 20 * np.log10(rms), rtol=1e-9)
    outer = (tiny_rows["fault"] == "outer_race").to_numpy()
    assert np.median(tiny_features["bpfo_h1_db"][outer]) > np.median(tiny_features["bpfo_h1_db"][~outer]) + 5


def test_domain_auroc_is_near_half_for_one_distribution_and_near_one_against_white_noise(tiny_rows, tiny_features):
    rng = np.random.default_rng(2)
    same = rng.normal(size=(600, 10))
    assert realism.domain_auroc(same, np.arange(600) % 2 == 0) == pytest.approx(0.5, abs=0.08)
    F, fault = tiny_features.to_numpy(float), tiny_rows["fault"].to_numpy()
    self_split = []
    for _ in range(10):  # one split of 12 windows against 12 scatters by +-0.15: the mean of ten
        halves = np.zeros(len(F), bool)
        for c in set(fault):  # half of each class's windows on each side
            halves[rng.permutation(np.flatnonzero(fault == c))[: np.sum(fault == c) // 2]] = True
        self_split.append(realism.domain_auroc(F, halves, fault, n_repeats=2))
    assert np.mean(self_split) == pytest.approx(0.5, abs=0.1)
    noise = tiny_rows.copy()
    noise["signal"] = [rng.normal(scale=np.std(s), size=s.size).astype(np.float32) for s in tiny_rows["signal"]]
    both = np.vstack([F, realism.realism_features(noise).to_numpy(float)])
    assert realism.domain_auroc(both, np.r_[np.zeros(len(F)), np.ones(len(F))].astype(bool), np.r_[fault, fault]) > 0.95


def test_real_percentiles_place_the_real_median_in_the_synthetic_windows():
    import pandas as pd

    syn = pd.DataFrame({"a": np.arange(100.0), "b": np.arange(100.0), "fault": "healthy", "side": "synthetic"})
    real = pd.DataFrame({"a": [24.5, 25.5, 30.0], "b": [500.0, 600.0, 700.0], "fault": "healthy", "side": "real"})
    table = pd.concat([syn, real], ignore_index=True)
    p = realism.real_percentiles(table, ["a", "b"], ["healthy"])
    assert p.loc["healthy", "a"] == pytest.approx(26.0)  # 0..25 lie below the real median 25.5
    assert p.loc["healthy", "b"] == 100.0
    assert realism.uncovered(p) == {"healthy": {"b": 100.0}}
    table.loc[table["side"] == "real", "a"] = 10.0  # ties count half
    assert realism.real_percentiles(table, ["a"], ["healthy"]).loc["healthy", "a"] == pytest.approx(10.5)


def test_domain_auroc_is_nan_without_two_windows_of_each_side():
    F = np.random.default_rng(3).normal(size=(10, 3))
    assert np.isnan(realism.domain_auroc(F, np.arange(10) == 0))
    assert np.isnan(realism.domain_auroc(F, np.zeros(10, bool)))


def test_a_class_missing_on_one_side_is_refused_when_asked_for_and_skipped_otherwise(tiny_rows):
    real = tiny_rows[tiny_rows["fault"] != "ball"]
    with pytest.raises(ValueError, match=r"^real='R' has no windows of class ball$"):
        realism.compared_classes(tiny_rows, real, ["healthy", "ball"], "R", "D")
    used, skipped = realism.compared_classes(tiny_rows, real, None, "R", "D")
    assert used == ["healthy", "outer_race", "inner_race"]
    assert skipped == ["skipped class ball: real='R' has no windows of it"]
    with pytest.raises(ValueError, match="classes='bal' is unknown.*did you mean 'ball'"):
        realism.compared_classes(tiny_rows, real, ["bal"])


def _refused(capsys, argv, words):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("spallsim: error: ") and words in err, err
    return err


def test_refusals_are_one_line_and_write_nothing(tiny, tmp_path, capsys):
    out = tmp_path / "r"
    notcorpus = tmp_path / "notcorpus"
    notcorpus.mkdir()
    real = ["--real", "cwru", str(DEFAULT_DIR if HAVE_CWRU else tmp_path)]
    _refused(capsys, ["realism", "--data", str(notcorpus), *real, "--out", str(out)],
             f"data={str(notcorpus)!r} is not a spallsim corpus")
    _refused(capsys, ["realism", "--data", str(tiny), *real, "--out", str(out), "--window-s", "0.5"],
             "window_s=0.5 is out of range; valid range is [0.1, 0.25]")
    _refused(capsys, ["realism", "--data", str(tiny), *real, "--out", str(out), "--classes", "bal"],
             "classes='bal' is unknown")
    _refused(capsys, ["realism", "--data", str(tiny), "--real", "kaggle", "--out", str(out)], "real='kaggle'")
    assert not out.exists()


@needs_cwru
def test_a_real_folder_lacking_an_asked_for_class_is_refused_in_one_line(tiny, tmp_path, capsys):
    real = tmp_path / "cwru_healthy"
    real.mkdir()
    shutil.copy(DEFAULT_DIR / "normal_0_97.mat", real)
    out = tmp_path / "r"
    _refused(capsys, ["realism", "--data", str(tiny), "--real", "cwru", str(real), "--out", str(out), "--classes",
                      "healthy", "ball"], f"real={str(real)!r} has no windows of class ball")
    assert not out.exists()


@needs_cwru
def test_the_report_on_cwru(tiny, tmp_path_factory, capsys):
    out = tmp_path_factory.mktemp("report") / "r"
    assert main(["realism", "--data", str(tiny), "--real", "cwru", "--out", str(out)]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert LAST.match(lines[-1]), lines[-1]
    summary = json.loads((out / "realism.json").read_text())
    assert summary["classes"] == ["healthy", "outer_race", "inner_race", "ball"] and not summary["skipped"]
    assert lines[-1].startswith(f"domain_auroc={summary['domain_auroc']['overall']:.4f} ")
    assert summary["windows"]["healthy"] == {"synthetic": int(np.sum(load(tiny, columns=["fault"])["fault"]
                                                                     == "healthy")), "real": 243938 // 12000}
    for c in summary["classes"]:
        assert 0.0 <= summary["domain_auroc"][c] <= 1.0
        assert set(summary["medians"][c]) == {"synthetic", "real"}
    # the real records' pits are EDM-cut and the synthetic defects of one engine: at least one class is told apart
    assert max(summary["domain_auroc"][c] for c in summary["classes"]) > 0.7
    md = (out / "realism.md").read_text()
    for png in ("band_powers.png", "envelope_lines.png", "statistics.png", "pass_to_pass.png", "domain_auroc.png"):
        assert (out / png).stat().st_size > 1000 and f"({png})" in md
    assert "| feature | healthy synthetic | healthy real | outer_race synthetic | outer_race real |" in md
