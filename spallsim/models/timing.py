"""The entry/exit timing rule for defect length (Sawalhi & Randall 2011; paper eq. 17)."""

from __future__ import annotations

import math

import numpy as np

from spallsim._validate import check_positive


def eq17_length_mm(t_i_samples, rpm, pitch_diameter_mm, ball_diameter_mm, fs_hz):
    """Defect length from the entry-to-impact time, paper eq. 17 [mm].

    Parameters
    ----------
    t_i_samples : float or array_like
        Time from the entry event (start of the low-frequency de-stressing) to the exit impact,
        in samples at ``fs_hz``.
    rpm : float
        Shaft speed [rev/min]; f_r = rpm / 60 [Hz].
    pitch_diameter_mm, ball_diameter_mm : float
        D_p and D_b [mm].
    fs_hz : float
        Sampling rate [Hz].

    Returns
    -------
    float or ndarray
        l [mm].

    Notes
    -----
    l = T_i pi f_r (D_p^2 - D_b^2) / (D_p f_s). The contact point moves over the outer race at
    v = pi f_r (D_p^2 - D_b^2) / (2 D_p) (MODEL.md), so l = 2 v T: the rule assumes the impact
    comes when the ball centre is half-way through the defect.
    """
    fr = check_positive("rpm", rpm) / 60.0
    dp = check_positive("pitch_diameter_mm", pitch_diameter_mm)
    db = check_positive("ball_diameter_mm", ball_diameter_mm)
    return np.asarray(t_i_samples) * math.pi * fr * (dp * dp - db * db) / (dp * check_positive("fs_hz", fs_hz))


def defect_length_from_events(t_entry, t_exit_impact, bearing, rpm):
    """Eq. 17 applied to ground-truth event times [mm].

    Parameters
    ----------
    t_entry, t_exit_impact : float or array_like
        Entry and first exit-edge contact times of a ball pass [s] (``SimulationResult.events``).
    bearing : spallsim.gen.Bearing
    rpm : float
        Shaft speed [rev/min].

    Returns
    -------
    float or ndarray
        Eq. 17's length [mm]; NaN where an event is missing.
    """
    dt = np.asarray(t_exit_impact, dtype=float) - np.asarray(t_entry, dtype=float)
    return eq17_length_mm(dt, rpm, bearing.pitch_diameter_mm, bearing.ball_diameter_mm, 1.0)
