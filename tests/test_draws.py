"""The step's compiled draws give numpy's numbers and leave numpy's state, in blocks too."""

from __future__ import annotations

import numpy as np

from embodied.draws import (
    NUMBA_FROM,
    Draws,
    IntegerBlocks,
    NormalBlocks,
    bitgen_handle,
    fill_standard_normal,
    fill_uniform,
)


def test_compiled_fills_give_numpys_numbers_and_leave_the_same_state():
    mine, ref = np.random.default_rng(11), np.random.default_rng(11)
    for size in (1, 7, NUMBA_FROM - 1, NUMBA_FROM, 3 * NUMBA_FROM + 5, 0, 12, 40_000):
        out = np.zeros((size, 1)) if size % 2 else np.zeros(size)
        fill_standard_normal(mine, out)
        np.testing.assert_array_equal(out.reshape(-1), ref.standard_normal(size))
        fill_uniform(mine, out)
        np.testing.assert_array_equal(out.reshape(-1), ref.random(size))
        # numpy's own calls on the same generator carry on from where the kernels left it
        np.testing.assert_array_equal(mine.random(2), ref.random(2))
        np.testing.assert_array_equal(mine.integers(9, size=3), ref.integers(9, size=3))
    assert mine.bit_generator.state == ref.bit_generator.state


def test_handles_follow_their_generator_and_its_restored_state():
    a, b = np.random.default_rng(4), np.random.default_rng(4)
    assert bitgen_handle(a) is bitgen_handle(a)
    assert not np.array_equal(bitgen_handle(a), bitgen_handle(b))
    start = a.bit_generator.state
    first = Draws().normal(a, 500).copy()
    np.testing.assert_array_equal(Draws().normal(b, 500), first)
    a.bit_generator.state = start  # restored in place: the same handle draws again
    np.testing.assert_array_equal(Draws().normal(a, 500), first)
    for seed in range(40):  # generators made and dropped: ids may be reused
        g, r = np.random.default_rng(seed), np.random.default_rng(seed)
        np.testing.assert_array_equal(Draws().uniform(g, 3), r.random(3))


def test_draws_buffer_grows_and_serves_views():
    d, ref = Draws(), np.random.default_rng(2)
    rng = np.random.default_rng(2)
    for n in (3, 100, 0, 7, 1000):
        np.testing.assert_array_equal(d.uniform(rng, n), ref.random(n))
        np.testing.assert_array_equal(d.normal(rng, n), ref.standard_normal(n))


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


def test_integer_blocks_give_the_scalar_draws_and_resume_mid_block():
    for high in (1, 2, 7, 100, 10_000, 2**31, 2**33):
        blocks, rng, ref = (
            IntegerBlocks(high, k=8),
            np.random.default_rng(5),
            np.random.default_rng(5),
        )
        got = []
        for step in range(19):
            got.append(blocks.next(rng))
            if step == 10:
                saved, saved_rng = blocks.state(), rng.bit_generator.state
        assert got == [int(ref.integers(high)) for _ in range(19)]
        # the generator ends where 24 scalar draws (three blocks) leave it
        ref.integers(high, size=5)
        assert rng.bit_generator.state == ref.bit_generator.state
        again, rng2 = IntegerBlocks(high, k=8), np.random.default_rng(0)
        again.set_state(saved)
        rng2.bit_generator.state = saved_rng
        assert [again.next(rng2) for _ in range(8)] == got[11:19]


def test_integer_blocks_resume_from_a_state_without_blocks():
    # a checkpoint from before the blocks saved the generator after scalar draws only
    rng, ref = np.random.default_rng(9), np.random.default_rng(9)
    [ref.integers(50) for _ in range(3)]
    rng.bit_generator.state = ref.bit_generator.state
    blocks = IntegerBlocks(50)
    blocks.set_state(None)
    assert [blocks.next(rng) for _ in range(70)] == [int(ref.integers(50)) for _ in range(70)]
