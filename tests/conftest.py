"""Shared simulations: the engine is deterministic, so a result computed once serves many tests."""

import functools

import pytest

from spallsim.gen import Bearing, Operating, OuterRaceDefect, simulate

FS = 48000.0


@functools.cache
def paper_case(length_mm: float, duration_s: float = 0.03, traces: bool = True):
    """The paper's bearing (a 6205) at 1200 rpm and 1 kN with a 0.25 mm deep outer-race defect."""
    return simulate(Bearing.from_catalog("6205"), OuterRaceDefect(length_mm, 0.25), Operating(1200, 1000),
                    duration_s, FS, traces=traces)


@pytest.fixture(scope="session")
def case1():
    return paper_case(1.1)


@pytest.fixture(scope="session")
def case2():
    return paper_case(6.93)


@pytest.fixture(scope="session")
def quick_corpus(tmp_path_factory):
    """The ``quick`` preset's corpus (48 windows of 0.25 s, half healthy), generated once per session."""
    from spallsim.gen import generate, load_preset

    out = tmp_path_factory.mktemp("quick") / "corpus"
    generate(load_preset("quick"), out, workers=1, progress=False)
    return out
