"""The fresh-process helper shares what a fresh process compiled with the run's numba cache:
a function the run's cache lacks is copied whole (data and index), one it has is left alone."""

from __future__ import annotations

from fresh_process import share_compiled


def _function(folder, stem, overloads, text):
    folder.mkdir(parents=True, exist_ok=True)
    for n in range(1, overloads + 1):
        (folder / f"{stem}.{n}.nbc").write_text(f"{text} data {n}")
    (folder / f"{stem}.nbi").write_text(f"{text} index")


def test_missing_functions_are_copied_whole_and_present_ones_left_alone(tmp_path):
    fresh, run = tmp_path / "fresh", tmp_path / "run"
    _function(fresh / "0123456789abcdef", "_rod_batch.solve_batch-40.py311", 2, "fresh")
    _function(fresh / "0123456789abcdef", "_rod_shoot.shoot-12.py311", 1, "fresh")
    _function(fresh / "fedcba9876543210", "_entry.run_serial-224.py311", 1, "fresh")
    _function(run / "0123456789abcdef", "_rod_shoot.shoot-12.py311", 1, "run")
    (fresh / "fedcba9876543210" / ".last-used").touch()  # a stamp, not a kernel

    assert share_compiled(fresh, run) == 2
    rod = run / "0123456789abcdef"
    assert (rod / "_rod_batch.solve_batch-40.py311.nbi").read_text() == "fresh index"
    assert (rod / "_rod_batch.solve_batch-40.py311.2.nbc").read_text() == "fresh data 2"
    assert (rod / "_rod_shoot.shoot-12.py311.nbi").read_text() == "run index"  # left alone
    assert (rod / "_rod_shoot.shoot-12.py311.1.nbc").read_text() == "run data 1"
    entry = run / "fedcba9876543210"
    assert sorted(p.name for p in entry.iterdir()) == [
        "_entry.run_serial-224.py311.1.nbc",
        "_entry.run_serial-224.py311.nbi",
        "_entry.run_serial-224.py311.nbi.lock",  # the index's writer lock (_numba_cache_lock)
    ]  # no stamp, no temporary file left
    assert share_compiled(fresh, run) == 0  # all there now
    assert share_compiled(fresh, fresh) == 0  # the same cache: nothing to do
