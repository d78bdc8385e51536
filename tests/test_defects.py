"""Inner-race, ball, profiled and multiple defects, and changing speed (issue 5's physics)."""

import numpy as np
import pytest

from spallsim.gen import (
    RECTANGULAR,
    BallDefect,
    Bearing,
    Case,
    InnerRaceDefect,
    Operating,
    OuterRaceDefect,
    SpeedProfile,
    simulate_batch,
    sloped_profile,
)
from spallsim.models.spectra import line_to_background_db, squared_envelope_spectrum

B = Bearing.from_catalog("6205")
OP = Operating(1200, 1000)
FF = B.fault_frequencies(1200)
FS = 96000.0  # the 30 kHz resonance inside the band


def _rel(a, b):
    return float(np.linalg.norm(a - b) / np.linalg.norm(b))


@pytest.fixture(scope="module")
def one_second():
    """1 s of an outer-race, inner-race and ball defect (1 x 0.2 mm) at 1200 rpm and 1 kN."""
    cases = [Case(B, d, OP, ball0_angle_deg=0.0)
             for d in (OuterRaceDefect(1.0, 0.2), InnerRaceDefect(1.0, 0.2), BallDefect(1.0, 0.2))]
    return dict(zip(("outer", "inner", "ball"), simulate_batch(cases, 1.0, FS), strict=True))


def _lines(result, freqs):
    f, s = squared_envelope_spectrum(result.acceleration, FS, band_hz=(20e3, 40e3))
    return [line_to_background_db(f, s, x, 0.6) for x in freqs]


def test_outer_race_envelope_spectrum_peaks_at_bpfo_with_no_shaft_sidebands(one_second):
    bpfo, lower, upper, bpfi = _lines(one_second["outer"], [FF.bpfo_hz, FF.bpfo_hz - FF.shaft_hz,
                                                           FF.bpfo_hz + FF.shaft_hz, FF.bpfi_hz])
    assert bpfo > 15.0
    assert max(lower, upper, bpfi) < 6.0


def test_inner_race_envelope_spectrum_peaks_at_bpfi_with_shaft_sidebands(one_second):
    """The defect turns with the shaft: it passes the load zone once per revolution (amplitude
    modulation at the shaft speed)."""
    bpfi, lower, upper, bpfo = _lines(one_second["inner"], [FF.bpfi_hz, FF.bpfi_hz - FF.shaft_hz,
                                                           FF.bpfi_hz + FF.shaft_hz, FF.bpfo_hz])
    assert bpfi > 15.0
    assert min(lower, upper) > 12.0
    assert bpfo < 6.0


def test_ball_envelope_spectrum_peaks_at_twice_bsf_with_cage_sidebands(one_second):
    """The defect strikes both races once per spin (2 x BSF) and is carried round the load zone by the
    cage (FTF)."""
    two_bsf, lower, upper, bpfo, bpfi = _lines(one_second["ball"], [
        2 * FF.bsf_hz, 2 * FF.bsf_hz - FF.ftf_hz, 2 * FF.bsf_hz + FF.ftf_hz, FF.bpfo_hz, FF.bpfi_hz])
    assert two_bsf > 15.0
    assert min(lower, upper) > 10.0
    assert max(bpfo, bpfi) < 6.0


def test_passes_recur_at_the_kinematic_fault_frequencies(one_second):
    for name, rate, race in (("outer", FF.bpfo_hz, "outer"), ("inner", FF.bpfi_hz, "inner")):
        ev = one_second[name].events
        assert set(ev["race"]) == {race} and set(ev["defect"]) == {0}
        assert 1.0 / np.diff(ev["t_entry"].dropna()).mean() == pytest.approx(rate, rel=1e-4)
    ev = one_second["ball"].events
    assert set(ev["ball"]) == {0}
    entries = ev.dropna(subset=["t_entry"])
    # it strikes the outer and the inner race in turn, each once per spin
    assert (entries["race"].to_numpy()[1:] != entries["race"].to_numpy()[:-1]).all()
    assert 1.0 / np.diff(entries["t_entry"]).mean() == pytest.approx(2 * FF.bsf_hz, rel=1e-4)


def test_every_pass_of_a_long_ball_defect_window_is_recorded():
    """The pass records are sized from each defect's rate: 1.5 s at 1800 rpm hold 2 x BSF x 1.5 s passes."""
    r = simulate_batch([Case(B, BallDefect(1.0, 0.2), Operating(1800, 1000))], 1.5, 48000.0)[0]
    expected = 2 * B.fault_frequencies(1800).bsf_hz * 1.5
    assert abs(len(r.events) - expected) <= 2


def test_inner_race_exit_impacts_happen_in_the_load_zone_only(one_second):
    """With no clearance the loaded arc is the lower half: outside it the balls roll over the defect
    without load, and nothing strikes its exit edge."""
    r = one_second["inner"]
    ev = r.events.dropna(subset=["t_entry", "t_exit"])
    omega_c = B.cage_speed_rad_s(1200)
    spacing = 2 * np.pi / B.n_balls
    t_mid = 0.5 * (ev["t_entry"] + ev["t_exit"])
    angle = np.degrees(np.angle(np.exp(1j * (omega_c * t_mid + spacing * ev["ball"]))))  # from the bottom
    loaded = np.abs(angle) < 60.0
    unloaded = np.abs(angle) > 100.0
    assert loaded.sum() >= 10 and unloaded.sum() >= 10
    assert ev.loc[loaded, "t_exit_impact"].notna().all()
    assert ev.loc[unloaded, "t_exit_impact"].isna().all()


@pytest.fixture(scope="module")
def profiles():
    """A 4 x 0.05 mm outer-race defect, deep enough for the ball to strike its bottom, with four profiles."""
    split = ((0, 0), (0, 0.5), (0, 1), (0.5, 1), (1, 1), (1, 0.5), (1, 0))  # rectangular, more points
    shapes = {"rectangular": RECTANGULAR, "split": split, "steep": sloped_profile(1e-4),
              "sloped": sloped_profile(0.4)}
    cases = [Case(B, OuterRaceDefect(4.0, 0.05, profile=p), OP) for p in shapes.values()]
    return dict(zip(shapes, simulate_batch(cases, 0.05, 48000.0), strict=True))


def test_a_profile_with_vertical_edges_reproduces_the_rectangular_defect(profiles):
    ref = profiles["rectangular"]
    assert ref.events["t_bottom"].notna().any()
    split = profiles["split"]
    assert _rel(split.acceleration, ref.acceleration) < 1e-9
    np.testing.assert_allclose(split.events[["t_entry", "t_bottom", "t_exit_impact"]],
                               ref.events[["t_entry", "t_bottom", "t_exit_impact"]], atol=1e-9)


def test_sloped_edges_converge_to_the_sharp_ones_and_soften_the_impacts(profiles):
    ref = profiles["rectangular"]
    assert _rel(profiles["steep"].acceleration, ref.acceleration) < 0.05
    sloped = profiles["sloped"]
    assert _rel(sloped.acceleration, ref.acceleration) > 0.3
    # the ball rolls down a 0.03 mm/mm slope instead of dropping off a corner and striking one
    assert np.abs(sloped.acceleration).max() < 0.5 * np.abs(ref.acceleration).max()


def test_event_spacing_under_a_ramp_follows_the_instantaneous_cage_speed():
    """600 -> 1800 rpm in 0.5 s: each ball enters the defect when the integrated cage angle has
    turned one ball spacing further."""
    ramp = SpeedProfile.ramp(600, 1800, 0.5)
    r = simulate_batch([Case(B, OuterRaceDefect(1.0, 0.2), Operating(1200, 1000), speed_profile=ramp)],
                       0.5, 48000.0)[0]
    t = r.events["t_entry"].dropna().to_numpy()
    kappa = B.cage_speed_rad_s(1200) / 1200  # cage rad/s per rpm
    theta = kappa * (600 * t + 0.5 * (1200 / 0.5) * t**2)  # integral of the cage speed
    steps = np.diff(theta) / (2 * np.pi / B.n_balls)
    np.testing.assert_allclose(steps, 1.0, atol=2e-4)
    # the spacing itself halves and more as the speed triples
    gaps = np.diff(t)
    assert gaps[0] / gaps[-1] > 2.0


def test_multiple_defects_keep_each_ones_passes():
    outer, inner = OuterRaceDefect(1.0, 0.2), InnerRaceDefect(0.8, 0.15, 90.0)
    cases = [Case(B, d, OP, ball0_angle_deg=-20.0) for d in ((outer, inner), outer, inner)]
    both, alone_o, alone_i = simulate_batch(cases, 0.1, 48000.0)
    for k, alone in enumerate((alone_o, alone_i)):
        mine = both.events[both.events["defect"] == k]
        np.testing.assert_allclose(mine["t_entry"].to_numpy(), alone.events["t_entry"].to_numpy(), atol=1e-6)
    assert _rel(both.acceleration, alone_o.acceleration) > 0.1


@pytest.mark.parametrize("kwargs, message", [
    (dict(defect=(OuterRaceDefect(1.0, 0.2), OuterRaceDefect(1.0, 0.2, 2.0))), "overlaps"),
    (dict(defect=BallDefect(1.0, 0.2, ball=9)), "ball=9"),
    (dict(defect=OuterRaceDefect(1.0, 0.2), speed_profile=(600, 1200)), "speed_profile"),
])
def test_bad_cases_are_refused_in_one_line(kwargs, message):
    with pytest.raises(ValueError, match=message) as err:
        Case(B, operating=OP, **kwargs)
    assert "\n" not in str(err.value)


@pytest.mark.parametrize("profile, message", [
    (((0, 0), (0.5, 1)), "end at"),
    (((0, 0), (0.6, 1), (0.4, 1), (1, 0)), "must lie after"),
    (((0, 0), (0.5, 0.5), (1, 0)), "deepest point"),
    (((0, 0), (0.5, 1.5), (1, 0)), "profile\\[1\\] depth"),
])
def test_bad_profiles_are_refused_naming_the_point(profile, message):
    with pytest.raises(ValueError, match=message):
        OuterRaceDefect(1.0, 0.2, profile=profile)
