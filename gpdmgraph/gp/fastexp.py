"""``exp`` over an array, vectorised, with the very bits of the C library's ``exp``.

numpy computes float64 ``exp`` with its own SIMD code only on AVX-512 machines; elsewhere it
calls the C library's ``exp`` element by element (5-8 ns each on the AMD EPYC of 2026-12-21:
0.27-0.43 ms for the 52 000 entries of one packed covariance at N = 323, a tenth of an
evaluation, and about 4 ms of a tracked frame's decoding and dynamics). glibc's ``exp``
(since 2.28; the ARM optimized-routines algorithm, Szabolcs Nagy 2018) is a table lookup and a
short polynomial, chosen at load time in its FMA build on a CPU with FMA and AVX2. This module
repeats that build's arithmetic operation for operation (the same constants, the same 128-entry
table of 2^(k/128), the same fused multiply-adds in the same places, read from the machine
code of glibc 2.36's ``__exp_fma``), as a loop without calls that LLVM vectorises, and leaves
the inputs glibc sends to its special cases (``|x| >= 512``, ``|x| < 2^-54``, inf, NaN) to the
C library's ``exp`` itself.

Bit-identity is checked, not assumed: on import, :data:`EXACT` says whether this kernel and
``np.exp`` agree to the bit on a fixed set of inputs over the whole double range (special
cases included); where they do not (another C library, a CPU without FMA, numpy's own AVX-512
``exp``), :func:`exp_inplace` is ``np.exp``. So results never depend on which one ran.
"""

from __future__ import annotations

import struct
from decimal import Decimal, localcontext

import numba
import numpy as np
from llvmlite import ir
from numba import types
from numba.extending import intrinsic

from gpdmgraph.fused import fma


def _from_bits(word: int) -> float:
    return struct.unpack("<d", struct.pack("<Q", word))[0]


def _to_bits(x: float) -> int:
    return struct.unpack("<Q", struct.pack("<d", x))[0]


INV_LN2_N = _from_bits(0x40671547652B82FE)
"""128 / ln 2 (glibc's ``__exp_data.invln2N``)."""
NEG_LN2_HI_N = _from_bits(0xBF762E42FEFA0000)
NEG_LN2_LO_N = _from_bits(0xBD0CF79ABC9E3B3A)
"""-ln 2 / 128 in two parts."""
SHIFT = _from_bits(0x4338000000000000)
"""1.5 * 2^52: adding it rounds to an integer (k) in the low bits."""
C2, C3, C4, C5 = (_from_bits(w) for w in (0x3FDFFFFFFFFFFDBD, 0x3FC555555555543C,
                                          0x3FA55555CF172B91, 0x3F81111167A4D017))
"""exp(r) - 1 - r ~= C2 r^2 + C3 r^3 + C4 r^4 + C5 r^5."""


def _table() -> np.ndarray:
    """glibc's ``__exp_data.tab`` (256 words): for k < 128, word 2k is the double T_k and word
    2k + 1 the bits of S_k less k << 45, with S_k the double nearest 2^(k/128) and
    S_k (1 + T_k) = 2^(k/128) to double precision. Computed here to 60 digits (equal, word for
    word, to the table in glibc 2.36's libm.so.6)."""
    words = np.empty(256, dtype=np.int64)
    with localcontext() as context:
        context.prec = 60
        for k in range(128):
            exact = Decimal(2) ** (Decimal(k) / Decimal(128))
            scale = float(exact)
            tail = float(exact / Decimal(scale) - 1)
            words[2 * k] = np.int64(np.uint64(_to_bits(tail)).view(np.int64))
            words[2 * k + 1] = _to_bits(scale) - (k << 45)
    return words


TABLE = _table()
TAILS = TABLE[0::2].view(np.float64).copy()
SCALE_BITS = TABLE[1::2].copy()

BLOCK = 256
"""Entries per block: each block is computed by the vectorised path, then any special input in
it is redone by the C library (the block's inputs are kept, so the output may be the input)."""


@intrinsic
def _bits(typingctx, x):
    """The bits of the double x as an int64."""
    if x != types.float64:
        return None

    def codegen(context, builder, signature, args):
        return builder.bitcast(args[0], ir.IntType(64))

    return types.int64(types.float64), codegen


@intrinsic
def _double(typingctx, word):
    """The double whose bits are the int64 ``word``."""
    if word != types.int64:
        return None

    def codegen(context, builder, signature, args):
        return builder.bitcast(args[0], ir.DoubleType())

    return types.float64(types.int64), codegen


@numba.njit("void(f8[::1], f8[::1], f8[::1], i8[::1])", cache=True, nogil=True)
def _exp_kernel(x, out, tails, scale_bits):
    """out <- exp(x) (``out`` may be ``x``), as glibc's FMA build computes it. No fastmath:
    every rounding is the written one.

    Block by block: a scalar pass copies the inputs and looks up each one's table entries
    (indexed loads, which LLVM will not vectorise on this CPU), then a pass without lookups
    or calls, which it does, computes the results (reading the copy: a loop whose output
    overlaps its input is left scalar), and last the C library redoes any special input.
    """
    n = x.shape[0]
    keep = np.empty(BLOCK)
    tail_of = np.empty(BLOCK)
    bits_of = np.empty(BLOCK, dtype=np.int64)
    for start in range(0, n, BLOCK):
        count = min(BLOCK, n - start)
        x_block = x[start:start + count]
        out_block = out[start:start + count]
        for j in range(count):
            xi = x_block[j]
            keep[j] = xi
            k = _bits(fma(xi, INV_LN2_N, SHIFT)) & 127
            tail_of[j] = tails[k]
            bits_of[j] = scale_bits[k]
        special = 0
        for j in range(count):
            xi = keep[j]
            top = ((_bits(xi) >> 52) & 0x7FF) - 0x3C9
            special |= top >= 0x3F  # |x| >= 512, inf, NaN
            kd = fma(xi, INV_LN2_N, SHIFT)
            ki = _bits(kd)
            kd = kd - SHIFT
            r = fma(kd, NEG_LN2_HI_N, xi)
            r = fma(kd, NEG_LN2_LO_N, r)
            scale = _double(bits_of[j] + (ki << 45))
            r2 = r * r
            tmp = fma(r2, fma(r, C3, C2), tail_of[j] + r)
            tmp = fma(r2 * r2, fma(r, C5, C4), tmp)
            # |x| < 2^-54 (top < 0): glibc returns 1 + x (the mapping kernel's diagonal, 0).
            out_block[j] = 1.0 + xi if top < 0 else fma(scale, tmp, scale)
        if special:
            for j in range(count):
                if ((_bits(keep[j]) >> 52) & 0x7FF) - 0x3C9 >= 0x3F:
                    out_block[j] = np.exp(keep[j])  # the C library's exp


def table_exp_inplace(x: np.ndarray) -> np.ndarray:
    """x <- exp(x) by the table kernel, for a contiguous float64 array of any shape; returns
    x. Whether it equals ``np.exp`` to the bit on this machine is :data:`EXACT`."""
    flat = x.reshape(-1)
    if not (x.dtype == np.float64 and x.flags.c_contiguous):
        raise ValueError("expected a C-contiguous float64 array")
    _exp_kernel(flat, flat, TAILS, SCALE_BITS)
    return x


def check_inputs() -> np.ndarray:
    """The inputs of the import-time check: seeded uniform draws over the whole range where
    exp is finite and nonzero and over the ranges the GP kernels use, the boundaries of
    glibc's special cases on both sides, and inf, NaN and zeros."""
    rng = np.random.default_rng(20261221)
    edges = np.array([2.0 ** -54, 512.0, 708.0, 709.7, 745.0, 746.0, 1024.0])
    edges = np.concatenate([edges, np.nextafter(edges, 0.0), np.nextafter(edges, np.inf)])
    return np.concatenate([
        rng.uniform(-760.0, 720.0, 4096), rng.uniform(-40.0, 8.0, 4096),
        rng.uniform(-1e-3, 1e-3, 512), rng.standard_normal(512) * 1e-12,
        edges, -edges, [0.0, -0.0, np.inf, -np.inf, np.nan, 1e300, -1e300]])


def _agrees() -> bool:
    """Whether the table kernel gives ``np.exp``'s bits on :func:`check_inputs`."""
    x = check_inputs()
    with np.errstate(over="ignore", under="ignore"):
        expected = np.exp(x)
    return bool(np.array_equal(table_exp_inplace(x.copy()).view(np.int64),
                               expected.view(np.int64)))


EXACT = _agrees()
"""True where the table kernel equals ``np.exp`` to the bit (then :func:`exp_inplace` uses
it)."""


def exp_inplace(x: np.ndarray) -> np.ndarray:
    """x <- exp(x) for a C-contiguous float64 array, bit for bit what ``np.exp(x, out=x)``
    gives: by the vectorised table kernel where it is :data:`EXACT`, else by numpy."""
    if EXACT and x.dtype == np.float64 and x.flags.c_contiguous:
        return table_exp_inplace(x)
    return np.exp(x, out=x)
