"""The two GPDM kernels (Wang, Fleet and Hertzmann 2008), in log-hyperparameters.

* mapping, latent -> pose: ``k_Y(x, x') = exp(-b1/2 |x - x'|^2) + delta / b2``; the signal scale of
  each pose dimension is carried by the GPDM's per-dimension weights W, so the kernel has none.
  ``log_beta = (log b1, log b2)``: inverse width, noise precision.
* dynamics, z_{t-1} -> z_t: ``k_X(x, x') = a1 exp(-a2/2 |x - x'|^2) + a3 x.x' + delta / a4``;
  ``log_alpha = (log a1, log a2, log a3, log a4)``: signal variance, inverse width, linear
  weight, noise precision.

(The paper's Eqs. 5 and 6 print these with the names swapped; this module follows Wang.)

Every function works on many points at once. ``*_grad`` functions take a square ``G`` and return
the gradients ``dL/dX`` and ``dL/dlog_theta`` of ``L = sum(G * K(X, X))`` by the chain rule, the
form an objective needs. G need not be symmetric: K is, so only ``(G + G^T) / 2`` matters, and the
objective passes ``2 tril(G) - diag(G)`` for its symmetric dL/dK, the one triangle LAPACK gives.
The white term belongs to the training covariance only (``X2 is None``); cross-covariances with
test points have none. ``*_parts`` build one triangle of a training covariance (what the
objective's LAPACK calls read) together with the pieces its gradient reuses (the exponential,
packed, and the row norms), so nothing is computed twice; ``buffers`` lets a loop of
same-sized evaluations reuse its N x N arrays instead of allocating them.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from gpdmgraph.gp.linalg import Buffers

JITTER = 1e-8
"""Added to every training covariance's diagonal, on top of the learned noise."""

EXP_FLOOR = -700.0
"""Exponents are clipped here before ``exp``: exp(-700) = 1e-304 is zero for every use, and
exponents below -708 underflow into subnormals, where ``np.exp`` runs 15-100x slower."""


def _exp_inplace(x: np.ndarray) -> np.ndarray:
    """x <- exp(x) in place, bit for bit ``np.exp`` (``gp.fastexp``: a vectorised copy of the C
    library's exp where it agrees with numpy's, 2.6x faster than numpy's one call per entry
    on the AMD EPYC of 2026-12-21; numpy's own elsewhere)."""
    from gpdmgraph.gp import fastexp  # numba loads on first use

    return fastexp.exp_inplace(x)


def sq_dists(A: np.ndarray, B: np.ndarray | None = None) -> np.ndarray:
    """Squared Euclidean distances between the rows of A (P,d) and B (N,d): (P,N), never < 0."""
    if B is None:
        B = A
    a2 = np.einsum("ij,ij->i", A, A)
    b2 = a2 if B is A else np.einsum("ij,ij->i", B, B)
    R = A @ B.T
    R *= -2.0
    R += a2[:, None]
    R += b2[None, :]
    np.maximum(R, 0.0, out=R)
    if B is A:
        np.fill_diagonal(R, 0.0)
    return R


def _cross_rbf(Z: np.ndarray, X: np.ndarray, gamma: float, scale: float, linear: float):
    """scale * exp(-gamma/2 |z - x|^2) + linear * z.x for test rows Z (P,d), training X (N,d).

    One matrix product G = Z X^T, then exp(min(g G - g/2 |x|^2 - g/2 |z|^2, 0)): the exponent
    and the scale and linear part each one compiled pass over (P,N) (``gp.contract``: numpy's
    seven passes, the same operations in the same order, so the same bits), the exp in place.
    """
    from gpdmgraph.gp import contract  # numba loads on first use

    G = Z @ X.T
    K = np.empty_like(G)
    contract.cross_exponent(G, (-0.5 * gamma) * np.einsum("ij,ij->i", Z, Z),
                            (-0.5 * gamma) * np.einsum("ij,ij->i", X, X), float(gamma), K)
    _exp_inplace(K)
    if linear:
        contract.cross_finish(K, G, float(scale), float(linear))
    elif scale != 1.0:
        K *= scale
    return K


def _cross_rbf_numpy(Z: np.ndarray, X: np.ndarray, gamma: float, scale: float, linear: float):
    """:func:`_cross_rbf` in numpy alone (the reference its tests compare with, to the bit)."""
    G = Z @ X.T
    K = G * gamma
    K += (-0.5 * gamma) * np.einsum("ij,ij->i", X, X)[None, :]
    K += (-0.5 * gamma) * np.einsum("ij,ij->i", Z, Z)[:, None]
    np.minimum(K, 0.0, out=K)
    np.exp(K, out=K)
    if scale != 1.0:
        K *= scale
    if linear:
        G *= linear
        K += G
    return K


class Parts(NamedTuple):
    """What a training covariance's gradient reuses from building it."""

    XT: np.ndarray
    """The points as columns (d, N), contiguous."""
    x2: np.ndarray
    """Squared norms of X's rows (N,), so |x_i - x_j|^2 = x2_i + x2_j - 2 x_i.x_j."""
    E: np.ndarray
    """The RBF part scale * exp(-gamma/2 |x_i - x_j|^2) (scale: a1 for the dynamics, else 1),
    its upper triangle packed row by row (``gp.contract``)."""


def _training_parts(
    X: np.ndarray, gamma: float, scale: float, linear: float, noise: float, buffers: Buffers
) -> tuple[np.ndarray, Parts]:
    """``scale exp(-gamma/2 R) + linear X X^T + noise I``'s upper triangle (C order; below the
    diagonal is not written) and the :class:`Parts` of its gradient, in ``buffers``' arrays.

    Compiled (``gp.contract``): the exponents of one triangle, numpy's ``exp`` over them in
    place, then the covariance's triangle from them: three passes over half an N x N array
    (the numpy version made five over the whole one, 0.17 ms at N = 323).
    """
    from gpdmgraph.gp import contract  # numba loads on first use

    n = X.shape[0]
    XT = np.ascontiguousarray(X.T)
    x2 = np.einsum("ij,ij->i", X, X)
    E = buffers.get("E", (contract.packed_size(n),))
    contract.packed_exponent(XT, x2, float(gamma), float(np.log(scale)), EXP_FLOOR, E)
    _exp_inplace(E)
    K = buffers.get("K", (n, n))
    contract.fill_upper(E, XT, float(linear), float(noise + JITTER), K)
    return K, Parts(XT, x2, E)


def _training(X: np.ndarray, gamma: float, scale: float, linear: float, noise: float):
    """The whole training covariance (both triangles) in numpy, for one-off uses (the
    closed-form W, prediction's cache); the fit uses the compiled triangle, which tests check
    against this. The exponent comes out of one matrix product of augmented points:
    [gamma x_i, -h_i + log scale, -1] . [x_j, 1, h_j] = log scale - gamma/2 |x_i - x_j|^2 with
    h = gamma/2 |x|^2; the diagonal's exactly log scale, the floor clip only where some exponent
    can reach it (|x_i - x_j|^2 <= 4 max |x|^2). Unchanged since models were first saved, so a
    saved model predicts the same to the bit."""
    n, d = X.shape
    x2 = np.einsum("ij,ij->i", X, X)
    half = (0.5 * gamma) * x2
    left = np.empty((n, d + 2))
    left[:, :d] = gamma * X
    left[:, d] = np.log(scale) - half
    left[:, d + 1] = -1.0
    right = np.empty((n, d + 2))
    right[:, :d] = X
    right[:, d] = 1.0
    right[:, d + 1] = half
    E = left @ right.T
    E.flat[::n + 1] = np.log(scale)
    if np.log(scale) - 2.0 * gamma * float(x2.max()) < EXP_FLOOR:
        np.maximum(E, EXP_FLOOR, out=E)
    _exp_inplace(E)
    if linear:
        K = np.matmul(linear * X, X.T)
        K += E
    else:
        K = E
    K.flat[::n + 1] += noise + JITTER
    return K


def rbf_white(X: np.ndarray, log_beta: np.ndarray, X2: np.ndarray | None = None) -> np.ndarray:
    """Mapping kernel: training covariance K(X, X) (with noise) or cross-covariance K(X, X2)."""
    gamma = np.exp(log_beta[0])
    if X2 is not None:
        return _cross_rbf(X, X2, gamma, 1.0, 0.0)
    return _training(X, gamma, 1.0, 0.0, np.exp(-log_beta[1]))


def rbf_white_parts(
    X: np.ndarray, log_beta: np.ndarray, buffers: Buffers | None = None
) -> tuple[np.ndarray, Parts]:
    """Mapping training covariance K's upper triangle (noise included; below the diagonal is
    not written) and the :class:`Parts` of its gradient."""
    return _training_parts(X, np.exp(log_beta[0]), 1.0, 0.0, np.exp(-log_beta[1]),
                           buffers or Buffers())


def rbf_white_diag(n: int, log_beta: np.ndarray) -> np.ndarray:
    """k_Y(x, x) for n points, the white noise included: (n,)."""
    return np.full(n, 1.0 + np.exp(-log_beta[1]))


def triangle_of(G: np.ndarray) -> np.ndarray:
    """The one triangle H (upper, C-ordered) with sum_{i<=j} H_ij K_ij = sum(G * K) for
    symmetric K: ``triu(G + G^T) - diag(G)``, for any square G."""
    H = np.triu(G + G.T)
    H.flat[::len(H) + 1] = np.diagonal(G)
    return H


def _triangle_sums(X: np.ndarray, H: np.ndarray, parts: Parts, gamma: float, linear: float):
    """dL/dX (N,d) and the sums of :func:`gp.contract.triangle_gradients` for triangle H."""
    from gpdmgraph.gp.contract import triangle_gradients  # numba loads on first use

    dXT = np.empty_like(parts.XT)
    sums = triangle_gradients(np.ascontiguousarray(H), parts.E, parts.XT, parts.x2,
                              float(gamma), float(linear), dXT)
    return dXT.T, sums


def rbf_white_grad_triangle(
    X: np.ndarray, log_beta: np.ndarray, H: np.ndarray, parts: Parts
) -> tuple[np.ndarray, np.ndarray]:
    """dL/dX (N,d) and dL/dlog_beta (2,) of L = sum over i <= j of H_ij K_ij (H's upper
    triangle, as the objective keeps dL/dK), reusing ``parts`` from :func:`rbf_white_parts`."""
    gamma = np.exp(log_beta[0])
    dX, (_, sum_mr, _, trace) = _triangle_sums(X, H, parts, gamma, 0.0)
    return dX, np.array([-0.5 * gamma * sum_mr, -np.exp(-log_beta[1]) * trace])


def rbf_white_grad(
    X: np.ndarray,
    log_beta: np.ndarray,
    G: np.ndarray,
    parts: Parts | None = None,
    buffers: Buffers | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """dL/dX (N,d) and dL/dlog_beta (2,) of L = sum(G * K(X, X)), G any square matrix.

    ``parts`` from :func:`rbf_white_parts` saves rebuilding them.
    """
    if parts is None:
        parts = rbf_white_parts(X, log_beta, buffers)[1]
    return rbf_white_grad_triangle(X, log_beta, triangle_of(G), parts)


def rbf_linear_white(
    X: np.ndarray, log_alpha: np.ndarray, X2: np.ndarray | None = None
) -> np.ndarray:
    """Dynamics kernel: training covariance K(X, X) (with noise) or cross-covariance K(X, X2)."""
    a1, a2, a3, a4 = np.exp(log_alpha)
    if X2 is not None:
        return _cross_rbf(X, X2, a2, a1, a3)
    return _training(X, a2, a1, a3, 1.0 / a4)


def rbf_linear_white_parts(
    X: np.ndarray, log_alpha: np.ndarray, buffers: Buffers | None = None
) -> tuple[np.ndarray, Parts]:
    """Dynamics training covariance K's upper triangle (noise included; below the diagonal is
    not written) and the :class:`Parts` of its gradient."""
    a1, a2, a3, a4 = np.exp(log_alpha)
    return _training_parts(X, a2, a1, a3, 1.0 / a4, buffers or Buffers())


def rbf_linear_white_diag(Z: np.ndarray, log_alpha: np.ndarray) -> np.ndarray:
    """k_X(z, z) for the rows of Z, the white noise included: (P,)."""
    a1, _, a3, a4 = np.exp(log_alpha)
    return a1 + a3 * np.einsum("ij,ij->i", Z, Z) + 1.0 / a4


def rbf_linear_white_grad_triangle(
    X: np.ndarray, log_alpha: np.ndarray, H: np.ndarray, parts: Parts
) -> tuple[np.ndarray, np.ndarray]:
    """dL/dX (N,d) and dL/dlog_alpha (4,) of L = sum over i <= j of H_ij K_ij (H's upper
    triangle), reusing ``parts`` from :func:`rbf_linear_white_parts`."""
    _, a2, a3, a4 = np.exp(log_alpha)
    dX, (sum_m, sum_mr, sum_hxx, trace) = _triangle_sums(X, H, parts, a2, a3)
    return dX, np.array([sum_m, -0.5 * a2 * sum_mr, a3 * sum_hxx, -trace / a4])


def rbf_linear_white_grad(
    X: np.ndarray,
    log_alpha: np.ndarray,
    G: np.ndarray,
    parts: Parts | None = None,
    buffers: Buffers | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """dL/dX (N,d) and dL/dlog_alpha (4,) of L = sum(G * K(X, X)), G any square matrix.

    ``parts`` from :func:`rbf_linear_white_parts` saves rebuilding them.
    """
    if parts is None:
        parts = rbf_linear_white_parts(X, log_alpha, buffers)[1]
    return rbf_linear_white_grad_triangle(X, log_alpha, triangle_of(G), parts)
