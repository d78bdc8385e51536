"""The bearing model (Moazen-Ahmadi & Howard 2013, as corrected in docs/model.md), its integrator, the sensor
chain and corpus generation, with the corpus folder it writes (schema, atomic writers, folder checks) and the
recordings it can mix in as a measured background."""

from spallsim.gen.bearing import CATALOG, Bearing, FaultFrequencies
from spallsim.gen.corpus import generate, regenerate
from spallsim.gen.parameters import (
    RECTANGULAR,
    BallDefect,
    Dynamics,
    InnerRaceDefect,
    Operating,
    OuterRaceDefect,
    SpeedProfile,
    rounded_profile,
    sloped_profile,
)
from spallsim.gen.problem import BearingProblem
from spallsim.gen.sensor import SensorParams, measure
from spallsim.gen.simulation import Case, ImplausibleRunError, SimulationResult, simulate, simulate_batch
from spallsim.gen.spec import CorpusSpec, load_preset, load_spec

__all__ = [
    "CATALOG", "RECTANGULAR", "BallDefect", "Bearing", "BearingProblem", "Case", "CorpusSpec", "Dynamics",
    "FaultFrequencies", "ImplausibleRunError", "InnerRaceDefect", "Operating", "OuterRaceDefect", "SensorParams",
    "SimulationResult", "SpeedProfile", "generate", "load_preset", "load_spec", "measure", "regenerate",
    "rounded_profile", "simulate", "simulate_batch", "sloped_profile",
]
