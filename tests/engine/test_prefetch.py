"""The prefetch hints compile for the arrays the kernels pass and change nothing."""
import numpy as np
import pytest
from numba import njit
from numba.core.errors import TypingError

from soilbin.engine.prefetch import prefetch_elem, prefetch_item, prefetch_row


@njit
def _sum_with_prefetch(a, ahead):
    s = 0.0
    last = a.shape[0] - 1
    for i in range(a.shape[0]):
        prefetch_row(a, min(i + ahead, last))
        s += a[i, 0]
    return s


@njit
def _gather_with_prefetch(a, b, index, ahead):
    """Sum of ``a[index[q], 1] + b[index[q]]``, prefetching ``ahead`` entries further."""
    s = 0.0
    last = index.shape[0] - 1
    for q in range(index.shape[0]):
        far = index[min(q + ahead, last)]
        prefetch_item(a, far, 1)
        prefetch_elem(b, far)
        s += a[index[q], 1] + b[index[q]]
    return s


@pytest.mark.parametrize("dtype", [np.float64, np.int64])
def test_prefetch_changes_no_result(dtype):
    a = np.arange(40, dtype=dtype).reshape(20, 2)
    before = a.copy()
    assert _sum_with_prefetch(a, 3) == a[:, 0].sum()
    assert _sum_with_prefetch(a[::2], 7) == a[::2, 0].sum()  # a strided view
    assert np.array_equal(a, before)
    b = np.arange(20, dtype=dtype)
    index = np.random.default_rng(1).permutation(20)
    assert _gather_with_prefetch(a, b, index, 4) == a[index, 1].sum() + b.sum()
    assert np.array_equal(a, before)


def test_prefetch_refuses_arrays_of_the_wrong_dimension():
    @njit
    def one_d(a):
        prefetch_row(a, 0)

    @njit
    def two_d(a):
        prefetch_elem(a, 0)

    with pytest.raises(TypingError):
        one_d(np.zeros(3))
    with pytest.raises(TypingError):
        two_d(np.zeros((3, 2)))
