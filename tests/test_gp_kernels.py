"""GPDM kernels: training and cross forms agree; gradients match finite differences."""

import numpy as np
import pytest

from gpdmgraph.gp import kernels, linalg

RNG_SEED = 3


def _data():
    rng = np.random.default_rng(RNG_SEED)
    X = rng.normal(size=(12, 3))
    G = rng.normal(size=(12, 12))
    return X, G + G.T


def _rel_err(analytic, numeric):
    return np.max(np.abs(analytic - numeric) / np.maximum(np.abs(numeric), 1e-3))


def test_sq_dists_matches_direct():
    rng = np.random.default_rng(0)
    A, B = rng.normal(size=(7, 3)), rng.normal(size=(5, 3))
    direct = ((A[:, None, :] - B[None, :, :]) ** 2).sum(-1)
    np.testing.assert_allclose(kernels.sq_dists(A, B), direct, atol=1e-12)
    assert np.all(np.diag(kernels.sq_dists(A)) == 0.0)


@pytest.mark.parametrize(
    ("kern", "diag", "log_theta"),
    [
        (kernels.rbf_white, None, np.array([0.4, 3.0])),
        (kernels.rbf_linear_white, kernels.rbf_linear_white_diag, np.array([0.2, -0.3, -1.5, 4.0])),
    ],
)
def test_training_covariance_is_cross_plus_noise(kern, diag, log_theta):
    X, _ = _data()
    K = kern(X, log_theta)
    noise = np.exp(-log_theta[-1]) + kernels.JITTER
    np.testing.assert_allclose(K, kern(X, log_theta, X) + noise * np.eye(len(X)), atol=1e-12)
    assert np.all(np.linalg.eigvalsh(K) > 0)
    expected_diag = (kernels.rbf_white_diag(len(X), log_theta) if diag is None
                     else diag(X, log_theta))
    np.testing.assert_allclose(np.diag(K), expected_diag + kernels.JITTER, atol=1e-12)


def test_rbf_white_value():
    X = np.array([[0.0, 0.0, 0.0], [1.0, 2.0, 2.0]])
    K = kernels.rbf_white(X, np.log([0.5, 10.0]), X[:1])
    np.testing.assert_allclose(K[:, 0], [1.0, np.exp(-0.25 * 9.0)], rtol=1e-14)


def test_rbf_linear_white_value():
    X = np.array([[1.0, 0.0, 0.0], [1.0, 2.0, 2.0]])
    K = kernels.rbf_linear_white(X, np.log([2.0, 0.5, 0.1, 10.0]), X[:1])
    np.testing.assert_allclose(K[:, 0], [2.0 + 0.1, 2.0 * np.exp(-0.25 * 8.0) + 0.1], rtol=1e-14)


@pytest.mark.parametrize(
    ("kern", "grad", "log_theta"),
    [
        (kernels.rbf_white, kernels.rbf_white_grad, np.array([0.4, 3.0])),
        (kernels.rbf_linear_white, kernels.rbf_linear_white_grad,
         np.array([0.2, -0.3, -1.5, 4.0])),
    ],
)
def test_kernel_gradients_match_finite_differences(kern, grad, log_theta):
    X, G = _data()
    dX, dtheta = grad(X, log_theta, G)
    h = 1e-6

    def loss(Xc, th):
        return np.sum(G * kern(Xc, th))

    num_X = np.zeros_like(X)
    for idx in np.ndindex(*X.shape):
        e = np.zeros_like(X)
        e[idx] = h
        num_X[idx] = (loss(X + e, log_theta) - loss(X - e, log_theta)) / (2 * h)
    num_t = np.array([(loss(X, log_theta + h * e) - loss(X, log_theta - h * e)) / (2 * h)
                      for e in np.eye(len(log_theta))])
    assert _rel_err(dX, num_X) < 1e-5
    assert _rel_err(dtheta, num_t) < 1e-5


@pytest.mark.parametrize("n", [5, 64, 65, 130, 301])
def test_inverse_from_cholesky_matches_numpy(n):
    """The blocked triangular inverse (LAPACK below LEAF, halves above) and lauum give K^-1."""
    rng = np.random.default_rng(n)
    X = rng.normal(size=(n, 3))
    K = kernels.rbf_white(X, np.array([0.3, 4.0]))
    expected = np.linalg.inv(K)
    L = linalg.cholesky_inplace(K.copy())
    np.testing.assert_allclose(L @ L.T, K, atol=1e-12)
    lower = linalg.inverse_from_cholesky(L, linalg.Buffers())
    assert np.all(np.triu(lower, 1) == 0.0)
    scale = np.abs(expected).max()
    np.testing.assert_allclose(linalg.symmetric_from_lower(lower), expected, atol=1e-9 * scale)


@pytest.mark.parametrize("n", [1, 5, 32, 33, 65, 130, 301])
def test_inverse_factor_is_the_inverse_of_the_cholesky_factor(n):
    """L^-1 by halves (potrf and trtri below FACTOR_LEAF, triangular products and rank updates
    above) is numpy's inverse of numpy's Cholesky factor; the upper triangle is untouched."""
    rng = np.random.default_rng(n)
    X = rng.normal(size=(n, 3))
    K = kernels.rbf_linear_white(X, np.array([0.2, -0.3, -1.5, 4.0]))
    expected = np.linalg.inv(np.linalg.cholesky(K))
    F = np.asfortranarray(K.copy())
    linalg.inverse_factor_inplace(F)
    np.testing.assert_array_equal(np.triu(F, 1), np.triu(K, 1))
    scale = np.abs(expected).max()
    np.testing.assert_allclose(np.tril(F), expected, atol=1e-11 * scale)
    np.testing.assert_allclose(-2.0 * np.sum(np.log(np.diag(F))), np.linalg.slogdet(K)[1],
                               rtol=1e-12)


@pytest.mark.parametrize("n", [2, 100, 301])
def test_cholesky_names_a_matrix_that_is_not_positive_definite(n):
    """Either way to a factor, a matrix that is not positive definite raises (here the
    identity with a pair of off-diagonal 2s at the end: eigenvalue -1, in the last leaf
    block when n > 32)."""
    with pytest.raises(np.linalg.LinAlgError, match="not positive definite"):
        linalg.cholesky_inplace(np.array([[1.0, 2.0], [2.0, 1.0]]))
    K = np.eye(n, order="F")
    K[-1, -2] = K[-2, -1] = 2.0
    with pytest.raises(np.linalg.LinAlgError, match="not positive definite"):
        linalg.inverse_factor_inplace(K)


@pytest.mark.parametrize(
    ("grad", "log_theta"),
    [(kernels.rbf_white_grad, np.array([0.4, 3.0])),
     (kernels.rbf_linear_white_grad, np.array([0.2, -0.3, -1.5, 4.0]))],
)
def test_kernel_gradients_take_any_square_G(grad, log_theta):
    """sum(G * K) only sees (G + G^T) / 2, so the objective may pass one triangle."""
    X, G = _data()
    triangle = 2.0 * np.triu(G) - np.diag(np.diag(G))
    for a, b in zip(grad(X, log_theta, G), grad(X, log_theta, triangle), strict=True):
        np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize(("n", "d"), [(2, 1), (65, 2), (97, 3), (130, 4)])
def test_compiled_contractions_match_dense_numpy(n, d):
    """The one-pass triangle contraction (gp.contract) against the dense chain rule, for
    the fused d = 3 pass and the general one, and for larger N than the finite-difference
    tests'."""
    rng = np.random.default_rng(n)
    X = rng.normal(size=(n, d))
    G = rng.normal(size=(n, n))
    S = (G + G.T) / 2
    a1, a2, a3, a4 = np.exp(log_alpha := np.array([0.3, -0.4, -1.2, 2.5]))
    R = kernels.sq_dists(X)
    M = S * a1 * np.exp(-0.5 * a2 * R)
    dX = 2 * a2 * (M @ X - M.sum(1)[:, None] * X) + 2 * a3 * S @ X
    dlog = [M.sum(), -0.5 * a2 * np.sum(M * R), a3 * np.sum(S * (X @ X.T)), -np.trace(S) / a4]
    got_dX, got_dlog = kernels.rbf_linear_white_grad(X, log_alpha, G)
    np.testing.assert_allclose(got_dX, dX, rtol=1e-10, atol=1e-10 * np.abs(dX).max())
    np.testing.assert_allclose(got_dlog, dlog, rtol=1e-10, atol=1e-10)


@pytest.mark.parametrize(("n", "d"), [(1, 3), (2, 3), (65, 3), (130, 3), (65, 2), (40, 5)])
@pytest.mark.parametrize(
    ("parts", "dense", "log_theta", "gamma_scale"),
    [(kernels.rbf_white_parts, kernels.rbf_white, np.array([0.4, 3.0]),
      lambda t: (np.exp(t[0]), 1.0)),
     (kernels.rbf_linear_white_parts, kernels.rbf_linear_white,
      np.array([0.2, -0.3, -1.5, 4.0]), lambda t: (np.exp(t[1]), np.exp(t[0])))],
)
def test_compiled_triangle_is_the_dense_covariance(n, d, parts, dense, log_theta, gamma_scale):
    """The fit's covariance triangle and packed exponential (gp.contract; its fused d = 3
    pass and the general one) against the numpy training covariance, the points spread far
    enough for exponents to reach the floor
    (exp(-700) = 1e-304 where the true value is smaller). Exponents of -600 carry absolute
    rounding errors of about 1e-13, hence the relative tolerance."""
    rng = np.random.default_rng(n)
    X = rng.normal(size=(n, d)) * 20.0
    K, got = parts(X, log_theta, linalg.Buffers())
    upper = np.triu_indices(n)  # row by row: the packed order
    np.testing.assert_allclose(K[upper], dense(X, log_theta)[upper], rtol=1e-11, atol=1e-300)
    gamma, scale = gamma_scale(log_theta)
    E = scale * np.exp(-0.5 * gamma * kernels.sq_dists(X))
    np.testing.assert_allclose(got.E, E[upper], rtol=1e-11, atol=1e-300)
    assert n < 65 or np.any(got.E == np.exp(kernels.EXP_FLOOR))
    np.testing.assert_array_equal(got.XT, X.T)


def test_compiled_parts_never_compile_at_call_time():
    """Compiled for one signature when imported (from numba's disk cache): a fit cannot
    trigger a compile inside a timed loop, and other types are refused rather than compiled
    (the compiled LAPACK/BLAS loop also refuses a call it cannot make)."""
    from gpdmgraph.gp import calls, contract

    X, G = _data()
    linalg.inverse_factor_inplace(np.eye(3, order="F"))
    kernels.rbf_white_grad(X, np.array([0.4, 3.0]), G)
    kernels.rbf_linear_white_grad(X[:5, :2], np.array([0.2, -0.3, -1.5, 4.0]), G[:5, :5])
    compiled = (contract.triangle_gradients, contract.packed_exponent, contract.fill_upper,
                calls.run_calls)
    assert [len(f.signatures) for f in compiled] == [1, 1, 1, 1]
    packed = np.ones(contract.packed_size(len(X)))
    with pytest.raises(TypeError, match="No matching definition"):
        contract.triangle_gradients(G.astype(np.float32), packed, X.T.copy(), X[:, 0].copy(),
                                    1.0, 0.0, X.T.copy())
    with pytest.raises(TypeError, match="No matching definition"):
        contract.packed_exponent(X.T.copy(), X[:, 0].copy(), 1.0, 0.0, -700.0,
                                 packed.astype(np.float32))
    with pytest.raises(TypeError, match="No matching definition"):
        calls.run_calls(np.zeros((1, 13), dtype=np.int64))
    with pytest.raises(ValueError, match="7 arguments"):
        calls.call_table([(1, (0,) * 7)])
    assert [len(f.signatures) for f in compiled] == [1, 1, 1, 1]


def test_in_place_routines_refuse_arrays_they_cannot_address():
    """They hand raw addresses to LAPACK: anything but a Fortran-ordered float64 square (or
    an (n, k) Fortran panel) is refused before any call."""
    K = np.eye(4, order="F")
    for bad in (np.eye(4)[:, :3], np.eye(4, dtype=np.float32), np.ones((4, 4))[::2, ::2]):
        with pytest.raises(ValueError, match="Fortran-ordered"):
            linalg.cholesky_lower_inplace(bad)
    with pytest.raises(ValueError, match="Fortran-ordered"):
        linalg.inverse_factor_times_inplace(K, np.ones((4, 2)))  # a C-ordered panel
    with pytest.raises(ValueError, match="Fortran-ordered"):
        linalg.inverse_and_update_inplace(K, np.ones((3, 2), order="F"), -1.0, 1.0)  # 3 rows
    linalg.inverse_factor_times_inplace(K, B := np.ones((4, 2), order="F"))  # the good ones run
    np.testing.assert_array_equal(B, np.ones((4, 2)))
