"""The compiled CSV formatter writes exactly what Python's % formatting writes."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from embodied.textrows import _POW10, FLOAT, INT, _format_rows, format_rows, row_template


def _python(ints: np.ndarray, floats: np.ndarray, layout: np.ndarray) -> str:
    template = row_template(layout)
    out = []
    for i, f in zip(ints.tolist(), floats.tolist(), strict=True):
        out.append(template % tuple(i[c] if k == INT else f[c] for k, c, _ in layout.tolist()))
    return "".join(out)


def _floats_only(values: np.ndarray, prec: int) -> tuple[str, str]:
    floats = np.asarray(values, dtype=np.float64).reshape(-1, 1)
    ints = np.zeros((len(floats), 0), dtype=np.int64)
    layout = np.array([[FLOAT, 0, prec]])
    return format_rows(ints, floats, layout), _python(ints, floats, layout)


def _boundaries(prec: int) -> np.ndarray:
    """Powers of ten and exact halves, with their neighbouring doubles."""
    base = [10.0**k for k in range(-12, 25)]
    base += [(2 * k + 1) * 0.5 * 10.0**e for k in range(1, 30) for e in range(-prec - 3, 3)]
    base += [1 - 10.0**-prec / 2, 10.0**prec - 0.5, 9.5, 0.5, 1.5, 2.5, 0.0001, 9.99995e-5]
    vals = np.array(base)
    near = [vals, np.nextafter(vals, np.inf), np.nextafter(vals, -np.inf)]
    return np.concatenate(near + [-v for v in near])


@pytest.mark.parametrize("prec", [1, 6, 10, 15])
def test_floats_match_python_over_many_values(prec):
    rng = np.random.default_rng(prec)
    n = 40_000
    values = np.concatenate(
        [
            rng.uniform(-1, 1, n),
            rng.normal(size=n) * 10.0 ** rng.integers(-25, 25, n),
            rng.integers(-(10**8), 10**8, n).astype(np.float64),
            np.round(rng.uniform(0, 10, n), prec) + 0.5 * 10.0**-prec,
            rng.integers(0, 2**63 - 1, n).view(np.float64),
            _boundaries(prec),
            [0.0, -0.0, math.nan, -math.nan, math.inf, -math.inf, 5e-324, -5e-324],
            [1.7976931348623157e308, 2.2250738585072014e-308, 123456789012345.6],
        ]
    )
    got, want = _floats_only(values, prec)
    assert got == want


@settings(max_examples=300, deadline=None)
@given(st.lists(st.floats(allow_nan=True, allow_infinity=True), min_size=1, max_size=50))
def test_floats_match_python_for_any_double(values):
    for prec in (6, 10):
        got, want = _floats_only(np.array(values), prec)
        assert got == want


def test_ints_and_mixed_rows_match_python():
    rng = np.random.default_rng(3)
    m = 5_000
    ints = rng.integers(-(2**63), 2**63 - 1, (m, 3), dtype=np.int64)
    ints[:10] = [[0, -1, 2**63 - 1]] * 10
    ints[10, 0] = -(2**63)
    floats = rng.normal(size=(m, 2))
    floats[20, 1] = 1e-40  # outside the exact powers of ten: formatted by Python
    layout = np.array([[INT, 0, 0], [FLOAT, 1, 6], [INT, 2, 0], [FLOAT, 0, 10], [INT, 1, 0]])
    assert format_rows(ints, floats, layout) == _python(ints, floats, layout)


def test_uncertain_rows_are_marked_and_left_empty():
    floats = np.array([[0.25], [1e-40], [2.5]])
    ints = np.zeros((3, 0), dtype=np.int64)
    layout = np.array([[FLOAT, 0, 6]])
    buf = np.empty(100, dtype=np.uint8)
    ends = np.empty(3, dtype=np.int64)
    bad = np.zeros(3, dtype=np.bool_)
    n = _format_rows(ints, floats, layout, _POW10, buf, ends, bad)
    assert bad.tolist() == [False, True, False]
    assert buf[:n].tobytes() == b"0.25\n2.5\n"
    assert ends.tolist() == [5, 5, 9]
    assert format_rows(ints, floats, layout) == "0.25\n1e-40\n2.5\n"


def test_precision_out_of_range_is_refused():
    with pytest.raises(ValueError, match="precision"):
        format_rows(np.zeros((1, 0), dtype=np.int64), np.zeros((1, 1)), np.array([[FLOAT, 0, 16]]))
    assert (
        format_rows(np.zeros((0, 1), dtype=np.int64), np.zeros((0, 1)), np.array([[INT, 0, 0]]))
        == ""
    )
