"""Closed-loop control on the interactive plant: the targets on short runs (fast mode), the
command path's limits, the safe state winning, the references and bad input.

Tracking error and force are the PLANT's truth (its own tip and probe force), never the
controller's estimate. Tolerances: the product's targets (docs/control.md, "Closed loop").
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from ccrobot.control.closed_loop import (
    CommandStatus,
    ForceRegulator,
    Limits,
    TipTracker,
    limit_tensions,
    tensions_from_pairs,
)
from ccrobot.robot import load_robot
from ccrobot.runtime.control_run import ControlOptions, reference_from_spec, run_control
from ccrobot.runtime.estimate import Estimate
from ccrobot.runtime.plant import PlantBackend, PlantParams, perturbed_robot
from ccrobot.statics import Solver


@pytest.fixture(scope="module")
def tracked():
    """5 mm circle (radius 2.5 mm) at 0.25 Hz: 1 s ramp + 1.6 s of circle."""
    return run_control(ControlOptions(mode="track", duration_s=2.6))


@pytest.fixture(scope="module")
def pressed():
    """0.1 N on the probe, 1 mm from the rest tip: 2 s to settle, 1.2 s held."""
    return run_control(ControlOptions(mode="force", newton=0.1, duration_s=3.2, settle_s=2.0))


def test_circle_is_tracked_on_the_perturbed_plant(tracked):
    out, loop, backend = tracked
    assert out["tracking_rms_mm"] <= 0.3  # target, mm
    assert out["tracking_max_mm"] <= 1.0  # target, mm
    assert out["tracking_rms_mm"] < 0.2 and out["tracking_max_mm"] < 0.3  # docs/control.md
    assert out["safe_state_events"] == 0 and out["plant_failures"] == 0
    assert out["tension_max_N"] <= Limits().max_tension + 1e-9
    assert out["strain_max"] <= load_robot("dual").material.strain_limit
    # it moved: the plant's tip swept the circle (not a run that held still at the centre)
    tips = np.array([r[1] for r in backend.truth if r[0] > 1.5])
    rest = backend.truth[0][1]
    lateral = np.linalg.norm(tips[:, :2] - rest[:2], axis=1)
    assert np.all(np.abs(lateral - 2.5e-3) < 0.5e-3)  # m
    # 90 to 234 deg of the turn: x sweeps 0 .. -R, y R .. -0.81 R
    assert np.ptp(tips[:, 0]) > 2e-3 and np.ptp(tips[:, 1]) > 4e-3  # m: both axes swept


def test_force_is_regulated_on_the_probe(pressed):
    out, loop, backend = pressed
    assert out["force_error_mean_mN"] <= 10.0  # target, mN after settling
    assert out["force_error_mean_mN"] < 4.0  # mN: docs/control.md (averaged readings)
    assert out["force_max_N"] <= 0.15  # target: no overshoot above 0.15 N
    assert 0.07 <= out["force_max_N"] < 0.11  # N: it pressed; docs/control.md
    assert out["safe_state_events"] == 0
    assert out["tension_max_N"] <= Limits().max_tension + 1e-9


def test_plant_differs_from_the_model_as_documented():
    r = load_robot("dual")
    p = perturbed_robot(r, PlantParams())
    assert p.segments[0].beam_depth == pytest.approx(1.03 * r.segments[0].beam_depth)
    assert p.cables.mu == pytest.approx(1.15 * r.cables.mu)
    assert p.cables.drive_compliance == pytest.approx(1.20 * r.cables.drive_compliance)


def test_plant_drive_follows_a_step_with_its_time_constant():
    b = PlantBackend("dual", PlantParams(rest_s=0.0), realtime=False)
    cmd = np.full(8, 0.3)
    cmd[0] = 2.3
    assert b.write_tensions(cmd)
    with b:
        for _ in range(301):
            b.read()
    t = np.array([r[0] for r in b.truth])
    T0 = np.array([r[3][0] for r in b.truth])
    tau = 0.05 * 1.20  # s: the drive's time constant at the plant's compliance
    expect = 2.3 - 2.0 * np.exp(-t / tau)
    np.testing.assert_allclose(T0, expect, atol=1e-9)  # N
    assert b.truth[-1][1][0] > 1e-3  # m: C1 bends the tip toward +x
    assert not b.write_tensions(np.full(8, np.nan)) and not b.write_tensions(-cmd)


def test_limits_clamp_floor_max_rate_and_strain():
    lim = Limits(floor=0.3, max_tension=2.0, rate=10.0)
    prev = np.full(8, 0.5)
    T, clamped = limit_tensions(np.r_[5.0, 0.0, np.full(6, 0.5)], prev, 0.01, lim)
    assert clamped and np.all(T >= 0.3) and np.all(T <= 2.0)
    assert np.max(np.abs(T - prev)) == pytest.approx(10.0 * 0.01)  # N: the rate limit
    T, _ = limit_tensions(np.r_[5.0, 0.0, np.full(6, 0.5)], prev, 1.0, lim)  # rate not binding
    np.testing.assert_allclose(T[:2], [2.0, 0.3])  # N: the maximum and the floor
    T, clamped = limit_tensions(prev + 0.01, prev, 0.01, lim)
    assert not clamped and np.allclose(T, prev + 0.01)
    # the strain limit: a step whose strain passes it is halved, then held
    T, clamped = limit_tensions(prev + 0.08, prev, 0.01, lim, lambda x: float(x[0]), 0.56)
    assert clamped and T[0] == pytest.approx(0.54)
    T, clamped = limit_tensions(prev + 0.08, prev, 0.01, lim, lambda x: 1.0, 0.56)
    assert clamped and np.array_equal(T, prev)


def _estimate(p):
    T = np.eye(4)
    T[:3, 3] = p
    return Estimate(0.0, True, "", np.full(8, 0.3), T_base_tip=T)


class _Reading:
    def __init__(self, t):
        self.frame = type("F", (), {"time": t, "T_base_tip": None})()


def test_tracker_moves_the_model_tip_toward_the_error():
    """A target 1 mm off along x, then y: the command moves the model's tip along that axis
    (a sign or an axis slip in the feedback or the Jacobian fails here); in every pair one
    cable stays at the floor."""
    robot = load_robot("dual")
    solver = Solver(robot)
    rest = np.asarray(solver.solve(np.full(8, 0.3)).tip_position)
    est = rest + np.array([0.8e-3, -0.8e-3, 0.0])  # off the axis: x and y differ
    for axis in (0, 1):
        goal = est.copy()
        goal[axis] += 1e-3
        c = TipTracker(robot, lambda t, g=goal: (g, np.zeros(3)), tracker_blend=0.0, tau=0.0)
        assert c(_Reading(0.0), _estimate(est)) is None  # the first estimate starts the clock
        for k in range(1, 4):
            out = c(_Reading(0.005 * k), _estimate(est))
        move = np.asarray(solver.solve(out).tip_position) - rest
        assert move[axis] > 0.9 * np.linalg.norm(move) > 0  # along the error
        assert np.allclose(np.minimum(out[:4], out[4:]), 0.3)  # N: the floor


def test_tracker_step_is_clamped_by_every_limit():
    robot = load_robot("dual")
    lim = Limits(max_tension=1.0, rate=5.0)
    far = np.array([0.02, 0.0, 0.03])  # 20 mm away: a violating step is asked for
    c = TipTracker(robot, lambda t: (far, np.zeros(3)), limits=lim, tracker_blend=0.0)
    rest = np.array([0.0, 0.0, 0.0403])
    c(_Reading(0.0), _estimate(rest))
    prev = c.T.copy()
    out = c(_Reading(0.005), _estimate(rest))  # the drives' lead (tau 0.05 s) included
    assert c.clamped == 1 and c.last.status == CommandStatus.CLAMPED and c.last.valid
    assert c.step(_Reading(0.006), _estimate(rest)).status == CommandStatus.NOT_DUE
    stale = Estimate(0.007, False, "flagged tensions", np.full(8, np.nan))
    r = c.step(_Reading(0.011), stale)
    assert r.status == CommandStatus.NO_FEEDBACK and not r.valid and r.reason
    assert np.isnan(r.as_row()["tension"]).all()
    assert np.max(np.abs(out - prev)) <= 5.0 * 0.005 + 1e-12  # N: the rate limit
    for k in range(2, 200):
        last, out = out, c(_Reading(0.005 * k), _estimate(rest))
        assert np.max(np.abs(out - last)) <= 5.0 * 0.005 + 1e-12  # N: every written step
    assert np.all(out <= 1.0 + 1e-12) and np.all(out >= 0.3 - 1e-12) and out.max() == 1.0
    s = TipTracker(robot, lambda t: (far, np.zeros(3)), limits=Limits(strain_limit=0.002),
                   tracker_blend=0.0, tau=0.0)  # fmt: skip
    s(_Reading(0.0), _estimate(rest))
    for k in range(1, 100):
        out = s(_Reading(0.005 * k), _estimate(rest))
    assert s._strain_of(out) <= 0.002 and s.clamped > 0


def test_force_regulator_pushes_until_the_force_is_reached():
    robot = load_robot("dual")
    c = ForceRegulator(robot, 0.1, (1.0, 0.0, 0.0))
    est0 = Estimate(0.0, True, "", np.full(8, 0.3), contact_force=np.zeros(3))
    c(_Reading(0.0), est0)
    out = c(_Reading(0.01), est0)
    solver = Solver(robot)
    move = np.asarray(solver.solve(out).tip_position - solver.solve(np.full(8, 0.3)).tip_position)
    assert move[0] > 0.9 * np.linalg.norm(move) > 0  # pushes toward +x
    # the probe pushes back with more than the setpoint: the command backs off
    T_before = c.T.copy()
    high = Estimate(0.02, True, "", np.full(8, 0.3), contact_force=np.array([-0.2, 0, 0]))
    c(_Reading(0.02), high)
    assert c.T[0] < T_before[0]
    with pytest.raises(ValueError, match="force setpoint"):
        ForceRegulator(robot, math.nan)


def test_watchdog_trip_wins_and_holds_the_command():
    out, loop, backend = run_control(
        ControlOptions(mode="track", duration_s=0.8, faults=("plc_error@1.0",))
    )
    assert out["safe_state_events"] == 1 and out["safe_state_reasons"] == ["plc_error"]
    trip = loop.safe_state_events[0]["time_s"]
    assert backend.last_command_time is not None and backend.last_command_time < trip
    held = np.array([r[3] for r in backend.truth if r[0] > trip + 0.2])
    assert np.ptp(held, axis=0).max() < 0.05  # N: the drives settle on the held command


def test_circle_reference_geometry():
    rest = np.array([0.0, 0.0, 0.04])
    ref = reference_from_spec("circle", rest, 0.04, radius=2.5e-3, frequency=0.25, ramp_s=1.0)
    p0, v0 = ref(0.0)
    assert np.allclose(p0, rest) and np.allclose(v0, 0.0)
    for t in (1.0, 1.7, 3.3):
        p, v = ref(t)
        assert math.hypot(p[0], p[1]) == pytest.approx(2.5e-3)  # m
        h = 1e-6
        dv = (ref(t + h)[0] - ref(t - h)[0]) / (2 * h)
        np.testing.assert_allclose(v, dv, atol=1e-7)  # m/s: the velocity is the derivative
    assert ref(1.0)[0][0] == pytest.approx(2.5e-3 * math.cos(2 * math.pi * 0.25))
    line = reference_from_spec("line", rest, 0.04, radius=2e-3, ramp_s=0.0)
    assert line(1.0)[0][0] == pytest.approx(2e-3) and line(1.0)[0][1] == 0.0


def test_csv_reference_and_its_bad_inputs(tmp_path):
    rest = np.array([0.0, 0.0, 0.04])
    f = tmp_path / "ref.csv"
    f.write_text("t_s,x_mm,y_mm,z_mm\n0,0,0,40\n1,1,0,40\n2,1,1,40\n")
    ref = reference_from_spec(str(f), rest, 0.04)
    np.testing.assert_allclose(ref(0.5)[0], [0.5e-3, 0, 0.04])
    np.testing.assert_allclose(ref(5.0)[0], [1e-3, 1e-3, 0.04])
    bad = {
        "x,y\n0,0\n": "header",
        "t_s,x_mm,y_mm,z_mm\n0,0,0,40\n": "at least 2 rows",
        "t_s,x_mm,y_mm,z_mm\n0,0,0,40\n0,1,0,40\n": "increase",
        "t_s,x_mm,y_mm,z_mm\n0,0,0,40\n1,nan,0,40\n": "finite",
        "t_s,x_mm,y_mm,z_mm\n0,0,0,40\n1,30,0,40\n": "within 15 mm",
        "t_s,x_mm,y_mm,z_mm\n0,0,0,40\n1,a,0,40\n": "number",
    }
    for text, why in bad.items():
        f.write_text(text)
        with pytest.raises(ValueError, match=why):
            reference_from_spec(str(f), rest, 0.04)
    with pytest.raises(FileNotFoundError):
        reference_from_spec(str(tmp_path / "none.csv"), rest, 0.04)


def test_pairs_give_the_floor_to_the_antagonist():
    T = tensions_from_pairs(np.array([1.0, -0.5, 0.0, 0.2]), 0.3)
    np.testing.assert_allclose(T, [1.3, 0.3, 0.3, 0.5, 0.3, 0.8, 0.3, 0.3])


STATS_KEYS = ("tracking_rms_mm", "tracking_max_mm", "force_error_mean_mN", "tension_max_N",
              "strain_max", "rate_hz", "latency_p99_ms", "safe_state_events")  # fmt: skip


def test_cli_safe_state_exits_4_with_stats_and_log(tmp_path, capsys):
    import json

    from ccrobot.cli import EXIT_SAFE_STATE, main
    from ccrobot.runtime.log import read_log

    s, log = tmp_path / "s.json", tmp_path / "l.h5"
    code = main(["control", "track", "--backend", "sim", "--fast", "--duration-s", "0.8",
                 "--fault", "plc_error@1.0", "--stats", str(s), "--log", str(log)])  # fmt: skip
    assert code == EXIT_SAFE_STATE
    err = capsys.readouterr().err
    assert "safe state: plc_error" in err
    d = json.loads(s.read_text())
    assert all(k in d for k in STATS_KEYS) and d["safe_state_events"] == 1
    assert d["rate_hz"] == pytest.approx(1000.0)
    rec = read_log(log)
    assert rec.streams["gauges"].time.size > 1000
    assert rec.meta["stats"]["safe_state_events"] == 1  # the statistics in the log too


@pytest.mark.parametrize(
    "argv, why",
    [
        (["track", "--radius-mm", "-1"], "--radius-mm"),
        (["track", "--frequency-hz", "nan"], "--frequency-hz"),
        (["track", "--trajectory", "nowhere.csv"], "nowhere.csv"),
        (["track", "--max-tension-N", "0.2"], "--max-tension-N"),
        (["track", "--duration-s", "0"], "--duration-s"),
        (["track", "--radius-mm", "8", "--max-tension-N", "1"], "out of reach"),
        (["track", "--backend", "rig"], "--backend"),
        (["track", "--fault", "boom@1"], "--fault"),
        (["force", "--newton", "5"], "--newton"),
        (["force", "--probe-gap-mm", "-2"], "--probe-gap-mm"),
    ],
)
def test_cli_bad_input_exits_2_with_one_line(argv, why, capsys):
    from ccrobot.cli import EXIT_USAGE, main

    assert main(["control", *argv, "--fast"]) == EXIT_USAGE
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and why in err and "Traceback" not in err


def test_plant_keeps_its_friction_memory_between_solves():
    """Up to 2.3 N on C1, back to 2.0 N: the plant (solved with ``previous=``) keeps more
    bend than a fresh loading solve at 2.0 N (capstan friction holds the distal spans), and
    less than the 2.3 N state."""
    b = PlantBackend("dual", PlantParams(rest_s=0.0), realtime=False)
    up = np.full(8, 0.3)
    up[0] = 2.3
    down = up.copy()
    down[0] = 2.0
    with b:
        b.write_tensions(up)
        for _ in range(500):
            b.read()
        x_up = b.truth[-1][1][0]
        b.write_tensions(down)
        for _ in range(500):
            b.read()
    x_down = b.truth[-1][1][0]
    x_fresh = float(b.solver.solve(b.truth[-1][3]).tip_position[0])
    assert x_fresh + 20e-6 < x_down < x_up  # m: hysteresis well above the solver's tolerance


def test_a_refused_tension_command_is_a_plc_fault():
    """The loop's command hook: a command the drives refuse (NaN) trips the PLC watchdog and
    no command is written after the trip."""
    from ccrobot.runtime.estimate import ShapeFromTensions, TensionStage
    from ccrobot.runtime.loop import run_loop

    b = PlantBackend("dual", PlantParams(rest_s=0.2), realtime=False)
    ts = TensionStage(b.calibration, known_tension=b.known_tension, tare_duration=0.15)
    calls = []

    def command(reading, est):
        calls.append(reading.frame.time)
        return np.full(8, np.nan) if reading.frame.time >= 0.3 else None

    with b:
        stats = run_loop(b, ts, ShapeFromTensions(load_robot("dual")), max_frames=500,
                         command=command, estimate_every=10)  # fmt: skip
    ev = stats.safe_state_events
    assert len(ev) == 1 and ev[0]["reason"] == "plc_not_answering"
    assert "tension command refused" in ev[0]["detail"]
    assert max(calls) <= ev[0]["time_s"] + 1e-9  # nothing commanded after the trip
    assert b.last_command_time is None


def test_documented_defaults_of_the_closed_loop():
    """The numbers docs/control.md states about the defaults."""
    import inspect

    from ccrobot.control import closed_loop as control
    from ccrobot.runtime import control_run, plant

    p = PlantParams()
    assert (p.drive_tau_s, p.solve_period_s, p.pretension, p.rest_s) == (0.05, 0.005, 0.3, 0.5)
    assert plant.Probe().stiffness == 2000.0  # N/m
    assert PlantBackend.TRACKER_PERIOD_S == pytest.approx(0.05)  # s: 20 Hz
    lim = Limits()
    assert (lim.floor, lim.max_tension, lim.rate, lim.strain_limit) == (0.3, 4.3, 20.0, None)
    kw = inspect.signature(TipTracker).parameters
    assert (kw["gain"].default, kw["integral"].default, kw["tracker_blend"].default,
            kw["period"].default) == (25.0, 150.0, 0.3, 0.005)  # fmt: skip
    assert inspect.signature(ForceRegulator).parameters["bandwidth"].default == 3.0
    assert control._Controller.JACOBIAN_EVERY == 10
    assert control_run.MAX_REACH == 15e-3 and control_run.REACH_CHECKS == 17
    o = ControlOptions()
    assert (o.radius, o.frequency, o.ramp_s, o.settle_s, o.probe_gap) == (
        2.5e-3, 0.25, 1.0, 2.0, 1.0e-3)  # fmt: skip
