"""The Dynamics preset as data: spallsim/gen/parameter_sets/paper.toml gives exactly the values the code held."""

import dataclasses
import math
import tomllib
from pathlib import Path

import pytest

from spallsim.gen import Dynamics
from spallsim.gen import parameters as P

# the values of Dynamics' fields before they moved to paper.toml (spallsim/gen/parameters.py, as literals)
BEFORE = dict(inner_race_mass_kg=1.0, shaft_stiffness_n_m=7.42e6, shaft_damping_ns_m=1376.8, resonator_hz=30e3,
              resonator_damping_ratio=0.08, resonator_mass_kg=0.05, ball_damping_ns_m=10.0, gravity_m_s2=9.81)


def test_every_field_is_the_value_the_code_held_bit_for_bit():
    fields = [f.name for f in dataclasses.fields(Dynamics)]
    assert fields == list(BEFORE)
    for d in (Dynamics(), Dynamics.preset(), Dynamics.preset("paper"), P.PRESETS["paper"]):
        for name, value in BEFORE.items():
            got = getattr(d, name)
            assert type(got) is float and got.hex() == value.hex(), (name, got, value)
    assert Dynamics() == Dynamics.preset("paper") == Dynamics(**BEFORE)
    assert {f.name: f.default for f in dataclasses.fields(Dynamics)} == BEFORE
    assert Dynamics.preset("paper", resonator_hz=2e4).resonator_hz == 2e4


def test_each_value_has_its_unit_and_source():
    table = P.load_parameter_set("paper")
    assert list(table) == list(BEFORE)
    for name, entry in table.items():
        assert set(entry) == set(P.PARAMETER_SET_KEYS) and entry["unit"] and len(entry["source"]) > 8, name
    assert table["resonator_hz"]["unit"] == "Hz" and "Sawalhi" in table["shaft_damping_ns_m"]["source"]
    assert P.parameter_set_names() == sorted(P.PRESETS) and "paper" in P.PRESETS


def test_the_file_is_package_data():
    root = Path(__file__).resolve().parents[1]
    pyproject = tomllib.loads((root / "pyproject.toml").read_text())
    globs = pyproject["tool"]["setuptools"]["package-data"]["spallsim.gen"]
    shipped = {p.relative_to(root / "spallsim" / "gen") for g in globs for p in (root / "spallsim" / "gen").glob(g)}
    assert Path("parameter_sets/paper.toml") in shipped


def test_a_malformed_set_is_refused_in_one_line(tmp_path, monkeypatch):
    good = (P._parameter_sets_dir() / "paper.toml").read_text()
    (tmp_path / "paper.toml").write_text(good)
    (tmp_path / "nounit.toml").write_text(good.replace('unit = "Hz"\n', ""))
    (tmp_path / "short.toml").write_text(good.split("[gravity_m_s2]")[0])
    (tmp_path / "text.toml").write_text(good.replace("value = 0.05", 'value = "0.05"'))
    monkeypatch.setattr(P, "_parameter_sets_dir", lambda: tmp_path)
    assert P.load_parameter_set("paper")["gravity_m_s2"]["value"] == 9.81
    for name, match in (("nounit", r"\[resonator_hz\] must hold exactly value"),
                        ("short", r"fields missing \['gravity_m_s2'\]"),
                        ("text", r"\[resonator_mass_kg\] must hold exactly value \(a number\)")):
        with pytest.raises(ValueError, match=match) as e:
            P.load_parameter_set(name)
        assert "\n" not in str(e.value) and f"{name}.toml" in str(e.value)
    with pytest.raises(ValueError, match="dynamics preset"):
        P.load_parameter_set("papper")
    with pytest.raises(ValueError, match="dynamics preset"):
        Dynamics.preset("papper")
    assert math.isfinite(Dynamics().resonator_hz)
