"""Compile options shared by the package's compiled functions.

:func:`inner` compiles a function that only other compiled functions call, never Python.
numba compiles, with every function, a CPython wrapper (unboxing each argument; for a named
tuple of arrays it is as large as the function itself) and a C wrapper, and optimises and
emits their machine code; for an inner function both are dead code. Without them its compile
is cheaper and the machine code of its body is the same. Called from Python, such a function
raises TypeError (numba would have no entry point to call).
"""

from __future__ import annotations

from numba.core.registry import CPUDispatcher


class InnerDispatcher(CPUDispatcher):
    """A numba dispatcher compiled without a Python entry point (see :func:`inner`)."""

    def __call__(self, *args, **kwargs):
        raise TypeError(
            f"{self.py_func.__module__}.{self.py_func.__qualname__} is compiled without a "
            "Python entry point: call it from a compiled function"
        )


def inner(py_func=None, **options):
    """``numba.njit(cache=True, error_model="numpy", **options)`` for a function that only
    compiled functions call: no CPython or C wrapper is compiled for it. Use as ``@inner`` or
    ``@inner(fastmath=...)``."""

    def decorate(func):
        targetoptions = dict(
            nopython=True,
            error_model="numpy",
            no_cpython_wrapper=True,
            no_cfunc_wrapper=True,
            **options,
        )
        dispatcher = InnerDispatcher(py_func=func, locals={}, targetoptions=targetoptions)
        dispatcher.enable_caching()
        return dispatcher

    return decorate if py_func is None else decorate(py_func)


@inner
def copy_into(dst, src):
    """``dst[...] = src`` for two contiguous arrays of the same shape, element by element.

    The same copy as the slice assignment, without what numba compiles with every array slice
    assignment of a process: its shape-mismatch message, whose string formatting is about
    4 s of compile (measured on the rod kernel). A shape mismatch raises ValueError here too.
    """
    if dst.shape != src.shape:
        raise ValueError("copy_into: the two arrays differ in shape")
    d = dst.reshape(dst.size)
    s = src.reshape(src.size)
    for i in range(d.size):
        d[i] = s[i]
