"""The Case Western Reserve University (CWRU) bearing data's files: a recording's drive-end signal, its rpm, and
the labels its name gives. Generation mixes one in as a measured background (``--background``);
:func:`spallsim.datasets.read_cwru` cuts them into labelled windows.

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
import scipy.io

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


def read_drive_end(path) -> tuple[Path, np.ndarray, float]:
    """The file (resolved as :func:`read_cwru_recording` does), its drive-end signal [g] and its rpm."""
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


def read_cwru_recording(path: str | os.PathLike[str]) -> tuple[np.ndarray, float, float]:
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
    p, x, rpm = read_drive_end(path)
    return x, parse_name(p.name)["fs_hz"], rpm
