"""Corpus specs: presets, distributions, the sampling plan, split designs, error messages, round trips."""

import numpy as np
import pandas as pd
import pytest
from scipy import stats

from spallsim.gen.spec import (
    DIST_MODELS,
    FAULT_CLASSES,
    PLAN_COLUMNS,
    Bearings,
    Choice,
    CorpusSpec,
    Defect,
    Fixed,
    HoldoutSplit,
    LogUniform,
    Normal,
    Operating,
    RandomSplit,
    Uniform,
    Window,
    list_presets,
    load_preset,
    load_spec,
    spec_table_markdown,
)

BASE = """
name = "t"
root_seed = 3
n_samples = {n}
[faults]
healthy = 0.3
outer_race = 0.7
[defect]
length_mm = {{dist = "loguniform", low = 0.2, high = 7.0}}
depth_mm = {{dist = "uniform", low = 0.1, high = 0.3}}
[operating]
rpm = {{dist = "uniform", low = 900, high = 1800}}
load_n = {{dist = "normal", mean = 1000, std = 300, low = 500, high = 2000}}
[sensor]
snr_db = {{dist = "choice", values = [10, 20, 30], weights = [0.2, 0.3, 0.5]}}
"""


def spec(n=20, extra="", **overrides) -> CorpusSpec:
    s = load_spec(BASE.format(n=n) + extra)
    return s.model_copy(update=overrides) if overrides else s


def error_of(text: str) -> str:
    with pytest.raises(ValueError) as info:
        load_spec(text)
    return str(info.value)


# --- presets -------------------------------------------------------------------------------------------------------

@pytest.mark.parametrize("name", ["quick", "size_regression", "detection"])
def test_presets_load_and_plan(name):
    s = load_preset(name)
    plan = s.plan()
    assert len(plan) == s.n_samples and set(plan.split) <= {"train", "validation", "test"}
    assert list(plan.columns) == list(PLAN_COLUMNS) + list(s.sensor)


def test_preset_contents():
    assert set(list_presets()) >= {"quick", "size_regression", "detection"}
    q = load_preset("quick")
    assert q.n_samples * q.window.duration_s <= 20 and q.window.fs_hz == 48000 and q.bearings.names == ["6205"]
    size = load_preset("size_regression")
    assert size.defect.length_mm == LogUniform(low=0.2, high=7.0) and size.splits.by == "defect_length_mm"
    assert load_preset("detection").splits.by == "rpm" and load_preset("detection").faults == {
        "healthy": 0.5, "outer_race": 0.5}


def test_unknown_preset_suggests():
    with pytest.raises(ValueError, match="did you mean 'quick'"):
        load_preset("quik")


# --- distributions ---------------------------------------------------------------------------------------------------

N = 4000


def draws(dist, seed=1):
    return dist.sample(np.random.default_rng(seed), N)


def test_uniform_bounds_and_moments():
    x = draws(Uniform(low=2.0, high=5.0))
    assert x.min() >= 2 and x.max() <= 5 and abs(x.mean() - 3.5) < 0.05
    assert stats.kstest(x, stats.uniform(2, 3).cdf).pvalue > 0.01


def test_loguniform_is_uniform_in_log_space():
    x = draws(LogUniform(low=0.2, high=7.0))
    assert x.min() >= 0.2 and x.max() <= 7.0
    lo, hi = np.log(0.2), np.log(7.0)
    assert stats.kstest(np.log(x), stats.uniform(lo, hi - lo).cdf).pvalue > 0.01


@pytest.mark.parametrize("low, high", [(-1.0, 2.5), (1.5, 4.0), (-4.0, -2.0)])  # incl. one tail only
def test_truncated_normal(low, high):
    d = Normal(mean=0.5, std=1.5, low=low, high=high)
    x = draws(d)
    assert x.min() >= low and x.max() <= high
    ref = stats.truncnorm((low - 0.5) / 1.5, (high - 0.5) / 1.5, loc=0.5, scale=1.5)
    assert abs(x.mean() - ref.mean()) < 4 * ref.std() / np.sqrt(N)
    assert stats.kstest(x, ref.cdf).pvalue > 0.01


def test_choice_frequencies():
    x = draws(Choice(values=[1.0, 2.0, 5.0], weights=[0.2, 0.3, 0.5]))
    assert set(np.unique(x)) == {1.0, 2.0, 5.0}
    freq = [np.mean(x == v) for v in (1.0, 2.0, 5.0)]
    assert np.allclose(freq, [0.2, 0.3, 0.5], atol=0.03)
    assert set(draws(Choice(values=[7.0]))) == {7.0}


def test_fixed_and_one_uniform_per_draw():
    assert np.all(draws(Fixed(value=3.0)) == 3.0)
    for d in (Fixed(value=1.0), Uniform(low=0, high=1), Normal(mean=0, std=1, low=-1, high=1), Choice(values=[1, 2])):
        rng = np.random.default_rng(5)
        d.sample(rng, 7)
        assert rng.random() == np.random.default_rng(5).random(8)[-1]  # stream position independent of the kind


def test_bare_number_is_fixed():
    assert Operating.model_validate({"rpm": 1200, "load_n": 1000.5}).rpm == Fixed(value=1200.0)


# --- plan --------------------------------------------------------------------------------------------------------

def test_plan_deterministic_and_seed_dependent():
    a, b = spec().plan(), spec().plan()
    pd.testing.assert_frame_equal(a, b)
    c = spec(root_seed=4).plan()
    assert not np.allclose(a.rpm, c.rpm)


def test_rows_independent_of_n_samples():
    small, large = spec(10).plan(), spec(20).plan()
    pd.testing.assert_frame_equal(small, large.iloc[:10])
    pd.testing.assert_frame_equal(spec(20).plan([13]).reset_index(drop=True),
                                  large.iloc[[13]].reset_index(drop=True))


def test_seed_columns_regenerate_the_child():
    s = spec()
    row = s.plan().iloc[7]
    child = np.random.SeedSequence(int(row.seed_entropy), spawn_key=(int(row.seed_spawn_key),))
    spawned = np.random.SeedSequence(s.root_seed).spawn(s.n_samples)[7]
    assert np.array_equal(child.generate_state(4), spawned.generate_state(4))
    assert np.array_equal(s.seed_sequence(7).generate_state(4), spawned.generate_state(4))


def test_plan_columns_and_healthy_nan():
    plan = spec().plan()
    assert list(plan.columns) == list(PLAN_COLUMNS) + ["snr_db"]
    healthy = plan.fault == "healthy"
    assert plan.loc[healthy, ["defect_length_mm", "defect_depth_mm", "defect_angle_deg"]].isna().all().all()
    assert plan.loc[~healthy, ["defect_length_mm", "defect_depth_mm", "defect_angle_deg"]].notna().all().all()
    assert (plan.sample_id == np.arange(20)).all() and (plan.duration_s == 1.0).all()


def test_class_shares_and_random_split_fractions():
    plan = spec(4000).plan()
    assert abs(np.mean(plan.fault == "outer_race") - 0.7) < 0.03
    frac = plan.split.value_counts(normalize=True)
    assert abs(frac["train"] - 0.8) < 0.03 and abs(frac["validation"] - 0.1) < 0.02 and abs(frac["test"] - 0.1) < 0.02


def test_changing_a_share_moves_no_parameter():
    a = spec(200).plan()
    b = spec(200, faults={"healthy": 0.6, "outer_race": 0.4}).plan()
    assert np.array_equal(a.rpm, b.rpm) and np.array_equal(a.snr_db, b.snr_db)


HOLDOUT = '[splits]\nmethod = "holdout"\nby = "{by}"\nvalidation = [{v0}, {v1}]\ntest = [{t0}, {t1}]\n'


@pytest.mark.parametrize("by, ranges", [("rpm", (1000, 1100, 1700, 1800)), ("defect_length_mm", (0.7, 1.0, 2.1, 3.0))])
def test_holdout_split_exact(by, ranges):
    v0, v1, t0, t1 = ranges
    plan = spec(3000, HOLDOUT.format(by=by, v0=v0, v1=v1, t0=t0, t1=t1)).plan()
    x = plan[by]
    in_val, in_test = (x >= v0) & (x <= v1), (x >= t0) & (x <= t1)
    assert in_val.sum() > 20 and in_test.sum() > 20
    assert ((plan.split == "validation") == in_val).all() and ((plan.split == "test") == in_test).all()
    train = x[plan.split == "train"].dropna()
    assert not ((train >= v0) & (train <= v1)).any() and not ((train >= t0) & (train <= t1)).any()


# --- validation and errors ---------------------------------------------------------------------------------------

def test_unknown_key_suggests():
    msg = error_of(BASE.format(n=5).replace("rpm =", "rmp ="))
    assert "operating.rmp" in msg and "did you mean 'rpm'" in msg


def test_all_bad_fields_in_one_error():
    text = (BASE.format(n=0).replace("low = 900", "low = -5").replace("std = 300", "std = 0")
            .replace("outer_race = 0.7", "outr_race = 0.7") + '[window]\nfs_hz = "48k"\n')
    lines = error_of(text).splitlines()
    expected = ["n_samples=0", "operating.rpm.low=-5.0", "valid range is (0, 60000)", "operating.load_n.std=0.0",
                "faults.outr_race", "window.fs_hz='48k'"]
    for part in expected:
        assert sum(part in line for line in lines) == 1, (part, lines)
    assert len(lines) == 5


def test_misspelled_bearing_suggests():
    msg = error_of(BASE.format(n=5) + '[bearings]\nnames = ["6250"]\n')
    assert "bearings.names[0]='6250'" in msg and "did you mean '6205'" in msg


def test_depth_must_stay_below_ball_radius():
    text = BASE.format(n=5).replace("high = 0.3", "high = 3.5") + '[bearings]\nnames = ["6205", "6203"]\n'
    msg = error_of(text)
    assert "defect.depth_mm.high=3.5" in msg and "6203" in msg and "3.373" in msg
    # reported even when another field of the defect is bad too
    assert "defect.depth_mm.high=3.5" in error_of(text.replace("low = 0.2", "low = -1"))


def test_holdout_ranges_checked():
    msg = error_of(BASE.format(n=5) + HOLDOUT.format(by="rpm", v0=1000, v1=1200, t0=1100, t1=2000))
    assert "splits.test" in msg and "overlaps" in msg
    msg = error_of(BASE.format(n=5) + HOLDOUT.format(by="rpm", v0=800, v1=1000, t0=1500, t1=1600))
    assert "splits.validation=[800.0, 1000.0] lies outside the sampled range [900, 1800]" in msg


def test_other_refusals():
    assert "splits.method='randm'" in error_of(BASE.format(n=5) + '[splits]\nmethod = "randm"\n')
    bad_tag = BASE.format(n=5).replace('"uniform", low = 900', '"unifrm", low = 900')
    assert "operating.rpm.dist='unifrm'" in error_of(bad_tag) and "did you mean 'uniform'" in error_of(bad_tag)
    assert "defect is missing" in error_of(BASE.format(n=5).replace("[defect]", "[x]"))
    assert "sensor.class" in error_of(BASE.format(n=5).replace("snr_db", "class"))
    assert "sum to 1.1" in error_of(BASE.format(n=5).replace("healthy = 0.3", "healthy = 0.4"))
    assert "malformed" in error_of("name = ")


# --- round trip and documentation --------------------------------------------------------------------------------

@pytest.mark.parametrize("make", [lambda: spec(extra=HOLDOUT.format(by="rpm", v0=1000, v1=1100, t0=1700, t1=1800)),
                                  lambda: load_preset("detection"), lambda: load_preset("quick")])
def test_toml_round_trip(make):
    s = make()
    assert load_spec(s.to_toml()) == s


def test_markdown_table_has_every_field():
    table = spec_table_markdown()
    models = (CorpusSpec, Window, Bearings, Defect, Operating, RandomSplit, HoldoutSplit) + DIST_MODELS
    for model in models:
        for name in model.model_fields:
            assert f"`{name}`" in table or f"`[{name}]`" in table or name in ("faults", "sensor"), name
    assert all(c in table for c in FAULT_CLASSES) and "<name>" in table
    assert all(line.count("|") - line.count("\\|") == 7 for line in table.strip().splitlines())
