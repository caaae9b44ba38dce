"""numba as the package's kernels use it: imported from here, so that before the first kernel is
decorated their cache entries are stamped with the digest of the package's sources
(:mod:`pursuit_physics._kernel_cache`). numba itself loads only with the first module that holds
a kernel, never for ``--help`` or a map check."""

from __future__ import annotations

from numba import njit, prange

from ._kernel_cache import stamp_kernels

__all__ = ["njit", "prange"]

stamp_kernels()
