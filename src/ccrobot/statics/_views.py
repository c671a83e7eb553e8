"""A :class:`~ccrobot.statics.StaticsResult` over the compiled solver's output buffers, whose
arrays are built on first read.

A solve returns up to 18 arrays, each a reshaped view of one block of the kernel's flat
output buffer (:mod:`ccrobot.statics._layout`). Building all of them costs about 1 us each,
a large share of a warm single solve, while a caller typically reads two or three (the tip
pose, the status). :class:`BufferResult` keeps the buffers and builds each view when it is
first read, then keeps it: the values, shapes and identities (``res.state is res.state``)
are those of a result built with every view up front, and the class is a ``StaticsResult``
(``isinstance``, ``dataclasses.fields``, ``dataclasses.replace``, ``repr`` all work).
"""

from __future__ import annotations

import numpy as np

from ccrobot.statics import _layout
from ccrobot.statics.result import StaticsResult

#: The fields a BufferResult builds on first read (the rest are set when it is made).
LAZY_FIELDS = (
    "state",
    "T_base_beam_base",
    "T_base_beam_tip",
    "tip_pose",
    "cable_points",
    "span_tensions",
    "cable_lengths",
    "cable_length_change",
    "base_wrench",
    "peak_strain",
    "beam_loads",
    "status",
    "iterations",
    "residual",
    "load_fraction",
    "sensed_wrench",
    "ring_gap",
    "rim_force",
)


class _View:
    """Non-data descriptor: builds the named output view on first read and stores it in the
    instance's ``__dict__``, which then answers every later read directly."""

    __slots__ = ("name",)

    def __init__(self, name: str) -> None:
        self.name = name

    def __get__(self, obj, owner=None):
        if obj is None:
            return self
        value = obj._build(self.name)
        obj.__dict__[self.name] = value
        return value


class BufferResult(StaticsResult):
    """A StaticsResult whose arrays are views of the kernel's buffers, built when first read.

    Made by :func:`result_from_buffers`; use it as any StaticsResult.
    """

    def _build(self, name: str):
        d = self.__dict__
        if name == "status":
            return d["_iout"][:, 0].reshape(d["_batch_shape"])
        if name == "iterations":
            return d["_iout"][:, 1].reshape(d["_batch_shape"])
        if name == "cable_length_change":
            return self._lengths()[..., 1]
        if name == "cable_lengths":
            return self._lengths()[..., 0]
        block = d["_slices"].get(name)
        if block is None:  # a heavy output of a light buffer
            return None
        a, b, shape = block
        return d["_fout"][a:b].reshape(shape)

    def _lengths(self) -> np.ndarray:
        """(..., 8, 2): the kernel's cable length block (length, change from straight)."""
        a, b, shape = self.__dict__["_slices"]["cable_lengths"]
        return self.__dict__["_fout"][a:b].reshape(shape)


for _name in LAZY_FIELDS:
    setattr(BufferResult, _name, _View(_name))
del _name


def result_from_buffers(
    fout: np.ndarray,
    iout: np.ndarray,
    batch_shape: tuple,
    slices: dict,
    info: dict,
    strain_limit: float,
) -> BufferResult:
    """A :class:`BufferResult` over the output buffer ``fout`` and the (B, 2) int buffer
    ``iout`` (status, iterations); ``slices`` maps every output block present in ``fout`` to
    (start, stop, shape) (:func:`block_slices`)."""
    result = object.__new__(BufferResult)
    # the fields come straight from the kernel buffers: no frozen-dataclass __init__
    result.__dict__.update(
        _fout=fout,
        _iout=iout,
        _batch_shape=batch_shape,
        _slices=slices,
        info=info,
        strain_limit=strain_limit,
    )
    return result


def block_slices(batch_shape: tuple, n: int, J: int, nc: int, full: bool) -> dict:
    """{name: (start, stop, shape)} of the output blocks of a batch buffer
    (:func:`ccrobot.statics._layout.output_slices` as a mapping)."""
    return {
        name: (a, b, shape)
        for name, a, b, shape in _layout.output_slices(batch_shape, n, J, nc, full)
    }
