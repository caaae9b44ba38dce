"""Calls into C functions, and stores into C memory, at addresses known only when the program runs,
from numba-compiled code.

Why: numba cannot call pymunk's cffi functions (it refuses their opaque struct pointers), and a
ctypes function made from an address is baked into the compiled code, which then cannot be cached
(the address changes from one process to the next). These intrinsics take the address as an
argument instead, so the kernels that use them compile once and are cached like any other.
Under ``NUMBA_DISABLE_JIT=1`` the same names are plain Python functions that go through ctypes,
so the kernels run the same calls in the same order.

Every address is a ``uintp``; a function's arguments are pointers (``p``) or doubles (``d``), as
in the names, and so is what it returns: ``call_pd(function, pointer, double)`` calls
``void function(void *, double)``, ``call_pp(function, first, second)`` calls
``void function(void *, void *)`` (a result the function has is ignored), ``double_p(function,
pointer)`` calls ``double function(void *)`` and ``uint32_p`` ``uint32_t function(void *)`` (a
numpy bit generator's ``next_double`` and ``next_uint32``).
"""

from __future__ import annotations

import ctypes
from functools import cache
from typing import Any

from numba import config, types
from numba.extending import intrinsic

__all__ = ["call_pd", "call_pp", "call_ppp", "double_p", "store_f64", "uint32_p"]

_RETURNS = {"v": None, "d": ctypes.c_double, "u": ctypes.c_uint32}
"""What a function returns: nothing, a double or a uint32."""

if config.DISABLE_JIT:

    @cache
    def _function(address: int, kinds: str, returns: str = "v") -> Any:
        arguments = [ctypes.c_void_p if kind == "p" else ctypes.c_double for kind in kinds]
        return ctypes.CFUNCTYPE(_RETURNS[returns], *arguments)(int(address))

    def call_pd(function: int, pointer: int, value: float) -> None:
        """``void function(void *pointer, double value)``."""
        _function(int(function), "pd")(int(pointer), float(value))

    def call_pp(function: int, first: int, second: int) -> None:
        """``void function(void *first, void *second)``."""
        _function(int(function), "pp")(int(first), int(second))

    def call_ppp(function: int, first: int, second: int, third: int) -> None:
        """``void function(void *first, void *second, void *third)``."""
        _function(int(function), "ppp")(int(first), int(second), int(third))

    def double_p(function: int, pointer: int) -> float:
        """``double function(void *pointer)``."""
        return float(_function(int(function), "p", "d")(int(pointer)))

    def uint32_p(function: int, pointer: int) -> int:
        """``uint32_t function(void *pointer)``."""
        return int(_function(int(function), "p", "u")(int(pointer)))

    def store_f64(address: int, value: float) -> None:
        """``*(double *)address = value``."""
        ctypes.c_double.from_address(int(address)).value = float(value)

else:
    from llvmlite import ir

    _VOID_POINTER = ir.IntType(8).as_pointer()
    _LLVM_RETURNS = {"v": ir.VoidType(), "d": ir.DoubleType(), "u": ir.IntType(32)}
    _NUMBA_RETURNS = {"v": types.void, "d": types.float64, "u": types.uint32}

    def _argument(builder: Any, value: Any, kind: str) -> Any:
        return builder.inttoptr(value, _VOID_POINTER) if kind == "p" else value

    def _caller(kinds: str, returns: str = "v") -> Any:
        """An intrinsic ``(function, *arguments)`` that calls ``function(...)`` of ``kinds``, returning ``returns``."""
        llvm_types = [_VOID_POINTER if kind == "p" else ir.DoubleType() for kind in kinds]
        numba_types = [types.uintp if kind == "p" else types.float64 for kind in kinds]

        def typer(typingctx: Any, function: Any, *arguments: Any) -> Any:
            if len(arguments) != len(kinds):
                return None
            signature = _NUMBA_RETURNS[returns](types.uintp, *numba_types)

            def codegen(context: Any, builder: Any, sig: Any, args: Any) -> Any:
                function_type = ir.FunctionType(_LLVM_RETURNS[returns], llvm_types)
                address, *values = args  # numba has cast them to the signature's types
                target = builder.inttoptr(address, function_type.as_pointer())
                result = builder.call(target, [_argument(builder, v, k) for v, k in zip(values, kinds, strict=True)])
                return context.get_dummy_value() if returns == "v" else result

            return signature, codegen

        typer.__name__ = f"call_{kinds}"
        return typer

    def _call_pd(typingctx: Any, function: Any, pointer: Any, value: Any) -> Any:
        return _caller("pd")(typingctx, function, pointer, value)

    def _call_pp(typingctx: Any, function: Any, first: Any, second: Any) -> Any:
        return _caller("pp")(typingctx, function, first, second)

    def _call_ppp(typingctx: Any, function: Any, first: Any, second: Any, third: Any) -> Any:
        return _caller("ppp")(typingctx, function, first, second, third)

    def _double_p(typingctx: Any, function: Any, pointer: Any) -> Any:
        return _caller("p", "d")(typingctx, function, pointer)

    def _uint32_p(typingctx: Any, function: Any, pointer: Any) -> Any:
        return _caller("p", "u")(typingctx, function, pointer)

    def _store_f64(typingctx: Any, address: Any, value: Any) -> Any:
        signature = types.void(types.uintp, types.float64)

        def codegen(context: Any, builder: Any, sig: Any, args: Any) -> Any:
            where, what = args  # cast to the signature's types already
            builder.store(what, builder.inttoptr(where, ir.DoubleType().as_pointer()))
            return context.get_dummy_value()

        return signature, codegen

    call_pd = intrinsic(_call_pd)
    call_pp = intrinsic(_call_pp)
    call_ppp = intrinsic(_call_ppp)
    double_p = intrinsic(_double_p)
    uint32_p = intrinsic(_uint32_p)
    store_f64 = intrinsic(_store_f64)
