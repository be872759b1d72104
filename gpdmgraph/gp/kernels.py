"""The two GPDM kernels (Wang, Fleet and Hertzmann 2008), in log-hyperparameters.

* mapping, latent -> pose: ``k_Y(x, x') = exp(-b1/2 |x - x'|^2) + delta / b2``; the signal scale of
  each pose dimension is carried by the GPDM's per-dimension weights W, so the kernel has none.
  ``log_beta = (log b1, log b2)``: inverse width, noise precision.
* dynamics, z_{t-1} -> z_t: ``k_X(x, x') = a1 exp(-a2/2 |x - x'|^2) + a3 x.x' + delta / a4``;
  ``log_alpha = (log a1, log a2, log a3, log a4)``: signal variance, inverse width, linear
  weight, noise precision.

(The paper's Eqs. 5 and 6 print these with the names swapped; this module follows Wang.)

Every function works on many points at once. ``*_grad`` functions take ``G = dL/dK`` for a
symmetric training covariance and return ``dL/dX`` and ``dL/dlog_theta`` by the chain rule, the
form an objective needs. The white term belongs to the training covariance only (``X2 is None``);
cross-covariances with test points have none.
"""

from __future__ import annotations

import numpy as np

JITTER = 1e-8
"""Added to every training covariance's diagonal, on top of the learned noise."""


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

    One matrix product and in-place updates: exp(-g/2 |z|^2 - g/2 |x|^2 + g z.x), so a call for
    a thousand particles makes two (P,N) arrays and no more.
    """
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


def rbf_white(X: np.ndarray, log_beta: np.ndarray, X2: np.ndarray | None = None) -> np.ndarray:
    """Mapping kernel: training covariance K(X, X) (with noise) or cross-covariance K(X, X2)."""
    gamma = np.exp(log_beta[0])
    if X2 is not None:
        return _cross_rbf(X, X2, gamma, 1.0, 0.0)
    K = sq_dists(X)
    K *= -0.5 * gamma
    np.exp(K, out=K)
    K[np.diag_indices_from(K)] += np.exp(-log_beta[1]) + JITTER
    return K


def rbf_white_diag(n: int, log_beta: np.ndarray) -> np.ndarray:
    """k_Y(x, x) for n points, the white noise included: (n,)."""
    return np.full(n, 1.0 + np.exp(-log_beta[1]))


def rbf_white_grad(
    X: np.ndarray, log_beta: np.ndarray, G: np.ndarray, K: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """dL/dX (N,d) and dL/dlog_beta (2,) from G = dL/dK(X, X); K may be passed to save work."""
    gamma = np.exp(log_beta[0])
    if K is None:
        K = rbf_white(X, log_beta)
    Kr = K.copy()
    Kr[np.diag_indices_from(Kr)] = 1.0
    M = G * Kr
    dX = -2.0 * gamma * (M.sum(axis=1)[:, None] * X - M @ X)
    d_log_gamma = -0.5 * gamma * np.sum(M * sq_dists(X))
    d_log_prec = -np.exp(-log_beta[1]) * np.trace(G)
    return dX, np.array([d_log_gamma, d_log_prec])


def rbf_linear_white(
    X: np.ndarray, log_alpha: np.ndarray, X2: np.ndarray | None = None
) -> np.ndarray:
    """Dynamics kernel: training covariance K(X, X) (with noise) or cross-covariance K(X, X2)."""
    a1, a2, a3, _ = np.exp(log_alpha)
    if X2 is not None:
        return _cross_rbf(X, X2, a2, a1, a3)
    K = sq_dists(X)
    K *= -0.5 * a2
    np.exp(K, out=K)
    K *= a1
    K += a3 * (X @ X.T)
    K[np.diag_indices_from(K)] += np.exp(-log_alpha[3]) + JITTER
    return K


def rbf_linear_white_diag(Z: np.ndarray, log_alpha: np.ndarray) -> np.ndarray:
    """k_X(z, z) for the rows of Z, the white noise included: (P,)."""
    a1, _, a3, a4 = np.exp(log_alpha)
    return a1 + a3 * np.einsum("ij,ij->i", Z, Z) + 1.0 / a4


def rbf_linear_white_grad(
    X: np.ndarray, log_alpha: np.ndarray, G: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """dL/dX (N,d) and dL/dlog_alpha (4,) from G = dL/dK(X, X)."""
    a1, a2, a3, a4 = np.exp(log_alpha)
    R = sq_dists(X)
    E = np.exp(-0.5 * a2 * R)
    M = G * E
    M *= a1
    GX = G @ X
    dX = -2.0 * a2 * (M.sum(axis=1)[:, None] * X - M @ X) + 2.0 * a3 * GX
    grads = np.array([
        np.sum(M),
        -0.5 * a2 * np.sum(M * R),
        a3 * np.sum(GX * X),
        -np.trace(G) / a4,
    ])
    return dX, grads
