"""The anti-alias filter: the engine's dense output on its fine grid (an integer multiple m of the output rate, at
least 200 kHz) low-passed and decimated to the output rate, zero delay (docs/model.md, "Dense output and the
output grid")."""

from __future__ import annotations

import functools
from typing import Any

import numba as nb
import numpy as np
from scipy import fft, signal


class _Decimated:
    """Fine-grid channels, anti-aliased and decimated when first asked for (see ``_decimate``)."""

    def __init__(self, fine: np.ndarray, m: int, start: int, n: int):
        self._fine: Any = fine  # None once decimated
        self._m, self._start, self._n = m, start, n
        self._coarse: np.ndarray | None = None

    def get(self) -> np.ndarray:
        if self._coarse is None:
            self._coarse = _decimate(self._fine, self._m)[..., self._start:self._start + self._n]
            self._fine = None
        return self._coarse


def _decimate(x: np.ndarray, m: int) -> np.ndarray:
    """Anti-alias filter along the last axis and keep every m-th sample (zero delay).

    Linear-phase FIR, flat to 0.40 fs_out and > 80 dB down from 0.50 fs_out (Kaiser window,
    transition 0.1 fs_out), applied in the frequency domain: one real FFT of the zero-padded fine
    signal, the filter's response, and an inverse FFT of only the output band. What that leaves out
    (the aliases of the band above 0.5 fs_out) is the filter's stopband, more than 80 dB down.
    """
    nfft, response = _aa_response(x.shape[-1], m)
    workers = nb.get_num_threads()
    spec = fft.rfft(x.astype(np.float64), nfft, axis=-1, workers=workers)[..., :response.size] * response
    return fft.irfft(spec, nfft // m, axis=-1, workers=workers)[..., :x.shape[-1] // m] / m


@functools.lru_cache(maxsize=8)
def _aa_response(n: int, m: int) -> tuple[int, np.ndarray]:
    """FFT length (no wrap-around, a multiple of 2m) and the filter's response over the output band."""
    h = signal.firwin(110 * m + 1, 0.9 / m, window=("kaiser", 8.0))
    half = len(h) // 2
    nfft = 2 * m * fft.next_fast_len(-(-(n + half) // (2 * m)), real=True)
    hc = np.zeros(nfft)
    hc[:half + 1], hc[-half:] = h[half:], h[:half]  # centred: zero delay
    return nfft, fft.rfft(hc)[:nfft // (2 * m) + 1]
