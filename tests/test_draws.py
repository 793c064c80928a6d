"""fill_standard_normal gives numpy's numbers whichever path it takes."""

from __future__ import annotations

import numpy as np

from embodied.draws import NUMBA_FROM, NormalBlocks, fill_standard_normal


def test_both_paths_give_numpys_numbers_and_leave_the_same_state():
    mine, ref = np.random.default_rng(11), np.random.default_rng(11)
    for size in (1, 7, NUMBA_FROM - 1, NUMBA_FROM, 3 * NUMBA_FROM + 5, 0, 12):
        out = np.zeros((size, 1)) if size % 2 else np.zeros(size)
        fill_standard_normal(mine, out)
        np.testing.assert_array_equal(out.reshape(-1), ref.standard_normal(size))
        np.testing.assert_array_equal(mine.random(2), ref.random(2))
    assert mine.bit_generator.state == ref.bit_generator.state


def test_blocks_serve_the_per_step_numbers_and_resume_mid_block():
    for size in (5, 400, NUMBA_FROM + 1):
        blocks, ref = NormalBlocks(size), np.random.default_rng(3)
        rng = np.random.default_rng(3)
        assert blocks.k == {5: 64, 400: 21, NUMBA_FROM + 1: 1}[size]
        out = np.zeros(size)
        for step in range(2 * blocks.k + 3):
            blocks.next(rng, out)
            np.testing.assert_array_equal(out, ref.standard_normal(size))
            if step == blocks.k + 1:
                saved, saved_rng = blocks.state(), rng.bit_generator.state
        # a copy restored from the saved state continues exactly as the original did
        again = NormalBlocks(size)
        again.set_state(saved)
        rng2 = np.random.default_rng(0)
        rng2.bit_generator.state = saved_rng
        ref2 = np.random.default_rng(3)
        ref2.standard_normal(size * (blocks.k + 2))
        for _ in range(blocks.k + 2):
            again.next(rng2, out)
            np.testing.assert_array_equal(out, ref2.standard_normal(size))
