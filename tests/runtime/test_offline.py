"""``ccrobot estimate`` on a runtime log: the replay's path, so its estimates equal
``ccrobot run --backend replay LOG``'s bit for bit; metrics and a figure without truth."""

from __future__ import annotations

import json

import numpy as np
import pytest

from ccrobot.cli import main
from ccrobot.frames import read_recording
from ccrobot.runtime.log import read_log

pytest.importorskip("ccrobot.estimation")

FIELDS = ("force", "force_std", "s", "s_low", "s_high", "contact", "observable", "T_base_tip")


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
    assert main(["run", "--backend", "replay", str(sim_log), "--estimate", "contact",
                 "--estimate-every", "4", "--log", str(replayed), "--stats", str(stats)]) == 0  # fmt: skip
    assert main(["estimate", str(sim_log), "--out", str(out), "--every", "4"]) == 0
    a = read_recording(out / "estimates.h5")["estimate"]
    b = read_log(replayed)["estimate"]
    assert a.time.size == b.time.size > 100
    np.testing.assert_array_equal(a.time, b.time)
    for k in FIELDS:
        np.testing.assert_array_equal(a[k], b[k], err_msg=k)
    np.testing.assert_array_equal(a["status"], b["status"])
    # the decimation: every 4th tared reading, the rest window in full
    d = json.loads(stats.read_text())
    assert d["estimate_rate_hz"] == pytest.approx(250.0, rel=0.02)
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
