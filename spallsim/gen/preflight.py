"""What :func:`spallsim.gen.generate` checks before it creates a folder or simulates a sample.

A spec is valid on its own (:class:`spallsim.gen.spec.CorpusSpec` refuses every bad field, sensor ranges
included); what depends on the run is checked here: the output folder can be written, the scheduler is one
generation can use, the background recording is readable and long enough for a window and is actually used, and
the shards being simulated at once fit in memory. Each refusal is one line naming the argument, its value and
what is valid, so that a corpus is never left half-written by an input known to fail.
"""

from __future__ import annotations

import difflib
import importlib.util
import math
import numbers
import re

import numpy as np

from spallsim._threads import default_workers
from spallsim._validate import check_memory, check_output_folder
from spallsim.gen import sensor
from spallsim.gen.simulation import memory_bytes

#: Schedulers by name; anything else must be a Dask scheduler's address.
SCHEDULERS = ("local", "dask")
#: A Dask scheduler address: an optional protocol, a host name or [IPv6] address, and a port.
_ADDRESS = re.compile(r"(?:(?:tcp|tls|ucx|ws|wss)://)?(?:\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9_.-]+):(\d{1,5})")


def check_generation(spec, out_dir, *, workers=None, scheduler: str = "local", background_path=None) -> None:
    """Refuse, before any work, generation inputs that would fail (or silently mislabel) a run.

    Parameters
    ----------
    spec : spallsim.gen.spec.CorpusSpec
    out_dir : str or os.PathLike
        The output folder; it or its nearest existing parent must be a writable folder.
    workers : int, optional
        Parallel workers (>= 1); with a local scheduler or cluster their shards must fit in memory together.
    scheduler : str
        ``local``, ``dask`` or a scheduler address such as ``tcp://host:8786`` or ``host:8786``.
    background_path : str or os.PathLike, optional
        A readable CWRU ``.mat`` recording long enough for one window, given exactly when the spec's
        ``background_gain`` can be > 0.

    Raises
    ------
    ValueError
        One line naming the bad argument, its value and the valid range.
    """
    if workers is not None and not (isinstance(workers, numbers.Integral) and workers >= 1):
        raise ValueError(f"workers={workers!r} is out of range; valid range is integers >= 1")
    check_scheduler(scheduler)
    check_background(spec, background_path)
    if "://" not in str(out_dir):  # a cluster's shared store is the cluster's to check
        check_output_folder("out", out_dir)
    if scheduler in SCHEDULERS:  # a remote cluster's memory is not this machine's
        _check_shard_memory(spec, workers)


def check_scheduler(scheduler) -> str:
    """``scheduler`` if it is ``local``, ``dask`` or a Dask address (and Dask is installed where needed)."""
    if scheduler in SCHEDULERS:
        name = scheduler
    else:
        m = _ADDRESS.fullmatch(str(scheduler))
        if m is None or not 1 <= int(m.group(1)) <= 65535:
            close = difflib.get_close_matches(str(scheduler), SCHEDULERS, n=1, cutoff=0.3)
            hint = f"; did you mean {close[0]!r}?" if close else ""
            raise ValueError(f"scheduler={scheduler!r} is unknown; valid values are 'local', 'dask' or a Dask "
                             f"scheduler's address, tcp://host:port or host:port (port 1-65535){hint}")
        name = "an address"
    if name != "local" and importlib.util.find_spec("distributed") is None:
        raise ValueError(f"scheduler={scheduler!r} needs Dask: pip install 'spallsim[dist]' (or use local)")
    return scheduler


def check_background(spec, background_path) -> None:
    """Refuse a background recording that cannot be used, and one given or missing against the spec."""
    gain = spec.sensor.get("background_gain")
    mixed = gain is not None and gain.support()[1] > 0
    if background_path is None:
        if mixed:
            raise ValueError(f"sensor.background_gain reaches {gain.support()[1]:g} but no background recording is "
                             "given; pass background_path (--background healthy.mat) or keep background_gain = 0")
        return
    label = f"background={str(background_path)!r}"
    if not mixed:  # the card would call the corpus not synthetic only, with nothing of the recording in it
        raise ValueError(f"{label} is given but sensor.background_gain is 0 for every sample, so it would never be "
                         "added; give background_gain > 0 in the spec's [sensor] table or drop the background")
    from spallsim.gen.recordings import read_cwru_recording

    try:
        recording, fs_in, _ = read_cwru_recording(background_path)
        # one window's segment, as each worker will cut them: a short or non-finite recording fails here
        n = round(spec.window.duration_s * spec.window.fs_hz)
        sensor.background_segment(recording, fs_in, spec.window.fs_hz, n, np.random.default_rng(0))
    except (OSError, ValueError) as exc:
        raise ValueError(f"{label} is not a usable background recording: {_first_line(exc)}") from None


def _check_shard_memory(spec, workers) -> None:
    """The shards simulated at once (one per worker) must fit in the memory available."""
    shard = min(spec.shard_size, spec.n_samples)
    at_once = min(workers or default_workers(), math.ceil(spec.n_samples / shard))
    n_balls = max(spec.bearings.bearing(name).n_balls for name in spec.bearings.names)
    varying = spec.operating.speed_profile.possible() != {"constant"}
    need = at_once * memory_bytes(shard, spec.window.duration_s, spec.window.fs_hz, n_balls=n_balls,
                                  speed_profile=varying)
    check_memory(f"generating {at_once} shard(s) of shard_size={shard} windows of window.duration_s="
                 f"{spec.window.duration_s:g} at window.fs_hz={spec.window.fs_hz:g} at once", need,
                 "lower shard_size, the workers, the window's duration or its rate")


def _first_line(exc: BaseException) -> str:
    lines = str(exc).strip().splitlines()
    return lines[0] if lines else type(exc).__name__
