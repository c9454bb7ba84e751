"""``trackkit aero ...``: the CFD step from the command line.

:func:`cli_main` takes the arguments after ``aero`` and returns the exit code: 0 when every
angle converged (or the command needed no run), 1 when the work ran but some angle did not
converge or failed (the others are kept), 2 on bad input, with a one-line reason.

The project's CLI module (``trackkit/cli.py``) wires it in; this module is the argument parser
of the ``aero`` subcommands only.
"""

from __future__ import annotations

import argparse
import logging
import sys
from pathlib import Path

from .case import DEFAULT_ALPHAS, load_sweep, write_case
from .collect import collect
from .presets import PRESETS
from .results import write_report
from .run import RunSettings, run_sweeps, sweep_results

log = logging.getLogger("trackkit.aero")


class _Parser(argparse.ArgumentParser):
    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def _alphas(text: str) -> list[float]:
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


def _case_args(p):
    p.add_argument("stl", nargs="+" if p.prog.endswith("sweep") else None,
                   help="watertight disc mesh(es) in metres (STL)")
    p.add_argument("--out", required=True, help="sweep folder (one sub-folder per disc for several STLs)")
    p.add_argument("--preset", choices=sorted(PRESETS), default="coarse")
    p.add_argument("--alphas", type=_alphas, default=list(DEFAULT_ALPHAS),
                   help="angles of attack, degrees: -10,0,10 or -10:30:5 (default -10:30:5)")
    p.add_argument("--ranks", type=int, default=1, help="MPI ranks per angle (default 1)")
    p.add_argument("--upside-down", action="store_true", help="the file's top is toward -z")


def _run_args(p):
    p.add_argument("--workers", type=int, default=1, help="angles side by side (Dask LocalCluster when > 1)")
    p.add_argument("--scheduler", default=None, help="Dask scheduler address for a cluster (tcp://host:8786)")
    p.add_argument("--nice", type=int, default=0, help="nice increment of the OpenFOAM processes (0-19)")
    p.add_argument("--timeout", type=float, default=None, help="seconds one tool may run")
    p.add_argument("--force", action="store_true", help="run converged angles again")
    p.add_argument("--only", type=_alphas, default=None, help="run only these angles")


def _collect_args(p, out_required: bool):
    p.add_argument("--fill", default=None,
                   help="reference table for the angles outside the CFD range (library disc or YAML)")
    p.add_argument("--mass", type=float, default=None, help="disc mass, kg (default 0.175)")
    p.add_argument("--include-unconverged", action="store_true",
                   help="also use angles that ran but did not meet the convergence check")


def build_parser() -> argparse.ArgumentParser:
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("-v", "--verbose", action="count", default=argparse.SUPPRESS,
                        help="more log output (-vv: debug)")
    parser = _Parser(prog="trackkit aero", description="OpenFOAM coefficient tables from a disc mesh",
                     parents=[common])
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    add = sub.add_parser
    sub.add_parser = lambda *a, **k: add(*a, parents=[common], **k)  # -v after the subcommand too

    p = sub.add_parser("case", help="write one OpenFOAM case per angle of attack")
    _case_args(p)

    p = sub.add_parser("run", help="mesh and solve every angle of a sweep folder (resumable)")
    p.add_argument("dir", nargs="+", help="sweep folder(s)")
    _run_args(p)

    p = sub.add_parser("status", help="report every angle of a sweep folder (runs nothing)")
    p.add_argument("dir", help="sweep folder")

    p = sub.add_parser("collect", help="write the disc file simcore flies")
    p.add_argument("dir", help="sweep folder")
    p.add_argument("--out", required=True, help="disc YAML file")
    _collect_args(p, True)

    p = sub.add_parser("sweep", help="case, run and collect, for one or more discs")
    _case_args(p)
    _run_args(p)
    _collect_args(p, False)
    return parser


def _report(results) -> int:
    bad = 0
    for r in results:
        line = f"alpha {r.alpha:6g}: {r.status:11s} it {r.iterations:5d}  Cl {r.Cl:8.4f}  Cd {r.Cd:8.4f}  Cm {r.Cm:8.4f}"
        print(line + (f"  ({r.message})" if r.message else ""))
        bad += r.status != "converged"
    return bad


def _settings(args) -> RunSettings:
    return RunSettings(nice=args.nice, timeout=args.timeout, force=args.force)


def _sweep_dirs(args) -> list[tuple[Path, Path]]:
    stls = [Path(s) for s in (args.stl if isinstance(args.stl, list) else [args.stl])]
    out = Path(args.out)
    if len(stls) == 1:
        return [(stls[0], out)]
    stems = [s.stem for s in stls]
    if len(set(stems)) != len(stems):
        raise ValueError("stl: several meshes with the same file name; give them distinct names")
    return [(s, out / s.stem) for s in stls]


def cli_main(argv: list[str]) -> int:
    """Run ``trackkit aero`` with ``argv`` (the words after ``aero``); return the exit code."""
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # --help, or a usage error already reported in one line
        return int(exc.code or 0)
    verbose = getattr(args, "verbose", 0)
    if verbose and not logging.getLogger().handlers:
        logging.basicConfig(level=logging.WARNING - 10 * min(verbose, 2),
                            format="%(levelname)s %(name)s: %(message)s")
    try:
        if args.command == "case":
            sweep = write_case(args.stl, args.out, preset=args.preset, alphas=args.alphas,
                               ranks=args.ranks, upside_down=args.upside_down)
            print(f"{sweep.root}: {len(sweep.alphas)} case(s), preset {sweep.preset.name}")
            return 0
        if args.command == "run":
            results = run_sweeps(args.dir, workers=args.workers, scheduler=args.scheduler,
                                 settings=_settings(args), alphas=args.only)
            bad = sum(_report(r) for r in results.values())
            return 1 if bad else 0
        if args.command == "status":
            results = sweep_results(args.dir)
            write_report(load_sweep(args.dir).root, results)
            return 1 if _report(results) else 0
        if args.command == "collect":
            done = collect(args.dir, args.out, fill=args.fill, mass=args.mass,
                           include_unconverged=args.include_unconverged)
            print(done.describe())
            return 1 if done.skipped else 0
        if args.command == "sweep":
            pairs = _sweep_dirs(args)
            sweeps = [write_case(stl, out, preset=args.preset, alphas=args.alphas, ranks=args.ranks,
                                 upside_down=args.upside_down) for stl, out in pairs]
            results = run_sweeps(sweeps, workers=args.workers, scheduler=args.scheduler,
                                 settings=_settings(args), alphas=args.only)
            bad = sum(_report(r) for r in results.values())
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
    except (ValueError, TypeError, FileNotFoundError) as exc:
        message = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        print(f"trackkit aero {args.command}: error: {message}", file=sys.stderr)
        return 2
    return 2  # pragma: no cover - argparse requires a command
