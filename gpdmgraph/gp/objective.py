"""The GPDM negative log posterior, term by term, with analytic gradients.

Wang, Fleet and Hertzmann (PAMI 2008), Eqs. 13-16: with Y (N,D) centred poses, X (N,d) latent
points, W = diag(w), the MAP objective is

    L = L_Y + lambda * L_X + sum(log alpha) + sum(log beta) + sum(w^2) / (2 kappa^2)
    L_Y = D/2 log|K_Y| + 1/2 tr(K_Y^-1 Y W^2 Y^T) - N sum(log w)
    L_X = d/2 log|K_X| + 1/2 tr(K_X^-1 X_out X_out^T) + 1/2 sum |x_first|^2

where K_X is the dynamics covariance of the inputs X_in (each frame but a sequence's last) and
X_out the frames that follow them, so no pair crosses a sequence boundary; ``x_first`` are the
first points of the sequences (their Gaussian prior); the ``log`` terms are the 1/theta priors.
lambda is 1, or D/d for the balanced GPDM (Urtasun et al. 2006). Normalising constants (2 pi)
are included so the value is a true negative log density up to the hyperparameter priors.

One evaluation costs, per covariance K: the inverse L^-1 of its Cholesky factor, built by
halves straight from K (``gp.linalg``), which gives the log-determinant, K^-1 Y as two
triangular products with L^-1, then K^-1 = L^-T L^-1 (the log-determinant's gradient needs
every entry of it) and dL/dK over it, all in K's own memory.
Symmetric matrices are computed and kept as one triangle: ``dL/dK`` reaches the kernels as
``2 triu(G) - diag(G)``, whose sum against the symmetric K is G's, and the kernels reuse the
exponential part they built K from. No (N x N x d) temporaries. With one ``buffers`` passed to
every call (as the fit does) the N x N work arrays are allocated once per fit.
"""

from __future__ import annotations

from concurrent.futures import Executor, wait

import numpy as np

from gpdmgraph.gp import kernels, linalg

LOG_2PI = float(np.log(2.0 * np.pi))
KAPPA = 1e3
"""Width of the Gaussian prior on each weight w_m (Wang's kappa)."""


def _cho_inverse(L: np.ndarray) -> np.ndarray:
    """K^-1 from K's lower Cholesky factor L, as a full symmetric (C-ordered) matrix."""
    return linalg.symmetric_from_lower(linalg.inverse_from_cholesky(np.asfortranarray(L)))


def gaussian_term(
    K: np.ndarray, Y: np.ndarray, buffers: linalg.Buffers | None = None
) -> tuple[float, np.ndarray, np.ndarray]:
    """-log N(Y | 0, K) for the D columns of Y (N,D), H = 2 triu(G) - diag(G) for G = dL/dK
    (so that sum(H * dK) = sum(G * dK) for symmetric dK), and K^-1 Y.

    Only K's upper triangle (C order) is read, and overwritten: H is that triangle, in K's
    memory (below the diagonal nothing is read or written). In Fortran order (``K.T``) that
    triangle is the lower one, where L^-1, then K^-1 are formed in place.
    """
    n, dim = Y.shape
    buffers = buffers if buffers is not None else linalg.Buffers()
    F = K.T
    A = buffers.get("A", (n, dim), order="F")
    np.copyto(A, Y)
    # L^-1 (K = L L^T) in K's memory and B = L^-1 Y, so Y' K^-1 Y = |B|^2; then A = L^-T B =
    # K^-1 Y in the same (Fortran-ordered) array (two triangular products with L^-1 measured
    # 10 % cheaper than one symmetric product with K^-1 afterwards), K^-1 = L^-T L^-1, and
    # 2 G = dim K^-1 - A A^T for G = dL/dK = dim/2 K^-1 - 1/2 A A^T.
    linalg.inverse_factor_times_inplace(F, A)
    logdet = -2.0 * np.sum(np.log(np.diagonal(F)))
    quad = float(np.vdot(A.T, A.T))  # A.T is C-contiguous: vdot(A, A) would copy A first
    linalg.inverse_and_update_inplace(F, A, -1.0, float(dim))
    value = 0.5 * dim * logdet + 0.5 * quad + 0.5 * n * dim * LOG_2PI
    # In the triangle form H the off-diagonal entries of G double: 2 G is that, but for the
    # diagonal.
    K.reshape(-1)[::n + 1] *= 0.5
    return float(value), K, A


def mapping_term(
    X: np.ndarray, Yw: np.ndarray, log_beta: np.ndarray, buffers: linalg.Buffers | None = None
) -> tuple[float, np.ndarray, np.ndarray]:
    """-log p(Y | X, beta, W) without the W terms, for W-scaled poses Yw = Y W.

    Returns the value, dL/dX (N,d) and dL/dlog_beta (2,).
    """
    K, parts = kernels.rbf_white_parts(X, log_beta, buffers)
    value, H, _ = gaussian_term(K, Yw, buffers)
    dX, dlog = kernels.rbf_white_grad_triangle(X, log_beta, H, parts)
    return value, dX, dlog


def weight_terms(w: np.ndarray, n: int) -> float:
    """The W part of the objective: -N sum(log w) + sum(w^2) / (2 kappa^2)."""
    return float(-n * np.sum(np.log(w)) + np.sum(w**2) / (2.0 * KAPPA**2))


def dynamics_term(
    X: np.ndarray,
    idx_in: np.ndarray,
    idx_out: np.ndarray,
    first: np.ndarray,
    log_alpha: np.ndarray,
    buffers: linalg.Buffers | None = None,
) -> tuple[float, np.ndarray, np.ndarray]:
    """-log p(X | alpha): the dynamics pairs (idx_in -> idx_out) and the first-point prior.

    Returns the value, dL/dX (N,d) and dL/dlog_alpha (4,).
    """
    dX = np.zeros_like(X)
    Xin = X[idx_in]
    Xout = X[idx_out]
    K, parts = kernels.rbf_linear_white_parts(Xin, log_alpha, buffers)
    value, H, A = gaussian_term(K, Xout, buffers)
    dXin, dlog = kernels.rbf_linear_white_grad_triangle(Xin, log_alpha, H, parts)
    dX[idx_out] = A  # each frame is the output of one pair at most
    dX[idx_in] += dXin
    X1 = X[first]
    value += 0.5 * np.sum(X1 * X1) + 0.5 * X1.size * LOG_2PI
    dX[first] += X1
    return float(value), dX, dlog


def closed_form_weights(
    X: np.ndarray, Y: np.ndarray, log_beta: np.ndarray, buffers: linalg.Buffers | None = None
) -> np.ndarray:
    """W minimising the objective for fixed X, beta: w_m^2 = N / (y_m' K^-1 y_m + 1/kappa^2),
    with y_m' K^-1 y_m = |L^-1 y_m|^2 (the mapping term's triangle and L^-1, in ``buffers``'
    arrays if given)."""
    buffers = buffers if buffers is not None else linalg.Buffers()
    K, _ = kernels.rbf_white_parts(X, log_beta, buffers)
    B = buffers.get("A", Y.shape, order="F")
    np.copyto(B, Y)
    linalg.inverse_factor_times_inplace(K.T, B)
    quad = np.einsum("ij,ij->j", B, B)
    return np.sqrt(X.shape[0] / (quad + 1.0 / KAPPA**2))


def negative_log_posterior(
    X: np.ndarray,
    Yw: np.ndarray,
    log_beta: np.ndarray,
    log_alpha: np.ndarray,
    pairs: tuple[np.ndarray, np.ndarray, np.ndarray],
    lam: float = 1.0,
    buffers: linalg.Buffers | None = None,
    executor: Executor | None = None,
) -> tuple[float, np.ndarray, np.ndarray, np.ndarray]:
    """The objective for fixed W (W-scaled poses Yw) and its gradients.

    ``pairs = (idx_in, idx_out, first)`` index the dynamics pairs and the sequences' first
    points. Returns the value (without the constant W terms), dL/dX, dL/dlog_beta and
    dL/dlog_alpha; the 1/theta priors add ``sum(log theta)``. An optimiser passes one
    ``buffers`` to every call, so the N x N work arrays are allocated once. With an
    ``executor`` the dynamics term runs on it while this thread does the mapping term (the
    two share nothing, and their LAPACK, BLAS, numpy and compiled calls release the GIL);
    the arithmetic, and so the result, is the same either way.
    """
    buffers = buffers or linalg.Buffers()
    args = (X, *pairs, log_alpha, buffers.child("dynamics"))
    if executor is None:
        fy, gXy, gb = mapping_term(X, Yw, log_beta, buffers.child("mapping"))
        fx, gXx, ga = dynamics_term(*args)
    else:
        pending = executor.submit(dynamics_term, *args)
        try:
            fy, gXy, gb = mapping_term(X, Yw, log_beta, buffers.child("mapping"))
        finally:
            wait([pending])  # never leave it writing into the buffers after an error here
        fx, gXx, ga = pending.result()
    value = fy + lam * fx + float(np.sum(log_beta) + np.sum(log_alpha))
    return value, gXy + lam * gXx, gb + 1.0, lam * ga + 1.0
