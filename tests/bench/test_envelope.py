"""The strain-safe envelope of docs/model.md section 5: peak strain over two-cable sets on
`dual` (one segment-A cable 0-9.5 N x one segment-B cable 0-4.3 N), the fraction past 8 %,
the figure and `ccrobot bench envelope`."""

from __future__ import annotations

import numpy as np
import pytest

import ccrobot
from ccrobot.bench.envelope import strain_envelope
from ccrobot.cli import main


@pytest.fixture(scope="module")
def envelope(dual):
    return strain_envelope(dual)


def test_documented_fraction_and_worst(envelope):
    """27,456 combinations, all converged: 6.6 % exceed 8 %, worst 11.3 % (0.1 % -> +-0.05)."""
    assert envelope.peak_strain.size == 27456 and envelope.converged.all()
    assert 100 * envelope.fraction_exceeding == pytest.approx(6.6, abs=0.05)  # [%]
    assert 100 * envelope.worst == pytest.approx(11.3, abs=0.05)  # [%]


def test_one_cable_alone_stays_within_the_limit(envelope):
    """The edges of the grid (one cable slack) are the documented one-cable ranges: <= 8 %."""
    assert np.all(envelope.peak_strain[:, :, :, 0] <= 0.08)
    assert np.all(envelope.peak_strain[:, :, 0, :] <= 0.08)


def test_grid_cell_is_a_plain_solve(dual, envelope):
    """C3 (i = 1) at 9.5 N with C4 (j = 1) at 4.3 N: the same as ccrobot.solve."""
    res = ccrobot.solve(dual, {"C3": 9.5, "C4": 4.3})
    assert envelope.peak_strain[1, 1, -1, -1] == pytest.approx(res.peak_strain.max(), rel=1e-12)


def test_cli_writes_the_figure_and_refuses_to_overwrite(
    tmp_path, capsys, monkeypatch, dual, envelope
):
    # the CLI's two envelopes of `dual` (a first run, then --force) are the module's: the same
    # function of an equal robot, computed once in this process (27,456 solves each); any
    # other robot or grid is computed as before
    import ccrobot.bench.envelope as module

    computed = module.strain_envelope
    monkeypatch.setattr(module, "strain_envelope",
                        lambda robot, **kw: envelope if robot == dual and not kw
                        else computed(robot, **kw))  # fmt: skip
    assert main(["bench", "envelope", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "6.6 % of the combinations, worst 11.3 %" in out
    assert (tmp_path / "strain-envelope.png").stat().st_size > 10_000
    assert main(["bench", "envelope", "--out", str(tmp_path)]) != 0  # exists, no --force
    assert main(["bench", "envelope", "--out", str(tmp_path), "--force"]) == 0


def test_bad_grid_step(dual):
    with pytest.raises(ValueError, match="a_step"):
        strain_envelope(dual, a_step=0.0)
