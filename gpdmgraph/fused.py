"""The CPU's fused multiply-add inside numba kernels, for code that must repeat another
library's arithmetic to the bit (``gpdmgraph.gp.fastexp``, ``gpdmgraph.vision.cone_projection``)."""

from __future__ import annotations

from numba import types
from numba.extending import intrinsic


@intrinsic
def fma(typingctx, a, b, c):
    """a * b + c rounded once (LLVM's ``llvm.fma``), all three float32 or all float64."""
    if not (a == b == c and a in (types.float32, types.float64)):
        return None

    def codegen(context, builder, signature, args):
        return builder.fma(*args)

    return a(a, a, a), codegen
