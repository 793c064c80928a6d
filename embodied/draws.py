"""Gaussian draws for the step: the same numbers as numpy's, faster for large batches.

numpy's ``Generator.standard_normal(out=...)`` costs about 11 ns a number on our 2-core
machines; numba's implementation of the same Generator method (the same ziggurat on the
same bit generator state) costs about 4 ns, but passing a Generator into a compiled
function costs about 10 us. :func:`fill_standard_normal` therefore calls numba for
batches of :data:`NUMBA_FROM` numbers or more and numpy below; both leave the generator
in the same state, so the choice never changes a run (``tests/test_draws.py``).
"""

from __future__ import annotations

import numba as nb
import numpy as np

__all__ = ["NUMBA_FROM", "fill_standard_normal"]

NUMBA_FROM = 3000


@nb.njit(cache=True)
def _fill(rng, flat):  # pragma: no cover
    for i in range(flat.shape[0]):
        flat[i] = rng.standard_normal()


def fill_standard_normal(rng: np.random.Generator, out: np.ndarray) -> None:
    """Fill the C-contiguous float64 array ``out`` with standard normal draws from ``rng``."""
    if out.size >= NUMBA_FROM:
        _fill(rng, out.reshape(-1))
    elif out.size:
        rng.standard_normal(out=out)
