"""The integrator's LU: on large systems it follows the factors' recorded sparsity; that must give bit for bit
what the dense loops give (the same operations in the same order, only the x - 0 * y terms skipped), on the
block-sparse Jacobians of the plants and on dense matrices, with row swaps."""
import numpy as np
import pytest

from clutch_sim_ros.core import integrator as I


def _arrowhead(rng, blocks=4, size=9, shared=4, swap=True):
    """Clutch blocks coupled through a few shared states (the shift plant's pattern), padded like mat[1]."""
    n = blocks * size + shared
    A = np.zeros((n + 8, n + 8))
    for b in range(blocks):
        s = slice(b * size, (b + 1) * size)
        A[s, s] = rng.normal(size=(size, size)) * (rng.random((size, size)) < 0.5)
        A[s, n - shared:n] = rng.normal(size=(size, shared))
        A[n - shared:n, s] = rng.normal(size=(shared, size)) * (rng.random((shared, size)) < 0.3)
    A[n - shared:n, n - shared:n] = rng.normal(size=(shared, shared))
    A[:n, :n] += np.diag(rng.uniform(0.1, 2.0, n) if swap else np.full(n, 20.0))
    return A, n


def _both(A, n, b):
    sparse, dense = A.copy(), A.copy()
    ps = np.zeros(I.piv_size(A.shape[0]), dtype=np.int64)
    pd = np.zeros(I.piv_size(A.shape[0]), dtype=np.int64)
    assert I._lu_factor(sparse, n, ps) and I._lu_factor_dense(dense, n, pd)
    xs, xd = b.copy(), b.copy()
    I._lu_solve(sparse, xs, n, ps)
    I._lu_solve_dense(dense, xd, n, pd)
    return sparse, dense, ps, pd, xs, xd


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("kind", ["arrowhead", "arrowhead_dominant", "dense"])
def test_sparse_lu_is_bit_identical_to_dense(seed, kind):
    rng = np.random.default_rng(seed)
    if kind == "dense":
        n = 30
        A = np.zeros((n + 3, n + 3))
        A[:n, :n] = rng.normal(size=(n, n))
    else:
        A, n = _arrowhead(rng, swap=kind == "arrowhead")
    assert n >= I.SPARSE_LU_MIN
    b = np.zeros(A.shape[0])
    b[:n] = rng.normal(size=n)
    sparse, dense, ps, pd, xs, xd = _both(A, n, b)
    assert np.array_equal(ps[:n], pd[:n])
    assert np.array_equal(sparse[:n, :n], dense[:n, :n])
    assert np.array_equal(xs, xd)
    # and it is a solution: A x = b
    np.testing.assert_allclose(A[:n, :n] @ xs[:n], b[:n], rtol=0, atol=1e-9 * np.abs(b).max() * np.abs(A).max() * n)
    if kind == "arrowhead":
        assert np.any(ps[:n] != np.arange(n))  # pivoting happened: the recorded pattern survived the swaps


def test_singular_is_reported():
    rng = np.random.default_rng(1)
    A, n = _arrowhead(rng)
    A[:, 3] = 0.0
    assert not I._lu_factor(A.copy(), n, np.zeros(I.piv_size(A.shape[0]), dtype=np.int64))
