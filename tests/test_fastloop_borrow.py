"""usv_mj/fastloop_borrow.py: the same arrays, without reference counts. (That the plant block
with borrowed arguments still runs bit for bit the Python loop's runs is what
tests/test_fastloop_records.py, tests/test_fastloop_plant.py and tests/test_digests.py check.)"""
from __future__ import annotations

import numba
import numpy as np

from usv_mj.fastloop_borrow import borrowed, borrowed_null, meminfo_is_null


@numba.njit
def _write_through(args):
    a, (b, scale), k = borrowed(args)
    for i in range(a.shape[0]):
        a[i] = scale * b[i, k]
    view = b[1]  # a view of a borrowed array is borrowed too
    view[0] = -1.0
    return meminfo_is_null(a), meminfo_is_null(view), meminfo_is_null(args[0])


def test_borrowed_arrays_carry_no_count_and_the_originals_still_do():
    assert borrowed_null(np.zeros(3))
    assert not meminfo_is_null(np.zeros(3))


def test_reads_and_writes_go_to_the_callers_arrays_in_nested_tuples():
    base = np.arange(12.0).reshape(4, 3)
    a, b = np.zeros(4), base[:, ::-1]  # a strided view: strides kept
    expected_a = 2.0 * base[:, 1]
    a_null, view_null, original_null = _write_through((a, (b, 2.0), 1))
    assert a_null and view_null and not original_null
    assert np.array_equal(a, expected_a)
    assert b[1, 0] == -1.0 and base[1, 2] == -1.0
