"""The prefetch hint compiles for the arrays the kernels pass and changes nothing."""
import numpy as np
import pytest
from numba import njit
from numba.core.errors import TypingError

from soilbin.engine.prefetch import prefetch_row


@njit
def _sum_with_prefetch(a, ahead):
    s = 0.0
    last = a.shape[0] - 1
    for i in range(a.shape[0]):
        prefetch_row(a, min(i + ahead, last))
        s += a[i, 0]
    return s


@pytest.mark.parametrize("dtype", [np.float64, np.int64])
def test_prefetch_changes_no_result(dtype):
    a = np.arange(40, dtype=dtype).reshape(20, 2)
    before = a.copy()
    assert _sum_with_prefetch(a, 3) == a[:, 0].sum()
    assert _sum_with_prefetch(a[::2], 7) == a[::2, 0].sum()  # a strided view
    assert np.array_equal(a, before)


def test_prefetch_refuses_what_is_not_a_row_of_a_2d_array():
    @njit
    def one_d(a):
        prefetch_row(a, 0)

    with pytest.raises(TypingError):
        one_d(np.zeros(3))
