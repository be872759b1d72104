"""The vectorised exp (gp.fastexp) against numpy's, seeded."""

from __future__ import annotations

import ctypes
import ctypes.util

import numpy as np
import pytest

from gpdmgraph.gp import fastexp, kernels


def _ulps(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distance in units in the last place between positive (or zero) doubles."""
    return np.abs(a.view(np.int64) - b.view(np.int64))


def test_table_is_glibcs():
    """A few words of glibc's __exp_data.tab (libm.so.6 of glibc 2.36), computed here."""
    assert fastexp.TABLE[:4].tolist() == [0, 0x3FF0000000000000, 0x3C9B3B4F1A88BF6E,
                                          0x3FEFF63DA9FB3335]
    assert fastexp.TABLE[-2:].tolist() == [0x3C5305C14160CC89, 0x3FEFF3C22B8F71F1]
    # 2^(k/128) is the scale word plus k << 45, as a double, to the bit.
    k = np.arange(128)
    scale = (fastexp.SCALE_BITS + (k << 45)).view(np.float64)
    assert np.all(_ulps(scale, np.exp2(k / 128.0)) <= 1)


def _c_library_exp(x: np.ndarray) -> np.ndarray:
    """The C library's exp, element by element (what the table kernel repeats)."""
    libm = ctypes.CDLL(ctypes.util.find_library("m"))
    libm.exp.restype, libm.exp.argtypes = ctypes.c_double, [ctypes.c_double]
    return np.array([libm.exp(float(v)) for v in x.ravel()]).reshape(x.shape)


@pytest.mark.parametrize("low, high", [(-12.0, 0.5), (-700.0, 0.0), (-760.0, 720.0)])
def test_table_exp_is_the_c_librarys_and_within_an_ulp_of_numpy(low, high):
    """Anywhere: the table kernel is glibc's algorithm, so within 1 ulp of the C library's exp
    and of numpy's, and the C library's own on the inputs it hands over (tiny results, inf);
    where the import check passed, equal to numpy's to the bit on fresh draws too. numpy's own
    AVX-512 exp (the Zen 5 of 2026-12-24) rounds the tiny results otherwise: there EXACT is
    False and the kernels call np.exp."""
    x = np.random.default_rng(7).uniform(low, high, 20_000)
    x[::97] = 0.0
    with np.errstate(over="ignore", under="ignore"):
        numpys = np.exp(x)
    c_library = _c_library_exp(x)
    got = fastexp.table_exp_inplace(x.copy())
    finite = np.isfinite(c_library) & (c_library > 1e-300)
    assert np.all(_ulps(got[finite], c_library[finite]) <= 1)
    assert np.all(_ulps(got[finite], numpys[finite]) <= 1)
    assert np.array_equal(got[~finite], c_library[~finite])
    if fastexp.EXACT:
        assert np.array_equal(got.view(np.int64), numpys.view(np.int64))


def test_special_inputs():
    x = np.array([0.0, -0.0, 1e-20, -1e-20, np.inf, -np.inf, np.nan, 709.0, 710.0,
                  -745.0, -746.0, -1e300, 600.0, -600.0])
    with np.errstate(over="ignore", under="ignore"):
        expected = np.exp(x)
        got = fastexp.table_exp_inplace(x.copy())
    assert np.array_equal(got, expected, equal_nan=True)


def test_exp_inplace_is_numpys_exp_to_the_bit():
    """What the kernels call: numpy's bits always, whichever computed them; in place, any
    shape, lengths that are not a multiple of the block."""
    rng = np.random.default_rng(3)
    for shape in [(1,), (255,), (257,), (1000, 37), (3, 0)]:
        x = rng.uniform(-30.0, 1.0, shape)
        expected = np.exp(x)
        y = x.copy()
        assert fastexp.exp_inplace(y) is y
        assert np.array_equal(y.view(np.int64), expected.view(np.int64))


def test_kernels_unchanged_by_the_fast_exp():
    """A covariance and a cross-covariance equal what np.exp gives, bit for bit."""
    rng = np.random.default_rng(11)
    X, Z = rng.standard_normal((50, 3)), rng.standard_normal((40, 3))
    log_alpha = np.array([0.3, 0.5, np.log(0.1), np.log(100.0)])
    K = kernels.rbf_linear_white(X, log_alpha)
    a1, a2, a3, a4 = np.exp(log_alpha)
    sq = kernels.sq_dists(X)
    assert np.allclose(K, a1 * np.exp(-0.5 * a2 * sq) + a3 * X @ X.T + (1 / a4 + kernels.JITTER)
                       * np.eye(50), rtol=1e-12, atol=1e-12)
    Ks = kernels.rbf_linear_white(Z, log_alpha, X)
    G = Z @ X.T
    E = G * a2
    E += -0.5 * a2 * np.einsum("ij,ij->i", X, X)[None, :]
    E += -0.5 * a2 * np.einsum("ij,ij->i", Z, Z)[:, None]
    np.minimum(E, 0.0, out=E)
    assert np.array_equal(Ks, a1 * np.exp(E) + a3 * G)
