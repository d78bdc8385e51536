"""The timing rule (paper eq. 17): defect length from the entry-to-impact time, assuming the exit impact comes when
the ball centre is half-way through the defect (docs/model.md, "The timing rule (eq. 17)"); its correction by the
engine's impact position is :func:`spallsim.models.timing.corrected_length_mm`."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import numpy.typing as npt

from spallsim._validate import check_positive
from spallsim.gen import Bearing


def contact_speed_m_s(rpm, pitch_diameter_mm, ball_diameter_mm):
    """Speed of the ball's contact point over the outer race, v = pi f_r (D_p^2 - D_b^2) / (2 D_p) [m/s].

    Parameters
    ----------
    rpm : float or array_like
        Shaft speed [rev/min]; f_r = rpm / 60 [Hz]. With a slipping cage use the effective speed, 60 x the
        measured pass rate over the BPFO order.
    pitch_diameter_mm, ball_diameter_mm : float
        D_p and D_b [mm].

    Returns
    -------
    float or ndarray
        v [m/s] (docs/model.md, "The timing rule (eq. 17)"): the cage speed times r_o, zero contact angle.
    """
    dp, db = pitch_diameter_mm, ball_diameter_mm
    return np.asarray(rpm, dtype=float) / 60.0 * math.pi * (dp * dp - db * db) / (2.0 * dp) * 1e-3


def eq17_length_mm(t_i_samples: npt.ArrayLike, rpm: float, pitch_diameter_mm: float, ball_diameter_mm: float,
                   fs_hz: float) -> Any:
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
    v = pi f_r (D_p^2 - D_b^2) / (2 D_p) (docs/model.md, "The timing rule (eq. 17)"), so l = 2 v T: the rule
    assumes the impact comes when the ball centre is half-way through the defect.
    """
    fr = check_positive("rpm", rpm) / 60.0
    dp = check_positive("pitch_diameter_mm", pitch_diameter_mm)
    db = check_positive("ball_diameter_mm", ball_diameter_mm)
    return np.asarray(t_i_samples) * math.pi * fr * (dp * dp - db * db) / (dp * check_positive("fs_hz", fs_hz))


def defect_length_from_events(t_entry: npt.ArrayLike, t_exit_impact: npt.ArrayLike, bearing: Bearing,
                              rpm: float) -> Any:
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
