"""xoshiro256** pseudo-random generator as plain numba functions.

Its whole state is four uint64 words in an array, so a run's random stream is
saved in a checkpoint and resumed exactly, with no pickle and no dependence on
numba's internal generator.
"""
import numpy as np

from .compile import compiled_inline, kernel_inline

# The generator's constants as uint64 globals, which numba reads as constants (a call
# ``uint64(5)`` in the code is typed and lowered again at every inlined call site).
_5, _7, _9, _11, _17, _19, _45, _57 = (np.uint64(k) for k in (5, 7, 9, 11, 17, 19, 45, 57))


@compiled_inline
def uniform(s):
    """A double uniform on [0, 1) from the top 53 bits of the generator's next output.

    The xoshiro256** step is written out here, rotations included, rather than called:
    numba copies an inlined function's code per call site, and the functions it calls
    once more each time (some ten call sites, three functions each, on a cold start)."""
    x = s[1] * _5
    result = ((x << _7) | (x >> _57)) * _9     # rotl(s1 * 5, 7) * 9
    t = s[1] << _17
    s[2] ^= s[0]
    s[3] ^= s[1]
    s[1] ^= s[2]
    s[0] ^= s[3]
    s[2] ^= t
    s[3] = (s[3] << _45) | (s[3] >> _19)              # rotl(s3, 45)
    return float(result >> _11) * (1.0 / 9007199254740992.0)


@kernel_inline
def uniform_once(s):
    """``uniform`` compiled once and inlined by LLVM (``compile.kernel_inline``), for the
    draws outside the learning step (the start and target sampler, the motor noise):
    their call sites then cost a call to type, not the generator's code to type and
    lower again each. The learning step's own two draws per step stay ``uniform``."""
    return uniform(s)


@compiled_inline
def uniform_range(s, low, high):
    return low + (high - low) * uniform_once(s)


_MASK = (1 << 64) - 1


def uniforms(s, n):
    """``n`` draws of ``uniform``, in order, as a float64 array, in plain Python:
    the same doubles and the same state ``s`` after (updated in place) as ``n``
    compiled calls, for code run once per command (the initial weights), which
    then needs no compile."""
    s0, s1, s2, s3 = (int(w) for w in s)
    out = np.empty(n)
    for k in range(n):
        r = (s1 * 5) & _MASK
        r = (((r << 7) | (r >> 57)) & _MASK) * 9 & _MASK
        t = (s1 << 17) & _MASK
        s2 ^= s0
        s3 ^= s1
        s1 ^= s2
        s0 ^= s3
        s2 ^= t
        s3 = ((s3 << 45) | (s3 >> 19)) & _MASK
        out[k] = float(r >> 11) * (1.0 / 9007199254740992.0)   # exact: a 53-bit integer times 2**-53
    s[0], s[1], s[2], s[3] = s0, s1, s2, s3
    return out


def seed_state(seed):
    """Expand an integer seed into the 4-word state with splitmix64 (as the xoshiro authors advise)."""
    mask = (1 << 64) - 1
    x = int(seed) & mask
    words = []
    for _ in range(4):
        x = (x + 0x9E3779B97F4A7C15) & mask
        z = x
        z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & mask
        z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & mask
        words.append(z ^ (z >> 31))
    return np.array(words, dtype=np.uint64)
