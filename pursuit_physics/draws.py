"""numpy's random draws from compiled code: the same numbers from the same generator.

A kernel that explores or breaks ties draws from the learner's own ``np.random.Generator``
through its bit generator's C functions (``next_double``, ``next_uint32``), at addresses held in
a :func:`generator_handle`. The generator's state stays where numpy keeps it, so a draw made here
advances it exactly as the same draw made through numpy does, and checkpoints, ``reset(seed=...)``
and the draws numpy makes before and after are unchanged. numba could take the Generator itself,
but unboxing one costs about 7 us a call, more than the kernels that draw.

Byte-identical to numpy (tested): :func:`uniform` is ``rng.random()``, and :func:`bounded` is
one element of ``rng.integers(high, size=n)``: numpy fills such an array element by element with
Lemire's rejection method on 32-bit draws, and so does a loop of :func:`bounded`.
"""

from __future__ import annotations

import ctypes

import numpy as np

from ._ccall import double_p, uint32_p
from ._jit import njit

__all__ = ["bounded", "generator_handle", "uniform"]

_STATE, _NEXT_DOUBLE, _NEXT_UINT32 = range(3)
_LOW_32 = np.uint64(0xFFFFFFFF)
_SHIFT = np.uint64(32)


def generator_handle(rng: np.random.Generator) -> np.ndarray:
    """``(3,)`` uint64: the address of ``rng``'s bit generator state and of its ``next_double`` and
    ``next_uint32``. Valid while ``rng``'s bit generator lives (its state is set in place)."""
    interface = rng.bit_generator.ctypes
    return np.array(
        [
            interface.state_address,
            ctypes.cast(interface.next_double, ctypes.c_void_p).value,
            ctypes.cast(interface.next_uint32, ctypes.c_void_p).value,
        ],
        dtype=np.uint64,
    )


@njit(cache=True, nogil=True)
def uniform(handle: np.ndarray) -> float:
    """A float in [0, 1): ``rng.random()``."""
    return double_p(handle[_NEXT_DOUBLE], handle[_STATE])


@njit(cache=True, nogil=True)
def bounded(handle: np.ndarray, high: int) -> int:
    """An integer in ``[0, high)``, ``1 <= high <= 2**32``: the next element of ``rng.integers(high,
    size=n)`` (numpy's ``buffered_bounded_lemire_uint32``; ``high`` 1 draws nothing, as numpy)."""
    top = np.uint64(high - 1)  # numpy's `rng`: the largest value
    if top == 0:
        return np.int64(0)  # every return an int64: numba would unify mixed ones as a float
    state, next_uint32 = handle[_STATE], handle[_NEXT_UINT32]
    if top == _LOW_32:
        return np.int64(uint32_p(next_uint32, state))
    span = top + np.uint64(1)
    m = np.uint64(uint32_p(next_uint32, state)) * span
    leftover = m & _LOW_32
    if leftover < span:
        threshold = (_LOW_32 - top) % span
        while leftover < threshold:
            m = np.uint64(uint32_p(next_uint32, state)) * span
            leftover = m & _LOW_32
    return np.int64(m >> _SHIFT)
