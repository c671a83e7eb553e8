"""Timing of the inverse statics and the Jacobian (docs/control.md, "Measurements").

``python -m ccrobot.bench.inverse_speed [robot]`` prints the table of docs/control.md: CPU
time of one thread (``time.thread_time``), best of ``repeats`` per target, the median over
the targets, for

* warm: a target near the current state (the forward model at tensions ~0.15 N away, with
  the current state's friction memory), from that state: ``inverse(..., previous=state,
  x0_tensions=T)``;
* warm, carried Jacobian: the steps of a 5 mm circle (tip z free), each from the last
  result with its Jacobian (``jacobian=last.jacobian``): a command loop;
* cold: the same targets from the pretension floor and straight;
* scipy: ``scipy.optimize.least_squares`` (trf, bounds) on the same residual and the same
  forward-difference Jacobian (8 warm solves), for the warm and cold targets;
* ``Solver.jacobian`` (17 cases, tol 1e-12) and one warm ``Solver.solve``.

Solve counts, statuses and errors are machine-independent; the times are not (the header
names the CPU and the load).
"""

from __future__ import annotations

import os
import platform
import time
from functools import partial

import numpy as np

import ccrobot
from ccrobot.control import InverseStatus, inverse
from ccrobot.control.gauss_newton import Problem

__all__ = ["measure_inverse", "warm_targets"]


def warm_targets(solver, n: int, seed: int = 0):
    """(start tensions (n, 8), start states (list of results), targets (n, 3) [m]): a start of
    one or two pulled cables, the target the forward model's tip ~0.15 N away."""
    rng = np.random.default_rng(seed)
    T0 = np.full((n, 8), 0.3)
    for k in range(n):
        T0[k, rng.integers(8)] += rng.uniform(1, 4)
        T0[k, rng.integers(8)] += rng.uniform(0, 2)
    states = [solver.solve(t) for t in T0]
    T1 = np.clip(T0 + rng.normal(0, 0.15, size=T0.shape), 0.3, 10.0)
    targets = np.array(
        [solver.solve(t, previous=s).tip_position for t, s in zip(T1, states, strict=True)]
    )
    return T0, states, targets


def _best(fn, repeats: int) -> tuple[float, object]:
    best, out = np.inf, None
    for _ in range(repeats):
        t = time.thread_time()
        out = fn()
        best = min(best, time.thread_time() - t)
    return best, out


class _Met(Exception):
    """Raised inside the residual once the target is met: stops least_squares there."""


def _scipy_inverse(solver, target, T0, state):
    """scipy.optimize.least_squares (trf, bounds [0.3, 10] N) on the inverse's residual (tol
    0.05 mm units) with the inverse's forward-difference Jacobian and the same friction
    memory, stopped as soon as a residual evaluation is within 0.05 mm (as the inverse
    stops); no co-tension or strain handling; (error [mm], solves)."""
    from scipy.optimize import least_squares

    memory = None if state is None else state.span_tensions[None]
    prob = Problem(
        solver, target[None], None, np.full(8, 0.3), np.full(8, 10.0), 1.0, 0.05, 0.1, memory
    )
    memo = {"x": None if state is None else state.state, "n": 0}
    idx = np.array([0])

    def fun(T):
        res = solver.solve(T, x0=memo["x"], previous=None if memory is None else memory[0])
        memo["x"], memo["n"] = res.state, memo["n"] + 1
        r = -prob.residual(res.tip_pose[None], idx)[0]
        memo["err"] = float(np.linalg.norm(r) * 0.05)
        if memo["err"] <= 0.05:
            raise _Met
        return r

    def jac(T):
        res = solver.solve(T, x0=memo["x"], previous=None if memory is None else memory[0])
        J, _ = prob.jacobian(idx, T[None], res.state[None], res.tip_pose[None])
        memo["n"] += 9
        return J[0]

    try:
        least_squares(
            fun,
            np.clip(T0, 0.3, 10.0),
            jac=jac,
            bounds=(0.3, 10.0),
            method="trf",
            xtol=1e-8,
            ftol=1e-8,
            gtol=1e-8,
            max_nfev=200,
        )
    except _Met:
        pass
    return memo["err"], memo["n"]


def measure_inverse(
    robot: str = "dual",
    n: int = 20,
    seed: int = 0,
    repeats: int = 5,
    circle_steps: int = 40,
    with_scipy: bool = True,
) -> dict:
    """The figures of docs/control.md for one robot: per scenario the median CPU time [ms],
    the mean solves, the status counts and the largest error [mm]."""
    solver = ccrobot.Solver(ccrobot.load_robot(robot))
    T0, states, targets = warm_targets(solver, n, seed)
    rows: dict[str, dict] = {}

    def record(name, times, solves, statuses, errors):
        rows[name] = {
            "median_ms": 1e3 * float(np.median(times)),
            "max_ms": 1e3 * float(np.max(times)),
            "mean_solves": float(np.mean(solves)),
            "ok": int(np.sum(np.asarray(statuses) == InverseStatus.OK)),
            "n": len(times),
            "max_error_mm": float(np.max(errors)),
        }

    for name, warm in (("warm", True), ("cold", False)):
        res = [
            _best(
                partial(
                    inverse,
                    solver,
                    targets[k],
                    **({"previous": states[k], "x0_tensions": T0[k]} if warm else {}),
                ),
                repeats,
            )
            for k in range(n)
        ]
        record(
            name,
            [t for t, _ in res],
            [o.solves for _, o in res],
            [o.status for _, o in res],
            [o.error_mm for _, o in res],
        )
    start = solver.solve(np.array([2.0, 0.3, 0.3, 0.3, 0.3, 0.3, 0.3, 0.3]))
    c = start.tip_position
    last = inverse(
        solver,
        c + [2.5e-3, 0, 0],
        previous=start,
        x0_tensions=[2.0, 0.3, 0.3, 0.3, 0.3, 0.3, 0.3, 0.3],
        axes="xy",
    )
    times, solves, statuses, errors = [], [], [], []
    for k in range(1, circle_steps + 1):
        a = 2 * np.pi * k / circle_steps
        target = c + 2.5e-3 * np.array([np.cos(a), np.sin(a), 0.0])
        t, out = _best(
            partial(
                inverse,
                solver,
                target,
                previous=last.result,
                x0_tensions=last.tensions,
                jacobian=last.jacobian,
                axes="xy",
            ),
            repeats,
        )
        times.append(t)
        solves.append(out.solves)
        statuses.append(out.status)
        errors.append(out.error_mm)
        last = out
    record("warm, carried Jacobian (circle)", times, solves, statuses, errors)
    if with_scipy:
        for name, warm in (
            ("scipy least_squares, warm", True),
            ("scipy least_squares, cold", False),
        ):
            res = [
                _best(
                    partial(
                        _scipy_inverse,
                        solver,
                        targets[k],
                        T0[k] if warm else np.full(8, 0.3),
                        states[k] if warm else None,
                    ),
                    max(1, repeats // 2),
                )
                for k in range(n)
            ]
            record(
                name,
                [t for t, _ in res],
                [o[1] for _, o in res],
                [InverseStatus.OK if o[0] <= 0.05 else InverseStatus.NOT_CONVERGED for _, o in res],
                [o[0] for _, o in res],
            )
    T = np.array([3.0, 1.0, 0.5, 0.5, 0.5, 0.5, 1.0, 0.0])
    tj, _ = _best(lambda: solver.jacobian(T), repeats)
    state = solver.solve(T)
    ts, _ = _best(lambda: solver.solve(T + 0.01, x0=state), repeats)
    rows["Solver.jacobian (17 cases)"] = {"median_ms": 1e3 * tj}
    rows["Solver.solve, warm"] = {"median_ms": 1e3 * ts}
    return {
        "robot": robot,
        "cpu": platform.processor() or platform.machine(),
        "load": os.getloadavg(),
        "rows": rows,
    }


def main() -> None:  # pragma: no cover - a measurement, not a test
    import sys

    out = measure_inverse(sys.argv[1] if len(sys.argv) > 1 else "dual")
    print(
        f"robot {out['robot']}, CPU {out['cpu']}, load average "
        f"{', '.join(f'{v:.1f}' for v in out['load'])}"
    )
    print(
        "| scenario | median CPU time [ms] | max [ms] | mean solves | met (0.05 mm) | max error "
        "[mm] |"
    )
    print("|---|---|---|---|---|---|")
    for name, r in out["rows"].items():
        if "n" in r:
            print(
                f"| {name} | {r['median_ms']:.2f} | {r['max_ms']:.2f} | {r['mean_solves']:.2f} | "
                f"{r['ok']} of {r['n']} | {r['max_error_mm']:.3f} |"
            )
        else:
            print(f"| {name} | {r['median_ms']:.3f} | | | | |")
    print(f"load average at the end: {', '.join(f'{v:.1f}' for v in os.getloadavg())}")


if __name__ == "__main__":  # pragma: no cover
    main()
