"""``exp`` for compiled code straight from the C library, without the compatibility
wrapper numba links.

numba binds ``math.exp`` to the address its helper library was linked against, which
on glibc is the symbol's oldest version (``exp@GLIBC_2.2.5``): a wrapper that checks
the result for errno and SVID error handling, then calls the same ``__exp`` core. The
current default version (``exp@@GLIBC_2.29``) is that core itself. Both return the same
double for every argument (the wrapper only sets errno, and returns the core's value
or, where that is 0 or infinite, the same 0 or infinity): bit for bit the same
sigmoid, about a third less time per ``exp`` (23 of them a learning step).

``exp`` here is that function where the C library's ``exp`` can be found by ctypes, and
``math.exp`` otherwise (same values, numba's binding).
"""
import ctypes
import ctypes.util
import math

SYMBOL = "handreach_libm_exp"


def _address():
    try:
        name = ctypes.util.find_library("m")
        if name is None:
            return None
        return ctypes.cast(ctypes.CDLL(name).exp, ctypes.c_void_p).value
    except (OSError, AttributeError):  # pragma: no cover - no C math library found
        return None


ADDRESS = _address()

if ADDRESS:
    from llvmlite import binding as _binding
    from llvmlite import ir as _ir
    from numba import types as _types
    from numba.core import cgutils as _cgutils
    from numba.core.extending import intrinsic as _intrinsic

    # Cached machine code refers to the symbol by name: it is bound again at each import.
    _binding.add_symbol(SYMBOL, ADDRESS)

    @_intrinsic
    def exp(typingctx, x):
        """e ** x (float64), calling the C library's ``exp``."""
        if x != _types.float64:
            return None

        def codegen(context, builder, signature, args):
            fnty = _ir.FunctionType(_ir.DoubleType(), [_ir.DoubleType()])
            fn = _cgutils.get_or_insert_function(builder.module, fnty, SYMBOL)
            for attribute in ("nounwind", "readnone"):   # a pure function to LLVM, as llvm.exp is
                fn.attributes.add(attribute)
            return builder.call(fn, args)

        return _types.float64(_types.float64), codegen
else:  # pragma: no cover - no C math library found
    exp = math.exp
