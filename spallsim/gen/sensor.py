"""The sensor chain: what a real measurement adds to the bearing's own response.

The engine gives ``clean``, the resonator acceleration [m/s^2] at ``fs_hz``. A measured signal [g] is

.. code-block:: text

    clean --> transmission_path --> accelerometer --> + interference --> + broadband noise at snr_db
          --> + impulsive noise --> + measured background (optional) --> adc --> signal [g]

One pure function per stage, each taking numpy arrays and, where it draws random numbers, a
:class:`numpy.random.Generator` (the only source of randomness); :func:`measure` composes them from one
:class:`SensorParams`. Same inputs and the same generator state give the same output, bit for bit.

Resonances (the path's modes, the accelerometer's mount) are applied as their exact analog response
H(j 2 pi f) on the FFT grid of the window, padded on both sides with its first and last value: the
samples are band-limited, so this is what the analog system does to the band they carry. A bilinear
(Tustin) IIR design, even prewarped at the resonance, is exact only at DC and at f_n: it narrows the
peak (|H| 4 % low at 1.1 f_n for a 4 kHz mode at 48 kHz, 10 % at 6 kHz) and cannot represent a
resonance above the Nyquist frequency at all (a 28 kHz mount sampled at 48 kHz would move to 16 kHz
without prewarping, fold to 20 kHz with matched poles).
The conditioner's high-pass, far below Nyquist, is a Butterworth IIR (second-order sections, bilinear,
prewarped), started in the steady state of the first sample (:func:`steady_state_zi`), so that a DC offset
leaves no start transient.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from fractions import Fraction
from typing import Any

import numpy as np
import numpy.typing as npt
from scipy import fft as sp_fft
from scipy import signal as sps

from spallsim._validate import check_choice, check_positive, check_range

G0 = 9.80665  # standard gravity [m/s^2]: 1 g
#: Amplitude of the mains hum's 3rd harmonic relative to the fundamental (transformer saturation and
#: rectifier loads make the odd harmonics dominate; the 3rd is typically 20-50 % of the fundamental).
MAINS_THIRD_HARMONIC_RATIO = 0.3

SNR_DEFINITION = (
    "SNR: `snr_db` = 10 log10(P_s / P_n), where P_n is the mean square of the added broadband (white + pink) "
    "noise over the window and P_s = max(mean square of the transmitted bearing response at the sensor "
    "[g^2], `reference_rms_g`^2). The transmitted response is the engine's acceleration after the "
    "transmission path and the accelerometer, before interference, impulses, background and ADC, none of "
    "which count in P_s or P_n. The floor `reference_rms_g` gives a window whose own response is tiny "
    "(a healthy bearing, a small defect) noise at a realistic absolute level, P_n = reference_rms_g^2 "
    "10^(-snr_db/10), instead of noise scaled down to its near-silent signal: for such windows the "
    "actual ratio of response to noise power is below `snr_db`."
)


# --- helpers --------------------------------------------------------------------------------------


def _as_signal(x: npt.ArrayLike, name: str = "x") -> np.ndarray:
    """``x`` as a finite 1-D float64 array, or a one-line ValueError."""
    a = np.asarray(x, dtype=np.float64)
    if a.ndim != 1 or a.size == 0:
        raise ValueError(f"{name} must be a non-empty 1-D array; got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name} holds {int(np.count_nonzero(~np.isfinite(a)))} non-finite values")
    return a


def _check_int(name: str, value: Any, low: int, high: int) -> int:
    """``value`` must be an integer (an integral float is accepted) in [low, high]."""
    try:
        ok = float(value).is_integer() and low <= int(value) <= high
    except (TypeError, ValueError, OverflowError):
        ok = False
    if not ok:
        raise ValueError(f"{name}={value!r} is out of range; valid range is integers in [{low}, {high}]")
    return int(value)


def _check_n(n: Any) -> int:
    return _check_int("n", n, 1, 2**40)


def _rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(x)))) if x.size else 0.0


def _sosfilt_steady(sos: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Filter as if ``x[0]`` had been applied forever before t = 0 (no start transient)."""
    y, _ = sps.sosfilt(sos, x, zi=steady_state_zi(sos) * x[0])
    return y


def steady_state_zi(sos: np.ndarray) -> np.ndarray:
    """The states of a cascade of biquads (scipy's transposed direct form II) after a unit step forever.

    What ``scipy.signal.sosfilt_zi`` returns, written out: scipy solves a linear system through LAPACK, whose
    BLAS kernel (and so the last bit) is chosen per CPU. Section k with gain G_k = sum(b) / sum(a) sees the
    input level s_k = G_0 ... G_(k-1); its states are s_k (b1 + b2 - (a1 + a2) G_k) and s_k (b2 - a2 G_k).
    """
    zi = np.empty((len(sos), 2))
    level = 1.0
    for k, (b0, b1, b2, a0, a1, a2) in enumerate(np.asarray(sos, dtype=float)):
        b0, b1, b2, a1, a2 = b0 / a0, b1 / a0, b2 / a0, a1 / a0, a2 / a0
        gain = (b0 + b1 + b2) / (1.0 + a1 + a2)
        zi[k] = level * (b1 + b2 - (a1 + a2) * gain), level * (b2 - a2 * gain)
        level *= gain
    return zi


def _apply_resonance(x: np.ndarray, fs_hz: float, f_n_hz: float, damping: float, gain: float) -> np.ndarray:
    """g w_n^2 / (s^2 + 2 zeta w_n s + w_n^2) applied to ``x`` through its exact frequency response."""
    # Padding with the edge values emulates a steady input before and after the window; the periodic wrap
    # of the FFT is then absorbed by m samples over which the impulse response decays by e^-12.
    # (capped at 2^22 samples, 87 s at 48 kHz, which only a mode far lighter than SensorParams allows reaches)
    m = min(max(64, math.ceil(12.0 / (damping * 2.0 * math.pi * f_n_hz) * fs_hz)), 2**22)
    n_fft = sp_fft.next_fast_len(x.size + 2 * m, real=True)
    padded = np.empty(n_fft)
    padded[:m], padded[m:m + x.size], padded[m + x.size:] = x[0], x, x[-1]
    r = sp_fft.rfftfreq(n_fft, 1.0 / fs_hz) / f_n_hz
    response = gain / (1.0 - r * r + 2j * damping * r)
    return sp_fft.irfft(sp_fft.rfft(padded) * response, n_fft)[m:m + x.size]


# --- the stages -----------------------------------------------------------------------------------


def transmission_path(x: npt.ArrayLike, fs_hz: float, modes: Sequence[tuple[float, float, float]]) -> np.ndarray:
    """The structural path from the bearing to the sensor: a sum of second-order modes.

    Parameters
    ----------
    x : array_like
        Acceleration at the bearing [m/s^2], sampled at ``fs_hz``.
    fs_hz : float
        Sampling rate [Hz].
    modes : sequence of (frequency_hz, damping, gain)
        Each mode's natural frequency f_k [Hz] (> 0), damping ratio zeta_k in (0, 1) and low-frequency
        gain g_k [-] (>= 0; a zero-gain mode is skipped).

    Returns
    -------
    numpy.ndarray
        Acceleration at the sensor mount [m/s^2], same length as ``x``.

    Notes
    -----
    The modes act in parallel on the same input:

    .. math:: H(s) = \\sum_k g_k \\frac{\\omega_k^2}{s^2 + 2 \\zeta_k \\omega_k s + \\omega_k^2},
              \\qquad \\omega_k = 2 \\pi f_k,

    so that :math:`|H_k(j\\omega)| = g_k / \\sqrt{(1 - r^2)^2 + (2 \\zeta_k r)^2}` with
    :math:`r = \\omega / \\omega_k`: g_k well below the mode, g_k / (2 zeta_k) at it, falling as
    (f_k / f)^2 above it. Each term is a base-excited mass on a spring, the damper's feed-through term
    (2 zeta w s in the numerator) left out so that the path is a clean band-limiter above its modes.
    Each mode is applied through its exact frequency response (module docstring), the window padded with
    its edge values so that it starts and ends in a steady state.
    """
    x = _as_signal(x)
    fs = check_positive("fs_hz", fs_hz)
    if len(modes) == 0:
        raise ValueError("modes is empty; give at least one (frequency_hz, damping, gain) mode")
    y = np.zeros_like(x)
    for i, mode in enumerate(modes):
        if len(mode) != 3:
            raise ValueError(f"modes[{i}]={mode!r} must be (frequency_hz, damping, gain)")
        f_n = check_range(f"modes[{i}] frequency_hz", mode[0], 0.0, math.inf)
        zeta = check_range(f"modes[{i}] damping", mode[1], 0.0, 1.0)
        gain = check_range(f"modes[{i}] gain", mode[2], 0.0, math.inf, low_open=False)
        if gain > 0.0:
            y += _apply_resonance(x, fs, f_n, zeta, gain)
    return y


def accelerometer(x: npt.ArrayLike, fs_hz: float, resonance_hz: float, damping: float, highpass_hz: float,
                  sensitivity_mv_per_g: float = 100.0) -> np.ndarray:
    """A mounted accelerometer and its signal conditioner: mount resonance, AC coupling, m/s^2 to g.

    Parameters
    ----------
    x : array_like
        Acceleration at the mount [m/s^2], sampled at ``fs_hz``.
    fs_hz : float
        Sampling rate [Hz].
    resonance_hz : float
        Mounted resonance f_a [Hz]; may lie above the Nyquist frequency (then only its rising skirt is in
        band, as for a 25-30 kHz stud mount sampled at 48 kHz).
    damping : float
        Damping ratio zeta_a of the mounted resonance, in (0, 1).
    highpass_hz : float
        Corner f_c [Hz] of the conditioner's 2nd-order Butterworth high-pass (AC coupling); 0 disables it.
    sensitivity_mv_per_g : float
        Sensitivity S [mV/g]. It does not change the output, which is calibrated in g: it only says which
        voltage V = S a / 1000 [V] the ADC sees, i.e. an ADC input range of +-V_max holds
        +-1000 V_max / S [g] (see :func:`adc`).

    Returns
    -------
    numpy.ndarray
        Acceleration [g] as the conditioner reports it.

    Notes
    -----
    .. math:: H(s) = \\frac{1}{g_0} \\frac{\\omega_a^2}{s^2 + 2 \\zeta_a \\omega_a s + \\omega_a^2}
              \\frac{s^2}{s^2 + \\sqrt{2} \\omega_c s + \\omega_c^2}, \\qquad g_0 = 9.80665\\ m/s^2,

    unit gain (calibration) in the flat band between f_c and f_a. The resonance is applied through its exact
    frequency response (module docstring; above Nyquist only its rising skirt, x2 at 20 kHz for
    28 kHz, is in band); the high-pass is scipy's Butterworth (second-order sections, bilinear, prewarped
    at f_c), started in steady state so that a DC offset is removed from the first sample.
    """
    x = _as_signal(x)
    fs = check_positive("fs_hz", fs_hz)
    f_a = check_positive("resonance_hz", resonance_hz)
    zeta = check_range("damping", damping, 0.0, 1.0)
    f_c = check_range("highpass_hz", highpass_hz, 0.0, fs / 2, low_open=False)
    check_positive("sensitivity_mv_per_g", sensitivity_mv_per_g)
    y = _apply_resonance(x, fs, f_a, zeta, 1.0)
    if f_c > 0.0:
        y = _sosfilt_steady(sps.butter(2, f_c, "highpass", fs=fs, output="sos"), y)
    return y / G0


def white_noise(n: int, rng: np.random.Generator) -> np.ndarray:
    """Gaussian white noise, exactly zero mean and unit RMS over the ``n`` samples.

    Parameters
    ----------
    n : int
        Number of samples.
    rng : numpy.random.Generator
        Source of randomness.

    Returns
    -------
    numpy.ndarray
        ``n`` samples [-].

    Notes
    -----
    w = (z - mean z) / rms(z - mean z), z ~ N(0, 1) i.i.d.: normalised to the sample so that a noise
    level set from it is exact in every window, not only on average.
    """
    z = rng.standard_normal(_check_n(n))
    z -= z.mean()
    return z / (_rms(z) or 1.0)


def pink_noise(n: int, rng: np.random.Generator) -> np.ndarray:
    """Pink (1/f) Gaussian noise, exactly zero mean and unit RMS over the ``n`` samples.

    Parameters
    ----------
    n : int
        Number of samples.
    rng : numpy.random.Generator
        Source of randomness.

    Returns
    -------
    numpy.ndarray
        ``n`` samples [-].

    Notes
    -----
    White Gaussian noise shaped in the frequency domain: its FFT is multiplied by 1/sqrt(f) for f > 0 and
    the DC bin set to zero, so that the power spectral density is proportional to 1/f (-10 dB per
    decade) from the lowest bin, 1/(n T), to Nyquist; then normalised like :func:`white_noise`. The
    result is periodic over ``n`` samples, as any FFT-shaped noise.
    """
    n = _check_n(n)
    spectrum = np.fft.rfft(rng.standard_normal(n))
    f = np.fft.rfftfreq(n)
    spectrum[0] = 0.0
    spectrum[1:] /= np.sqrt(f[1:])
    x = np.fft.irfft(spectrum, n)
    x -= x.mean()
    return x / (_rms(x) or 1.0)


def impulsive_noise(n: int, fs_hz: float, rate_hz: float, amplitude: float, rng: np.random.Generator,
                    decay_s: float = 1e-4) -> np.ndarray:
    """Random spikes, Poisson in time: cable and connector glitches, knocks from nearby machinery.

    Parameters
    ----------
    n : int
        Number of samples.
    fs_hz : float
        Sampling rate [Hz].
    rate_hz : float
        Mean number of spikes per second [Hz]; 0 gives zeros.
    amplitude : float
        Peak magnitude of each spike [g] (or the unit of the signal it is added to).
    rng : numpy.random.Generator
        Source of randomness.
    decay_s : float
        Time constant tau of each spike's exponential decay [s]; 0 makes each spike a single sample.

    Returns
    -------
    numpy.ndarray
        ``n`` samples.

    Notes
    -----
    The number of spikes is K ~ Poisson(rate_hz n / fs_hz), their onsets uniform over the window (a
    Poisson process), their signs random. Each is +-amplitude exp(-t / tau) from its onset, made by a
    one-pole filter y[i] = s[i] + exp(-1 / (tau fs)) y[i-1] on the train of onsets s; overlapping spikes
    add. The spikes are added after the accelerometer: they are electrical, or short enough that the
    mechanical chain would not shape them at these rates.
    """
    n = _check_n(n)
    fs = check_positive("fs_hz", fs_hz)
    rate = check_range("rate_hz", rate_hz, 0.0, math.inf, low_open=False)
    amp = check_range("amplitude", amplitude, 0.0, math.inf, low_open=False)
    tau = check_range("decay_s", decay_s, 0.0, math.inf, low_open=False)
    k = int(rng.poisson(rate * n / fs))
    onsets = rng.integers(0, n, size=k)
    signs = 2.0 * rng.integers(0, 2, size=k) - 1.0
    train = np.zeros(n)
    np.add.at(train, onsets, amp * signs)
    if tau == 0.0:
        return train
    return sps.lfilter([1.0], [1.0, -math.exp(-1.0 / (tau * fs))], train)


def add_noise_at_snr(signal: npt.ArrayLike, snr_db: float, pink_fraction: float, rng: np.random.Generator,
                     reference_rms: float | None = None, structural_fraction: float = 0.0,
                     structure: Callable[[np.ndarray], np.ndarray] | None = None) -> tuple[np.ndarray, float]:
    """Add white + pink broadband noise at a signal-to-noise ratio with an absolute floor.

    Parameters
    ----------
    signal : array_like
        The signal the noise is added to (any unit; the noise has the same).
    snr_db : float
        10 log10(P_s / P_n) [dB]; ``inf`` adds no noise.
    pink_fraction : float
        Fraction of the noise power that is pink (1/f), in [0, 1]; the rest is white.
    rng : numpy.random.Generator
        Source of randomness.
    reference_rms : float, optional
        Floor on the signal's RMS used for P_s (same unit as ``signal``); None or 0 means no floor.
    structural_fraction : float
        Share of the noise power that reaches the sensor through the structure, in [0, 1]: independent white +
        pink noise (the same pink share) through ``structure`` (the path and the accelerometer), the two parts
        mixed at unit RMS as sqrt(f) and sqrt(1 - f) before the whole is scaled to P_n.
    structure : callable, optional
        The structure's filter, array -> array of the same length; needed when ``structural_fraction`` > 0.

    Returns
    -------
    noisy : numpy.ndarray
        ``signal`` + noise.
    noise_rms : float
        RMS of the noise added, sqrt(P_n).

    Notes
    -----
    .. math:: P_s = \\max(\\overline{x^2}, x_{ref}^2), \\qquad P_n = P_s \\, 10^{-\\mathrm{snr}/10}

    The floor gives a window whose own response is tiny (a healthy bearing) noise at a realistic
    absolute level instead of noise scaled down with it; there the actual ratio is below ``snr_db``.
    The noise is sqrt(1 - p) w + sqrt(p) q, with w white and q pink (each zero mean, unit RMS, q made
    orthogonal to w over the window), scaled so that its mean square over the window is exactly P_n.
    Both w and q are always drawn, so the generator advances the same way for any ``pink_fraction``.

    A machine's background is mostly mechanical (flow, rubbing, other machines): it reaches the sensor through
    the same housing modes and mounted resonance as the bearing's impacts, and so shares their band, where the
    envelope is taken (Randall & Antoni 2011, sec. 2). Only the sensor's own noise is white at its output.
    """
    x = _as_signal(signal, "signal")
    snr = check_range("snr_db", snr_db, -100.0, math.inf, low_open=False, high_open=False)
    p = check_range("pink_fraction", pink_fraction, 0.0, 1.0, low_open=False, high_open=False)
    ref = 0.0 if reference_rms is None else check_range("reference_rms", reference_rms, 0.0, math.inf,
                                                        low_open=False)
    p_s = max(float(np.mean(x * x)), ref * ref)
    w, q = white_noise(x.size, rng), pink_noise(x.size, rng)
    if p_s == 0.0 and math.isfinite(snr):
        raise ValueError("signal is all zeros and reference_rms is 0: the noise level at snr_db is undefined")
    noise_rms = math.sqrt(p_s * 10.0 ** (-snr / 10.0))
    # Remove q's (tiny) sample correlation with w: the white and pink powers are then exactly 1-p and p.
    q = q - (float(np.sum(q * w)) / x.size) * w  # not np.dot: BLAS picks a per-CPU kernel and summation order
    q /= _rms(q) or 1.0
    mix = math.sqrt(1.0 - p) * w + math.sqrt(p) * q
    f = check_range("structural_fraction", structural_fraction, 0.0, 1.0, low_open=False, high_open=False)
    if f > 0.0:
        if structure is None:
            raise ValueError(f"structural_fraction={f:g} needs structure, the path's filter")
        # a source of its own, drawn after w and q (so that they are as without it), of the same colour
        w2, q2 = white_noise(x.size, rng), pink_noise(x.size, rng)
        shaped = structure(math.sqrt(1.0 - p) * w2 + math.sqrt(p) * q2)
        mix = math.sqrt(1.0 - f) * mix / (_rms(mix) or 1.0) + math.sqrt(f) * shaped / (_rms(shaped) or 1.0)
    noise = noise_rms / (_rms(mix) or 1.0) * mix
    return x + noise, noise_rms


def interference(n: int, fs_hz: float, shaft_hz: float, rng: np.random.Generator,
                 shaft_harmonic_amps_g: Sequence[float] = (), gear_teeth: int = 0, gear_amp_g: float = 0.0,
                 gear_sideband_amp_g: float = 0.0, mains_hz: float = 50.0, mains_amp_g: float = 0.0,
                 mains_third_ratio: float = MAINS_THIRD_HARMONIC_RATIO) -> np.ndarray:
    """Deterministic tones of the machine and the installation: shaft harmonics, gear mesh, mains hum.

    Parameters
    ----------
    n : int
        Number of samples.
    fs_hz : float
        Sampling rate [Hz].
    shaft_hz : float
        Shaft speed f_r [Hz].
    rng : numpy.random.Generator
        Source of the random phases.
    shaft_harmonic_amps_g : sequence of float
        Amplitudes [g] of the 1x, 2x, 3x, ... shaft harmonics (imbalance, misalignment, looseness).
    gear_teeth : int
        Teeth Z of a gear on the shaft; the mesh tone is at Z f_r. 0: no gear.
    gear_amp_g : float
        Amplitude of the mesh tone [g].
    gear_sideband_amp_g : float
        Amplitude of each of the two sidebands at Z f_r +- f_r [g] (the gear's run-out modulating the mesh).
    mains_hz : float
        Mains frequency, 50 or 60 [Hz].
    mains_amp_g : float
        Amplitude of the hum at ``mains_hz`` [g]; its 3rd harmonic has ``mains_third_ratio`` times this.
    mains_third_ratio : float
        Amplitude of the 3rd mains harmonic relative to the fundamental [-].

    Returns
    -------
    numpy.ndarray
        The sum of the tones [g], ``n`` samples.

    Notes
    -----
    Every tone is A sin(2 pi f t + phi), t = i / fs, with A its (peak) amplitude and phi ~ U(0, 2 pi)
    independent. The phases are always drawn, one per possible tone in a fixed order (harmonics, mesh,
    lower and upper sideband, mains, 3rd mains harmonic), so that the generator advances the same way
    whatever the amplitudes. Tones at or above the Nyquist frequency are left out, as a real acquisition's
    anti-alias filter would remove them.
    """
    n = _check_n(n)
    fs = check_positive("fs_hz", fs_hz)
    fr = check_range("shaft_hz", shaft_hz, 0.0, math.inf, low_open=False)
    teeth = PARAM_RANGES["gear_teeth"].check("gear_teeth", gear_teeth)
    check_choice("mains_hz", float(mains_hz), (50.0, 60.0))
    amps = [check_range(f"shaft_harmonic_amps_g[{i}]", a, 0.0, math.inf, low_open=False)
            for i, a in enumerate(shaft_harmonic_amps_g)]
    tones = [((i + 1) * fr, a) for i, a in enumerate(amps)]
    mesh = teeth * fr
    gear = check_range("gear_amp_g", gear_amp_g, 0.0, math.inf, low_open=False) if teeth else 0.0
    side = check_range("gear_sideband_amp_g", gear_sideband_amp_g, 0.0, math.inf, low_open=False) if teeth else 0.0
    mains = check_range("mains_amp_g", mains_amp_g, 0.0, math.inf, low_open=False)
    third = check_range("mains_third_ratio", mains_third_ratio, 0.0, math.inf, low_open=False)
    tones += [(mesh, gear), (mesh - fr, side), (mesh + fr, side), (mains_hz, mains), (3 * mains_hz, third * mains)]
    phases = rng.uniform(0.0, 2.0 * math.pi, size=len(tones))
    t = np.arange(n) / fs
    y = np.zeros(n)
    for (f, a), phi in zip(tones, phases, strict=True):
        if a > 0.0 and 0.0 < f < fs / 2:
            y += a * np.sin(2.0 * math.pi * f * t + phi)
    return y


def adc(x: npt.ArrayLike, bits: int, range_g: float) -> np.ndarray:
    """An analog-to-digital converter: clipping at the input range and uniform quantisation.

    Parameters
    ----------
    x : array_like
        Signal [g].
    bits : int
        Resolution [bits], 0 to 32; 0 disables the ADC (no clipping, no quantisation).
    range_g : float
        Full scale +-range_g [g]; with a sensitivity S [mV/g] and an ADC range +-V_max [V] it is
        1000 V_max / S (e.g. +-5 V at 100 mV/g: 50 g).

    Returns
    -------
    numpy.ndarray
        The digitised signal [g] (float64).

    Notes
    -----
    Mid-tread two's-complement quantiser with step q = 2 range_g / 2^bits:
    y = q clip(round(x / q), -2^(bits-1), 2^(bits-1) - 1), so inputs beyond the range are clipped to
    -range_g and range_g - q.
    """
    x = _as_signal(x)
    b = PARAM_RANGES["adc_bits"].check("bits", bits)
    if b == 0:
        return x.copy()
    r = check_positive("range_g", range_g)
    q = 2.0 * r / 2.0**b
    codes = np.clip(np.round(x / q), -(2.0 ** (b - 1)), 2.0 ** (b - 1) - 1)
    return codes * q


def background_segment(recording: npt.ArrayLike, fs_in_hz: float, fs_out_hz: float, n: int, rng: np.random.Generator,
                       gain: float = 1.0) -> np.ndarray:
    """A random segment of a measured (healthy) recording, resampled to the output rate and scaled.

    Parameters
    ----------
    recording : array_like
        The measured signal [g] at ``fs_in_hz``.
    fs_in_hz, fs_out_hz : float
        Sampling rates of the recording and of the output [Hz].
    n : int
        Output samples.
    rng : numpy.random.Generator
        Source of the segment's start.
    gain : float
        Scale factor [-] (>= 0).

    Returns
    -------
    numpy.ndarray
        ``n`` samples [g]: gain times the segment, its mean removed.

    Notes
    -----
    The rate ratio fs_out/fs_in is approximated by up/down = Fraction(fs_out / fs_in).limit_denominator(1000)
    and the segment resampled with ``scipy.signal.resample_poly`` (polyphase, Kaiser-windowed anti-alias
    filter): frequencies are scaled by (up/down) / (fs_out/fs_in), exactly 1 for rational ratios such
    as 48 kHz -> 25.6 kHz (8/15). The start is uniform over the recording; the segment is cut with a
    margin of real samples on both sides that is dropped after resampling, so no filter edge effect
    remains. The mean is removed (a DAQ offset is not vibration). Above fs_in/2 an upsampled segment
    is empty.
    """
    rec = _as_signal(recording, "recording")
    fs_in = check_positive("fs_in_hz", fs_in_hz)
    fs_out = check_positive("fs_out_hz", fs_out_hz)
    n = _check_n(n)
    g = check_range("gain", gain, 0.0, math.inf, low_open=False)
    ratio = Fraction(fs_out / fs_in).limit_denominator(1000)
    if ratio == 0:
        raise ValueError(f"fs_out_hz/fs_in_hz={fs_out / fs_in:g} is below 1/1000; cannot resample")
    up, down = ratio.numerator, ratio.denominator
    # resample_poly's filter spans 10 max(up, down) samples either side at the upsampled rate
    pad_in = math.ceil(10 * max(up, down) / up) + 1
    need = math.ceil(n * down / up) + 2 * pad_in + 1
    if rec.size < need:
        raise ValueError(f"recording has {rec.size} samples; a background of n={n} at {fs_out:g} Hz needs "
                         f">= {need} at {fs_in:g} Hz")
    start = int(rng.integers(0, rec.size - need + 1))
    seg = rec[start:start + need]
    y = sps.resample_poly(seg - seg.mean(), up, down) if (up, down) != (1, 1) else seg - seg.mean()
    first = math.ceil(pad_in * up / down)
    return g * y[first:first + n]


# --- parameters and the composed chain ------------------------------------------------------------


@dataclass(frozen=True)
class ParamRange:
    """Valid values of one :class:`SensorParams` field: an interval, integers in it, or a set of values.

    One table (:data:`PARAM_RANGES`) serves ``SensorParams`` itself and the corpus spec, which checks every
    ``[sensor]`` distribution's support against it before any work (spallsim.gen.spec).
    """

    low: float
    high: float
    low_open: bool = False
    high_open: bool = False
    integer: bool = False
    values: tuple[float, ...] | None = None  # the only valid values (then low/high are their extremes)

    def text(self) -> str:
        """The valid range in words, e.g. ``[0, 1]``, ``integers in [0, 32]`` or ``50, 60``."""
        if self.values is not None:
            return ", ".join(f"{v:g}" for v in self.values)
        bracket = ("(" if self.low_open else "[") + f"{self.low:g}, {self.high:g}" + (")" if self.high_open else "]")
        return f"integers in {bracket}" if self.integer else bracket

    def contains(self, x: float) -> bool:
        """Whether ``x`` is a valid value."""
        if self.values is not None:
            return x in self.values
        inside = (x > self.low if self.low_open else x >= self.low) and (x < self.high if self.high_open
                                                                         else x <= self.high)
        return inside and (not self.integer or float(x).is_integer())

    def check(self, name: str, value: Any) -> int | float:
        """``value`` as a float (an int for integer fields), or a one-line ValueError naming the range."""
        try:
            x = float(value)
        except (TypeError, ValueError):
            raise ValueError(f"{name}={value!r} is not a number") from None
        if not self.contains(x):
            valid = "valid values are" if self.values is not None else "valid range is"
            raise ValueError(f"{name}={value!r} is out of range; {valid} {self.text()}")
        return int(x) if self.integer else x


def _param_ranges() -> dict[str, ParamRange]:
    inf = math.inf
    closed = lambda low, high: ParamRange(low, high)  # noqa: E731
    damping = ParamRange(1e-3, 1.0, high_open=True)  # a damping ratio of 1 or more is no resonance
    level = closed(0.0, 1e4)  # amplitudes [g] and gains [-]
    ranges: dict[str, ParamRange] = {}
    for k in (1, 2, 3):
        ranges |= {f"path{k}_hz": closed(10.0, 1e6), f"path{k}_damping": damping, f"path{k}_gain": level}
    ranges |= {
        "accel_resonance_hz": closed(1000.0, 1e6), "accel_damping": damping, "highpass_hz": closed(0.0, 1000.0),
        "sensitivity_mv_per_g": ParamRange(0.0, 1e5, low_open=True), "snr_db": closed(-40.0, inf),
        "pink_fraction": closed(0.0, 1.0), "reference_rms_g": level, "structural_noise_fraction": closed(0.0, 1.0),
        "impulse_rate_hz": closed(0.0, 1e4), "impulse_amp_g": level, "impulse_decay_s": closed(0.0, 0.1),
    }
    ranges |= {f"shaft_harmonic_{k}x_g": level for k in (1, 2, 3)}
    ranges |= {"gear_teeth": ParamRange(0, 10000, integer=True), "gear_amp_g": level, "gear_sideband_amp_g": level,
               "mains_hz": ParamRange(50.0, 60.0, values=(50.0, 60.0)), "mains_amp_g": level,
               "background_gain": level, "adc_bits": ParamRange(0, 32, integer=True),
               "adc_range_g": ParamRange(0.0, 1e6, low_open=True)}
    return ranges


#: The valid values of every :class:`SensorParams` field (field name -> :class:`ParamRange`).
PARAM_RANGES: dict[str, ParamRange] = _param_ranges()


@dataclass(frozen=True)
class SensorParams:
    """Every parameter of the sensor chain, one scalar each, the unit in its name.

    The defaults are a neutral chain: one structural mode, a stud-mounted 100 mV/g accelerometer, 20 dB
    broadband noise, no interference, no impulses, no background, no ADC. A zero gain or amplitude
    disables its part.

    Parameters
    ----------
    path1_hz, path1_damping, path1_gain : float
        First transmission-path mode: natural frequency [Hz] in [10, 1e6], damping ratio [-] in [0.001, 1),
        low-frequency gain [-] >= 0 (:func:`transmission_path`). Likewise ``path2_*`` and ``path3_*`` (off by
        default).
    accel_resonance_hz, accel_damping : float
        Accelerometer mounted resonance [Hz] in [1000, 1e6] and its damping ratio [-] in [0.001, 1).
    highpass_hz : float
        Conditioner high-pass corner [Hz]; 0 disables it.
    sensitivity_mv_per_g : float
        Accelerometer sensitivity [mV/g]; only relates ``adc_range_g`` to volts.
    snr_db, pink_fraction, reference_rms_g : float
        Broadband noise (:func:`add_noise_at_snr`, :data:`SNR_DEFINITION`): SNR [dB] (inf: none), pink share of
        its power [-], floor on the signal RMS used for the SNR [g].
    structural_noise_fraction : float
        Share of that noise that passes the transmission path and the accelerometer as the bearing's response
        does (structure-borne machine noise) [-], in [0, 1]; the rest is white at the sensor's output.
    impulse_rate_hz, impulse_amp_g, impulse_decay_s : float
        Impulsive noise (:func:`impulsive_noise`): mean rate [Hz], peak [g], decay time constant [s].
    shaft_harmonic_1x_g, shaft_harmonic_2x_g, shaft_harmonic_3x_g : float
        Shaft-harmonic amplitudes [g].
    gear_teeth : int
        Teeth of a gear on the shaft (mesh at gear_teeth x shaft speed); 0: none.
    gear_amp_g, gear_sideband_amp_g : float
        Mesh tone and each +-1x sideband [g].
    mains_hz, mains_amp_g : float
        Mains frequency (50 or 60) [Hz] and hum amplitude [g].
    background_gain : float
        Scale of the measured background segment [-]; 0: none.
    adc_bits : int
        ADC resolution [bits], 0 (off) to 32.
    adc_range_g : float
        ADC full scale +-[g].
    """

    # Levels: the engine's clean response is large (RMS 50-200 m/s^2, peaks of hundreds for 0.5-1 mm defects at
    # 1 kN and 1800 rpm), the housing's far smaller: CWRU's faulty drive-end records are 0.14-1.3 g RMS.
    # Most of that energy lies below 2 kHz, where the 4 kHz mode passes it at about its gain: 0.05 brings 0.5-1 mm
    # defects to ~0.45-1.3 g RMS at the sensor.
    path1_hz: float = 4000.0
    path1_damping: float = 0.05
    path1_gain: float = 0.05
    path2_hz: float = 9000.0
    path2_damping: float = 0.05
    path2_gain: float = 0.0
    path3_hz: float = 14000.0
    path3_damping: float = 0.05
    path3_gain: float = 0.0
    accel_resonance_hz: float = 28000.0
    accel_damping: float = 0.03
    highpass_hz: float = 5.0
    sensitivity_mv_per_g: float = 100.0
    snr_db: float = 20.0
    pink_fraction: float = 0.5
    reference_rms_g: float = 0.5
    structural_noise_fraction: float = 0.0
    impulse_rate_hz: float = 0.0
    impulse_amp_g: float = 1.0
    impulse_decay_s: float = 1e-4
    shaft_harmonic_1x_g: float = 0.0
    shaft_harmonic_2x_g: float = 0.0
    shaft_harmonic_3x_g: float = 0.0
    gear_teeth: int = 0
    gear_amp_g: float = 0.0
    gear_sideband_amp_g: float = 0.0
    mains_hz: float = 50.0
    mains_amp_g: float = 0.0
    background_gain: float = 0.0
    adc_bits: int = 0
    adc_range_g: float = 50.0

    def __post_init__(self) -> None:
        for name, rng in PARAM_RANGES.items():
            object.__setattr__(self, name, rng.check(name, getattr(self, name)))  # plain scalars: Parquet columns

    def as_dict(self) -> dict[str, Any]:
        """The parameters as a flat dict of scalars (field name -> value), one future Parquet column each."""
        return dataclasses.asdict(self)

    def path_modes(self) -> list[tuple[float, float, float]]:
        """The transmission-path modes (frequency_hz, damping, gain), all three (a zero gain is skipped)."""
        return [(getattr(self, f"path{k}_hz"), getattr(self, f"path{k}_damping"), getattr(self, f"path{k}_gain"))
                for k in (1, 2, 3)]


def measure(clean_m_s2: npt.ArrayLike, fs_hz: float, shaft_hz: float, params: SensorParams, rng: np.random.Generator,
            background: tuple[np.ndarray, float] | None = None) -> tuple[np.ndarray, dict[str, float]]:
    """The measured signal of one window: the engine's response through the whole sensor chain.

    Parameters
    ----------
    clean_m_s2 : array_like
        The engine's resonator acceleration [m/s^2] at ``fs_hz``.
    fs_hz : float
        Sampling rate [Hz].
    shaft_hz : float
        Shaft speed [Hz] (the interference tones follow it).
    params : SensorParams
        The chain.
    rng : numpy.random.Generator
        The only source of randomness.
    background : (numpy.ndarray, float), optional
        A measured healthy recording [g] and its sampling rate [Hz]; a segment of it is added when
        ``params.background_gain`` > 0.

    Returns
    -------
    signal_g : numpy.ndarray
        The measured acceleration [g], float32, same length as ``clean_m_s2``.
    info : dict
        ``transmitted_rms_g`` (the bearing response at the sensor, what P_s is taken from),
        ``noise_rms_g`` (the broadband noise actually added), ``response_snr_db`` (10 log10 of the
        transmitted response's mean square over the noise's; below ``snr_db`` where the floor acted),
        ``interference_rms_g``, ``impulse_rms_g``, ``background_rms_g`` and ``clipped_fraction`` (share of
        samples at the ADC's limits).

    Notes
    -----
    transmission_path -> accelerometer -> + interference -> + broadband noise at ``snr_db`` (SNR of the
    transmitted response alone, :data:`SNR_DEFINITION`; its structural share through the path and the
    accelerometer too) -> + impulsive noise -> + background -> adc.
    Each random stage draws from its own generator, seeded in a fixed order from ``rng``, so that
    changing one stage's parameters (an impulse rate, say) leaves the other stages' random draws as
    they were; the same ``rng`` state gives the same output.
    """
    x = _as_signal(clean_m_s2, "clean_m_s2")
    fs = check_positive("fs_hz", fs_hz)
    fr = check_positive("shaft_hz", shaft_hz)
    if not isinstance(params, SensorParams):
        raise ValueError(f"params must be a SensorParams; got {type(params).__name__}")
    p = params
    rng_tones, rng_noise, rng_spikes, rng_background = (np.random.default_rng(s)
                                                        for s in rng.integers(0, 2**63, size=4))
    def structure(u: np.ndarray) -> np.ndarray:  # bearing to sensor output
        return accelerometer(transmission_path(u, fs, p.path_modes()), fs, p.accel_resonance_hz, p.accel_damping,
                             p.highpass_hz, p.sensitivity_mv_per_g)

    response = structure(x)
    tones = interference(x.size, fs, fr, rng_tones, (p.shaft_harmonic_1x_g, p.shaft_harmonic_2x_g,
                                                     p.shaft_harmonic_3x_g), p.gear_teeth, p.gear_amp_g,
                         p.gear_sideband_amp_g, p.mains_hz, p.mains_amp_g)
    noisy, noise_rms = add_noise_at_snr(response, p.snr_db, p.pink_fraction, rng_noise, p.reference_rms_g,
                                        p.structural_noise_fraction, structure)
    spikes = impulsive_noise(x.size, fs, p.impulse_rate_hz, p.impulse_amp_g, rng_spikes, p.impulse_decay_s)
    y = noisy + tones + spikes
    bg_rms = 0.0
    if background is not None and p.background_gain > 0.0:
        recording, fs_in = background
        bg = background_segment(recording, fs_in, fs, x.size, rng_background, p.background_gain)
        bg_rms = _rms(bg)
        y += bg
    out = adc(y, p.adc_bits, p.adc_range_g)
    clipped = float(np.mean(np.abs(y) >= p.adc_range_g)) if p.adc_bits else 0.0
    resp_rms = _rms(response)
    if noise_rms == 0.0:
        response_snr = math.inf
    else:
        response_snr = 20.0 * math.log10(resp_rms / noise_rms) if resp_rms > 0.0 else -math.inf
    info = {
        "transmitted_rms_g": resp_rms, "noise_rms_g": noise_rms, "response_snr_db": response_snr,
        "interference_rms_g": _rms(tones), "impulse_rms_g": _rms(spikes), "background_rms_g": bg_rms,
        "clipped_fraction": clipped,
    }
    return out.astype(np.float32), info


def params_table_markdown() -> str:
    """Markdown table of every :class:`SensorParams` key with its valid range and default (units are in the
    names)."""
    lines = ["| key | valid range | default |", "|---|---|---|"]
    lines += [f"| `{f.name}` | {PARAM_RANGES[f.name].text()} | `{f.default}` |"
              for f in dataclasses.fields(SensorParams)]
    return "\n".join(lines)
