"""Reading the Case Western Reserve University (CWRU) bearing data: real drive-end recordings.

The files are the Bearing Data Center's original MATLAB files under their original names (see
``shared/data/cwru/README.md``): ``normal_0_97.mat``, ``48k_Drive_End_OR007@6_0_135.mat``, ... Each holds
``X###_DE_time`` (drive-end accelerometer [g]), ``X###_FE_time`` and ``X###RPM``. The labels come from
the file name, the rpm from the file. These recordings are test data, never training data for a model
that claims to be trained on synthetic data only.

Reading a file is :mod:`spallsim.gen.recordings` (generation reads one as a measured background); its names are
importable from here too. This module adds the labelled windows, with the bearing's geometry and fault frequencies.
"""

from __future__ import annotations

import math
import os

import numpy as np
import pandas as pd

from spallsim._validate import check_positive
from spallsim.gen.bearing import Bearing
from spallsim.gen.recordings import (  # noqa: F401  (the file reading, importable from here as before)
    DEFAULT_DIR,
    DEFECT_DEPTH_MM,
    FS_HZ,
    README_RPM,
    parse_name,
    read_cwru_recording,
    read_drive_end,
)

#: The drive-end bearing, SKF 6205-2RS JEM (geometry from spallsim's catalog).
BEARING = "6205"


def read_cwru(path: str | os.PathLike[str], window_s: float | None = None) -> pd.DataFrame:
    """A CWRU file as labelled rows: the whole record, or non-overlapping windows.

    Parameters
    ----------
    path : str or os.PathLike
        The ``.mat`` file, or its bare name in :data:`DEFAULT_DIR`.
    window_s : float, optional
        Window length [s]; the record is cut into floor(N / round(window_s fs)) non-overlapping windows
        from its start (the remainder is dropped). None: one row with the whole record.

    Returns
    -------
    pandas.DataFrame
        One row per window: ``signal`` (drive-end acceleration [g], float32 array), ``window_start_s``,
        ``duration_s``, ``fs_hz``, ``rpm``, ``load_n`` (NaN: 0 HP motor load, the radial load is not
        known), ``motor_load_hp``, the labels of :func:`parse_name` (``fault``, ``defect_length_mm``,
        ``defect_depth_mm``, ``defect_angle_deg``, ``record``), the bearing (``bearing`` = "6205",
        ``n_balls``, ``ball_diameter_mm``, ``pitch_diameter_mm``, ``contact_angle_deg``), its kinematic fault
        frequencies at ``rpm`` (``shaft_hz``, ``bpfo_hz``, ``bpfi_hz``, ``bsf_hz``, ``ftf_hz``) and ``file``.
    """
    p, x, rpm = read_drive_end(path)
    labels = parse_name(p.name)
    fs = labels["fs_hz"]
    if window_s is None:
        n_win, starts = x.size, range(1)
    else:
        n_win = round(check_positive("window_s", window_s) * fs)
        if not 1 <= n_win <= x.size:
            raise ValueError(f"window_s={window_s!r} is out of range; valid range is "
                             f"[{1 / fs:g}, {x.size / fs:g}] s for {p.name}")
        starts = range(0, x.size - n_win + 1, n_win)
    b = Bearing.from_catalog(BEARING)
    ff = b.fault_frequencies(rpm)
    common = dict(
        file=p.name, record=labels["record"], fs_hz=fs, duration_s=n_win / fs, rpm=rpm, load_n=math.nan,
        motor_load_hp=labels["motor_load_hp"], fault=labels["fault"], defect_length_mm=labels["defect_length_mm"],
        defect_depth_mm=labels["defect_depth_mm"], defect_angle_deg=labels["defect_angle_deg"], bearing=BEARING,
        n_balls=b.n_balls, ball_diameter_mm=b.ball_diameter_mm, pitch_diameter_mm=b.pitch_diameter_mm,
        contact_angle_deg=b.contact_angle_deg, shaft_hz=ff.shaft_hz, bpfo_hz=ff.bpfo_hz, bpfi_hz=ff.bpfi_hz,
        bsf_hz=ff.bsf_hz, ftf_hz=ff.ftf_hz,
    )
    rows = [dict(signal=x[s:s + n_win].astype(np.float32), window_start_s=s / fs, **common) for s in starts]
    return pd.DataFrame(rows)
