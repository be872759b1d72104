"""Run a planned sequence of LAPACK/BLAS calls in compiled code, without the GIL.

``gp.linalg`` plans its blocked routines as lists of calls to the routines scipy publishes
(``scipy.linalg.cython_blas`` / ``cython_lapack``), each argument a pointer. Calling them one
by one through ctypes costs about a microsecond each (a blocked inverse factor at N = 323 makes
44 calls, many of them on small blocks) and releases and retakes the GIL at every call: with
the objective's two terms on two threads, each short call can wait for the other thread to let
the GIL go. :func:`run_calls` makes the whole sequence in one compiled loop that holds no GIL.

A call is one row of a ``uintp`` table: the routine's address, its argument count, then its
arguments (addresses), zero-padded to ``MAX_ARGS``. The compiled loop converts each to a
pointer and calls the routine with exactly that many arguments (5, 6, 10 or 11: what potrf /
lauum, trtri, syrk and trmm take). Compiled eagerly for its one signature, from numba's on-disk
cache after the first run, when this module is imported.
"""

from __future__ import annotations

import numba
import numpy as np
from llvmlite import ir
from numba import types
from numba.extending import intrinsic

MAX_ARGS = 11
ARG_COUNTS = (5, 6, 10, 11)
"""The argument counts the compiled loop can call with (a row with another count is refused
when the table is made, by :func:`call_table`)."""


@intrinsic
def _call(typingctx, row):
    """Call the C function at address ``row[0]`` with the ``row[1]`` pointer arguments
    ``row[2:]`` (``row`` a contiguous ``uintp`` array, ``row[1]`` one of ARG_COUNTS)."""
    if not (isinstance(row, types.Array) and row.dtype == types.uintp and row.ndim == 1
            and row.layout == "C"):
        return None
    sig = types.void(row)

    def codegen(context, builder, signature, args):
        data = context.make_array(signature.args[0])(context, builder, args[0]).data
        word = [builder.load(builder.gep(data, [ir.Constant(ir.IntType(64), i)]))
                for i in range(2 + MAX_ARGS)]
        pointer = ir.IntType(8).as_pointer()
        values = [builder.inttoptr(w, pointer) for w in word[2:]]
        done = builder.append_basic_block("done")
        switch = builder.switch(word[1], done)
        for n in ARG_COUNTS:
            block = builder.append_basic_block(f"call{n}")
            switch.add_case(ir.Constant(word[1].type, n), block)
            with builder.goto_block(block):
                function = ir.FunctionType(ir.VoidType(), [pointer] * n)
                builder.call(builder.inttoptr(word[0], function.as_pointer()), values[:n])
                builder.branch(done)
        builder.position_at_end(done)
        return context.get_dummy_value()

    return sig, codegen


@numba.njit("void(uintp[:, ::1])", cache=True, nogil=True)
def run_calls(table):
    """Make the calls of ``table`` (rows: routine address, argument count, arguments), in
    order."""
    for row in range(table.shape[0]):
        _call(table[row])


def call_table(calls: list[tuple[int, tuple[int, ...]]]) -> np.ndarray:
    """The table of ``(routine address, arguments)`` pairs for :func:`run_calls`."""
    table = np.zeros((len(calls), 2 + MAX_ARGS), dtype=np.uintp)
    for row, (routine, arguments) in enumerate(calls):
        if len(arguments) not in ARG_COUNTS:
            raise ValueError(f"a call with {len(arguments)} arguments (the compiled loop "
                             f"calls with {ARG_COUNTS})")
        table[row, 0] = routine
        table[row, 1] = len(arguments)
        table[row, 2:2 + len(arguments)] = arguments
    return table
