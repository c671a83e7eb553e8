"""Faults a user can rehearse (``ccrobot run --backend sim --fault KIND@T``): each trips the
watchdog within 50 ms of its injection, with the expected reason, and the run exits 4; the
safe state holds the cables or releases them to their pretension, and the simulated plant
shows it. As-fast-as-possible runs use the sim clock: the timings asserted are exact."""

from __future__ import annotations

import json

import numpy as np
import pytest

from ccrobot.cli import EXIT_SAFE_STATE, main
from ccrobot.robot import load_robot
from ccrobot.runtime.estimate import ShapeFromTensions, TensionStage
from ccrobot.runtime.loop import run_loop
from ccrobot.runtime.sim import REHEARSALS, Faults, SimBackend

DETECT_MS = 50.0  # every rehearsed fault trips within 50 ms of its injection
T_FAULT = 1.5  # s

EXPECTED = {  # kind -> (reason, source)
    "ft_stall": ("stale_data", "ft"),
    "gauge_stall": ("stale_data", "gauges"),
    "nan_wrench": ("non_finite", "ft"),
    "nan_encoder": ("non_finite", "encoder"),
    "plc_error": ("plc_error", "plc"),
    "ads_disconnect": ("plc_not_answering", "plc"),
}


def run_sim(faults, duration_s=2.0, safe_state="hold", protocol="A-0g"):
    b = SimBackend(protocol, realtime=False, faults=faults)
    seen = []
    with b:
        stats = run_loop(
            b, TensionStage(b.calibration, known_tension=b.known_tension),
            ShapeFromTensions(load_robot(b.robot), full_output=False), duration_s=duration_s,
            setpoints=lambda r: b.protocol_setpoints(),
            subscribers=(lambda e, s: seen.append(e),), safe_state=safe_state,
        )  # fmt: skip
    return b, stats, seen


def test_every_rehearsal_has_an_expected_outcome():
    assert set(EXPECTED) == set(REHEARSALS)


@pytest.mark.parametrize("kind", REHEARSALS)
def test_each_rehearsed_fault_trips_within_50_ms_with_its_reason(kind):
    b, stats, seen = run_sim(Faults.from_specs([f"{kind}@{T_FAULT}"]))
    assert len(stats.safe_state_events) == 1, stats.safe_state_events
    ev = stats.safe_state_events[0]
    assert (ev["reason"], ev["source"]) == EXPECTED[kind]
    assert ev["injected"] == kind and ev["injected_s"] == T_FAULT
    assert 0.0 <= ev["detected_after_ms"] <= DETECT_MS, ev
    assert ev["detected_after_ms"] == pytest.approx((ev["time_s"] - T_FAULT) * 1e3)
    # nothing computed from a fault's data is presented as valid
    assert all(not e.valid for e in seen if e.time >= ev["time_s"])
    assert any(e.valid for e in seen if e.time < T_FAULT)


def test_a_nan_is_caught_by_the_watchdog_before_it_reaches_a_valid_estimate():
    b, stats, seen = run_sim(Faults(nan_wrench=T_FAULT))
    ev = stats.safe_state_events[0]
    assert ev["time_s"] == pytest.approx(T_FAULT, abs=1e-9)  # the first NaN sample trips
    assert "nan" in ev["detail"]


@pytest.mark.parametrize(
    ("spec", "match"),
    [("nan_wrench", "KIND@T"), ("bogus@1", "KIND@T"), ("ft_stall@x", "KIND@T"),
     ("plc_error@-1", "T >= 0"), ("nan_wrench@inf", "KIND@T")],
)  # fmt: skip
def test_malformed_rehearsals_are_refused_with_the_flag(spec, match):
    with pytest.raises(ValueError, match=match):
        Faults.from_specs([spec])
    with pytest.raises(ValueError, match="given twice"):
        Faults.from_specs(["plc_error@1", "plc_error@2"])


def test_two_stalls_at_once():
    f = Faults.from_specs(["ft_stall@1", "gauge_stall@1.2"])
    assert [i["kind"] for i in f.injections] == ["ft_stall", "gauge_stall"]


def _pulled(seen, t0, t1):
    """Mean measured tension above the rest of the cables pulled by A-0g (C1 and its
    neighbours C2, C8), N, over estimates published in [t0, t1) s."""
    T = np.array([e.tension for e in seen if t0 <= e.time < t1])
    return T[:, [0, 1, 7]].mean()


@pytest.mark.parametrize("mode", ["hold", "release"])
def test_the_safe_state_holds_or_releases_the_cables_and_the_plant_follows(mode):
    b, stats, seen = run_sim(Faults(plc_error=4.0), duration_s=4.6, safe_state=mode)
    ev = stats.safe_state_events[0]
    assert ev["safe_state"] == mode
    rest = _pulled(seen, 0.5, 0.9)  # N, the rest window
    at_trip = _pulled(seen, 3.9, 4.0) - rest  # N above rest at the trip (~1.7 N on C1..)
    later = _pulled(seen, 4.4, 4.6) - rest  # >= 8 time constants after the next block
    assert at_trip > 1.0
    if mode == "hold":
        # the protocol would have pulled on (+0.3 N by 4.6 s): held, the tension stays
        assert later == pytest.approx(at_trip, abs=0.1)  # N (gauge noise and drift)
        assert np.abs(b.setpoints).max() > 1e-4  # m: held where the trip left them
        assert not np.allclose(b.protocol_setpoints(), b.setpoints)  # the protocol went on
    else:
        assert later < 0.1 * at_trip  # back to the pretension
        np.testing.assert_array_equal(b.setpoints, np.zeros(4))  # m: the release setpoints


def test_the_cli_rehearsal_exits_4_and_reports_the_detection(tmp_path, capsys):
    stats = tmp_path / "s.json"
    code = main(["run", "--backend", "sim", "--fast", "--duration-s", "2", "--estimate",
                 "shape", "--fault", "nan_encoder@1.5", "--safe-state", "release",
                 "--stats", str(stats)])  # fmt: skip
    assert code == EXIT_SAFE_STATE
    ev = json.loads(stats.read_text())["safe_state_events"][0]
    assert ev["reason"] == "non_finite" and ev["injected"] == "nan_encoder"
    assert ev["detected_after_ms"] <= DETECT_MS and ev["safe_state"] == "release"
    err = capsys.readouterr().err
    assert "injected nan_encoder at 1.500 s" in err and "non_finite" in err


def test_fault_needs_the_sim_backend():
    from ccrobot.runtime.session import RunOptions

    with pytest.raises(ValueError, match="--backend sim"):
        RunOptions(backend="replay", replay_file="x.h5", faults=("plc_error@1",))
    with pytest.raises(ValueError, match="safe_state"):
        RunOptions(safe_state="limp")
