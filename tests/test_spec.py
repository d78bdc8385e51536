"""Corpus specs: presets, distributions, the sampling plan, split designs, error messages, round trips."""

import numpy as np
import pandas as pd
import pytest
from scipy import stats

from spallsim.gen.bearing import Bearing
from spallsim.gen.spec import (
    DIST_MODELS,
    FAULT_CLASSES,
    MULTIPLE_PAIRS,
    NAME_MODELS,
    PLAN_COLUMNS,
    Bearings,
    Choice,
    CorpusSpec,
    Defect,
    Fixed,
    HoldoutSplit,
    LogUniform,
    Normal,
    OperatingSection,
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

@pytest.mark.parametrize("name", ["quick", "size_regression", "detection", "size_evaluation", "faults"])
def test_presets_load_and_plan(name):
    s = load_preset(name)
    plan = s.plan()
    assert len(plan) == s.n_samples and set(plan.split) <= {"train", "validation", "test"}
    assert list(plan.columns) == list(PLAN_COLUMNS) + list(s.sensor)


def test_preset_contents():
    assert set(list_presets()) >= {"quick", "size_regression", "detection", "size_evaluation", "faults"}
    q = load_preset("quick")
    assert q.n_samples * q.window.duration_s <= 20 and q.window.fs_hz == 48000 and q.bearings.names == ["6205"]
    size = load_preset("size_regression")
    assert size.defect.length_mm == LogUniform(low=0.2, high=7.0) and size.splits.by == "defect_length_mm"
    assert load_preset("detection").splits.by == "rpm" and load_preset("detection").faults == {
        "healthy": 0.5, "outer_race": 0.5}


def test_faults_preset_is_detection_with_four_fault_types():
    faults, detection = load_preset("faults"), load_preset("detection")
    assert faults.faults == {"healthy": 0.25, "outer_race": 0.25, "inner_race": 0.25, "ball": 0.25}
    assert faults.bearings == detection.bearings and faults.splits == detection.splits  # hold-out by speed
    assert faults.operating == detection.operating and faults.sensor == detection.sensor
    assert faults.window == detection.window and faults.defect.depth_mm == detection.defect.depth_mm
    # every defect fits its surface: a ball defect stays below a 45 deg span of the 6203's ball (2.65 mm)
    assert faults.defect.length_mm == LogUniform(low=0.3, high=2.5)
    assert faults.defect.length_mm.support()[1] < min(faults.bearings.max_lengths_mm(["ball"]).values())
    # no more signal than detection's 2000 s, so that it generates in minutes
    assert faults.n_samples * faults.window.duration_s <= detection.n_samples * detection.window.duration_s
    plan = faults.plan()
    shares = plan.groupby("split")["fault"].value_counts(normalize=True)
    assert len(shares) == 12 and shares.min() > 0.15  # every class in every split (drawn: 18-35 % in each)
    test = plan[plan.split == "test"]
    assert test.rpm.min() >= 1710 and 0.07 < len(test) / len(plan) < 0.13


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
    assert OperatingSection.model_validate({"rpm": 1200, "load_n": 1000.5}).rpm == Fixed(value=1200.0)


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
                                  lambda: load_preset("detection"), lambda: load_preset("quick"),
                                  lambda: load_preset("faults"),
                                  lambda: load_spec(ALL_CLASSES.format(n=10))])
def test_toml_round_trip(make):
    s = make()
    assert load_spec(s.to_toml()) == s


def test_markdown_table_has_every_field():
    table = spec_table_markdown()
    models = ((CorpusSpec, Window, Bearings, Defect, OperatingSection, RandomSplit, HoldoutSplit) + DIST_MODELS
              + NAME_MODELS)
    for model in models:
        for name in model.model_fields:
            assert f"`{name}`" in table or f"`[{name}]`" in table or name in ("faults", "sensor"), name
    assert all(c in table for c in FAULT_CLASSES) and "<name>" in table
    assert all(line.count("|") - line.count("\\|") == 7 for line in table.strip().splitlines())


# --- fault classes, profiles, load angle and speed profiles (the second parameter stream) -------------------------

ALL_CLASSES = """
name = "all"
root_seed = 5
n_samples = {n}
[bearings]
names = ["6205", "6203"]
[faults]
healthy = 0.2
outer_race = 0.2
inner_race = 0.2
ball = 0.2
multiple = 0.2
[defect]
length_mm = {{dist = "loguniform", low = 0.2, high = 2.5}}
depth_mm = {{dist = "uniform", low = 0.1, high = 0.3}}
angle_deg = {{dist = "uniform", low = -10, high = 10}}
profile = {{dist = "choice", values = ["rectangular", "sloped", "rounded"], weights = [0.5, 0.25, 0.25]}}
edge_fraction = {{dist = "uniform", low = 0.05, high = 0.3}}
[operating]
rpm = {{dist = "uniform", low = 900, high = 1800}}
load_n = 1000
load_angle_deg = {{dist = "uniform", low = -30, high = 30}}
speed_profile = {{dist = "choice", values = ["constant", "ramp", "sinusoid"]}}
ramp_fraction = {{dist = "uniform", low = -0.3, high = 0.5}}
fluctuation = {{dist = "uniform", low = 0.0, high = 0.05}}
fluctuation_hz = 2.0
[sensor]
snr_db = {{dist = "uniform", low = 10, high = 30}}
"""
KINDS = ("outer_race", "inner_race", "ball")
OLD_COLUMNS = list(PLAN_COLUMNS[:15])  # the plan's columns before the second stream


def test_every_class_and_speed_profile_validates_and_plans():
    s = load_spec(ALL_CLASSES.format(n=3000))
    plan = s.plan()
    assert list(plan.columns) == list(PLAN_COLUMNS) + ["snr_db"]
    shares = plan.fault.value_counts(normalize=True)
    assert set(shares.index) == set(FAULT_CLASSES) and np.allclose(shares, 0.2, atol=0.025)
    healthy, multiple = plan.fault == "healthy", plan.fault == "multiple"
    single = ~healthy & ~multiple
    first = ["defect_kind", "defect_profile", "defect_edge_fraction", "defect_ball"]
    assert plan.loc[healthy, first].isna().all().all()
    assert (plan.defect_kind[single] == plan.fault[single]).all() and plan.defect2_kind[~multiple].isna().all()
    pairs = list(zip(plan.defect_kind[multiple], plan.defect2_kind[multiple], strict=True))
    assert set(pairs) == set(MULTIPLE_PAIRS)  # two different kinds, in FAULT_CLASSES order, every pair drawn
    second = ["defect2_length_mm", "defect2_depth_mm", "defect2_angle_deg"]
    assert plan.loc[multiple, second].notna().all().all() and plan.loc[~multiple, second].isna().all().all()
    assert (plan.defect2_length_mm[multiple] != plan.defect_length_mm[multiple]).all()  # their own draws
    assert plan.defect2_length_mm[multiple].between(0.2, 2.5).all()
    # the ball index: uniform over the sample's bearing's balls, wherever a ball defect is
    has_ball = (plan.defect_kind == "ball") | (plan.defect2_kind == "ball")
    assert plan.defect_ball[~has_ball].isna().all()
    n_balls = plan.bearing.map({b: Bearing.from_catalog(b).n_balls for b in ("6205", "6203")})
    ball = plan.defect_ball[has_ball]
    assert (ball == ball.round()).all() and (ball >= 0).all() and (ball < n_balls[has_ball]).all()
    assert set(ball[plan.bearing == "6205"]) == set(range(9))
    # profiles with their shares; the edge fraction only where the profile is sloped
    profiles = plan.defect_profile[~healthy].value_counts(normalize=True)
    assert np.allclose(profiles[["rectangular", "sloped", "rounded"]], [0.5, 0.25, 0.25], atol=0.03)
    sloped = plan.defect_profile == "sloped"
    edge = plan.defect_edge_fraction
    assert edge[sloped].between(0.05, 0.3).all() and edge[~sloped].isna().all()
    assert plan.defect2_profile[multiple].notna().all() and plan.defect2_profile[~multiple].isna().all()
    # speed: a ramp's mean is rpm, a sinusoid stays within rpm (1 +- fluctuation), a constant speed is rpm
    assert plan.load_angle_deg.between(-30, 30).all() and plan.load_angle_deg.std() > 10
    kind = plan.speed_profile
    assert np.allclose(kind.value_counts(normalize=True), 1 / 3, atol=0.03)
    ramp, sine, const = kind == "ramp", kind == "sinusoid", kind == "constant"
    r = plan[ramp]
    assert np.allclose((r.rpm_start + r.rpm_end) / 2, r.rpm, rtol=1e-12, atol=0)
    assert np.allclose(r.rpm_end / r.rpm_start - 1, r.ramp_fraction) and r.ramp_fraction.between(-0.3, 0.5).all()
    w = plan[sine]
    assert (np.abs(w.rpm_start / w.rpm - 1) <= w.fluctuation + 1e-12).all() and (w.fluctuation_hz == 2.0).all()
    assert w.fluctuation_phase_deg.between(-180, 180).all()
    assert (plan.rpm_start[const] == plan.rpm[const]).all() and (plan.rpm_end[const] == plan.rpm[const]).all()
    assert plan.loc[~ramp, "ramp_fraction"].isna().all() and plan.loc[~sine, "fluctuation"].isna().all()
    # the second stream too is per sample: a row is the same whichever others are asked
    pd.testing.assert_frame_equal(s.plan([17, 3]).reset_index(drop=True), plan.iloc[[17, 3]].reset_index(drop=True))


def test_new_keys_at_their_defaults_change_no_plan_column():
    defaults = ('\n[defect]\nprofile = "rectangular"\nedge_fraction = 0.1\n', 'load_angle_deg = 0\nspeed_profile = '
                '"constant"\nramp_fraction = 0.0\nfluctuation = 0.02\nfluctuation_hz = 1.0\n')
    text = BASE.format(n=50).replace("\n[defect]\n", defaults[0]).replace("[sensor]", defaults[1] + "[sensor]")
    explicit = load_spec(text)
    assert explicit == spec(50)  # the defaults, given explicitly
    pd.testing.assert_frame_equal(explicit.plan(), spec(50).plan())


def test_new_keys_move_no_draw_of_the_old_columns():
    """The second stream holds every new draw: the first stream's columns stay where they were."""
    old = spec(300).plan()
    text = BASE.format(n=300) + ""
    text = text.replace('outer_race = 0.7', 'outer_race = 0.7\ninner_race = 0.0\nball = 0.0\nmultiple = 0.0')
    text = text.replace("[sensor]", 'load_angle_deg = {dist = "uniform", low = -90, high = 90}\nspeed_profile = '
                        '{dist = "choice", values = ["ramp", "sinusoid"]}\nramp_fraction = 0.3\n[sensor]')
    text = text.replace("high = 7.0}", 'high = 2.0}\nprofile = "sloped"\nedge_fraction = 0.25')
    new = load_spec(text).plan()
    same = [c for c in OLD_COLUMNS if c != "defect_length_mm"]  # only the length's range was narrowed
    pd.testing.assert_frame_equal(new[same], old[same])
    assert (new.speed_profile != "constant").all() and (new.defect_profile.dropna() == "sloped").all()
    # other shares move the classes only, never another column's draw
    shares = load_spec(text.replace("healthy = 0.3", "healthy = 0.1").replace("inner_race = 0.0", "inner_race = 0.1")
                       .replace("ball = 0.0", "ball = 0.05").replace("multiple = 0.0", "multiple = 0.05")).plan()
    for col in ("rpm", "load_n", "snr_db", "load_angle_deg", "rpm_start", "rpm_end", "split"):
        assert np.array_equal(shares[col], new[col]), col


def test_quick_preset_plan_is_pinned():
    """Values recorded from the plan before inner-race, ball and multiple defects and speed profiles existed."""
    plan = load_preset("quick").plan().head(5)
    assert plan.fault.tolist() == ["healthy", "outer_race", "healthy", "healthy", "outer_race"]
    assert plan.rpm.tolist() == [1255.108034632034, 1363.4636117033824, 1664.6421283098284, 1033.973501843315,
                                 1753.9292313086116]
    assert plan.load_n.tolist() == [1306.3007511234603, 998.9146992913453, 1947.1717621538576, 1620.760810455874,
                                    973.5774248115013]
    assert plan.defect_length_mm.tolist()[1::3] == [1.98660204122619, 0.7982679921863602]
    assert plan.defect_depth_mm.tolist()[1::3] == [0.1549140620352052, 0.11603740012750624]
    assert plan.speed_ripple.tolist()[:2] == [0.0031897170568129752, 0.007564397351880093]
    assert plan.cage_slip.tolist()[:2] == [0.015580375844544865, 0.01226711330681215]
    assert plan.snr_db.tolist()[:2] == [20.953554952691412, 19.372649674381826]
    assert plan.split.tolist() == ["train"] * 5
    assert (plan.speed_profile == "constant").all() and (plan.load_angle_deg == 0).all()
    assert plan.defect_profile.tolist()[1::3] == ["rectangular"] * 2 and plan.defect_ball.isna().all()


def with_faults(faults: str, high: float, n: int = 5) -> str:
    """ALL_CLASSES with other fault shares and another upper defect length."""
    text = ALL_CLASSES.format(n=n).replace("high = 2.5", f"high = {high}")
    start, end = text.index("[faults]\n"), text.index("[defect]")
    return text[:start] + "[faults]\n" + faults + "\n" + text[end:]


def test_length_checked_against_the_smallest_surface_drawn():
    load_spec(with_faults("outer_race = 1.0", 10.0))  # below 45 deg of both outer races (6203: 10.5 mm)
    msg = error_of(with_faults("healthy = 0.5\ninner_race = 0.5", 10.0))
    assert msg == ("defect.length_mm.high=10.0 is out of range; valid range is (0, 8.543): it must stay below a 45 deg "
                   "span of the inner race (bearing 6203, the smallest of 6205, 6203)")
    for faults in ("outer_race = 0.5\nball = 0.5", "inner_race = 0.5\nmultiple = 0.5"):  # the ball is the smallest
        msg = error_of(with_faults(faults + "\nhealthy = 0.0", 3.0))
        assert msg.startswith("defect.length_mm.high=3.0 is out of range; valid range is (0, 2.649)") and \
            "45 deg span of the ball (bearing 6203" in msg, msg
    load_spec(with_faults("outer_race = 0.5\nball = 0.0\nhealthy = 0.5", 3.0))  # a zero share is not drawn
    # reported even when another field is bad too
    assert "45 deg span of the ball" in error_of(with_faults("ball = 1.0", 3.0, n=0))


def test_bad_new_keys_are_refused_with_suggestions():
    text = ALL_CLASSES.format(n=5)
    msg = error_of(text.replace('"sloped", "rounded"]', '"slopd", "rounded"]'))
    assert msg == ("defect.profile.values[1]='slopd' is unknown; valid values are 'rectangular', 'sloped', "
                   "'rounded'; did you mean 'sloped'?")
    msg = error_of(text.replace('speed_profile = {dist = "choice", values = ["constant", "ramp", "sinusoid"]}',
                                'speed_profile = "rmp"'))
    assert msg == ("operating.speed_profile='rmp' is unknown; valid values are 'constant', 'ramp', 'sinusoid'; did "
                   "you mean 'ramp'?")
    assert "defect.profile=3 is neither a name nor a {dist = ...} table" in error_of(
        BASE.format(n=5).replace("[operating]", "profile = 3\n[operating]"))
    assert "did you mean 'edge_fraction'" in error_of(BASE.format(n=5).replace("[operating]", "edge_frac = 0.1\n"
                                                                                              "[operating]"))
    assert "faults.multple is unknown" in error_of(text.replace("multiple =", "multple =")) and \
        "did you mean 'multiple'" in error_of(text.replace("multiple =", "multple ="))
    lines = error_of(text.replace("high = 0.5}\nfluctuation", "high = 2.5}\nfluctuation")
                     .replace("low = 0.05, high = 0.3", "low = 0.05, high = 0.5")
                     .replace("fluctuation_hz = 2.0", "fluctuation_hz = 0")
                     .replace("low = -30, high = 30", "low = -30, high = 190")).splitlines()
    assert lines == ["defect.edge_fraction.high=0.5 is out of range; valid range is [0, 0.5)",
                     "operating.load_angle_deg.high=190.0 is out of range; valid range is [-180, 180]",
                     "operating.ramp_fraction.high=2.5 is out of range; valid range is (-0.9, 2)",
                     "operating.fluctuation_hz=0.0 is out of range; valid range is (0, 100]"], lines
    fast = text.replace("low = 900, high = 1800", "low = 900, high = 45000")
    load_spec(fast)  # a ramp of +50 % about a mean of 45000 rev/min ends at 54000
    assert error_of(fast.replace("low = -0.3, high = 0.5", "low = -0.3, high = 1.5")) == (
        "operating.rpm.high=45000.0 is out of range with this speed profile: the window reaches 64285.7 rev/min "
        "(x1.429); valid range is (0, 60000)")
    assert "the window reaches 65250 rev/min (x1.45)" in error_of(fast.replace("low = 0.0, high = 0.05",
                                                                               "low = 0.0, high = 0.45"))
