"""numba options shared by the package's compiled functions.

``INNER``: a function that only other compiled functions call, never Python. numba compiles,
with every function, a CPython wrapper (unboxing each argument; for a named tuple of arrays
it is as large as the function itself) and a C wrapper, and optimises and emits their machine
code; for an inner function both are dead code. Without them its compile is cheaper and the
machine code of its body is the same. Calling such a function from Python is not possible
(numba gives the dispatcher no entry point): call it from a compiled function.
"""

from __future__ import annotations

from numba import njit

INNER = dict(cache=True, error_model="numpy", no_cpython_wrapper=True, no_cfunc_wrapper=True)


@njit(**INNER)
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
