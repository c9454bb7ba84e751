"""The ``trackkit`` command line: a thin layer over the packages' Python APIs.

Only this module parses arguments. Every command exits 0 on success, 1 when the work ran but
something could not be measured or calibrated, and 2 on bad input, with a one-line reason.
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import signal
import sys
import threading
from pathlib import Path

log = logging.getLogger("trackkit")


class UsageError(Exception):
    """Bad input from the command line: reported in one line, exit code 2."""


class _Parser(argparse.ArgumentParser):
    """Argument errors in one line (``trackkit simulate: error: ...``), exit code 2.

    Every command takes ``-v`` (also after its own arguments: ``trackkit aero run DIR -v``).
    """

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        # SUPPRESS: a command's parser sets verbose only when -v is given to it, so that it does
        # not overwrite a -v given before the command
        self.add_argument("-v", "--verbose", action="count", default=argparse.SUPPRESS,
                          help="more log output")

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def _finite(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"expected a finite number, got {text!r}")
    return value


def _add_throw_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--disc", default="dd2", help="library disc (dd2, cd1, cd5, fd2 or an alias) or a YAML file")
    p.add_argument("--mass", type=_finite, default=None, help="disc mass, kg (default 0.175)")
    p.add_argument("--speed", type=_finite, required=True, help="release speed, m/s")
    p.add_argument("--spin", type=_finite, required=True, help="spin, rad/s")
    p.add_argument("--pitch", type=_finite, default=0.0, help="launch angle, degrees")
    p.add_argument("--roll", type=_finite, default=0.0, help="roll (hyzer +), degrees")
    p.add_argument("--nose", type=_finite, default=0.0, help="nose angle, degrees")
    p.add_argument("--yaw", type=_finite, default=0.0, help="initial heading, degrees CCW from +x")
    p.add_argument("--wind-speed", type=_finite, default=0.0, help="wind speed at 1.5 m, m/s")
    p.add_argument("--wind-direction", type=_finite, default=0.0,
                   help="direction the wind blows toward, degrees CCW from +x")
    p.add_argument("--wind-profile", choices=("log", "uniform"), default="log")
    p.add_argument("--release-height", type=_finite, default=1.5, help="m")
    p.add_argument("--counter-clockwise", action="store_true",
                   help="disc spins counter-clockwise seen from above (left-handed backhand, right-handed forehand)")


def _throw_inputs(args):
    from simcore import ReleaseParameters, Wind, load_disc

    disc = load_disc(args.disc, mass=args.mass)
    release = ReleaseParameters.from_degrees(
        speed=args.speed, spin=args.spin, pitch=args.pitch, roll=args.roll, nose=args.nose,
        yaw=args.yaw, release_height=args.release_height,
        spin_direction=-1 if args.counter_clockwise else 1)
    wind = Wind.from_degrees(args.wind_speed, args.wind_direction, profile=args.wind_profile)
    return disc, release, wind


def cmd_simulate(args) -> int:
    from simcore import simulate
    from trackkit.io import atomic_write_text

    disc, release, wind = _throw_inputs(args)
    traj = simulate(disc, release, wind)
    summary = {"disc": disc.name, **traj.summary()}
    if args.csv:
        atomic_write_text(Path(args.csv), traj.to_frame().to_csv(index=False))
    if args.json:
        print(json.dumps(summary))
    else:
        print(f"{disc.name}: landing ({summary['landing_x']:.2f}, {summary['landing_y']:.2f}) m, "
              f"length {summary['length']:.2f} m, flight time {summary['flight_time']:.2f} s, "
              f"max height {summary['max_height']:.2f} m"
              + (f"; trajectory written to {args.csv}" if args.csv else ""))
    return 0


def cmd_montecarlo(args) -> int:
    from simcore.montecarlo import Uncertainty, monte_carlo

    disc, release, wind = _throw_inputs(args)
    overrides = {name: getattr(args, f"unc_{name}") for name in
                 ("speed", "spin", "pitch", "roll", "nose", "yaw", "wind_speed", "wind_direction")
                 if getattr(args, f"unc_{name}") is not None}
    for name, value in overrides.items():
        if value < 0:
            raise UsageError(f"--unc-{name.replace('_', '-')} must be >= 0, got {value}")
    result = monte_carlo(disc, release, wind, uncertainty=Uncertainty.from_degrees(**overrides),
                         samples=args.samples, rng=args.seed)
    out = {
        "disc": disc.name, "samples": int(args.samples), "landed": int(result.landed.sum()),
        "nominal_landing_x": float(result.nominal_landing[0]),
        "nominal_landing_y": float(result.nominal_landing[1]),
        "landing_area_m2": result.area_m2, **result.spread,
        "most_influential": result.most_influential,
        "sensitivity_m": result.sensitivity,
    }
    if args.json:
        print(json.dumps(out))
    else:
        print(f"{disc.name}: {out['landed']}/{out['samples']} landed, area {out['landing_area_m2']:.1f} m^2, "
              f"spread x {out['std_x']:.2f} m, y {out['std_y']:.2f} m; "
              f"most influential input: {out['most_influential']}")
    return 0


def cmd_calibrate(args) -> int:
    from trackkit.calibrate import calibrate_session, format_report

    report = calibrate_session(Path(args.session), reuse=Path(args.reuse) if args.reuse else None)
    print(format_report(report))
    failed = [c for c in report.cameras if c.status != "ok"]
    for cam in failed:
        print(f"trackkit calibrate: camera {cam.name!r} not calibrated: {cam.reason}", file=sys.stderr)
    return 1 if failed else 0


def cmd_sample(args) -> int:
    from trackkit.synthetic import write_session

    truth = write_session(Path(args.out), seed=args.seed, throws=args.throws, preset=args.preset,
                          handedness=args.handedness, style=args.style, disc=args.disc_name,
                          color=args.color)
    print(f"sample session written to {args.out} ({args.throws} throws, preset {args.preset})")
    del truth
    return 0


def cmd_process(args) -> int:
    from trackkit.pipeline import ProcessSettings, process_session

    throws = None
    if args.throws:
        throws = [t.strip() for t in args.throws.split(",") if t.strip()]
    settings = ProcessSettings(jobs=args.jobs, monte_carlo_samples=args.samples,
                               recording=not args.no_recording, connect=args.connect,
                               serve=args.serve, force=args.force)
    result = process_session(Path(args.session), Path(args.out), throws=throws, settings=settings)
    print(result.describe())
    return 0 if result.all_ok else 1


def _aero_alphas(text: str) -> list[float]:
    """``-10,0,10`` or ``-10:30:5`` (start:stop:step, stop included)."""
    out: list[float] = []
    try:
        for part in text.split(","):
            part = part.strip()
            if not part:
                continue
            if ":" in part:
                start, stop, step = (float(v) for v in part.split(":"))
                if step <= 0:
                    raise ValueError
                n = int(round((stop - start) / step))
                out += [start + i * step for i in range(n + 1)]
            else:
                out.append(float(part))
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected angles like -10,0,10 or -10:30:5 (degrees), got {text!r}") from None
    if not out:
        raise argparse.ArgumentTypeError("expected at least one angle")
    return out


def _aero_case_args(p):
    p.add_argument("stl", nargs="+" if p.prog.endswith("sweep") else None,
                   help="watertight disc mesh(es) in metres (STL)")
    p.add_argument("--out", required=True, help="sweep folder (one sub-folder per disc for several STLs)")
    from trackkit.aero.presets import PRESETS

    p.add_argument("--preset", choices=sorted(PRESETS), default="coarse")
    p.add_argument("--alphas", type=_aero_alphas, default=None,
                   help="angles of attack, degrees: -10,0,10 or -10:30:5 (default -10:30:5)")
    p.add_argument("--layers", type=int, default=None,
                   help="prism layers on the disc, overriding the preset's (docs/aero.md: what they change)")
    p.add_argument("--layer-expansion", type=float, default=None,
                   help="thickness ratio of neighbouring prism layers (preset 1.15)")
    p.add_argument("--final-layer", type=float, default=None,
                   help="outermost prism layer's thickness, share of the surface cell (preset 0.4)")
    p.add_argument("--ranks", type=int, default=1, help="MPI ranks per angle (default 1)")
    p.add_argument("--upside-down", action="store_true", help="the file's top is toward -z")


def _aero_run_args(p):
    p.add_argument("--workers", type=int, default=1, help="angles side by side (Dask LocalCluster when > 1)")
    p.add_argument("--scheduler", default=None, help="Dask scheduler address for a cluster (tcp://host:8786)")
    p.add_argument("--nice", type=int, default=0, help="nice increment of the OpenFOAM processes (0-19)")
    p.add_argument("--timeout", type=float, default=None, help="seconds one tool may run")
    p.add_argument("--force", action="store_true", help="run converged angles again")
    p.add_argument("--only", type=_aero_alphas, default=None, help="run only these angles")


def _aero_collect_args(p, out_required: bool):
    p.add_argument("--fill", default=None,
                   help="reference table for the angles outside the CFD range (library disc or YAML)")
    p.add_argument("--mass", type=float, default=None, help="disc mass, kg (default 0.175)")
    p.add_argument("--include-unconverged", action="store_true",
                   help="also use angles that ran but did not meet the convergence check")


def _aero_report(results) -> int:
    bad = 0
    for r in results:
        line = f"alpha {r.alpha:6g}: {r.status:11s} it {r.iterations:5d}  Cl {r.Cl:8.4f}  Cd {r.Cd:8.4f}  Cm {r.Cm:8.4f}"
        print(line + (f"  ({r.message})" if r.message else ""))
        bad += r.status != "converged"
    return bad


def _aero_settings(args):
    from trackkit.aero import RunSettings

    return RunSettings(nice=args.nice, timeout=args.timeout, force=args.force)


def _aero_sweep_dirs(args) -> list[tuple[Path, Path]]:
    stls = [Path(s) for s in (args.stl if isinstance(args.stl, list) else [args.stl])]
    out = Path(args.out)
    if len(stls) == 1:
        return [(stls[0], out)]
    stems = [s.stem for s in stls]
    if len(set(stems)) != len(stems):
        raise ValueError("stl: several meshes with the same file name; give them distinct names")
    return [(s, out / s.stem) for s in stls]


def _aero_preset(args):
    from trackkit.aero import get_preset

    # the options are named after the preset fields they change
    changes = {key: getattr(args, key) for key in ("layers", "layer_expansion", "final_layer")
               if getattr(args, key) is not None}
    return get_preset(args.preset).with_(**changes)


def cmd_aero(args) -> int:
    from trackkit.aero import DEFAULT_ALPHAS, collect, load_sweep, run_sweeps, sweep_results, write_case, write_report

    if getattr(args, "alphas", "unset") is None:
        args.alphas = list(DEFAULT_ALPHAS)
    if args.aero_command == "case":
        sweep = write_case(args.stl, args.out, preset=_aero_preset(args), alphas=args.alphas,
                           ranks=args.ranks, upside_down=args.upside_down)
        print(f"{sweep.root}: {len(sweep.alphas)} case(s), preset {sweep.preset.describe()}")
        return 0
    if args.aero_command == "run":
        results = run_sweeps(args.dir, workers=args.workers, scheduler=args.scheduler,
                             settings=_aero_settings(args), alphas=args.only)
        bad = sum(_aero_report(r) for r in results.values())
        return 1 if bad else 0
    if args.aero_command == "status":
        results = sweep_results(args.dir)
        write_report(load_sweep(args.dir).root, results)
        return 1 if _aero_report(results) else 0
    if args.aero_command == "collect":
        done = collect(args.dir, args.out, fill=args.fill, mass=args.mass,
                       include_unconverged=args.include_unconverged)
        print(done.describe())
        return 1 if done.skipped else 0
    if args.aero_command == "sweep":
        pairs = _aero_sweep_dirs(args)
        sweeps = [write_case(stl, out, preset=_aero_preset(args), alphas=args.alphas, ranks=args.ranks,
                             upside_down=args.upside_down) for stl, out in pairs]
        results = run_sweeps(sweeps, workers=args.workers, scheduler=args.scheduler,
                             settings=_aero_settings(args), alphas=args.only)
        bad = sum(_aero_report(r) for r in results.values())
        for sweep in sweeps:
            target = sweep.root.with_suffix(".yaml") if len(sweeps) > 1 else sweep.root / f"{sweep.name}.yaml"
            try:
                done = collect(sweep, target, fill=args.fill, mass=args.mass,
                               include_unconverged=args.include_unconverged)
                print(done.describe())
            except ValueError as exc:
                print(f"trackkit aero sweep: {sweep.name}: not collected: {exc}", file=sys.stderr)
                bad += 1
        return 1 if bad else 0
    return 2  # argparse requires a subcommand


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="trackkit", description=__doc__.splitlines()[0])
    parser.set_defaults(verbose=0)
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    p = sub.add_parser("simulate", help="simulate one throw with the study's flight model")
    _add_throw_arguments(p)
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--csv", metavar="FILE", help="write the trajectory table to FILE")
    p.set_defaults(func=cmd_simulate)

    p = sub.add_parser("montecarlo", help="landing area of a throw under release uncertainties")
    _add_throw_arguments(p)
    p.add_argument("--samples", type=int, default=1000)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--json", action="store_true")
    for name, unit in (("speed", "m/s"), ("spin", "rad/s"), ("pitch", "deg"), ("roll", "deg"),
                       ("nose", "deg"), ("yaw", "deg"), ("wind-speed", "m/s"), ("wind-direction", "deg")):
        p.add_argument(f"--unc-{name}", type=_finite, default=None,
                       help=f"half-width of the uniform interval, {unit}")
    p.set_defaults(func=cmd_montecarlo)

    p = sub.add_parser("calibrate", help="calibrate every camera of a session folder")
    p.add_argument("session", help="session folder")
    p.add_argument("--reuse", help="cameras.toml whose intrinsics to reuse for the same cameras")
    p.set_defaults(func=cmd_calibrate)

    p = sub.add_parser("sample", help="render a synthetic session with ground truth")
    p.add_argument("out", help="output session folder")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--throws", type=int, default=2)
    p.add_argument("--preset", default="sample", help="sample (small) or full (camera sizes)")
    p.add_argument("--handedness", choices=("right", "left"), default="right")
    p.add_argument("--style", choices=("backhand", "forehand"), default="backhand")
    p.add_argument("--disc", dest="disc_name", default=None, help="library disc (default: drawn once per session)")
    p.add_argument("--color", default=None, help="disc colour: a name or R,G,B (0-255)")
    p.set_defaults(func=cmd_sample)

    p = sub.add_parser("process", help="measure, simulate and compare every throw of a session")
    p.add_argument("session", help="session folder")
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument("--throws", help="subset, e.g. 1,3")
    p.add_argument("--jobs", type=int, default=1, help="throws processed in parallel")
    p.add_argument("--samples", type=int, default=500, help="Monte Carlo samples per throw")
    p.add_argument("--no-recording", action="store_true", help="skip the rerun recordings")
    p.add_argument("--connect", nargs="?", const="", default=None,
                   help="stream to a running rerun viewer (optional address)")
    p.add_argument("--serve", action="store_true", help="serve the recording to a web viewer")
    p.add_argument("--force", action="store_true", help="recompute even where results are cached")
    p.set_defaults(func=cmd_process)

    p = sub.add_parser("aero", help="coefficient table of a disc mesh with OpenFOAM (trackkit aero --help)")
    aero = p.add_subparsers(dest="aero_command", required=True, parser_class=_Parser)
    q = aero.add_parser("case", help="write one OpenFOAM case per angle of attack")
    _aero_case_args(q)
    q = aero.add_parser("run", help="mesh and solve every angle of a sweep folder (resumable)")
    q.add_argument("dir", nargs="+", help="sweep folder(s)")
    _aero_run_args(q)
    q = aero.add_parser("status", help="report every angle of a sweep folder (runs nothing)")
    q.add_argument("dir", help="sweep folder")
    q = aero.add_parser("collect", help="write the disc file simcore flies")
    q.add_argument("dir", help="sweep folder")
    q.add_argument("--out", required=True, help="disc YAML file")
    _aero_collect_args(q, True)
    q = aero.add_parser("sweep", help="case, run and collect, for one or more discs")
    _aero_case_args(q)
    _aero_run_args(q)
    _aero_collect_args(q, False)
    p.set_defaults(func=cmd_aero)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # --help, or a usage error already reported in one line
        return int(exc.code or 0)
    logging.basicConfig(level=logging.WARNING - 10 * min(args.verbose, 2),
                        format="%(levelname)s %(name)s: %(message)s")
    # SIGTERM (kill, a batch scheduler) unwinds like Ctrl-C, so that the OpenFOAM tools and worker
    # processes, which run in their own process groups, are stopped and no temporary file stays
    previous = None
    if threading.current_thread() is threading.main_thread():
        previous = signal.signal(signal.SIGTERM, _terminate)
    try:
        return args.func(args)
    except (UsageError, ValueError, TypeError, FileNotFoundError) as exc:
        message = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        command = " ".join(filter(None, [args.command, getattr(args, "aero_command", None)]))
        print(f"trackkit {command}: error: {message}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"trackkit {args.command}: interrupted", file=sys.stderr)
        return 130
    except _Terminated:
        print(f"trackkit {args.command}: terminated", file=sys.stderr)
        return 128 + signal.SIGTERM
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)


class _Terminated(BaseException):
    """SIGTERM, raised in the main thread (a BaseException, like KeyboardInterrupt)."""


def _terminate(signum, frame):
    raise _Terminated()


if __name__ == "__main__":
    sys.exit(main())
