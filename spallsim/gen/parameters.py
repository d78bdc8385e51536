"""Defects, operating conditions and the dynamic parameter preset of the bearing model.

The geometry lives in :class:`spallsim.gen.bearing.Bearing`; what the paper does not print (masses,
the shaft support, the resonator's mass, the impact loss) is one documented preset,
:class:`Dynamics`, each value overridable by keyword.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

from spallsim._validate import check_choice, check_positive, check_range


@dataclass(frozen=True)
class OuterRaceDefect:
    """A rectangular outer-race defect with sharp edges (paper eq. 4).

    Parameters
    ----------
    length_mm : float
        Arc length of the defect at the outer-race radius r_o, along the rolling direction [mm];
        the angular span is length / r_o.
    depth_mm : float
        Depth Delta below the raceway surface [mm]; must be smaller than the ball radius.
    angle_deg : float
        Angle of the defect's centre from the load-zone centre [deg], positive in the direction the
        balls roll. 0 is the bottom of the load zone (CWRU's "@6:00").
    """

    length_mm: float
    depth_mm: float
    angle_deg: float = 0.0

    def __post_init__(self):
        check_positive("length_mm", self.length_mm)
        check_positive("depth_mm", self.depth_mm)
        check_range("angle_deg", self.angle_deg, -180.0, 180.0, low_open=False, high_open=False)

    def check_fits(self, bearing) -> None:
        """Refuse a defect the geometry cannot hold: Delta < r_b and a span below 90 deg."""
        check_range("depth_mm", self.depth_mm, 0.0, bearing.ball_diameter_mm / 2)
        check_range("length_mm", self.length_mm, 0.0, 0.25 * math.pi * bearing.r_outer_m * 1e3)


@dataclass(frozen=True)
class Operating:
    """Operating condition: constant shaft speed and radial load.

    Parameters
    ----------
    rpm : float
        Shaft (inner-race) speed [rev/min], outer race stationary.
    load_n : float
        Static radial load W on the shaft, pushing the inner race along -y [N].
    """

    rpm: float
    load_n: float

    def __post_init__(self):
        check_range("rpm", self.rpm, 0.0, 60000.0)
        check_range("load_n", self.load_n, 0.0, 1e6, low_open=False)


@dataclass(frozen=True)
class Dynamics:
    """Lumped dynamic parameters the paper does not print (MODEL.md "Reference cases").

    Parameters
    ----------
    inner_race_mass_kg : float
        Inner race and the shaft mass it carries, m_in [kg].
    shaft_stiffness_n_m, shaft_damping_ns_m : float
        The shaft's support of the inner race besides this bearing, k_s [N/m] and c_s [N s/m].
        It takes part of the load: the balls carry W + m_in g minus k_s |y_in|. c_s is Sawalhi &
        Randall's (2008); k_s is a tenth of their 7.42e7 N/m, so that the balls carry ~90 % of the
        load. With their value the shaft takes over half of 1 kN, the inner race barely follows a
        ball into the defect, and the exit impact of the paper's case 1 moves to 0.57 of the span
        (T_i = 25.7 samples) instead of the paper's half-way (23 samples; 23.8 here).
    resonator_hz, resonator_damping_ratio : float
        The measured high-frequency mode (paper: 30 kHz, 8 %).
    resonator_mass_kg : float
        Its modal mass m_r [kg]; k_r = m_r omega_n^2, c_r = 2 zeta m_r omega_n.
    ball_damping_ns_m : float
        Impact-loss damping [c_rol]_* on a ball's radial motion while it touches a race [N s/m]
        (paper eq. 16); zero in free flight. 10 N s/m is about 1.5 % of critical for a loaded 6205
        ball; larger values hold the ball back after entry and delay case 1's impact (40: 0.55 of
        the span, 100: 0.57).
    gravity_m_s2 : float
        Gravitational acceleration along -y [m/s^2].
    """

    inner_race_mass_kg: float = 1.0
    shaft_stiffness_n_m: float = 7.42e6
    shaft_damping_ns_m: float = 1376.8
    resonator_hz: float = 30e3
    resonator_damping_ratio: float = 0.08
    resonator_mass_kg: float = 0.05
    ball_damping_ns_m: float = 10.0
    gravity_m_s2: float = 9.81

    def __post_init__(self):
        for f in dataclasses.fields(self):
            if f.name == "resonator_damping_ratio":
                check_range(f.name, self.resonator_damping_ratio, 0.0, 1.0, low_open=False)
            elif f.name in ("shaft_damping_ns_m", "ball_damping_ns_m", "gravity_m_s2", "shaft_stiffness_n_m"):
                check_range(f.name, getattr(self, f.name), 0.0, math.inf, low_open=False)
            else:
                check_positive(f.name, getattr(self, f.name))

    @classmethod
    def preset(cls, name: str = "paper", **overrides) -> Dynamics:
        """The named preset with any field overridden; unknown field names are refused."""
        check_choice("dynamics preset", name, PRESETS)
        names = [f.name for f in dataclasses.fields(cls)]
        for key in overrides:
            check_choice("dynamics parameter", key, names)
        return dataclasses.replace(PRESETS[name], **overrides)


PRESETS = {"paper": Dynamics()}
