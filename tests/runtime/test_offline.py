"""``ccrobot estimate`` on a runtime log: the replay's path, so its estimates equal
``ccrobot run --backend replay LOG``'s bit for bit; metrics and a figure without truth."""

from __future__ import annotations

import json

import numpy as np
import pytest

from ccrobot.cli import main
from ccrobot.frames import SCHEMA, read_recording
from ccrobot.runtime.log import read_log
from ccrobot.runtime.session import REPLAY_CONTACT_EVERY, RunOptions, estimate_every_for

pytest.importorskip("ccrobot.estimation")

FIELDS = (
    "force",
    "force_std",
    "s",
    "s_low",
    "s_high",
    "contact",
    "observable",
    "T_base_tip",
    "residual_force",
    "force_cov",
)


@pytest.fixture(scope="module")
def sim_log(tmp_path_factory):
    d = tmp_path_factory.mktemp("offline")
    log = d / "run.h5"
    assert main(["run", "--backend", "sim", "--protocol", "contact", "--fast", "--duration-s",
                 "1.6", "--estimate", "shape", "--log", str(log)]) == 0  # fmt: skip
    return log


def test_estimate_on_a_runtime_log_equals_the_replay_bit_for_bit(sim_log, tmp_path, capsys):
    replayed, out = tmp_path / "replay.h5", tmp_path / "est"
    stats = tmp_path / "stats.json"
    # no decimation given: both take the replay's default (every 4th reading once tared)
    assert main(["run", "--backend", "replay", str(sim_log), "--estimate", "contact",
                 "--log", str(replayed), "--stats", str(stats)]) == 0  # fmt: skip
    assert main(["estimate", str(sim_log), "--out", str(out)]) == 0
    a = read_recording(out / "estimates.h5")["estimate"]
    b = read_log(replayed)["estimate"]
    assert a.time.size == b.time.size > 100
    # every field of the one list (frames.SCHEMA), the diagnostics included, in both
    assert set(b.data) == set(a.data) == set(SCHEMA["estimate"])
    ok = b["valid"]
    assert (
        ok.any() and np.all(np.isfinite(b["force_cov"][ok])) and b["force_cov"].shape[1:] == (3, 3)
    )
    np.testing.assert_allclose(np.sqrt(np.diagonal(b["force_cov"][ok], axis1=1, axis2=2)),
                               b["force_std"][ok], rtol=1e-9)  # fmt: skip
    assert np.all(np.isfinite(b["residual_force"][ok]))
    np.testing.assert_array_equal(a.time, b.time)
    for k in FIELDS:
        np.testing.assert_array_equal(a[k], b[k], err_msg=k)
    np.testing.assert_array_equal(a["status"], b["status"])
    # the decimation: every 4th tared reading, the rest window in full
    d = json.loads(stats.read_text())
    assert d["estimate_every"] == REPLAY_CONTACT_EVERY == 4
    assert d["estimate_rate_hz"] == pytest.approx(250.0, rel=0.02)
    assert [p["phase"] for p in d["phases"]] == ["taring", "running"]
    m = json.loads((out / "metrics.json").read_text())
    assert m["estimates"] == a.time.size and 0 < m["valid"] <= m["estimates"]
    assert "no error metrics" in m["truth"]
    png = (out / "perception.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 10_000


def test_estimate_every_is_checked():
    with pytest.raises(ValueError, match="estimate-every"):
        main_raw(["run", "--backend", "sim", "--estimate-every", "0"])


def main_raw(argv):
    from ccrobot.cli import build_parser

    args = build_parser().parse_args(argv)
    return args.func(args)


def test_the_decimation_default_is_the_replays_only():
    """Offline contact replays decimate by default (>= 2x real time); a given value wins;
    live runs, --fast runs and the shape stage estimate every reading."""
    replay = RunOptions(backend="replay", replay_file="x.h5")
    assert estimate_every_for(replay, "contact") == REPLAY_CONTACT_EVERY
    assert estimate_every_for(replay, "shape") == 1
    given = RunOptions(backend="replay", replay_file="x.h5", estimate_every=1)
    assert estimate_every_for(given, "contact") == 1
    assert estimate_every_for(RunOptions(backend="sim", realtime=False), "contact") == 1
    assert estimate_every_for(RunOptions(backend="sim"), "contact") == 1
