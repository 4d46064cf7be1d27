"""Block bootstrap and least squares, shared by the fits."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .windows import FIT_WINDOWS_S, Window

BLOCK_S = 1.0
BOOTSTRAP_N = 400
SEED = 171


def _blocks(t: np.ndarray, window: Window) -> np.ndarray:
    return np.floor((t - window[0]) / BLOCK_S).astype(int)


@dataclass(frozen=True)
class _Design:
    """Rows of a fit, each tagged with its bootstrap block (1 s, numbered across windows)."""

    block: np.ndarray  # (N,) block number per row
    stratum: np.ndarray  # (n_blocks,) fit window of each block

    @classmethod
    def of(cls, parts: list[tuple[np.ndarray, int]]) -> _Design:
        """``parts``: (row times, window index) per segment, in row order."""
        blocks, strata, offset = [], [], 0
        for t, w in parts:
            b = _blocks(t, FIT_WINDOWS_S[w])
            uniq, inv = np.unique(b, return_inverse=True)
            blocks.append(inv + offset)
            strata.append(np.full(len(uniq), w))
            offset += len(uniq)
        return cls(np.concatenate(blocks), np.concatenate(strata))

    @property
    def n_blocks(self) -> int:
        return len(self.stratum)

    def counts(self, n: int = BOOTSTRAP_N, seed: int = SEED) -> np.ndarray:
        """(n, n_blocks) block multiplicities, resampled within each fit window."""
        rng = np.random.default_rng(seed)
        out = np.zeros((n, self.n_blocks))
        for w in np.unique(self.stratum):
            idx = np.flatnonzero(self.stratum == w)
            draws = rng.integers(0, len(idx), size=(n, len(idx)))
            for k in range(n):
                np.add.at(out[k], idx[draws[k]], 1.0)
        return out

    def weights(self, n: int = BOOTSTRAP_N, seed: int = SEED) -> np.ndarray:
        """(n, N) row weights: each row weighs as often as its block was drawn."""
        return self.counts(n, seed)[:, self.block]


def _bootstrap_std(estimate: Callable[[np.ndarray], np.ndarray], design: _Design) -> np.ndarray:
    reps = np.array([estimate(w) for w in design.weights()])
    return reps.std(axis=0, ddof=1)


def _wls(x: np.ndarray, y: np.ndarray, w: np.ndarray | None = None) -> np.ndarray:
    if w is None:
        return np.linalg.lstsq(x, y, rcond=None)[0]
    s = np.sqrt(w)
    return np.linalg.lstsq(x * s[:, None], y * s, rcond=None)[0]


def _r2(y: np.ndarray, fit: np.ndarray) -> float:
    return float(1.0 - np.sum((y - fit) ** 2) / np.sum((y - np.mean(y)) ** 2))


def _rms(r: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(r))))


def _block_r2(design: _Design, y: np.ndarray, fit: np.ndarray) -> float:
    n = np.bincount(design.block)
    ym = np.bincount(design.block, y) / n
    fm = np.bincount(design.block, fit) / n
    return _r2(ym, fm)
