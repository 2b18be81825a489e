"""core.libm: ``exp_fast`` (glibc's exp written out) returns the C library's double for every
argument in its range, and the sigmoid layer built on it gives ``network.sigmoid``'s doubles."""
import ctypes
import ctypes.util
import math
import struct
import sys
from pathlib import Path

import numpy as np
import pytest
from numba import njit

from handreach.core import libm, network

def _cpu_has_fma() -> bool:
    try:
        return any(line.startswith("flags") and "fma" in line.split() for line in Path("/proc/cpuinfo").open())
    except OSError:
        return False


# exp_fast is glibc's exp as glibc runs it on an x86-64 CPU with FMA (__exp_fma). Elsewhere the
# C library's exp is another build (SSE2's can differ in the last bit), so the two are not compared
# there; test_determinism's runs still pin the learner's bits.
linux_glibc = pytest.mark.skipif(not sys.platform.startswith("linux") or libm.ADDRESS is None or not _cpu_has_fma(),
                                 reason="exp_fast is glibc's exp as an x86-64 CPU with FMA runs it; this machine's "
                                        "C library is not that build")


@njit
def _both(xs, c_library, fast, in_range):
    for k in range(xs.shape[0]):
        c_library[k] = libm.exp(xs[k])
        in_range[k] = libm.exp_in_range(xs[k])
        fast[k] = libm.exp_fast(xs[k]) if in_range[k] else c_library[k]


def _arguments():
    rng = np.random.default_rng(24)
    ks = np.arange(-70_000, 70_000) * (math.log(2) / 128)   # every table entry, near its k and its ends
    half = math.log(2) / 256
    words = rng.integers(0, 2**63, 500_000, dtype=np.int64)
    special = [0.0, -0.0, 2.0**-54, -2.0**-54, 2.0**-55, math.nextafter(2.0**-54, 0.0), 511.99, -511.99, 512.0,
               -512.0, 709.78, 709.79, -745.1, -708.4, math.inf, -math.inf, math.nan, 1e-300, 5e-324]
    return np.concatenate([rng.uniform(-30.0, 30.0, 1_000_000), rng.normal(0.0, 2.0, 500_000),
                           rng.uniform(-746.0, 710.0, 300_000), ks, ks + half, ks - half,
                           np.nextafter(ks + half, np.inf), np.nextafter(ks - half, -np.inf),
                           words.view(np.float64), (-words).view(np.float64), special])


@linux_glibc
def test_exp_fast_is_the_c_library_exp():
    xs = _arguments()
    c_library, fast, in_range = np.empty_like(xs), np.empty_like(xs), np.empty(xs.size, np.bool_)
    _both(xs, c_library, fast, in_range)
    magnitude = np.abs(xs)
    assert (in_range == ((magnitude >= 2.0**-54) & (magnitude < 512.0))).all()   # NaN: out of range
    assert in_range.sum() > 2_000_000
    both_nan = np.isnan(c_library) & np.isnan(fast)
    assert ((fast.view(np.int64) == c_library.view(np.int64)) | both_nan).all()
    # and the C library's exp is Python's (the same libm): a check of the test itself
    sample = xs[:: 997]
    sample = sample[np.isfinite(sample) & (np.abs(sample) < 700)]
    expected = np.array([math.exp(x) for x in sample])
    got = np.empty_like(sample)
    _both(sample, got, np.empty_like(sample), np.empty(sample.size, np.bool_))
    assert (got.view(np.int64) == expected.view(np.int64)).all()


@linux_glibc
def test_exp_table_and_constants_are_the_c_library_s():
    """The table made from its definition, and the constants, against the bytes of this
    machine's libm, where that libm is the glibc 2.28+ build whose data lie as in e_exp_data.c:
    found by searching for the constants' bytes."""
    name = "/" + (ctypes.util.find_library("m") or "libm.so.6")
    maps = Path("/proc/self/maps").read_text().splitlines()
    path = next((line.split()[-1] for line in maps if line.rstrip().endswith(name)), None)
    if path is None:
        pytest.skip("libm's file not found")
    data = Path(path).read_bytes()
    head = struct.pack("<8d", libm.INV_LN2_N, libm.NEG_LN2_HI_N, libm.NEG_LN2_LO_N, libm.C2, libm.C3,
                       libm.C4, libm.C5, libm.SHIFT)
    at = data.find(head)
    if at < 0:
        pytest.skip("this libm's exp data are not laid out as glibc 2.28+'s")
    table = np.frombuffer(data, np.int64, 2 * libm.EXP_N, at + 0x70)
    assert (table[0::2] == libm.EXP_TAIL.view(np.int64)).all()
    assert (table[1::2] == libm.EXP_SCALE_BITS).all()


@njit
def _layer(u, out_layer, out_one):
    for j in range(u.shape[0]):
        out_layer[j] = u[j]
        out_one[j] = network.sigmoid(u[j])
    network.sigmoid_layer(out_layer, u.shape[0])


@linux_glibc
@pytest.mark.parametrize("special", [None, 0.0, 600.0, -math.inf, math.nan])
def test_sigmoid_layer_is_the_sigmoid(special):
    rng = np.random.default_rng(3)
    for _ in range(200):
        u = rng.normal(0.0, 4.0, 20)
        if special is not None:
            u[rng.integers(0, 20)] = special
        layer, one = np.empty(20), np.empty(20)
        _layer(u, layer, one)
        assert ((layer.view(np.int64) == one.view(np.int64)) | (np.isnan(layer) & np.isnan(one))).all()
        # the sigmoid itself, in Python with the same C library's exp (numpy's exp is its own)
        exact = np.array([1.0 / (1.0 + math.exp(-x)) - 0.5 if x > -700 else -0.5 for x in u])
        assert ((one.view(np.int64) == exact.view(np.int64)) | np.isnan(u)).all()
