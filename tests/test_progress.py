"""The progress lines and notices of long commands (ccrobot.progress, docs/cli.md): text with
the time left, nothing when quiet, one JSON object per line in json mode."""

from __future__ import annotations

import io
import json

import pytest

from ccrobot import progress
from ccrobot.progress import Progress, configure, eta_s, notice


@pytest.fixture
def stream():
    out = io.StringIO()
    yield out
    configure("text")


def _clock(times):
    it = iter(times)
    return lambda: next(it)


def test_text_lines_carry_the_count_and_the_time_left(stream):
    configure("text", stream=stream)  # not a terminal: a line per LOG_INTERVAL_S and the end
    with Progress("compare", 4, "cases", clock=_clock([0.0, 10.0, 12.0, 25.0, 40.0, 41.0])) as p:
        for k in range(1, 5):
            p(k, 4)
    lines = stream.getvalue().splitlines()
    # t = 10: first line; t = 12: within 10 s, skipped; t = 25: printed; t = 40: the last item
    assert lines[0] == "compare: 1/4 cases, 10 s, about 30 s left"  # 10 s per case, 3 to go
    assert lines[1] == "compare: 3/4 cases, 25 s, about 8 s left"  # 25 / 3 per case, 1 to go
    assert lines[2] == "compare: 4/4 cases, 40 s"
    assert lines[3] == "compare: done in 41 s"
    assert len(lines) == 4


def test_quiet_prints_nothing(stream):
    configure("quiet", stream=stream)
    with Progress("x", 3) as p:
        for k in range(1, 4):
            p(k)
    notice("compiling kernels")
    assert stream.getvalue() == ""


def test_json_lines_parse_and_say_what_they_are(stream):
    configure("json", stream=stream)
    notice("compiling kernels, first run only, about 60 s", kind="compile")
    with Progress("table2", 2, "steps", clock=_clock([0.0, 5.0, 9.0, 9.5])) as p:
        p(1)
        p(2)
    objs = [json.loads(line) for line in stream.getvalue().splitlines()]
    assert [o["event"] for o in objs] == ["notice", "progress", "progress", "done"]
    assert objs[0] == {
        "event": "notice",
        "kind": "compile",
        "message": "compiling kernels, first run only, about 60 s",
    }
    assert objs[1]["done"] == 1 and objs[1]["total"] == 2
    assert objs[1]["eta_s"] is None  # after the compile notice: not from the first item
    assert objs[1]["elapsed_s"] == 5.0 and objs[1]["unit"] == "steps"
    assert objs[3]["elapsed_s"] == 9.5 and "eta_s" not in objs[3]


def test_unknown_total_gives_no_estimate(stream):
    configure("json", stream=stream)
    p = Progress("sweep", clock=_clock([0.0, 1.0]))
    p(3)
    obj = json.loads(stream.getvalue())
    assert obj["total"] is None and obj["eta_s"] is None


def test_a_phase_restarts_the_estimate_but_not_the_elapsed_time(stream):
    configure("json", stream=stream)
    p = Progress("perception", clock=_clock([0.0, 100.0, 101.0]))
    progress.phase(p, "probe, weighted", total=10, unit="frames")  # at t = 100
    p(5)  # at 101: 1 s for 5 frames, 5 to go
    obj = json.loads(stream.getvalue())
    assert obj["phase"] == "probe, weighted" and obj["unit"] == "frames"
    assert obj["eta_s"] == 1.0 and obj["elapsed_s"] == 101.0
    progress.phase(print, "ignored")  # any other callable is left alone


def test_a_failed_task_prints_no_done_line(stream):
    configure("text", stream=stream)
    with pytest.raises(RuntimeError), Progress("x", 2, clock=_clock([0.0, 20.0, 21.0])) as p:
        p(1)
        raise RuntimeError
    assert "done" not in stream.getvalue()


@pytest.mark.parametrize(
    ("done", "total", "elapsed", "left"),
    [(1, 4, 10.0, 30.0), (4, 4, 10.0, 0.0), (0, 4, 10.0, None), (2, None, 10.0, None)],
)
def test_eta(done, total, elapsed, left):
    assert eta_s(done, total, elapsed) == left


def test_bad_mode():
    with pytest.raises(ValueError, match="progress mode 'loud'"):
        configure("loud")


def test_the_estimate_leaves_out_the_first_items_one_off_cost(stream):
    """The first item took 100 s (a cold compile), the next ones 1 s each: after three, 7 are
    left at 1 s each, not at the 34 s mean."""
    configure("json", stream=stream)
    p = Progress("compare", 10, clock=_clock([0.0, 100.0, 101.0, 102.0]))
    p(1)
    p(2)
    p(3)
    objs = [json.loads(line) for line in stream.getvalue().splitlines()]
    assert objs[0]["eta_s"] == 900.0  # one item seen: 100 s each, 9 to go
    assert objs[-1]["done"] == 3 and objs[-1]["eta_s"] == 7.0


def test_after_a_compile_notice_the_first_item_gives_no_estimate(stream):
    configure("json", stream=stream)
    notice("compiling kernels, first run only, about 60 s", kind="compile")
    p = Progress("compare", 10, clock=_clock([0.0, 100.0, 101.0]))
    p(1)
    p(2)
    objs = [json.loads(line) for line in stream.getvalue().splitlines()]
    assert objs[1]["eta_s"] is None  # the first item paid for the compile
    assert objs[2]["eta_s"] == 8.0  # from the second: 1 s each, 8 to go
