"""Fidelity metrics: how close a simulated signal comes to a measured one (numpy only).

Definitions, for a real series ``x`` and a simulated ``s`` at the same sample times:

* ``r2``: the share of the real signal's variance the simulated one explains,
  R² = 1 - Σ(x - s)² / Σ(x - x̄)²; 1 is a perfect match, 0 what the real mean alone achieves,
  and it is negative when the simulation is further from the data than that mean.
* ``rms``: the root mean square of a series (of an error, here).
* ``frequency_response``: Welch's cross-spectral estimate of a linear response from an input
  ``u`` to an output ``y`` sampled at ``fs_hz``, H(f) = P_uy(f) / P_uu(f), with the coherence
  γ²(f) = |P_uy|² / (P_uu P_yy): the share of the output's power at f that is linear in the
  input (1 for a noiseless linear system, lower with noise or nonlinearity).
* ``mismatch_cost``: Tischler's cost J of a model's response T_c against a measured T
  (Tischler & Remple, *Aircraft and Rotorcraft System Identification*, 2nd ed., AIAA 2012,
  ch. 11, the CIFER/NAVFIT cost): J = (20/n) Σ W_γ [W_g (|T_c| - |T|)² + W_p (∠T_c - ∠T)²],
  magnitudes in dB, phases in degrees, W_g = 1, W_p = 0.01745, W_γ = (1.58 (1 - exp(-γ²)))²
  from the measured response's coherence, over the n frequency points where that coherence is
  at least 0.6. The book's guide: J <= 100 is an acceptable model, J <= 50 nearly
  indistinguishable from the flight data.
* ``band_power``: the power of a series in a frequency band (Welch PSD integrated over it).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

# Tischler & Remple (2012), ch. 11: the weights of the mismatch cost and its coherence gate.
W_GAIN = 1.0  # per dB²
W_PHASE = 0.01745  # per deg²: 1 dB of gain weighs as 7.57 deg of phase
COHERENCE_MIN = 0.6
# Welch segments: 128 samples (12.8 s at the log's 10 Hz: 0.078 Hz resolution), half overlapping.
SEGMENT_SAMPLES = 128


def r2(real: np.ndarray, sim: np.ndarray) -> float:
    """R² = 1 - Σ(real - sim)² / Σ(real - mean(real))²; NaN when the real series is constant."""
    real, sim = np.asarray(real, dtype=float), np.asarray(sim, dtype=float)
    spread = float(np.sum((real - real.mean()) ** 2))
    if spread == 0.0:
        return float("nan")
    return 1.0 - float(np.sum((real - sim) ** 2)) / spread


def rms(e: np.ndarray) -> float:
    """sqrt(mean(e²))."""
    return float(np.sqrt(np.mean(np.asarray(e, dtype=float) ** 2)))


@dataclass(frozen=True)
class Response:
    """A frequency response: H at ``f_hz`` (complex, output per input unit) and its coherence."""

    f_hz: np.ndarray
    h: np.ndarray
    coherence: np.ndarray
    input_power: np.ndarray | None = None  # Welch's P_uu at f_hz (input unit² per segment)

    def where(self, keep: np.ndarray) -> Response:
        """The response at the frequencies ``keep`` (a boolean mask over ``f_hz``)."""
        p = None if self.input_power is None else self.input_power[keep]
        return Response(self.f_hz[keep], self.h[keep], self.coherence[keep], p)

    @property
    def gain_db(self) -> np.ndarray:
        return 20.0 * np.log10(np.abs(self.h))

    @property
    def phase_deg(self) -> np.ndarray:
        """In (-180, 180] deg: not unwrapped, since one point of low coherence would shift every
        point above it by a turn (the closed-loop lags compared here stay within half a turn)."""
        return np.degrees(np.angle(self.h))


def _segments(x: np.ndarray, n: int) -> np.ndarray:
    """(k, n): Hann-windowed, mean-removed, half-overlapping segments' spectra (rfft)."""
    step = max(n // 2, 1)
    starts = range(0, len(x) - n + 1, step)
    seg = np.stack([x[s : s + n] for s in starts])
    seg = seg - seg.mean(axis=1, keepdims=True)
    return np.fft.rfft(seg * np.hanning(n), axis=1)


def _segment_samples(length: int, segment: int | None) -> int:
    n = min(segment or SEGMENT_SAMPLES, length)
    if n < 8:
        raise ValueError(f"a frequency response needs at least 8 samples, got {length}")
    return n


def frequency_response(
    u: np.ndarray, y: np.ndarray, fs_hz: float, segment: int | None = None
) -> Response:
    """Welch's H = P_uy / P_uu and γ² = |P_uy|² / (P_uu P_yy) from input ``u`` to output ``y``.

    Parameters
    ----------
    u, y : ndarray
        Uniformly sampled input and output, same length.
    fs_hz : float
        Their sample rate, Hz.
    segment : int, optional
        Samples per Welch segment (Hann window, 50 % overlap); default :data:`SEGMENT_SAMPLES`,
        or the whole series if shorter. The zero-frequency point is left out.
    """
    return records_response([(u, y)], fs_hz, segment)


def records_response(
    records: Sequence[tuple[np.ndarray, np.ndarray]], fs_hz: float, segment: int | None = None
) -> Response:
    """:func:`frequency_response` of several separate records (input, output) of one system:
    Welch's average over the segments of all of them, none spanning two records (the gaps
    between held-out windows are not data). ``segment`` at most the shortest record's length."""
    pairs = [(np.asarray(u, dtype=float), np.asarray(y, dtype=float)) for u, y in records]
    for u, y in pairs:
        if u.shape != y.shape:
            raise ValueError(f"input and output differ in length: {u.shape} vs {y.shape}")
    n = _segment_samples(min(len(u) for u, _ in pairs), segment)
    fu = np.concatenate([_segments(u, n) for u, _ in pairs])
    fy = np.concatenate([_segments(y, n) for _, y in pairs])
    puu = np.mean(np.abs(fu) ** 2, axis=0)
    pyy = np.mean(np.abs(fy) ** 2, axis=0)
    puy = np.mean(np.conj(fu) * fy, axis=0)
    f = np.fft.rfftfreq(n, 1.0 / fs_hz)
    with np.errstate(divide="ignore", invalid="ignore"):
        h = puy / puu
        coh = np.abs(puy) ** 2 / (puu * pyy)
    return Response(f[1:], h[1:], np.nan_to_num(coh[1:]), puu[1:])


def psd(x: np.ndarray, fs_hz: float, segment: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Welch's one-sided power spectral density (unit² / Hz) of ``x``: (f_hz, psd)."""
    x = np.asarray(x, dtype=float)
    n = _segment_samples(len(x), segment)
    w = np.hanning(n)
    p = np.mean(np.abs(_segments(x, n)) ** 2, axis=0) / (fs_hz * np.sum(w**2))
    p[1:] *= 2.0  # one-sided: the negative frequencies' power folded in (Nyquist too, near enough)
    return np.fft.rfftfreq(n, 1.0 / fs_hz), p


def band_power(
    x: np.ndarray, fs_hz: float, band_hz: tuple[float, float], segment: int | None = None
) -> float:
    """∫ PSD df over ``lo <= f < hi`` (unit²): the power of ``x`` in the band."""
    f, p = psd(x, fs_hz, segment)
    keep = (f >= band_hz[0]) & (f < band_hz[1])
    return float(np.sum(p[keep]) * (f[1] - f[0]))


def mismatch_cost(model: Response, measured: Response) -> tuple[float, int]:
    """Tischler's J of ``model`` against ``measured`` (same frequencies) and its n points.

    Over the points where the measured coherence is at least :data:`COHERENCE_MIN`;
    J = NaN with n = 0 where there is none. Phase differences are wrapped to (-180, 180] deg.
    """
    if not np.array_equal(model.f_hz, measured.f_hz):
        raise ValueError("the two responses are on different frequency points")
    gate = measured.coherence >= COHERENCE_MIN
    n = int(np.count_nonzero(gate))
    if n == 0:
        return float("nan"), 0
    dg = (model.gain_db - measured.gain_db)[gate]
    dp = np.degrees(np.angle(model.h[gate] / measured.h[gate]))  # wrapped difference
    w = (1.58 * (1.0 - np.exp(-measured.coherence[gate]))) ** 2
    return float(20.0 / n * np.sum(w * (W_GAIN * dg**2 + W_PHASE * dp**2))), n


def phase_at(resp: Response, f_hz: float) -> float:
    """The phase (deg, in (-180, 180]) of H linearly interpolated (as a complex number) to
    ``f_hz``."""
    h = np.interp(f_hz, resp.f_hz, resp.h.real) + 1j * np.interp(f_hz, resp.f_hz, resp.h.imag)
    return float(np.degrees(np.angle(h)))


def uniform(t_s: np.ndarray, x: np.ndarray, fs_hz: float) -> np.ndarray:
    """``x`` sampled at ``t_s`` (increasing, jittered) interpolated onto a uniform ``fs_hz`` grid
    from ``t_s[0]``: Welch's estimates assume uniform samples; the log's 10 Hz records jitter
    by a few ms."""
    grid = t_s[0] + np.arange(int(np.floor((t_s[-1] - t_s[0]) * fs_hz)) + 1) / fs_hz
    return np.interp(grid, t_s, x)
