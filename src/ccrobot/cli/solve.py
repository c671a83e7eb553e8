"""``ccrobot solve`` and ``ccrobot demo``: the static model for given cable tensions."""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np

from ccrobot.cli._parse import add_force, parse_tension, parse_vector
from ccrobot.files import check_output_folder, check_outputs, write_text
from ccrobot.progress import notice

DEMO_TENSIONS = {"C1": 6.0, "C2": 2.5, "C3": 0.3, "C4": 0.3, "C5": 0.3, "C6": 0.3, "C7": 0.3,
                 "C8": 0.3}



def _summary(result, robot) -> dict:
    """JSON-ready summary of a single-case result, in designer units (suffixes say which)."""
    from ccrobot.robot.description import CABLE_NAMES

    T = result.tip_pose
    tip_angle = math.degrees(math.acos(max(-1.0, min(1.0, T[2, 2]))))
    return {
        "robot": robot.name,
        "status": str(result.status_names),
        "converged": bool(result.converged),
        "iterations": int(result.iterations),
        "residual": float(result.residual),
        "tip_position_mm": (T[:3, 3] * 1e3).round(6).tolist(),
        "tip_rotation": T[:3, :3].round(9).tolist(),
        "tip_bending_angle_deg": round(tip_angle, 4),
        "cable_length_change_mm": {
            n: round(float(v) * 1e3, 6) for n, v in zip(CABLE_NAMES, result.cable_length_change,
                                                        strict=True)},
        "base_force_N": result.base_wrench[:3].round(6).tolist(),
        "base_moment_Nmm": (result.base_wrench[3:] * 1e3).round(6).tolist(),
        "peak_strain_max": float(result.peak_strain.max()),
        "strain_limit": float(result.strain_limit),
        "strain_limit_exceeded": bool(result.strain_limit_exceeded),
    }


def percent(fraction: float) -> str:
    """A strain as a percentage for the terminal: two decimals in the physical range, three
    significant digits beyond 10,000 % (a diverged shape) so no line grows hundreds of digits.

    >>> percent(0.0695), percent(3.2e298), percent(float("nan"))
    ('6.95', '3.2e+300', 'nan')
    """
    p = 100.0 * fraction
    return f"{p:.2f}" if abs(p) < 1e4 or p != p else f"{p:.3g}"


def _warn_strain(s: dict) -> None:
    """A warning on stderr when a beam is strained past the material's recoverable strain."""
    if s["strain_limit_exceeded"]:
        print(f"warning: peak beam surface strain {percent(s['peak_strain_max'])} % exceeds "
              f"the material's strain limit {percent(s['strain_limit'])} % "
              f"([material] strain_limit of robot '{s['robot']}'): the beams would not "
              "fully recover (model.md section 5)", file=sys.stderr)


def _print_summary(s: dict) -> None:
    print(f"robot {s['robot']}: {s['status']} after {s['iterations']} iterations "
          f"(residual {s['residual']:.2e})")
    x, y, z = s["tip_position_mm"]
    print(f"tip position [mm]: x {x:9.4f}  y {y:9.4f}  z {z:9.4f}")
    print(f"tip bending angle from the base axis: {s['tip_bending_angle_deg']:.3f} deg")
    print("tip rotation:")
    for row in s["tip_rotation"]:
        print("   " + "  ".join(f"{v:+.6f}" for v in row))
    print("cable length change [mm]: " + ", ".join(
        f"{k} {v:+.4f}" for k, v in s["cable_length_change_mm"].items()))
    f, m = s["base_force_N"], s["base_moment_Nmm"]
    print(f"base wrench at the F/T frame: F [N] {f[0]:+.4f} {f[1]:+.4f} {f[2]:+.4f}   "
          f"M [N mm] {m[0]:+.4f} {m[1]:+.4f} {m[2]:+.4f}")
    print(f"peak beam surface strain: {percent(s['peak_strain_max'])} % "
          f"(limit {percent(s['strain_limit'])} %)")


def _tension_flags(pairs) -> dict:
    """{name: newtons} of the --tension flags (a cable named twice is an error)."""
    tensions = {}
    for name, value in pairs:
        if name in tensions:  # names are upper-cased by parse_tension: C1 and c1 collide
            raise ValueError(f"--tension {name} given twice ({tensions[name]:g} and {value:g} N)")
        tensions[name] = value
    return tensions


def _inverse_summary(out, robot, target_mm, rpy_deg) -> dict:
    """JSON-ready summary of an inverse-statics result (designer units, suffixes say which)."""
    from ccrobot.control import InverseStatus
    from ccrobot.robot.description import CABLE_NAMES

    res = out.result
    return {
        "robot": robot.name,
        "status": InverseStatus(int(out.status)).name.lower(),
        "reached": bool(out.ok),
        "reason": out.reason,
        "target_mm": list(target_mm),
        "target_rpy_deg": None if rpy_deg is None else list(rpy_deg),
        "tip_position_mm": (out.tip_position * 1e3).round(6).tolist(),
        "error_mm": round(float(out.error_mm), 6),
        "rotation_error_deg": round(float(out.rotation_error_deg), 6),
        "tensions_N": {n: round(float(v), 6) for n, v in zip(CABLE_NAMES, out.tensions,
                                                             strict=True)},
        "iterations": int(out.iterations),
        "solves": int(out.solves),
        "peak_strain_max": float(res.peak_strain.max()),
        "strain_limit": float(res.strain_limit),
    }


def _print_inverse(s: dict) -> None:
    print(f"robot {s['robot']}: inverse statics {s['status']} after {s['iterations']} "
          f"iterations ({s['solves']} solves)")
    print("target [mm]:   " + "  ".join(f"{k} {v:9.4f}" for k, v in zip("xyz", s["target_mm"],
                                                                          strict=True)))
    print("achieved [mm]: " + "  ".join(f"{k} {v:9.4f}" for k, v in zip(
        "xyz", s["tip_position_mm"], strict=True)) + f"   error {s['error_mm']:.4f} mm")
    if s["target_rpy_deg"] is not None:
        print(f"orientation error: {s['rotation_error_deg']:.4f} deg")
    print("tensions [N]: " + ", ".join(f"{k} {v:.4f}" for k, v in s["tensions_N"].items()))
    print(f"peak beam surface strain: {percent(s['peak_strain_max'])} % "
          f"(limit {percent(s['strain_limit'])} %)")


def _cmd_inverse(args: argparse.Namespace) -> int:
    """``ccrobot solve --target-mm``: tensions for a tip target (exit 1 when not reached)."""
    import ccrobot
    from ccrobot.control import inverse
    from ccrobot.robot.loading import rotation_from_rpy

    given = [f for f, v in (("--contact-force-N", args.contact_force),
                            ("--tip-force-N", args.tip_force), ("--plot", args.plot)) if v]
    if args.unloading:
        given.append("--unloading")
    if given:
        raise ValueError(f"{', '.join(given)} cannot be combined with --target-mm (the inverse "
                         "solves for the tensions alone)")
    for flag, vec in (("--target-mm", args.target), ("--target-rpy-deg", args.target_rpy)):
        if vec is not None and not all(math.isfinite(v) for v in vec):
            raise ValueError(f"{flag} {','.join(f'{v:g}' for v in vec)}: must be three finite "
                             "numbers")
    for flag, v in (("--pretension-N", args.pretension), ("--limit-N", args.limit),
                    ("--tol-mm", args.tol_mm)):
        if not math.isfinite(v) or v < 0 or (v == 0 and flag != "--pretension-N"):
            raise ValueError(f"{flag} {v:g}: must be a finite number "
                             f"{'>= 0' if flag == '--pretension-N' else '> 0'}")
    if args.limit <= args.pretension:
        raise ValueError(f"--limit-N {args.limit:g}: must exceed --pretension-N "
                         f"{args.pretension:g}")
    robot = ccrobot.load_robot(args.robot)
    solver = ccrobot.Solver(robot, beam=args.beam, max_iter=args.max_iter)
    x0 = None
    if args.tension:
        from ccrobot.statics.loads import tensions_from_mapping

        x0 = tensions_from_mapping(_tension_flags(args.tension))
    R = None
    if args.target_rpy is not None:
        R = rotation_from_rpy(*(math.radians(v) for v in args.target_rpy))
    out = inverse(solver, np.array(args.target) * 1e-3, target_rotation=R, x0_tensions=x0,
                  pretension=args.pretension, limits=args.limit, tol_mm=args.tol_mm)
    summary = _inverse_summary(out, robot, args.target, args.target_rpy)
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        _print_inverse(summary)
    if not out.ok:
        print(f"target not reached ({summary['status']}): {summary['reason']}; error "
              f"{summary['error_mm']:.4f} mm", file=sys.stderr)
        return 1
    return 0


def cmd_solve(args: argparse.Namespace) -> int:
    import ccrobot

    if args.target_rpy is not None and args.target is None:
        raise ValueError("--target-rpy-deg needs --target-mm (the tip position target)")
    if args.target is not None:
        return _cmd_inverse(args)
    if args.contact_force is None:
        given = [f for f, v in (("--contact-s-mm", args.contact_s),
                                ("--contact-theta-deg", args.contact_theta),
                                ("--contact-radius-mm", args.contact_radius)) if v is not None]
        if given:
            raise ValueError(f"{', '.join(given)} given without --contact-force-N (the force "
                             "of the contact): add it, or drop the contact flags")
    elif args.contact_s is None:
        raise ValueError("--contact-force-N needs --contact-s-mm (arc length of the contact)")
    if args.plot:
        check_outputs([args.plot], force=args.force)
    robot = ccrobot.load_robot(args.robot)
    tensions = _tension_flags(args.tension or [])
    contact = None
    if args.contact_force is not None:
        theta = 0.0 if args.contact_theta is None else args.contact_theta
        radius = None if args.contact_radius is None else args.contact_radius * 1e-3
        contact = ccrobot.Contact(force=args.contact_force, s=args.contact_s * 1e-3,
                                  theta=math.radians(theta), radius=radius)
    result = ccrobot.solve(robot, tensions, contact=contact, tip_force=args.tip_force,
                           unloading=args.unloading, beam=args.beam, max_iter=args.max_iter)
    summary = _summary(result, robot)
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        _print_summary(summary)
    _warn_strain(summary)
    if args.plot:
        from ccrobot.plots import plot_shape

        folder = Path(args.plot).parent
        if not folder.exists():
            try:
                folder.mkdir(parents=True)
                notice(f"--plot: created the folder {str(folder)!r}")
            except OSError:
                pass  # the figure's writer reports it, naming the file (exit 3)
        plot_shape(result, args.plot, title=f"{robot.name}: " + ", ".join(
            f"{k}={v:g} N" for k, v in tensions.items()))
        if not args.json:
            print(f"wrote {args.plot}")
    return 0 if result.converged else 1


def cmd_demo(args: argparse.Namespace) -> int:
    import ccrobot
    from ccrobot.plots import plot_shape

    out = Path(args.out)
    check_output_folder(out)
    check_outputs([out / "shape.png", out / "result.json"], force=args.force)
    robot = ccrobot.load_robot(args.robot)
    out.mkdir(parents=True, exist_ok=True)
    print(f"ccrobot {ccrobot.__version__} demo: robot '{robot.name}' ({robot.n_beams} beams, "
          f"{robot.length * 1e3:.1f} mm, {robot.material.model} material)")
    print("tensions [N]: " + ", ".join(f"{k} {v:g}" for k, v in DEMO_TENSIONS.items()))
    straight = ccrobot.solve(robot, np.zeros(8))
    loading = ccrobot.solve(robot, DEMO_TENSIONS)
    unloading = ccrobot.solve(robot, DEMO_TENSIONS, unloading=True)
    summary = _summary(loading, robot)
    _print_summary(summary)
    _warn_strain(summary)
    dz = (unloading.tip_position - loading.tip_position) * 1e3
    print(f"unloading (friction reversed) moves the tip by [mm] {dz[0]:+.3f} {dz[1]:+.3f} "
          f"{dz[2]:+.3f}")
    png = out / "shape.png"
    plot_shape([straight, loading, unloading], png, labels=["no tension", "loading",
                                                             "unloading"],
               title=f"{robot.name}: " + ", ".join(f"{k}={v:g} N" for k, v in
                                                    DEMO_TENSIONS.items() if v > 0.3))
    write_text(out / "result.json", json.dumps(summary, indent=2) + "\n")
    print(f"wrote {png} and {out / 'result.json'}")
    return 0 if loading.converged else 1



def add_solve_parsers(sub) -> None:
    """Register ``solve`` and ``demo``."""
    from ccrobot.beams.tbcm import VARIANTS

    p = sub.add_parser("solve", help="static shape for given cable tensions",
                       description="Solve the static model for given cable tensions.")
    p.add_argument("--robot", default="dual", help="preset name or TOML file (default: dual)")
    p.add_argument("--tension", action="append", type=parse_tension, metavar="CA=NEWTONS",
                   help="proximal tension of a cable, e.g. --tension C1=5 (repeatable; "
                        "unnamed cables 0 N)")
    p.add_argument("--contact-force-N", dest="contact_force", type=parse_vector,
                   metavar="FX,FY,FZ", help="contact force on the robot, base frame [N]")
    p.add_argument("--contact-s-mm", dest="contact_s", type=float, metavar="MM",
                   help="arc length of the contact from the base plane [mm]")
    p.add_argument("--contact-theta-deg", dest="contact_theta", type=float, default=None,
                   metavar="DEG", help="material angle of the contact from the C1 side [deg] "
                                       "(default 0)")
    p.add_argument("--contact-radius-mm", dest="contact_radius", type=float, default=None,
                   metavar="MM", help="distance of the contact from the backbone "
                                      "(default: tube surface)")
    p.add_argument("--tip-force-N", dest="tip_force", type=parse_vector, metavar="FX,FY,FZ",
                   help="dead force at the tip frame origin, base frame [N]")
    p.add_argument("--unloading", action="store_true",
                   help="friction of unloading cables (T0 exp(+mu S)) instead of loading")
    p.add_argument("--beam", default="tbcm", choices=sorted(VARIANTS), help="beam model")
    p.add_argument("--max-iter", type=int, default=200,
                   help="iteration limit of the solver (default 200); a solve that reaches "
                        "it reports status max_iterations and exits with code 1")
    p.add_argument("--target-mm", dest="target", type=parse_vector, metavar="X,Y,Z",
                   help="inverse statics: solve for the tensions that put the tip here (base "
                        "frame [mm]; a leading minus needs '=': --target-mm=-2,1,39); --tension "
                        "then gives the starting tensions. Exit 1 when the target is not "
                        "reached (the nearest pose is printed)")
    p.add_argument("--target-rpy-deg", dest="target_rpy", type=parse_vector, metavar="R,P,Y",
                   help="with --target-mm: the tip orientation, R = Rz(yaw) Ry(pitch) Rx(roll)")
    p.add_argument("--pretension-N", dest="pretension", type=float, default=0.3,
                   metavar="N", help="with --target-mm: lowest tension of every cable "
                                     "(default 0.3)")
    p.add_argument("--limit-N", dest="limit", type=float, default=10.0, metavar="N",
                   help="with --target-mm: highest tension of every cable (default 10)")
    p.add_argument("--tol-mm", dest="tol_mm", type=float, default=0.05, metavar="MM",
                   help="with --target-mm: the target counts as reached within this "
                        "distance (default 0.05)")
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    p.add_argument("--plot", metavar="FILE.png",
                   help="write a 3D shape figure (a missing folder is created, with a note)")
    add_force(p)
    p.set_defaults(func=cmd_solve)

    p = sub.add_parser("demo", help="solve the default robot and write a shape figure")
    p.add_argument("--robot", default="dual", help="preset name or TOML file (default: dual)")
    p.add_argument("--out", default="demo-output", help="output folder (default demo-output)")
    add_force(p)
    p.set_defaults(func=cmd_demo)

