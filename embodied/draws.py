"""Random draws for the step: the same numbers as numpy's, drawn in fewer, larger calls.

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

__all__ = ["BLOCK", "NUMBA_FROM", "IntegerBlocks", "NormalBlocks", "fill_standard_normal"]

NUMBA_FROM = 3000
BLOCK = 8192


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


class NormalBlocks:
    """``size`` standard normals per step from one generator, drawn ``k`` steps at a time.

    ``k`` is 1 when a step already needs :data:`NUMBA_FROM` numbers, else enough steps for
    :data:`BLOCK` numbers (at most 64): the numba call's fixed cost is then shared by k
    steps (at 100 robots' 1,100 sensor-noise numbers: 12.2 -> 6.8 us a step). The unused
    rows are part of the run's state (:meth:`state`), because the generator has already
    moved past them.
    """

    def __init__(self, size: int) -> None:
        self.k = 1 if size == 0 or size >= NUMBA_FROM else min(64, -(-BLOCK // size))
        self.block = np.zeros((self.k, size))
        self.next_row = self.k

    def advance(self, rng: np.random.Generator) -> int:
        """The row of :attr:`block` that holds this step's numbers (drawn when needed).

        Consumers keep views of the rows (made once) and use the one returned, so no
        step copies its numbers (at 1,000 robots 11,000 of them).
        """
        if self.next_row == self.k:
            fill_standard_normal(rng, self.block)
            self.next_row = 0
        self.next_row += 1
        return self.next_row - 1

    def next(self, rng: np.random.Generator, out: np.ndarray) -> None:
        """Copy this step's numbers into ``out`` (``size`` elements, C-contiguous)."""
        out.reshape(-1)[:] = self.block[self.advance(rng)]

    def state(self) -> tuple[np.ndarray, int]:
        return self.block.copy(), self.next_row

    def set_state(self, state: tuple[np.ndarray, int]) -> None:
        block, row = state
        self.block[...] = block
        self.next_row = int(row)


class IntegerBlocks:
    """One ``rng.integers(high)`` a step, drawn ``k`` steps at a time.

    ``rng.integers(high, size=k)`` gives exactly the numbers of k scalar calls and leaves
    the generator where they would (the same bounded draws, one per number;
    ``tests/test_draws.py``), and one call costs about what one scalar call does (1.6 us
    in a loop, about 5 us inside the step at 100 robots). As with :class:`NormalBlocks`,
    the unused numbers are part of the run's state (:meth:`state`).
    """

    def __init__(self, high: int, k: int = 64) -> None:
        self.high = int(high)
        self.k = int(k)
        self.values: list[int] = []
        self.next_row = self.k

    def next(self, rng: np.random.Generator) -> int:
        """This step's number in [0, high)."""
        if self.next_row == self.k:
            self.values = rng.integers(self.high, size=self.k).tolist()
            self.next_row = 0
        v = self.values[self.next_row]
        self.next_row += 1
        return v

    def state(self) -> tuple[np.ndarray, int]:
        return np.array(self.values, dtype=np.int64), self.next_row

    def set_state(self, state: tuple[np.ndarray, int] | None) -> None:
        """Restore :meth:`state`; ``None`` (a checkpoint from before the blocks) starts
        with an empty block, which continues the generator exactly."""
        if state is None:
            self.values, self.next_row = [], self.k
            return
        values, row = state
        self.values = [int(v) for v in values]
        self.next_row = int(row)
