"""Calls into C functions, and stores into C memory, at addresses known only when the program runs,
from numba-compiled code.

Why: numba cannot call pymunk's cffi functions (it refuses their opaque struct pointers), and a
ctypes function made from an address is baked into the compiled code, which then cannot be cached
(the address changes from one process to the next). These intrinsics take the address as an
argument instead, so the kernels that use them compile once and are cached like any other.
Under ``NUMBA_DISABLE_JIT=1`` the same names are plain Python functions that go through ctypes,
so the kernels run the same calls in the same order.

Every address is a ``uintp``; a function's arguments are pointers (``p``) or doubles (``d``), as
in the names: ``call_pd(function, pointer, double)`` calls ``void function(void *, double)``.
"""

from __future__ import annotations

import ctypes
from functools import cache
from typing import Any

from numba import config, types
from numba.extending import intrinsic

__all__ = ["call_pd", "call_ppp", "store_f64"]


if config.DISABLE_JIT:

    @cache
    def _function(address: int, kinds: str) -> Any:
        arguments = [ctypes.c_void_p if kind == "p" else ctypes.c_double for kind in kinds]
        return ctypes.CFUNCTYPE(None, *arguments)(int(address))

    def call_pd(function: int, pointer: int, value: float) -> None:
        """``void function(void *pointer, double value)``."""
        _function(int(function), "pd")(int(pointer), float(value))

    def call_ppp(function: int, first: int, second: int, third: int) -> None:
        """``void function(void *first, void *second, void *third)``."""
        _function(int(function), "ppp")(int(first), int(second), int(third))

    def store_f64(address: int, value: float) -> None:
        """``*(double *)address = value``."""
        ctypes.c_double.from_address(int(address)).value = float(value)

else:
    from llvmlite import ir

    _VOID_POINTER = ir.IntType(8).as_pointer()

    def _argument(builder: Any, value: Any, kind: str) -> Any:
        return builder.inttoptr(value, _VOID_POINTER) if kind == "p" else value

    def _caller(kinds: str) -> Any:
        """An intrinsic ``(function, *arguments)`` that calls ``void function(...)`` of ``kinds``."""
        llvm_types = [_VOID_POINTER if kind == "p" else ir.DoubleType() for kind in kinds]
        numba_types = [types.uintp if kind == "p" else types.float64 for kind in kinds]

        def typer(typingctx: Any, function: Any, *arguments: Any) -> Any:
            if len(arguments) != len(kinds):
                return None
            signature = types.void(types.uintp, *numba_types)

            def codegen(context: Any, builder: Any, sig: Any, args: Any) -> Any:
                function_type = ir.FunctionType(ir.VoidType(), llvm_types)
                address, *values = args  # numba has cast them to the signature's types
                target = builder.inttoptr(address, function_type.as_pointer())
                builder.call(target, [_argument(builder, v, k) for v, k in zip(values, kinds, strict=True)])
                return context.get_dummy_value()

            return signature, codegen

        typer.__name__ = f"call_{kinds}"
        return typer

    def _call_pd(typingctx: Any, function: Any, pointer: Any, value: Any) -> Any:
        return _caller("pd")(typingctx, function, pointer, value)

    def _call_ppp(typingctx: Any, function: Any, first: Any, second: Any, third: Any) -> Any:
        return _caller("ppp")(typingctx, function, first, second, third)

    def _store_f64(typingctx: Any, address: Any, value: Any) -> Any:
        signature = types.void(types.uintp, types.float64)

        def codegen(context: Any, builder: Any, sig: Any, args: Any) -> Any:
            where, what = args  # cast to the signature's types already
            builder.store(what, builder.inttoptr(where, ir.DoubleType().as_pointer()))
            return context.get_dummy_value()

        return signature, codegen

    call_pd = intrinsic(_call_pd)
    call_ppp = intrinsic(_call_ppp)
    store_f64 = intrinsic(_store_f64)
