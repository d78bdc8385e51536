"""Reading the Case Western Reserve University (CWRU) bearing data: real drive-end recordings.

The files are the Bearing Data Center's original MATLAB files under their original names (see
``shared/data/cwru/README.md``): ``normal_0_97.mat``, ``48k_Drive_End_OR007@6_0_135.mat``, ... Each holds
``X###_DE_time`` (drive-end accelerometer [g]), ``X###_FE_time`` and ``X###RPM``. The labels come from
the file name, the rpm from the file. These recordings are test data, never training data for a model
that claims to be trained on synthetic data only.
"""

from __future__ import annotations

import math
import os
import re
from pathlib import Path

import numpy as np
import pandas as pd
import scipy.io

from spallsim._validate import check_positive
from spallsim.gen.bearing import Bearing

#: Where bare file names are looked up: ``$SPALLSIM_CWRU_DIR``, else ``shared/data/cwru`` next to the repository.
DEFAULT_DIR = Path(os.environ.get("SPALLSIM_CWRU_DIR",
                                  Path(__file__).resolve().parents[3] / "shared" / "data" / "cwru"))
#: Sampling rate of every file here, the normal baseline included (many papers wrongly use 12 kHz for 97).
FS_HZ = 48000.0
#: Depth of every CWRU fault: single EDM pits 0.011" deep [mm].
DEFECT_DEPTH_MM = round(0.011 * 25.4, 6)
#: rpm of each record as the data README lists it, for a file without its ``X###RPM`` variable.
README_RPM = {97: 1796, 135: 1796, 201: 1796, 238: 1796, 109: 1796, 174: 1796, 213: 1796, 122: 1796,
              189: 1797, 226: 1797}
#: The drive-end bearing, SKF 6205-2RS JEM (geometry from spallsim's catalog).
BEARING = "6205"

_FAULTS = {"OR": "outer_race", "IR": "inner_race", "B": "ball"}
# normal_<hp>_<record>.mat | [<rate>k_][Drive_End_]<OR|IR|B><size in mils>[@<clock>]_<hp>_<record>.mat
_NAME = re.compile(
    r"^(?:normal_(?P<hp_n>\d+)_(?P<rec_n>\d+)"
    r"|(?:(?P<khz>\d+)k_)?(?:Drive_End_)?(?P<kind>OR|IR|B)(?P<mils>\d{3})(?:@(?P<clock>\d+))?_(?P<hp>\d+)_(?P<rec>\d+))"
    r"\.mat$", re.IGNORECASE)


def _resolve(path) -> Path:
    """``path`` itself if it exists, else a bare file name looked up in :data:`DEFAULT_DIR`."""
    p = Path(path)
    if p.is_file():
        return p
    if p.parent == Path(".") and (DEFAULT_DIR / p.name).is_file():
        return DEFAULT_DIR / p.name
    raise FileNotFoundError(f"CWRU file {str(path)!r} not found (nor in {DEFAULT_DIR})")


def parse_name(name: str) -> dict:
    """Labels from a CWRU file name.

    Parameters
    ----------
    name : str
        File name, e.g. ``48k_Drive_End_OR021@6_0_238.mat`` or ``normal_0_97.mat``.

    Returns
    -------
    dict
        ``record`` (int), ``fault`` (``healthy``, ``outer_race``, ``inner_race``, ``ball``),
        ``defect_length_mm`` (the pit's diameter, 0.007" = 0.178 mm etc.; NaN if healthy),
        ``defect_depth_mm`` (0.279 mm for faults, NaN if healthy), ``defect_angle_deg`` (outer race: clock
        position from the load-zone centre, @6 = 0, @3 = 90, @9 = -90, @12 = 180; NaN for healthy, inner race and
        ball faults, which rotate), ``motor_load_hp`` and ``fs_hz``.

    Notes
    -----
    The sign of @3 (90) is a convention: CWRU's drawings do not say which way the shaft turns.
    """
    m = _NAME.match(Path(name).name)
    if m is None:
        raise ValueError(f"{name!r} is not a CWRU file name (normal_<hp>_<rec>.mat or "
                         "48k_Drive_End_<OR|IR|B><mils>[@<clock>]_<hp>_<rec>.mat)")
    if m["rec_n"] is not None:
        return dict(record=int(m["rec_n"]), fault="healthy", defect_length_mm=math.nan, defect_depth_mm=math.nan,
                    defect_angle_deg=math.nan, motor_load_hp=float(m["hp_n"]), fs_hz=FS_HZ)
    kind = m["kind"].upper()
    angle = math.nan
    if kind == "OR":
        clock = float(m["clock"]) if m["clock"] else 6.0
        angle = ((6.0 - clock) * 30.0 + 180.0) % 360.0 - 180.0  # 30 deg per clock hour, 6:00 -> 0
        angle = 180.0 if angle == -180.0 else angle
    return dict(record=int(m["rec"]), fault=_FAULTS[kind], defect_length_mm=round(int(m["mils"]) * 0.0254, 6),
                defect_depth_mm=DEFECT_DEPTH_MM, defect_angle_deg=angle, motor_load_hp=float(m["hp"]),
                fs_hz=1000.0 * float(m["khz"]) if m["khz"] else FS_HZ)


def _load(path) -> tuple[Path, np.ndarray, float]:
    """The file, its drive-end signal [g] and its rpm."""
    p = _resolve(path)
    try:
        data = scipy.io.loadmat(p)
    except Exception as err:  # scipy raises several types for a corrupt or non-MAT file
        raise ValueError(f"{p} is not a readable MATLAB file: {err}") from None
    de = sorted(k for k in data if k.endswith("_DE_time"))
    if not de:
        raise ValueError(f"{p.name} has no drive-end variable (*_DE_time); it holds "
                         f"{', '.join(k for k in data if not k.startswith('__')) or 'nothing'}")
    # Read by suffix, never by the record number: ..._174.mat holds X173_* variables.
    x = np.asarray(data[de[0]], dtype=np.float64).ravel()
    rpm_keys = sorted(k for k in data if k.endswith("RPM"))
    if rpm_keys:
        rpm = float(np.asarray(data[rpm_keys[0]]).ravel()[0])
    else:
        record = parse_name(p.name)["record"]
        if record not in README_RPM:
            raise ValueError(f"{p.name} has no X###RPM variable and record {record} is not in the README table")
        rpm = float(README_RPM[record])
    return p, x, rpm


def read_cwru_recording(path) -> tuple[np.ndarray, float, float]:
    """A CWRU file's drive-end signal, for use as a measured background.

    Parameters
    ----------
    path : str or os.PathLike
        The ``.mat`` file, or its bare name in :data:`DEFAULT_DIR`.

    Returns
    -------
    signal_g : numpy.ndarray
        Drive-end acceleration [g], float64.
    fs_hz : float
        Sampling rate [Hz] (48000 for every file here).
    rpm : float
        Shaft speed [rev/min] from the file's ``X###RPM`` (the README table if absent).
    """
    p, x, rpm = _load(path)
    return x, parse_name(p.name)["fs_hz"], rpm


def read_cwru(path, window_s: float | None = None) -> pd.DataFrame:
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
    p, x, rpm = _load(path)
    labels = parse_name(p.name)
    fs = labels["fs_hz"]
    if window_s is None:
        n_win, starts = x.size, [0]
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
