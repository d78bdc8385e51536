"""Shared simulations: the engine is deterministic, so a result computed once serves many tests."""

import functools

import numpy as np
import pytest

from spallsim.gen import Bearing, Operating, OuterRaceDefect, simulate

FS = 48000.0

#: Modules whose results depend on how the CPU rounds (the engine's integration, libm, numpy's and torch's SIMD
#: kernels) and are compared against stored, published or tolerance-bound numbers. CI runs them a second time
#: as an older x86-64 CPU would (`make test-cpu-sensitive CPU=generic`).
CPU_SENSITIVE = {"test_batch", "test_bench", "test_cnn", "test_convergence", "test_corpus", "test_defects",
                 "test_envelope", "test_paper_cases", "test_reproducibility", "test_statics", "test_timing"}


def pytest_collection_modifyitems(items):
    for item in items:
        if item.module.__name__.rsplit(".", 1)[-1] in CPU_SENSITIVE:
            item.add_marker(pytest.mark.cpu_sensitive)


@functools.cache
def paper_case(length_mm: float, duration_s: float = 0.03, traces: bool = True):
    """The paper's bearing (a 6205) at 1200 rpm and 1 kN with a 0.25 mm deep outer-race defect."""
    return simulate(Bearing.from_catalog("6205"), OuterRaceDefect(length_mm, 0.25), Operating(1200, 1000),
                    duration_s, FS, traces=traces)


def exit_edge_peaks(result):
    """Per pass with an exit impact: (ball, exit-impact time [s], peak exit-edge force [N] from 0.1 ms before it to
    0.3 ms after it) of a result with traces."""
    t, q = result.traces["t"], result.traces["q_exit_edge"]
    rows = []
    for _, e in result.events.dropna(subset=["t_exit_impact"]).iterrows():
        j, t0 = int(e["ball"]), e["t_exit_impact"]
        rows.append((j, t0, q[j, (t > t0 - 1e-4) & (t < t0 + 3e-4)].max()))
    balls, times, peaks = (np.array(c) for c in zip(*rows, strict=True)) if rows else (np.array([]),) * 3
    return balls.astype(int), times, peaks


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
