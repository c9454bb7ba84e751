"""The ``trackkit`` command line: a thin layer over the packages' Python APIs.

Only this module parses arguments. Every command exits 0 on success, 1 when the work ran but
something could not be measured or calibrated, and 2 on bad input, with a one-line reason.
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import sys
from pathlib import Path

log = logging.getLogger("trackkit")


class UsageError(Exception):
    """Bad input from the command line: reported in one line, exit code 2."""


class _Parser(argparse.ArgumentParser):
    """Argument errors in one line (``trackkit simulate: error: ...``), exit code 2."""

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


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="trackkit", description=__doc__.splitlines()[0])
    parser.add_argument("-v", "--verbose", action="count", default=0, help="more log output")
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
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.WARNING - 10 * min(args.verbose, 2),
                        format="%(levelname)s %(name)s: %(message)s")
    try:
        return args.func(args)
    except (UsageError, ValueError, TypeError, FileNotFoundError) as exc:
        message = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        print(f"trackkit {args.command}: error: {message}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"trackkit {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
