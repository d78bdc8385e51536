"""The bearing model (Moazen-Ahmadi & Howard 2013, as corrected in MODEL.md) and its integrator."""

from spallsim.gen.bearing import CATALOG, Bearing, FaultFrequencies
from spallsim.gen.parameters import Dynamics, Operating, OuterRaceDefect
from spallsim.gen.simulation import Case, SimulationResult, simulate, simulate_batch

__all__ = [
    "CATALOG", "Bearing", "Case", "Dynamics", "FaultFrequencies", "Operating", "OuterRaceDefect",
    "SimulationResult", "simulate", "simulate_batch",
]
