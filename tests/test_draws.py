"""fill_standard_normal gives numpy's numbers whichever path it takes."""

from __future__ import annotations

import numpy as np

from embodied.draws import NUMBA_FROM, fill_standard_normal


def test_both_paths_give_numpys_numbers_and_leave_the_same_state():
    mine, ref = np.random.default_rng(11), np.random.default_rng(11)
    for size in (1, 7, NUMBA_FROM - 1, NUMBA_FROM, 3 * NUMBA_FROM + 5, 0, 12):
        out = np.zeros((size, 1)) if size % 2 else np.zeros(size)
        fill_standard_normal(mine, out)
        np.testing.assert_array_equal(out.reshape(-1), ref.standard_normal(size))
        np.testing.assert_array_equal(mine.random(2), ref.random(2))
    assert mine.bit_generator.state == ref.bit_generator.state
