"""Reading the CWRU drive-end recordings: sizes, labels, the 174 quirk and the published BPFO line."""

import numpy as np
import pytest
import scipy.io
from scipy import signal

from spallsim.datasets.cwru import DEFAULT_DIR, parse_name, read_cwru, read_cwru_recording

pytestmark = pytest.mark.skipif(not (DEFAULT_DIR / "normal_0_97.mat").is_file(),
                                reason=f"CWRU files not in {DEFAULT_DIR}")

OR021 = "48k_Drive_End_OR021@6_0_238.mat"


def test_record_97_is_healthy_at_48_khz_with_its_full_length():
    df = read_cwru("normal_0_97.mat")
    assert len(df) == 1
    r = df.iloc[0]
    assert r.fault == "healthy" and r.record == 97 and r.fs_hz == 48000.0 and r.rpm == 1796
    assert r.signal.dtype == np.float32 and r.signal.size == 243938
    assert np.isnan(r.defect_length_mm) and np.isnan(r.defect_depth_mm) and np.isnan(r.load_n)
    assert r.bearing == "6205" and r.n_balls == 9 and r.ball_diameter_mm == 7.94 and r.pitch_diameter_mm == 39.04
    assert r.shaft_hz == pytest.approx(1796 / 60)
    assert r.bpfo_hz / r.shaft_hz == pytest.approx(3.5848, abs=2e-4)
    assert r.bpfi_hz / r.shaft_hz == pytest.approx(5.4152, abs=2e-4)
    assert r.window_start_s == 0.0 and r.duration_s == pytest.approx(243938 / 48000)


def test_record_174_is_read_despite_its_x173_variable_names():
    r = read_cwru(DEFAULT_DIR / "48k_Drive_End_IR014_0_174.mat").iloc[0]
    assert r.record == 174 and r.fault == "inner_race" and r.signal.size == 63788
    assert r.defect_length_mm == pytest.approx(0.3556) and r.defect_depth_mm == pytest.approx(0.2794)
    assert np.isnan(r.defect_angle_deg)  # an inner-race defect turns with the shaft


def test_windows_are_non_overlapping_slices_of_the_record():
    whole = read_cwru("48k_Drive_End_B007_0_122.mat").iloc[0].signal
    df = read_cwru("48k_Drive_End_B007_0_122.mat", window_s=0.1)
    assert len(df) == 244739 // 4800
    assert {s.size for s in df.signal} == {4800}
    np.testing.assert_allclose(df.window_start_s.to_numpy(), 0.1 * np.arange(len(df)))
    np.testing.assert_array_equal(df.signal.iloc[3], whole[3 * 4800:4 * 4800])
    assert set(df.fault) == {"ball"} and df.duration_s.iloc[0] == pytest.approx(0.1)


def test_outer_race_labels_and_the_recording_reader():
    labels = parse_name(OR021)
    assert labels["fault"] == "outer_race" and labels["record"] == 238
    assert labels["defect_length_mm"] == pytest.approx(0.5334) and labels["defect_angle_deg"] == 0.0
    x, fs, rpm = read_cwru_recording(DEFAULT_DIR / "normal_0_97.mat")
    assert x.dtype == np.float64 and x.size == 243938 and fs == 48000.0 and rpm == 1796.0


def test_squared_envelope_spectrum_of_238_peaks_at_bpfo():
    # Smith & Randall's benchmark recipe: cepstral pre-whitening (|X| set to 1, which removes the shaft
    # harmonics that otherwise give the strongest envelope line, 1x, in this band), band-pass 2-6 kHz,
    # squared Hilbert envelope.
    r = read_cwru(OR021).iloc[0]
    x = r.signal.astype(np.float64)
    spectrum = np.fft.rfft(x)
    whitened = np.fft.irfft(spectrum / np.maximum(np.abs(spectrum), 1e-12), x.size)
    band = signal.sosfiltfilt(signal.butter(4, (2000, 6000), "bandpass", fs=r.fs_hz, output="sos"), whitened)
    envelope = np.abs(signal.hilbert(band)) ** 2
    f, p = signal.welch(envelope - envelope.mean(), r.fs_hz, nperseg=2**16)  # 0.73 Hz bins
    m = (f > 20) & (f < 300)
    peak_hz = f[m][np.argmax(p[m])]
    assert peak_hz == pytest.approx(3.5848 * r.shaft_hz, rel=0.02)
    assert peak_hz == pytest.approx(r.bpfo_hz, rel=0.02)


def test_missing_file_and_file_without_drive_end_signal_give_one_line_errors(tmp_path):
    with pytest.raises(FileNotFoundError, match="not found") as err:
        read_cwru(tmp_path / "normal_0_98.mat")
    assert "\n" not in str(err.value)
    bad = tmp_path / "normal_0_97.mat"
    scipy.io.savemat(bad, {"X097_FE_time": np.zeros((10, 1)), "X097RPM": np.array([[1796]])})
    with pytest.raises(ValueError, match="_DE_time") as err:
        read_cwru(bad)
    assert "\n" not in str(err.value)
    with pytest.raises(ValueError, match="not a CWRU file name"):
        parse_name("vibration.mat")
    with pytest.raises(ValueError, match="window_s"):
        read_cwru("normal_0_97.mat", window_s=100.0)
