"""Envelope analysis of one signal: fast kurtogram, squared envelope and order spectra, line ratios.

The classical diagnostic chain (Randall & Antoni 2011): find the band where the impacts ring (the kurtogram),
demodulate it (the squared Hilbert envelope) and look for lines at the kinematic fault orders. numpy only, so
that corpus inspection needs no machine-learning extra; the estimators built on it are in ``envelope.py``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from spallsim._validate import check_positive

_MIN_BAND_SAMPLES = 16  # fewer envelope samples than this make a kurtosis estimate meaningless
_MIN_BACKGROUND_BINS = 5  # the median needs a few bins even where +-10 % of an order is under one bin
_TINY = 1e-300



@dataclass(frozen=True)
class Kurtogram:
    """Result of :func:`fast_kurtogram`.

    Attributes
    ----------
    centre_hz, bandwidth_hz : float
        Centre frequency and width [Hz] of the band of largest spectral kurtosis.
    level : float
        Its level in the 1/3-binary tree (bandwidth = fs / 2^(level + 1)).
    kurtosis : numpy.ndarray
        Kurtosis map [levels, bands]: row i holds the ``len`` bands of level ``levels[i]``, the rest NaN
        (also NaN: bands too narrow for the signal's length).
    levels : numpy.ndarray
        Levels of the rows: 0, 1, 1.6, 2, 2.6, ..., n_levels.
    fs_hz : float
        Sampling rate [Hz].
    """

    centre_hz: float
    bandwidth_hz: float
    level: float
    kurtosis: np.ndarray
    levels: np.ndarray
    fs_hz: float

    @property
    def band_hz(self) -> tuple[float, float]:
        """(low, high) edges [Hz] of the best band."""
        return self.centre_hz - self.bandwidth_hz / 2, self.centre_hz + self.bandwidth_hz / 2


def _tree(n_levels: int) -> list[tuple[float, int]]:
    """(level, number of bands) of the 1/3-binary tree: 0, 1, 1.6, 2, 2.6, ..., n_levels."""
    rows = [(0.0, 1)]
    for k in range(1, n_levels + 1):
        rows.append((float(k), 2 ** k))
        if k < n_levels:
            rows.append((k + np.log2(3) - 1, 3 * 2 ** (k - 1)))
    return rows


def _complex_envelope_kurtosis(spec: np.ndarray) -> float:
    """Kurtosis of the complex envelope whose spectrum is ``spec`` (one band's rFFT bins)."""
    c = np.fft.ifft(spec)  # the band's bins alone: demodulated to baseband and decimated in one step
    p = np.abs(c) ** 2
    m2 = p.mean()
    return float((p ** 2).mean() / m2 ** 2 - 2.0) if m2 > 0 else np.nan


#: Bands weaker than this fraction of their level's strongest band are left out of the kurtogram.
MIN_POWER_RATIO = 1e-2


def fast_kurtogram(x: npt.ArrayLike, fs_hz: float, n_levels: int = 6) -> Kurtogram:
    """Fast kurtogram (Antoni 2007) of ``x``: the spectral kurtosis over a 1/3-binary tree of bands.

    Parameters
    ----------
    x : array_like
        1-D signal [any unit].
    fs_hz : float
        Sampling rate [Hz].
    n_levels : int
        Depth of the tree; the narrowest bands are fs / 2^(n_levels + 1) wide [Hz].

    Returns
    -------
    Kurtogram
        The best band (centre and bandwidth [Hz]) and the kurtosis map.

    Notes
    -----
    Level k splits [0, fs/2] into 2^k bands of width fs / 2^(k+1); the intermediate levels k + log2(3) - 1
    split it into 3 * 2^(k-1) bands, as in Antoni's 1/3-binary tree. The filter bank is ideal (brick-wall)
    and applied in the frequency domain: with X the rFFT of x, the complex envelope of band [f_a, f_b) is
    c = IFFT(X[f_a <= f < f_b]), already demodulated and decimated, and its spectral kurtosis is ::

        K = <|c|^4> / <|c|^2>^2 - 2,

    which is 0 for Gaussian noise and large for a band where sparse impacts ring. Antoni's quasi-analytic
    FIR tree gives the same map up to the filters' roll-off; this version costs one FFT per level. Bands with
    fewer than 16 bins are left NaN (kurtosis estimates from so few samples are noise), and so are bands whose
    mean power is below MIN_POWER_RATIO of the strongest band of their level: on real records (CWRU) such
    bands, ~50 dB down, hold isolated electrical glitches whose kurtosis is the highest of the map but whose
    envelope carries no fault line (measured: BPFO-score AUROC vs healthy record 97 rises from 0.61 / 0.71 to
    1.00 / 0.99 for records 135 / 238).
    """
    x = _as_signal(x)
    X = np.fft.rfft(x - x.mean())
    X[0] = 0.0
    n_bins = X.size - 1  # bins 0 .. n_bins-1 tile [0, fs/2); the Nyquist bin is dropped
    tree = _tree(int(n_levels))
    K = np.full((len(tree), max(n for _, n in tree)), np.nan)
    power = np.abs(X[:n_bins]) ** 2
    for i, (_, n_bands) in enumerate(tree):
        edges = np.round(np.linspace(0, n_bins, n_bands + 1)).astype(int)
        band_power = np.array([power[a:b].mean() if b > a else 0.0 for a, b in zip(edges[:-1], edges[1:],
                                                                                   strict=True)])
        for j in range(n_bands):
            # a band far below the strongest of its level holds the record's glitches, not its machine: its
            # kurtosis is high but its envelope carries no fault line
            if edges[j + 1] - edges[j] >= _MIN_BAND_SAMPLES and band_power[j] >= MIN_POWER_RATIO * band_power.max():
                K[i, j] = _complex_envelope_kurtosis(X[edges[j]:edges[j + 1]])
    if np.all(np.isnan(K)):
        raise ValueError(f"x has {x.size} samples; too few for a kurtogram (need >= {2 * _MIN_BAND_SAMPLES})")
    best = np.unravel_index(np.nanargmax(K), K.shape)
    i, j = int(best[0]), int(best[1])
    level, n_bands = tree[i]
    width = fs_hz / 2 / n_bands
    return Kurtogram(centre_hz=(j + 0.5) * width, bandwidth_hz=width, level=level, kurtosis=K,
                     levels=np.array([lv for lv, _ in tree]), fs_hz=float(fs_hz))


def squared_envelope_spectrum(x: npt.ArrayLike, fs_hz: float, band_hz: tuple[float, float] | None = None,
                              n_levels: int = 6) -> tuple[np.ndarray, np.ndarray]:
    """Squared envelope spectrum of ``x`` in a band [Hz]: (frequencies [Hz], amplitude).

    Parameters
    ----------
    x : array_like
        1-D signal [u].
    fs_hz : float
        Sampling rate [Hz].
    band_hz : (float, float), optional
        Band-pass edges [Hz]; None: the best band of :func:`fast_kurtogram`.
    n_levels : int
        Kurtogram depth when ``band_hz`` is None.

    Returns
    -------
    freqs_hz : numpy.ndarray
        Frequencies [Hz] of the rFFT bins, spaced fs / n.
    amplitude : numpy.ndarray
        One-sided amplitude of the squared envelope [u^2] per bin (a line of amplitude A in the squared
        envelope reads A).

    Notes
    -----
    With a(t) the analytic signal of the ideally band-passed x (its positive-frequency bins in the band,
    doubled), the squared envelope is e(t) = ``|a(t)|^2`` and ::

        SES(f) = 2 |FFT(e - <e>)|(f) / n,

    (Randall & Antoni 2011): impacts that excite the band show as lines at their repetition frequency.
    """
    x = _as_signal(x)
    if band_hz is None:
        band_hz = fast_kurtogram(x, fs_hz, n_levels).band_hz
    e = squared_envelope(x, fs_hz, band_hz)
    return np.fft.rfftfreq(x.size, 1.0 / fs_hz), 2.0 * np.abs(np.fft.rfft(e - e.mean())) / x.size


def squared_envelope(x: npt.ArrayLike, fs_hz: float, band_hz: tuple[float, float]) -> np.ndarray:
    """Squared envelope e(t) = |a(t)|^2 of ``x`` ideally band-passed to ``band_hz`` [u^2], one value per sample.

    Parameters
    ----------
    x : array_like
        1-D signal [u].
    fs_hz : float
        Sampling rate [Hz].
    band_hz : (float, float)
        Band-pass edges [Hz].

    Notes
    -----
    a(t) is the analytic signal of the band: the positive-frequency rFFT bins of the mean-removed x inside the
    band, doubled, transformed back (band-pass and Hilbert transform at once); :func:`squared_envelope_spectrum`
    is the spectrum of e.
    """
    x = _as_signal(x)
    lo, hi = _check_band(band_hz, fs_hz)
    n = x.size
    X = np.fft.rfft(x - x.mean())
    f = np.fft.rfftfreq(n, 1.0 / fs_hz)
    A = np.zeros(n, dtype=complex)
    keep = (f >= lo) & (f <= hi) & (f > 0) & (f < fs_hz / 2)
    A[:X.size][keep] = 2.0 * X[keep]  # one-sided spectrum, doubled: band-pass and Hilbert transform at once
    return np.abs(np.fft.ifft(A)) ** 2


def order_spectrum(x: npt.ArrayLike, fs_hz: float, rpm: float, band_hz: tuple[float, float] | None = None,
                   max_order: float = 20.0, resolution: float = 0.01,
                   n_levels: int = 6) -> tuple[np.ndarray, np.ndarray]:
    """Squared envelope spectrum on a grid of shaft orders f / f_r, so that spectra at different speeds pool.

    Parameters
    ----------
    x : array_like
        1-D signal [u].
    fs_hz : float
        Sampling rate [Hz].
    rpm : float
        Shaft speed [rev/min]; f_r = rpm / 60 [Hz].
    band_hz : (float, float), optional
        Band-pass edges [Hz]; None: the kurtogram's best band.
    max_order, resolution : float
        The grid 0, resolution, ..., max_order [orders].
    n_levels : int
        Kurtogram depth when ``band_hz`` is None.

    Returns
    -------
    orders : numpy.ndarray
        The order grid [-].
    amplitude : numpy.ndarray
        SES amplitude [u^2] at each order.

    Notes
    -----
    Order o is frequency o f_r. Where several SES bins fall in one grid cell [o - r/2, o + r/2) f_r the
    cell takes their maximum (a line is not averaged away); where none does (a grid finer than fs / n) the
    SES is linearly interpolated at o f_r.
    """
    f_r = check_positive("rpm", rpm) / 60.0
    f, s = squared_envelope_spectrum(x, fs_hz, band_hz, n_levels)
    orders = np.arange(0.0, max_order + resolution / 2, resolution)
    out = np.interp(orders * f_r, f, s)
    cell = np.round(f / f_r / resolution).astype(np.int64)
    inside = cell < orders.size
    pooled = np.full(orders.size, -np.inf)
    np.maximum.at(pooled, cell[inside], s[inside])
    hit = np.isfinite(pooled)
    out[hit] = pooled[hit]
    return orders, out


def line_to_background_db(f_hz: np.ndarray, ses: np.ndarray, centre_hz: float, half_width_hz: float,
                          background: float = 0.10) -> float:
    """Height of a spectral line over the local background [dB].

    Parameters
    ----------
    f_hz, ses : numpy.ndarray
        A spectrum: bin frequencies [Hz] and amplitudes.
    centre_hz : float
        Expected line frequency [Hz].
    half_width_hz : float
        The line is the largest bin within +-half_width_hz [Hz] (slip); at least the nearest bin.
    background : float
        The background is the median over +-background * centre_hz (at least +-5 bins).

    Notes
    -----
    R = 20 log10(max_{|f - f_c| <= w} SES / median_{|f - f_c| <= b f_c} SES) [dB].
    """
    df = f_hz[1] - f_hz[0]
    d = np.abs(f_hz - centre_hz)
    valid = f_hz > 0  # the DC bin of a mean-removed envelope is 0 by construction
    peak = ses[valid & (d <= max(half_width_hz, df / 2))]
    if peak.size == 0:
        return 0.0  # the line is beyond the spectrum
    bg = ses[valid & (d <= max(background * centre_hz, _MIN_BACKGROUND_BINS * df))]
    return float(20 * np.log10(max(peak.max(), _TINY) / max(np.median(bg), _TINY)))


def _as_signal(x) -> np.ndarray:
    x = np.asarray(x, dtype=float)
    if x.ndim != 1 or x.size < 4:
        raise ValueError(f"signal must be a 1-D array of >= 4 samples; got shape {x.shape}")
    return x


def _check_band(band_hz, fs_hz: float) -> tuple[float, float]:
    lo, hi = (float(b) for b in band_hz)
    if not 0 <= lo < hi or lo >= fs_hz / 2:
        raise ValueError(f"band_hz={tuple(band_hz)!r} is out of range; need 0 <= low < high, low < {fs_hz / 2:g} Hz")
    return lo, hi
