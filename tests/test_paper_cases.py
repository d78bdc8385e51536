"""The paper's two reference cases (docs/model.md, "Reference cases and the timing rule"): events, forces and eq. 17."""

import numpy as np
import pytest
from conftest import FS, paper_case

from spallsim.models import defect_length_from_events


def _first_full_pass(r):
    ev = r.events.dropna(subset=["t_entry", "t_exit"])
    return ev.iloc[0]


def _window(r, t0, t1):
    t = r.traces["t"]
    return (t >= t0) & (t <= t1)


def test_case1_timing_matches_paper_and_eq17(case1):
    passes = case1.events.dropna(subset=["t_entry", "t_exit"])
    assert len(passes) >= 2
    t_i = (passes["t_exit_impact"] - passes["t_entry"]) * FS
    assert np.all(np.abs(t_i - 23) <= 2), t_i.tolist()  # paper: T_i = 23 samples
    length = defect_length_from_events(passes["t_entry"], passes["t_exit_impact"], case1.case.bearing, 1200)
    assert np.all(np.abs(length - 1.1) <= 0.1), length.tolist()
    # the impact comes about half-way through the defect
    frac = (passes["t_exit_impact"] - passes["t_entry"]) / (passes["t_exit"] - passes["t_entry"])
    assert np.all((frac > 0.45) & (frac < 0.6)), frac.tolist()


def test_case1_ball_never_reaches_bottom_and_destresses_gradually(case1):
    assert case1.events["t_bottom"].isna().all()
    p = _first_full_pass(case1)
    j = int(p["ball"])
    tr = case1.traces
    q_out = tr["q_surface"][j] + tr["q_entry_edge"][j] + tr["q_exit_edge"][j]
    t = tr["t"]
    before = np.interp(p["t_entry"] - 50e-6, t, q_out)
    # gradual: a quarter of the way to lift-off the ball still carries most of its load, the decay is
    # monotone, and it reaches zero only at lift-off (a low-frequency event, not an impulse)
    t_quarter = p["t_entry"] + 0.25 * (p["t_liftoff"] - p["t_entry"])
    assert 0.3 * before < np.interp(t_quarter, t, q_out) < before
    w = _window(case1, p["t_entry"], p["t_liftoff"])
    assert np.all(np.diff(q_out[w]) <= 1e-6 * before)
    assert p["t_liftoff"] - p["t_entry"] > 0.1e-3


def test_case2_lift_off_bottom_strike_inner_race_impact_multiple_exit_impacts(case2):
    p = _first_full_pass(case2)
    j = int(p["ball"])
    tr = case2.traces
    t = tr["t"]
    assert p["t_entry"] < p["t_liftoff"] < p["t_bottom"] < p["t_exit_impact"] < p["t_exit"]
    # after lift-off the ball touches nothing for a while (free flight)
    q_all = tr["q_inner"][j] + tr["q_surface"][j] + tr["q_entry_edge"][j] + tr["q_exit_edge"][j]
    flight = _window(case2, p["t_liftoff"] + 1e-6, p["t_bottom"] - 1e-6)
    assert flight.sum() > 10 and np.all(q_all[flight] == 0)
    # the bottom strike is a short, small pulse (paper: half-sine of relatively low amplitude)
    strike = _window(case2, p["t_bottom"], p["t_bottom"] + 0.2e-3)
    before = np.interp(p["t_entry"] - 50e-6, t, tr["q_inner"][j])
    assert 0 < tr["q_surface"][j][strike].max() < 0.5 * before
    # an inner-race impact after lift-off, before the exit impact
    w = _window(case2, p["t_liftoff"] + 1e-6, p["t_exit_impact"])
    assert tr["q_inner"][j][w].max() > 0
    # several exit-edge contact onsets during the pass
    w = _window(case2, p["t_exit_impact"] - 1e-6, p["t_exit"])
    onsets = np.sum(np.diff((tr["q_exit_edge"][j][w] > 0).astype(int)) == 1)
    assert onsets >= 2


def test_case2_neighbours_take_the_load_and_eq17_is_biased(case2):
    p = _first_full_pass(case2)
    j = int(p["ball"])
    tr = case2.traces
    t = tr["t"]
    n = case2.case.bearing.n_balls
    flight = _window(case2, p["t_liftoff"], p["t_bottom"])
    for k in ((j - 1) % n, (j + 1) % n):
        before = np.interp(p["t_entry"], t, tr["q_inner"][k])
        assert tr["q_inner"][k][flight].max() > 1.05 * before
    length = defect_length_from_events(p["t_entry"], p["t_exit_impact"], case2.case.bearing, 1200)
    assert abs(length - 6.93) / 6.93 > 0.15


def test_narrow_defect_holds_the_ball_on_both_corners():
    r = paper_case(0.3, duration_s=0.02)
    p = _first_full_pass(r)
    j = int(p["ball"])
    both = (r.traces["q_entry_edge"][j] > 0) & (r.traces["q_exit_edge"][j] > 0)
    assert both.any()


def test_defect_below_the_sag_floor_has_no_impact_delay():
    # sag (l/2)^2 / (2 r_b) = 1.3 um for 0.2 mm, far below the ~13 um Hertz deflection: the ball
    # rides edge to edge, the "exit impact" comes right after entry (docs/model.md, "Short defects: the sag floor")
    r = paper_case(0.2, duration_s=0.02, traces=False)
    p = _first_full_pass(r)
    assert p["t_exit_impact"] - p["t_entry"] < 0.2 * (p["t_exit"] - p["t_entry"])
    assert np.isnan(p["t_liftoff"])


@pytest.mark.parametrize("length_mm", [1.1, 6.93])
def test_one_pass_per_ball_passage(length_mm):
    r = paper_case(length_mm)
    b = r.case.bearing
    passes = r.events.dropna(subset=["t_entry"])
    spacing = np.diff(passes["t_entry"].to_numpy())
    assert spacing == pytest.approx(1 / b.fault_frequencies(1200).bpfo_hz, rel=1e-6)
    # successive passes are successive balls, moving against the ball index
    assert np.all(np.diff(passes["ball"].to_numpy()) % b.n_balls == b.n_balls - 1)
