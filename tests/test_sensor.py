"""The sensor chain against analytic responses, spectra and its own definitions."""

import dataclasses
import math

import numpy as np
import pytest
from scipy import signal

from spallsim.gen import sensor
from spallsim.gen.sensor import SensorParams

FS = 48000.0


def _tone_amplitude(y, fs, f):
    """Least-squares amplitude of a tone at f in y (any phase)."""
    t = np.arange(y.size) / fs
    basis = np.column_stack([np.sin(2 * np.pi * f * t), np.cos(2 * np.pi * f * t), np.ones_like(t)])
    coef, *_ = np.linalg.lstsq(basis, y, rcond=None)
    return math.hypot(coef[0], coef[1])


def _mode_gain(f, f_n, zeta, g):
    r = f / f_n
    return g / math.sqrt((1 - r * r) ** 2 + (2 * zeta * r) ** 2)


def test_path_mode_matches_analytic_gain_at_below_and_above_resonance():
    f_n, zeta, g = 4000.0, 0.05, 0.3
    t = np.arange(24000) / FS
    for f in (200.0, 3600.0, f_n, 4400.0, 8000.0):
        y = sensor.transmission_path(np.sin(2 * np.pi * f * t), FS, [(f_n, zeta, g)])
        assert _tone_amplitude(y[4000:-4000], FS, f) == pytest.approx(_mode_gain(f, f_n, zeta, g), rel=2e-3)
    # the resonance amplifies 1/(2 zeta) = 10 times over the low-frequency gain
    low = _tone_amplitude(sensor.transmission_path(np.sin(2 * np.pi * 200 * t), FS, [(f_n, zeta, g)]), FS, 200)
    peak = _tone_amplitude(sensor.transmission_path(np.sin(2 * np.pi * f_n * t), FS, [(f_n, zeta, g)])[4000:],
                           FS, f_n)
    assert peak / low == pytest.approx(1 / (2 * zeta), rel=5e-3)


def test_path_modes_act_in_parallel_and_zero_gain_modes_are_skipped():
    x = np.random.default_rng(1).standard_normal(4800)
    a = sensor.transmission_path(x, FS, [(3000, 0.05, 0.2)])
    b = sensor.transmission_path(x, FS, [(9000, 0.1, 0.5)])
    both = sensor.transmission_path(x, FS, [(3000, 0.05, 0.2), (9000, 0.1, 0.5), (5000, 0.05, 0.0)])
    np.testing.assert_allclose(both, a + b, atol=1e-12)


def test_accelerometer_removes_dc_and_low_tones_and_shows_its_mount_resonance_skirt():
    t = np.arange(96000) / FS  # 2 s
    g0 = 9.80665
    x = 5.0 + 2.0 * np.sin(2 * np.pi * 1.0 * t) + g0 * np.sin(2 * np.pi * 1000 * t)
    y = sensor.accelerometer(x, FS, resonance_hz=28000, damping=0.03, highpass_hz=10.0)
    assert abs(y.mean()) < 1e-3  # 5 m/s^2 = 0.51 g of DC, gone from the first sample on
    assert abs(y[:100]).max() < 1.1  # no start transient beyond the 1 g tone
    assert _tone_amplitude(y, FS, 1.0) < 0.012 * 2.0 / g0  # 1 Hz under a 10 Hz 2nd-order corner: (1/10)^2
    assert _tone_amplitude(y, FS, 1000.0) == pytest.approx(_mode_gain(1000, 28000, 0.03, 1.0), rel=2e-3)
    # the 28 kHz mount resonance lies above Nyquist: only its rising skirt is in band (no folded peak)
    for f in (16000.0, 20000.0):
        z = sensor.accelerometer(g0 * np.sin(2 * np.pi * f * t[:24000]), FS, 28000, 0.03, 10.0)
        assert _tone_amplitude(z[2000:-2000], FS, f) == pytest.approx(_mode_gain(f, 28000, 0.03, 1.0), rel=3e-3)


def test_add_noise_at_snr_hits_the_requested_snr_and_uses_the_reference_floor():
    rng = np.random.default_rng(2)
    s = 0.8 * np.sin(2 * np.pi * 1234 * np.arange(2**17) / FS)
    for snr in (-5.0, 10.0, 30.0):
        noisy, noise_rms = sensor.add_noise_at_snr(s, snr, 0.5, rng)
        noise = noisy - s
        assert 10 * np.log10(np.mean(s**2) / np.mean(noise**2)) == pytest.approx(snr, abs=0.2)
        assert np.sqrt(np.mean(noise**2)) == pytest.approx(noise_rms, rel=1e-9)
    # a tiny (healthy) signal gets the noise of a reference_rms signal: P_s = max(mean s^2, ref^2)
    _, noise_rms = sensor.add_noise_at_snr(1e-4 * s, 20.0, 0.5, rng, reference_rms=0.5)
    assert noise_rms == pytest.approx(0.05, rel=1e-9)
    _, noise_rms = sensor.add_noise_at_snr(s, 20.0, 0.5, rng, reference_rms=0.01)  # floor below the signal
    assert noise_rms == pytest.approx(0.1 * 0.8 / math.sqrt(2), rel=1e-3)
    with pytest.raises(ValueError, match="all zeros"):
        sensor.add_noise_at_snr(np.zeros(100), 20.0, 0.5, rng)


def test_structure_borne_noise_takes_the_paths_shape_and_its_share_of_the_power():
    """With a share f through one path mode (f_n, zeta), the noise PSD is (1 - f) + f c |H|^2 (unit-power
    white noise through the path, c = 1 / mean |H|^2): near the mode against far below it; the SNR still holds."""
    rng = np.random.default_rng(7)
    s = 0.5 * np.sin(2 * np.pi * 1234 * np.arange(2**18) / FS)
    f_n, zeta = 6000.0, 0.05

    def path(u):
        return sensor.transmission_path(u, FS, [(f_n, zeta, 1.0)])

    gain = lambda f: 1.0 / ((1 - (f / f_n) ** 2) ** 2 + (2 * zeta * f / f_n) ** 2)  # noqa: E731
    freqs = np.fft.rfftfreq(2**18, 1 / FS)
    c = 1.0 / np.mean(gain(freqs))  # white noise through the path, rescaled to unit power: PSD c |H|^2
    for share in (1.0, 0.5):
        noisy, noise_rms = sensor.add_noise_at_snr(s, 10.0, 0.0, rng, structural_fraction=share, structure=path)
        noise = noisy - s
        assert 10 * np.log10(np.mean(s**2) / np.mean(noise**2)) == pytest.approx(10.0, abs=1e-6)
        f, p = signal.welch(noise, FS, nperseg=4096)
        near, below = abs(f - f_n) < 150, (f > 300) & (f < 1000)
        model = 1 - share + share * c * gain(f)
        ratio = np.mean(p[near]) / np.mean(p[below])
        assert 10 * np.log10(ratio) == pytest.approx(10 * np.log10(np.mean(model[near]) / np.mean(model[below])),
                                                     abs=0.5)
    with pytest.raises(ValueError, match="structural_fraction=0.5 needs structure"):
        sensor.add_noise_at_snr(s, 10.0, 0.0, rng, structural_fraction=0.5)


def _loglog_slope(x, f_lo=100.0, f_hi=10000.0):
    f, p = signal.welch(x, FS, nperseg=8192)
    m = (f >= f_lo) & (f <= f_hi)
    return np.polyfit(np.log10(f[m]), np.log10(p[m]), 1)[0]


def test_pink_noise_has_a_1_over_f_psd_and_white_noise_a_flat_one():
    rng = np.random.default_rng(3)
    pink, white = sensor.pink_noise(2**18, rng), sensor.white_noise(2**18, rng)
    for x in (pink, white):
        assert abs(x.mean()) < 1e-12 and np.sqrt(np.mean(x**2)) == pytest.approx(1.0, rel=1e-12)
    assert _loglog_slope(pink) == pytest.approx(-1.0, abs=0.15)  # -10 dB per decade
    assert _loglog_slope(white) == pytest.approx(0.0, abs=0.1)


def test_impulsive_noise_is_poisson_in_time_with_the_given_peak_and_decay():
    rng = np.random.default_rng(4)
    n, rate = int(10 * FS), 50.0
    spikes = sensor.impulsive_noise(n, FS, rate, 2.0, rng, decay_s=0.0)
    k = np.count_nonzero(spikes)
    assert abs(k - rate * 10) < 4 * math.sqrt(rate * 10)  # Poisson(500), a few coincident onsets aside
    assert set(np.unique(np.abs(spikes[spikes != 0]))) <= {2.0, 4.0}
    one = sensor.impulsive_noise(4800, FS, 1e-9, 1.0, rng)  # almost surely empty
    assert not one.any()
    burst = sensor.impulsive_noise(48000, FS, 2.0, 1.5, np.random.default_rng(5), decay_s=2e-4)
    i = int(np.argmax(np.abs(burst)))
    assert abs(burst[i]) == pytest.approx(1.5, rel=1e-3)
    assert burst[i + 1] / burst[i] == pytest.approx(math.exp(-1 / (2e-4 * FS)), rel=1e-6)


def test_interference_puts_gear_mesh_sidebands_shaft_harmonics_and_mains_at_their_frequencies():
    n = int(FS)  # 1 s: 1 Hz bins, every tone below on a bin
    y = sensor.interference(n, FS, 23.0, np.random.default_rng(6), shaft_harmonic_amps_g=(0.3, 0.2, 0.1),
                            gear_teeth=32, gear_amp_g=0.5, gear_sideband_amp_g=0.15, mains_hz=60, mains_amp_g=0.05)
    amp = 2 * np.abs(np.fft.rfft(y)) / n
    expected = {23: 0.3, 46: 0.2, 69: 0.1, 736: 0.5, 713: 0.15, 759: 0.15, 60: 0.05, 180: 0.015}
    for f, a in expected.items():
        assert amp[f] == pytest.approx(a, rel=1e-6), f
    assert set(np.argsort(amp)[-len(expected):]) == set(expected)
    assert np.delete(amp, list(expected)).max() < 1e-9
    # a tone above Nyquist is left out, as the acquisition's anti-alias filter would remove it
    above = sensor.interference(n, FS, 23.0, np.random.default_rng(6), gear_teeth=2000, gear_amp_g=1.0)
    assert not above.any()


def test_adc_clips_at_the_range_and_quantises_in_steps_of_2_range_over_2_to_the_bits():
    x = np.linspace(-3.0, 3.0, 100001)
    y = sensor.adc(x, bits=8, range_g=2.0)
    q = 2 * 2.0 / 2**8
    assert y.min() == -2.0 and y.max() == pytest.approx(2.0 - q)
    levels = np.unique(y)
    assert levels.size == 256 and np.allclose(np.diff(levels), q)
    inside = np.abs(x) < 2.0 - q
    assert np.abs(y - x)[inside].max() <= q / 2 + 1e-12
    np.testing.assert_array_equal(sensor.adc(x, 0, 2.0), x)  # 0 bits: no ADC


def test_background_segment_keeps_a_tone_at_its_frequency_through_resampling():
    rng = np.random.default_rng(7)
    rec = 0.2 + np.sin(2 * np.pi * 1234.0 * np.arange(int(3 * FS)) / FS)  # with a DC offset
    for fs_out in (25600.0, 44100.0, 48000.0):
        n = int(fs_out)
        y = sensor.background_segment(rec, FS, fs_out, n, rng, gain=0.5)
        assert y.size == n
        amp = 2 * np.abs(np.fft.rfft(y)) / n
        assert int(np.argmax(amp)) == 1234
        assert amp[1234] == pytest.approx(0.5, rel=2e-2)
        assert abs(y.mean()) < 5e-3
    with pytest.raises(ValueError, match="recording has"):
        sensor.background_segment(rec[:1000], FS, FS, 4800, rng)


def _clean(seed=0, n=12000):
    """A bearing-like clean signal [m/s^2]: decaying 3 kHz bursts at ~107 Hz plus a little noise."""
    t = np.arange(n) / FS
    x = np.zeros(n)
    for t0 in np.arange(0.001, t[-1], 1 / 107.3):
        m = t >= t0
        x[m] += 200 * np.exp(-(t[m] - t0) / 3e-4) * np.sin(2 * np.pi * 3000 * (t[m] - t0))
    return x + np.random.default_rng(seed).normal(0, 1, n)


def test_measure_is_deterministic_for_a_seed_and_differs_for_another():
    p = SensorParams(path2_gain=0.02, impulse_rate_hz=20.0, shaft_harmonic_1x_g=0.1, gear_teeth=30,
                     gear_amp_g=0.05, gear_sideband_amp_g=0.02, mains_amp_g=0.01, background_gain=0.5,
                     adc_bits=16, adc_range_g=20.0)
    clean = _clean()
    background = (np.random.default_rng(9).normal(0, 0.05, int(FS)), FS)
    y1, info1 = sensor.measure(clean, FS, 29.93, p, np.random.default_rng(42), background)
    y2, info2 = sensor.measure(clean, FS, 29.93, p, np.random.default_rng(42), background)
    y3, _ = sensor.measure(clean, FS, 29.93, p, np.random.default_rng(43), background)
    assert y1.dtype == np.float32 and y1.shape == clean.shape
    np.testing.assert_array_equal(y1, y2)
    assert info1 == info2
    assert not np.array_equal(y1, y3)
    assert info1["background_rms_g"] > 0 and info1["interference_rms_g"] > 0
    # the noise follows the SNR definition: P_s = max(transmitted power, reference_rms_g^2)
    expected = max(info1["transmitted_rms_g"], p.reference_rms_g) * 10 ** (-p.snr_db / 20)
    assert info1["noise_rms_g"] == pytest.approx(expected, rel=1e-9)


def test_measure_stages_draw_from_their_own_streams():
    clean = _clean()
    base = SensorParams(impulse_decay_s=0.0)
    y0, _ = sensor.measure(clean, FS, 30.0, base, np.random.default_rng(1))
    y1, _ = sensor.measure(clean, FS, 30.0, dataclasses.replace(base, impulse_rate_hz=200.0),
                           np.random.default_rng(1))
    diff = np.flatnonzero(y1 != y0)
    assert 0 < diff.size < 200  # only the spikes' samples changed; the noise is the same draw


def test_default_params_are_a_valid_neutral_chain_with_scalar_fields():
    p = SensorParams()
    d = p.as_dict()
    assert list(d) == [f.name for f in dataclasses.fields(SensorParams)]
    assert all(isinstance(v, (int, float)) for v in d.values())
    assert p.adc_bits == 0 and p.background_gain == 0 and p.gear_teeth == 0 and p.snr_db == 20
    assert 3000 <= p.path1_hz <= 6000 and 25000 <= p.accel_resonance_hz <= 30000
    assert SensorParams(gear_teeth=30.0, adc_bits=12.0).gear_teeth == 30  # plan columns come as floats
    assert "reference_rms_g" in sensor.SNR_DEFINITION


@pytest.mark.parametrize("field, value", [
    ("path1_damping", 1.5), ("path2_hz", -1.0), ("snr_db", "loud"), ("pink_fraction", 2.0),
    ("gear_teeth", 2.5), ("adc_bits", 40), ("mains_hz", 55.0), ("accel_resonance_hz", math.nan),
    ("impulse_rate_hz", -3.0),
])
def test_bad_params_raise_one_line_errors_naming_the_field(field, value):
    with pytest.raises(ValueError, match=f"^{field}=") as err:
        SensorParams(**{field: value})
    assert "\n" not in str(err.value) and repr(value) in str(err.value)


def test_bad_function_inputs_raise_one_line_errors():
    with pytest.raises(ValueError, match=r"modes\[0\] damping=0"):
        sensor.transmission_path(np.ones(10), FS, [(4000, 0.0, 1.0)])
    with pytest.raises(ValueError, match="bits=33"):
        sensor.adc(np.ones(10), 33, 1.0)
    with pytest.raises(ValueError, match="non-finite"):
        sensor.measure(np.array([1.0, np.nan]), FS, 30.0, SensorParams(), np.random.default_rng(0))


@pytest.mark.parametrize("sos", [signal.butter(2, 5 / 24000, "highpass", output="sos"),
                                 signal.butter(4, [1000 / 24000, 5000 / 24000], "bandpass", output="sos"),
                                 signal.cheby1(6, 1, 0.3, output="sos")])
def test_steady_state_zi_is_scipys_without_lapack_and_holds_a_constant_input(sos):
    zi = sensor.steady_state_zi(sos)
    np.testing.assert_allclose(zi, signal.sosfilt_zi(sos), rtol=0, atol=1e-9 * max(1.0, np.abs(zi).max()))
    dc = np.prod([np.sum(s[:3]) / np.sum(s[3:]) for s in sos])
    y, _ = signal.sosfilt(sos, np.full(4096, 2.5), zi=2.5 * zi)
    np.testing.assert_allclose(y, 2.5 * dc, rtol=0, atol=1e-12)
