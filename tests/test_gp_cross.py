"""The compiled cross-covariance passes (gp.contract.cross_*) against numpy's, to the bit."""

from __future__ import annotations

import numpy as np
import pytest

from gpdmgraph.gp import contract, kernels


@pytest.mark.parametrize("scale, linear", [(1.0, 0.0), (0.7, 0.0), (1.0, 0.05), (2.5, 0.3)])
def test_cross_rbf_is_numpys_to_the_bit(scale, linear):
    rng = np.random.default_rng(5)
    for p, n, spread in [(1, 1, 1.0), (257, 61, 1.0), (40, 300, 4.0), (1000, 80, 0.2)]:
        Z = rng.standard_normal((p, 3)) * spread
        X = rng.standard_normal((n, 3)) * spread
        Z[0] = X[0]  # an exponent of exactly 0 (a particle on a training point)
        gamma = float(np.exp(rng.uniform(-2.0, 3.0)))
        got = kernels._cross_rbf(Z, X, gamma, scale, linear)
        want = kernels._cross_rbf_numpy(Z, X, gamma, scale, linear)
        assert got.shape == (p, n)
        assert np.array_equal(got.view(np.int64), want.view(np.int64))


def test_cross_exponent_clips_like_np_minimum():
    G = np.array([[0.5, -1.0, np.nan, 2.0, -0.0]])
    K = np.empty_like(G)
    contract.cross_exponent(G, np.array([-0.25]), np.zeros(5), 1.0, K)
    want = np.minimum(G * 1.0 + 0.0 - 0.25, 0.0)
    assert np.array_equal(K, want, equal_nan=True)
    assert K[0, 0] == 0.0 and K[0, 1] == -1.25 and np.isnan(K[0, 2])


def test_cross_finish_adds_the_linear_part():
    rng = np.random.default_rng(2)
    K, G = rng.standard_normal((7, 9)), rng.standard_normal((7, 9))
    want = K * 0.3 + G * 0.02
    contract.cross_finish(K, G, 0.3, 0.02)
    assert np.array_equal(K, want)
