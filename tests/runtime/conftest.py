"""The runtime tests' process: what the tests before this one left on the heap is frozen
(``gc.freeze``) while it runs.

``run_loop`` makes a full collection before it freezes the collector for the run
(``gc_period_s``); a ``ccrobot run`` process does that once, on its own heap, but a test
worker does it in every test that runs a loop, over everything the earlier tests and the
imports of the whole suite left (tests/runtime at load 8: 61 full collections, 8.4 s of
CPU). Frozen objects are skipped by the collector, so the loop's collection covers what this
test made, as in the CLI's process; ``run_loop`` itself is unchanged (it still collects,
freezes and unfreezes), and the heap is unfrozen after the test (``gc.freeze`` and
``gc.unfreeze`` move whole generations: no cost per object)."""

from __future__ import annotations

import gc

import pytest


@pytest.fixture(autouse=True)
def _earlier_heap_frozen():
    gc.freeze()
    try:
        yield
    finally:
        gc.unfreeze()
