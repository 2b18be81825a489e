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

``exp_fast`` is the same function written out for compiled code, for the arguments of
its fast path (``exp_in_range``): the hidden layer's sigmoids without a call.
"""
import ctypes
import ctypes.util
import math

import numpy as np
from llvmlite import binding as _binding
from llvmlite import ir as _ir
from numba import types as _types
from numba.core import cgutils as _cgutils
from numba.core.extending import intrinsic as _intrinsic

from .compile import compiled_inline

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


# --- glibc's exp, written out ------------------------------------------------------------
#
# glibc's ``exp`` (since 2.28: sysdeps/ieee754/dbl-64/e_exp.c, from Arm's optimized-routines)
# is, for 2**-54 <= |x| < 512, a table of 2**(k/128) and a polynomial: some 20 instructions.
# Called, it costs a call, its errno wrapper and a barrier to the CPU's overlapping of the
# 20 hidden units' sigmoids. ``exp_fast`` is that fast path in compiled code, operation for
# operation as this machine's C library runs it (``__exp_fma``, the version glibc picks on an
# x86-64 CPU with FMA; each fused multiply-add of its machine code is an ``fma`` here, every
# other operation as written there), so it returns the C library's double for every argument
# in that range (``exp_in_range``); its caller calls ``exp`` for the others.
# tests/test_libm.py compares it with the C library on every table entry and millions of
# arguments, and checks the table and constants.
# (On a CPU without FMA, where glibc would run its SSE2 version, whose last bit can differ,
# ``fma`` is still the exact fused operation: the same bits as here on every machine.)

EXP_TABLE_BITS = 7
EXP_N = 1 << EXP_TABLE_BITS
# e_exp_data.c's constants, as the hexadecimal floats it writes them.
INV_LN2_N = float.fromhex("0x1.71547652b82fep0") * EXP_N
NEG_LN2_HI_N = float.fromhex("-0x1.62e42fefa0000p-8")
NEG_LN2_LO_N = float.fromhex("-0x1.cf79abc9e3b3ap-47")
SHIFT = float.fromhex("0x1.8p52")
C2 = float.fromhex("0x1.ffffffffffdbdp-2")
C3 = float.fromhex("0x1.555555555543cp-3")
C4 = float.fromhex("0x1.55555cf172b91p-5")
C5 = float.fromhex("0x1.1111167a4d017p-7")


def _exp_table():
    """e_exp_data.c's table, from its definition: 2**(k/N) ~= H[k] (1 + T[k]), H[k] the double
    nearest to 2**(k/N) and T[k] the double nearest to 2**(k/N) / H[k] - 1; glibc stores
    T[k]'s bits and H[k]'s less k << 45 (the exponent bits k / N adds back). Returns (T, those
    bits as int64). In integers: 2**(k/N) to 2**-240 or so as v / 2**P (k products of
    2**(1/N), seven square roots of 2, each rounded down to 2**-P), then Python's integer
    division, which rounds correctly; tests/test_libm.py compares the table with libm's."""
    precision = 256
    one = 1 << precision
    root = 1 << (EXP_N * precision + 1)
    for _ in range(EXP_TABLE_BITS):
        root = math.isqrt(root)                   # floor(2**(1/N) 2**P)
    tails = np.empty(EXP_N)
    scale_bits = np.empty(EXP_N, np.int64)
    v = one
    for k in range(EXP_N):
        h = v / one                               # H[k]
        m, d = h.as_integer_ratio()
        tails[k] = (v * d - m * one) / (one * m)  # (v / 2**P - H[k]) / H[k]
        scale_bits[k] = np.float64(h).view(np.int64) - (k << (52 - EXP_TABLE_BITS))
        v = v * root >> precision
    return tails, scale_bits


EXP_TAIL, EXP_SCALE_BITS = _exp_table()


@_intrinsic
def fma(typingctx, a, b, c):
    """a * b + c rounded once (float64): LLVM's ``llvm.fma``, the CPU's FMA instruction."""
    if not (a == _types.float64 and b == _types.float64 and c == _types.float64):
        return None

    def codegen(context, builder, signature, args):
        double = _ir.DoubleType()
        fn = _cgutils.get_or_insert_function(builder.module, _ir.FunctionType(double, [double] * 3), "llvm.fma.f64")
        return builder.call(fn, args)

    return _types.float64(_types.float64, _types.float64, _types.float64), codegen


@_intrinsic
def float_bits(typingctx, x):
    """The bits of a float64, as an int64."""
    if x != _types.float64:
        return None

    def codegen(context, builder, signature, args):
        return builder.bitcast(args[0], _ir.IntType(64))

    return _types.int64(_types.float64), codegen


@_intrinsic
def bits_float(typingctx, i):
    """The float64 of the bits of an int64."""
    if i != _types.int64:
        return None

    def codegen(context, builder, signature, args):
        return builder.bitcast(args[0], _ir.DoubleType())

    return _types.float64(_types.int64), codegen


@compiled_inline
def exp_in_range(x):
    """True where ``exp_fast`` is ``exp``: 2**-54 <= |x| < 512 (not inf, not NaN)."""
    top = (float_bits(x) >> 52) & 0x7FF
    return 0x3C9 <= top <= 0x407


@compiled_inline
def exp_fast(x):
    """``exp(x)`` for ``exp_in_range(x)``, without a branch (any double elsewhere).

    Each line is one step of glibc's ``__exp``, in its order: k = round(x N / ln 2) by the
    shift trick, r = x - k ln2 / N in two parts, exp(r) - 1 by the polynomial, and
    2**(k/N) (1 + tail) exp(r) as scale + scale * tmp."""
    kd = fma(x, INV_LN2_N, SHIFT)        # x N / ln 2 + 1.5 2**52: k in its low bits
    ki = float_bits(kd)
    kd -= SHIFT
    r = fma(kd, NEG_LN2_LO_N, fma(kd, NEG_LN2_HI_N, x))
    i = ki & (EXP_N - 1)                 # 0 <= i < N
    r2 = r * r
    tmp = fma(r2 * r2, fma(r, C5, C4), fma(fma(r, C3, C2), r2, EXP_TAIL[i] + r))
    scale = bits_float(EXP_SCALE_BITS[i] + (ki << (52 - EXP_TABLE_BITS)))
    return fma(scale, tmp, scale)

