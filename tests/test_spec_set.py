"""``--set KEY=VALUE`` overrides of a spec (spallsim.gen.spec.apply_overrides) and the ``sim2real`` preset."""

import math
import re
from pathlib import Path

import numpy as np
import pytest

from spallsim.cli import main
from spallsim.gen.spec import (
    Fixed,
    FixedName,
    LogUniform,
    Uniform,
    apply_overrides,
    load_preset,
    load_spec,
)

README = Path(__file__).resolve().parent.parent / "README.md"

SMALL = """
name = "t"
root_seed = 3
n_samples = 10
bearings = ["6205"]
[faults]
healthy = 0.5
outer_race = 0.5
[defect]
length_mm = {dist = "uniform", low = 0.5, high = 2.0}
depth_mm = 0.2
[operating]
rpm = {dist = "uniform", low = 900, high = 1800}
load_n = 1000
[sensor]
snr_db = 20
"""
CUSTOM = ('bearings={names=["b"], custom={b={n_balls=8, ball_diameter_mm=7, pitch_diameter_mm=34, '
          'contact_angle_deg=0}}}')


def error_of(overrides, source=SMALL) -> str:
    with pytest.raises(ValueError) as info:
        load_spec(source, overrides=overrides)
    return str(info.value)


# --- overrides that work -----------------------------------------------------------------------------------------

def test_overrides_on_a_preset_give_the_expected_spec():
    s = load_preset("sim2real", overrides=[
        "window.fs_hz=12000", 'bearings.names=["6203"]', 'operating.rpm={dist="uniform", low=1700, high=1800}',
        "n_samples=100", "root_seed=3", 'sensor.snr_db={dist="uniform", low=0, high=10}'])
    assert s.window.fs_hz == 12000 and s.bearings.names == ["6203"] and s.n_samples == 100 and s.root_seed == 3
    assert s.operating.rpm == Uniform(low=1700, high=1800) and s.sensor["snr_db"] == Uniform(low=0, high=10)
    untouched = load_preset("sim2real")
    assert s.defect == untouched.defect and s.faults == untouched.faults
    assert {k: v for k, v in s.sensor.items() if k != "snr_db"} == {k: v for k, v in untouched.sensor.items()
                                                                     if k != "snr_db"}


def test_a_whole_section_as_an_inline_table():
    s = load_spec(SMALL, overrides=[CUSTOM])
    assert s.bearings.names == ["b"] and s.bearings.bearing("b").n_balls == 8
    assert s.bearings.custom["b"].pitch_diameter_mm == 34


def test_later_overrides_win_and_edit_inside_a_table():
    s = load_spec(SMALL, overrides=["operating.rpm.low=1000", "operating.load_n=500", "operating.load_n=700",
                                    'defect.profile="sloped"', "defect.edge_fraction=0.2"])
    assert s.operating.rpm == Uniform(low=1000, high=1800) and s.operating.load_n == Fixed(value=700)
    assert s.defect.profile == FixedName(value="sloped") and s.defect.edge_fraction == Fixed(value=0.2)


def test_bare_bearing_list_takes_a_names_override_and_new_tables_are_created():
    s = load_spec(SMALL, overrides=['bearings.names=["6203"]', "splits.method='random'", "splits.train=0.6",
                                    "splits.validation=0.2", "splits.test=0.2"])
    assert s.bearings.names == ["6203"] and s.splits.train == 0.6


def test_apply_overrides_works_on_the_raw_dict_and_leaves_it_alone():
    raw = {"operating": {"rpm": 1200}, "name": "x"}
    out = apply_overrides(raw, ["operating.rpm=1500", 'name="y"', '"quoted key".inner=1'])
    assert out == {"operating": {"rpm": 1500}, "name": "y", "quoted key": {"inner": 1}}
    assert raw == {"operating": {"rpm": 1200}, "name": "x"}
    assert apply_overrides(raw, []) == raw


def test_the_sim2real_preset_on_another_machine_validates():
    s = load_preset("sim2real", overrides=["window.fs_hz=12000", 'bearings.names=["6203"]'])
    assert s.window.fs_hz == 12000 and s.bearings.names == ["6203"]
    assert s.defect.length_mm.support()[1] < min(s.bearings.max_lengths_mm(["ball"]).values())
    plan = s.plan(range(50))
    assert set(plan.bearing) == {"6203"} and (plan.fs_hz == 12000).all()


# --- refusals: one line each, naming key, value and range ------------------------------------------------------

REFUSALS = [
    ("operating.rmp=1200", ["operating.rmp=1200 is an unknown key", "did you mean 'rpm'?"]),
    ("nsamples=100", ["nsamples=100 is an unknown key", "did you mean 'n_samples'?"]),
    ("sensor.snr=5", ["sensor.snr", "did you mean 'snr_db'?"]),
    ("operating.speed_profile=sinusoid", ["operating.speed_profile='sinusoid' is not a TOML value",
                                          """quote a string: --set 'operating.speed_profile="sinusoid"'"""]),
    ('operating.rpm={dist="uniform", low=1', ["operating.rpm='{dist=\"uniform\", low=1' is not a TOML value"]),
    ('window.fs_hz="fast"', ["window.fs_hz='fast' is not a number", "valid range is [1000, 1e+06]"]),
    ("n_samples=1.5", ["n_samples=1.5 is not an integer", "valid range is [1, 100000000]"]),
    ('faults.healthy="half"', ["faults.healthy='half' is not a number", "valid range is [0, 1]"]),
    ("window.fs_hz=500", ["window.fs_hz=500.0 is out of range", "valid range is [1000, 1e+06]"]),
    ("sensor.mains_hz=55", ["sensor.mains_hz=55.0 is out of range", "valid values are 50, 60"]),
    ('sensor.snr_db={dist="uniform", low=-50, high=10}', ["sensor.snr_db.low=-50.0 is out of range",
                                                          "valid range is [-40, inf]"]),
    ("operating.speed_profile=3", ["operating.speed_profile=3 is neither a name", "'constant', 'ramp', 'sinusoid'"]),
    ("n_samples.x=3", ["n_samples=10 is not a table, so n_samples.x cannot be set; set n_samples itself"]),
    ("operating.load_n.low=3", ["operating.load_n=1000 is not a table"]),
    ("n_samples", ["--set 'n_samples' is not KEY=VALUE"]),
    ("=3", ["--set '=3' is not KEY=VALUE"]),
    ("a..b=1", ["--set key 'a..b' is not a dotted key path"]),
    ("n_samples=1\nroot_seed=4", ["is not one TOML value"]),
]


@pytest.mark.parametrize("override, words", REFUSALS, ids=[r[0] for r in REFUSALS])
def test_a_bad_override_is_one_line_naming_key_value_and_range(override, words):
    message = error_of([override])
    assert "\n" not in message, message
    for w in words:
        assert w in message, message


def test_every_bad_override_gets_its_own_line():
    lines = error_of(["operating.speed_profile=sinusoid", "a..b=1"]).split("\n")
    assert len(lines) == 2 and "sinusoid" in lines[0] and "a..b" in lines[1]
    lines = error_of(["operating.rmp=1200", "window.fs_hz=500"]).split("\n")
    assert len(lines) == 2 and {line.split("=")[0] for line in lines} == {"operating.rmp", "window.fs_hz"}


@pytest.mark.parametrize("override", ["operating.rmp=1200", "operating.speed_profile=sinusoid", 'window.fs_hz="x"',
                                      "window.fs_hz=500", "n_samples.x=3"])
def test_generate_refuses_a_bad_override_in_one_line_before_any_folder(capsys, tmp_path, override):
    out = tmp_path / "corpus"
    code = main(["generate", "--preset", "sim2real", "--set", override, "--out", str(out), "--no-progress"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and err[0].startswith("spallsim: error: "), err
    assert not out.exists() and list(tmp_path.iterdir()) == []


def test_generate_applies_overrides_to_a_spec_file(tmp_path, capsys):
    spec_file = tmp_path / "s.toml"
    spec_file.write_text(SMALL)
    out = tmp_path / "c"
    code = main(["generate", str(spec_file), "--set", "n_samples=2", "--set", "window.duration_s=0.05",
                 "--set", "shard_size=2", "--out", str(out), "--workers", "1", "--no-progress"])
    assert code == 0, capsys.readouterr().err
    written = load_spec(out / "spec.toml")
    assert written.n_samples == 2 and written.window.duration_s == 0.05


# --- the sim2real preset ---------------------------------------------------------------------------------------

def _plan_column(key: str) -> str:
    section, name = key.split(".")
    return f"defect_{name}" if section == "defect" else name


def _randomised_keys(s) -> dict:
    """``section.key`` -> distribution of every key of the spec that is drawn, not fixed."""
    out = {"bearings.ball_diameter_variation_um": s.bearings.ball_diameter_variation_um}
    out |= {f"defect.{k}": getattr(s.defect, k) for k in type(s.defect).model_fields}
    out |= {f"operating.{k}": getattr(s.operating, k) for k in type(s.operating).model_fields}
    out |= {f"sensor.{k}": v for k, v in s.sensor.items()}
    return {k: v for k, v in out.items() if not isinstance(v, (Fixed, FixedName))}


def _readme_ranges() -> dict:
    """``section.key`` -> (drawn, range) from the README's sim2real table: (low, high) or the choice's values."""
    text = README.read_text()
    table = text[text.index("### Adapting the `sim2real` preset"):]
    table = table[table.index("| key | drawn |"):].split("\n\n")[0]
    out = {}
    for row in table.splitlines()[2:]:
        keys_cell, drawn, range_cell = (c.strip() for c in row.strip("|").split(" | ")[:3])
        keys = re.findall(r"`([\w.]+)`", keys_cell)
        if drawn == "choice":
            values = [v.strip() for v in re.sub(r" (Hz|g)$", "", range_cell).split(",")]
            out[keys[0]] = (drawn, [float(v) if re.fullmatch(r"[\d.]+", v) else v for v in values])
            continue
        spans = [tuple(float(x) for x in m) for m in re.findall(r"(-?[\d.e+-]+?)–(-?[\d.e+-]+)", range_cell)]
        spans = spans * len(keys) if len(spans) == 1 else spans
        assert len(spans) == len(keys), row
        out |= {k: (drawn, span) for k, span in zip(keys, spans, strict=True)}
    return out


def test_sim2real_preset_is_a_modest_four_class_corpus_on_the_6205():
    s = load_preset("sim2real")
    assert s.faults == {"healthy": 0.25, "outer_race": 0.25, "inner_race": 0.25, "ball": 0.25}
    assert s.bearings.names == ["6205"] and s.window.fs_hz == 48000 and s.window.duration_s == 1.0
    assert s.n_samples * s.window.duration_s <= 1000  # minutes on 2 cores, not hours
    assert load_spec(s.to_toml()) == s
    text = (Path(__file__).resolve().parent.parent / "spallsim/gen/presets/sim2real.toml").read_text()
    assert "CWRU" in text.split("\nname =")[0]  # the header says no range was tuned to the test data


def test_every_randomised_key_is_documented_with_its_range():
    keys, documented = _randomised_keys(load_preset("sim2real")), _readme_ranges()
    assert len(keys) >= 30 and set(keys) == set(documented)
    for key, dist in keys.items():
        drawn, rng = documented[key]
        if drawn == "choice":
            assert list(dist.values) == rng, key
        else:
            assert drawn == {Uniform: "uniform", LogUniform: "log-uniform"}[type(dist)], key
            assert np.allclose(dist.support(), rng, rtol=1e-12), key


def test_sim2real_plan_draws_every_randomised_key_inside_its_range_and_varies_it():
    s = load_preset("sim2real")
    plan, documented = s.plan(range(200)), _readme_ranges()
    for key in _randomised_keys(s):
        values = plan[_plan_column(key)].dropna()
        drawn, rng = documented[key]
        assert len(values) >= 20 and values.nunique() > 1, key  # drawn for many windows, never constant
        if drawn == "choice":
            assert set(values) == set(rng), key  # every choice drawn in 200 windows
        else:
            lo, hi = rng
            assert values.min() >= lo and values.max() <= hi, key
            assert values.max() - values.min() > 0.5 * (hi - lo), key  # spread over the range
    assert math.isclose((plan.fault == "healthy").mean(), 0.25, abs_tol=0.1)
