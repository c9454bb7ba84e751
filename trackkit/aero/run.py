"""Running the disc cases: one OpenFOAM case per angle, resumable, locally or through Dask.

Each angle runs ``blockMesh``, ``surfaceFeatureExtract``, ``snappyHexMesh``, ``checkMesh`` and
``simpleFoam`` in its own folder (with more than one MPI rank: ``decomposePar`` first and the
mesher and the solver under ``mpirun -parallel``), each tool's output in ``log.<tool>``. A
tool whose log ends with ``End`` is done and is not run again; a solver that was stopped
resumes from its last written iteration; an angle whose result is ``converged`` is never run
again. While the solver runs, the coefficient history is watched: a diverging run is stopped at
once instead of burning its remaining iterations, and from the preset's ``min_iterations`` on,
a run whose coefficients and residuals meet the convergence criterion is asked (``stopAt
writeNow``) to write and finish.

Angles (and discs) are independent, so a sweep is a bag of tasks: with one worker they run one
after another in this process; with several workers, or a scheduler address, they go through
a Dask ``distributed`` cluster (a ``LocalCluster`` by default), one task per angle. On a real
cluster the sweep folder must be on a filesystem that every worker sees.
"""

from __future__ import annotations

import json
import logging
import math
import os
import re
import shutil
import signal
import subprocess
import time
from dataclasses import dataclass
from pathlib import Path

from trackkit.io import atomic_write_text

from .case import SweepCase, load_sweep
from .presets import Preset
from .results import (DIVERGED_LIMIT, STATUS_FILE, AngleResult, analyse_case, log_finished,
                      read_coefficients, read_residuals, read_status, write_report)

logger = logging.getLogger(__name__)

__all__ = ["RunSettings", "openfoam_missing", "foam_environment", "run_angle", "run_sweeps",
           "sweep_results"]

#: Where Debian's ``openfoam`` package puts the OpenFOAM tree.
DEBIAN_PROJECT_DIR = "/usr/share/openfoam"


@dataclass(frozen=True)
class RunSettings:
    """How to run the cases.

    Attributes
    ----------
    nice : int
        ``nice`` increment for every OpenFOAM process (19 on a shared machine).
    timeout : float or None
        Seconds one tool may run before it is stopped and the angle marked failed.
    poll : float
        Seconds between looks at a running solver's coefficients.
    force : bool
        Solve every angle again from iteration 0, converged ones included (the mesh is kept).
    """

    nice: int = 0
    timeout: float | None = None
    poll: float = 5.0
    force: bool = False

    def __post_init__(self) -> None:
        if not isinstance(self.nice, int) or not 0 <= self.nice <= 19:
            raise ValueError(f"nice: expected an integer 0-19, got {self.nice!r}")
        if self.timeout is not None and not (isinstance(self.timeout, (int, float)) and self.timeout > 0):
            raise ValueError(f"timeout: expected a positive number of seconds, got {self.timeout!r}")
        if not (isinstance(self.poll, (int, float)) and self.poll > 0):
            raise ValueError(f"poll: expected a positive number of seconds, got {self.poll!r}")


def foam_environment() -> dict[str, str]:
    """The process environment for OpenFOAM tools.

    Debian's build needs only ``WM_PROJECT_DIR``; ``mpirun`` refuses to run as root without the
    two ``OMPI_ALLOW_RUN_AS_ROOT`` variables.
    """
    env = dict(os.environ)
    if "WM_PROJECT_DIR" not in env and Path(DEBIAN_PROJECT_DIR).is_dir():
        env["WM_PROJECT_DIR"] = DEBIAN_PROJECT_DIR
    env.setdefault("OMPI_ALLOW_RUN_AS_ROOT", "1")
    env.setdefault("OMPI_ALLOW_RUN_AS_ROOT_CONFIRM", "1")
    env.setdefault("OMPI_MCA_rmaps_base_oversubscribe", "1")
    return env


def openfoam_missing(ranks: int = 1) -> str | None:
    """Why OpenFOAM cannot run here, or ``None`` when it can."""
    tools = ["blockMesh", "surfaceFeatureExtract", "snappyHexMesh", "checkMesh", "simpleFoam"]
    if ranks > 1:
        tools += ["decomposePar", "mpirun"]
    missing = [t for t in tools if shutil.which(t) is None]
    if missing:
        return (f"OpenFOAM not found ({', '.join(missing)} not on PATH); install it, e.g. "
                "`apt-get install -y openfoam` on Debian/Ubuntu")
    if "WM_PROJECT_DIR" not in foam_environment():
        return "WM_PROJECT_DIR is not set and /usr/share/openfoam does not exist; source OpenFOAM's etc/bashrc"
    return None


def _steps(ranks: int) -> list[tuple[str, list[str]]]:
    if ranks == 1:
        return [("blockMesh", ["blockMesh"]),
                ("surfaceFeatureExtract", ["surfaceFeatureExtract"]),
                ("snappyHexMesh", ["snappyHexMesh", "-overwrite"]),
                ("checkMesh", ["checkMesh"]),
                ("simpleFoam", ["simpleFoam"])]
    mpi = ["mpirun", "-np", str(ranks)]
    return [("blockMesh", ["blockMesh"]),
            ("surfaceFeatureExtract", ["surfaceFeatureExtract"]),
            ("decomposePar", ["decomposePar", "-force"]),
            ("snappyHexMesh", [*mpi, "snappyHexMesh", "-overwrite", "-parallel"]),
            ("checkMesh", [*mpi, "checkMesh", "-parallel"]),
            ("simpleFoam", [*mpi, "simpleFoam", "-parallel"])]


def _fatal_lines(log: Path) -> str:
    """The gist of an OpenFOAM error from the end of a log, in one line."""
    try:
        text = log.read_text(encoding="utf-8", errors="replace")
    except OSError:
        return ""
    at = text.rfind("FOAM FATAL")
    if at >= 0:
        lines = [ln.strip() for ln in text[at:].splitlines()[:8] if ln.strip()]
        return " ".join(lines)[:300]
    # every log's header announces "sigFpe : Enabling floating point exception trapping";
    # a trapped exception prints the signal handler's stack ("sigFpe::sigHandler")
    if "Floating point exception" in text or "sigFpe::sigHandler" in text[-5000:]:
        return "floating point exception (the solution blew up)"
    tail = [ln.strip() for ln in text.splitlines()[-3:] if ln.strip()]
    return " ".join(tail)[:300]


def _write_state(case: Path, **state) -> None:
    old = read_status(case)
    old.update(state)
    atomic_write_text(case / STATUS_FILE, json.dumps(old, indent=1) + "\n", durable=False)


def _latest_iteration(case: Path) -> tuple[int, bool]:
    """Last iteration of the coefficient history and whether it looks diverged."""
    try:
        history = read_coefficients(case)
    except ValueError:
        return 0, False
    if history.empty:
        return 0, False
    last = history.iloc[-1]
    values = [last["Cl"], last["Cd"], last["Cm"]]
    diverged = not all(math.isfinite(v) and abs(v) <= DIVERGED_LIMIT for v in values)
    return int(last["iteration"]), diverged


def _stop(process: subprocess.Popen) -> None:
    try:
        os.killpg(process.pid, signal.SIGTERM)
        process.wait(timeout=20)
    except (ProcessLookupError, subprocess.TimeoutExpired):
        try:
            os.killpg(process.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        process.wait()


def _run_tool(case: Path, name: str, command: list[str], settings: RunSettings,
              preset: Preset) -> str | None:
    """Run one tool in ``case``; ``None`` on success, else why it failed."""
    log = case / f"log.{name}"
    if log.exists():
        n = 1
        while (case / f"log.{name}.{n}").exists():
            n += 1
        log.rename(case / f"log.{name}.{n}")
    argv = (["nice", "-n", str(settings.nice)] if settings.nice else []) + command
    start = time.monotonic()
    last_report = start
    stop_asked = False
    if name == "simpleFoam":
        _set_stop_at(case, "endTime")  # a resumed run must not obey an earlier stop request
    with open(log, "wb") as out:
        process = subprocess.Popen(argv, cwd=case, stdout=out, stderr=subprocess.STDOUT,
                                   stdin=subprocess.DEVNULL, env=foam_environment(),
                                   start_new_session=True)
        try:
            while True:
                try:
                    code = process.wait(timeout=settings.poll)
                    break
                except subprocess.TimeoutExpired:
                    pass
                elapsed = time.monotonic() - start
                if settings.timeout is not None and elapsed > settings.timeout:
                    _stop(process)
                    return f"{name} stopped after the {settings.timeout:g} s timeout (see {log.name})"
                if name == "simpleFoam":
                    iteration, diverged = _latest_iteration(case)
                    if diverged:
                        _stop(process)
                        return f"simpleFoam diverged by iteration {iteration}; stopped"
                    if not stop_asked and _settled(case, preset, iteration):
                        stop_asked = True
                        logger.info("%s: coefficients settled at iteration %d; asking simpleFoam "
                                    "to write and stop", case.name, iteration)
                        _set_stop_at(case, "writeNow")
                    if time.monotonic() - last_report > 60:
                        last_report = time.monotonic()
                        logger.info("%s: iteration %d of %d (%.0f s)", case.name, iteration,
                                    preset.iterations, elapsed)
                        _write_state(case, state="running", iteration=iteration)
        except BaseException:
            _stop(process)
            raise
    if code != 0 or not log_finished(log):
        return f"{name} failed (exit {code}): {_fatal_lines(log)} (see {case.name}/{log.name})"
    return None


def _set_stop_at(case: Path, value: str) -> None:
    """Set ``stopAt`` in the case's controlDict (read by the solver at run time)."""
    path = case / "system" / "controlDict"
    text = path.read_text(encoding="utf-8")
    new = re.sub(r"^(\s*stopAt\s+)\w+;", lambda m: f"{m.group(1)}{value};", text, count=1, flags=re.M)
    if new != text:
        atomic_write_text(path, new, durable=False)


def _settled(case: Path, preset: Preset, iteration: int) -> bool:
    """Whether a running solver has met the convergence criterion (early stop)."""
    if preset.min_iterations is None or iteration < preset.min_iterations:
        return False
    try:
        window = read_coefficients(case).tail(preset.window)
    except ValueError:
        return False
    if len(window) < preset.window:
        return False
    for key, tol in preset.tolerance.items():
        if not float(window[key].max() - window[key].min()) <= tol:
            return False
    residuals = read_residuals(case / "log.simpleFoam")
    return bool(residuals) and all(v <= preset.max_residual for v in residuals.values())


def _clear_solution(case: Path) -> None:
    """Remove solver output (time folders after 0, in the case and in each processor folder,
    and postProcessing) so that the solver starts again from iteration 0 on the same mesh."""
    for folder in (case, *sorted(case.glob("processor*"))):
        for entry in folder.iterdir():
            if entry.is_dir() and _is_time(entry.name) and float(entry.name) > 0:
                shutil.rmtree(entry)
    if (case / "postProcessing").is_dir():
        shutil.rmtree(case / "postProcessing")


def _is_time(name: str) -> bool:
    try:
        float(name)
    except ValueError:
        return False
    return True


def _restore_fields(case: Path) -> None:
    """Give every processor the initial fields of the snapped mesh.

    decomposePar ran on the background mesh, whose fields know no ``disc`` patch; the case's own
    ``0/`` fields name every patch (and ``proc.*``), so a copy of them fits the snapped mesh.
    """
    for processor in sorted(case.glob("processor*")):
        target = processor / "0"
        target.mkdir(exist_ok=True)
        for source in (case / "0").iterdir():
            if source.is_file():
                shutil.copy2(source, target / source.name)


def run_angle(case: str | os.PathLike, preset: Preset, ranks: int = 1,
              settings: RunSettings = RunSettings()) -> AngleResult:
    """Mesh and solve one angle's case, resuming where it stopped.

    Never raises for an expected failure: a missing OpenFOAM, a tool that fails, a solver that
    diverges or times out all come back as a result with ``status`` and ``message``.

    Parameters
    ----------
    case : path
        A case folder written by :func:`trackkit.aero.write_case`.
    preset : Preset
        The sweep's preset (for the convergence check).
    ranks : int
        MPI ranks (the case's ``decomposeParDict`` must match; it does when written with it).
    settings : RunSettings

    Returns
    -------
    AngleResult
    """
    case = Path(case)
    before = analyse_case(case, preset)
    if before.status == "converged" and not settings.force:
        logger.info("%s: already converged; not run again", case.name)
        return before
    reason = openfoam_missing(ranks)
    if reason:
        _write_state(case, state="failed", message=reason)
        return analyse_case(case, preset)
    start = time.monotonic()
    _write_state(case, state="running", message="", started=time.time())
    redo = False
    for name, command in _steps(ranks):
        log = case / f"log.{name}"
        if not redo and log.is_file() and log_finished(log) and not (name == "simpleFoam" and settings.force):
            continue
        if name != "simpleFoam":
            redo = True  # every step after a re-run one must run again
        elif redo or settings.force:
            _clear_solution(case)
        logger.info("%s: %s", case.name, name)
        error = _run_tool(case, name, command, settings, preset)
        if error:
            # A solver killed from outside is not a diverged one: its values stay, flagged.
            state = "diverged" if ("diverged" in error or "floating point exception" in error) else "failed"
            logger.warning("%s: %s", case.name, error)
            _write_state(case, state=state, message=error, wall_time=time.monotonic() - start)
            return analyse_case(case, preset)
        if name == "snappyHexMesh" and ranks > 1:
            _restore_fields(case)
    _write_state(case, state="finished", message="", wall_time=time.monotonic() - start)
    result = analyse_case(case, preset)
    logger.info("%s: %s after %d iterations: Cl %.4f Cd %.4f Cm %.4f %s", case.name, result.status,
                result.iterations, result.Cl, result.Cd, result.Cm, result.message)
    return result


def _unexpected(case: Path, alpha: float, exc: BaseException) -> AngleResult:
    return AngleResult(alpha=alpha, case=str(case), status="failed",
                       message=f"unexpected error: {type(exc).__name__}: {exc}")


def run_sweeps(sweeps, *, workers: int = 1, scheduler: str | None = None,
               settings: RunSettings = RunSettings(), alphas=None) -> dict[Path, list[AngleResult]]:
    """Run every angle of one or more sweep folders.

    Parameters
    ----------
    sweeps : SweepCase, path, or a list of them
        Sweep folders written by :func:`trackkit.aero.write_case`.
    workers : int
        Angles side by side on this machine. 1 (and no ``scheduler``) runs them one after
        another in this process; more starts a Dask ``LocalCluster`` of that many workers.
    scheduler : str, optional
        Address of a running Dask scheduler (``tcp://host:8786``): the angles go to its
        workers; the sweep folders must be on a filesystem they share.
    settings : RunSettings
    alphas : iterable of float, optional
        Only these angles (degrees) of each sweep.

    Returns
    -------
    dict
        Sweep folder -> one :class:`AngleResult` per angle, by angle; ``report.csv`` and
        ``report.md`` are written into each folder.
    """
    if isinstance(sweeps, (SweepCase, str, os.PathLike)):
        sweeps = [sweeps]
    sweeps = [s if isinstance(s, SweepCase) else load_sweep(s) for s in sweeps]
    if not isinstance(workers, int) or workers < 1:
        raise ValueError(f"workers: expected a positive integer, got {workers!r}")
    wanted = None if alphas is None else {round(float(a), 3) for a in alphas}
    tasks = [(s, a) for s in sweeps for a in s.alphas if wanted is None or round(a, 3) in wanted]
    results: dict[Path, list[AngleResult]] = {s.root: [] for s in sweeps}
    from tqdm.auto import tqdm

    bar = tqdm(total=len(tasks), desc="aero", unit="angle", disable=None)
    if scheduler is None and workers == 1:
        for sweep, alpha in tasks:
            case = sweep.case_dir(alpha)
            try:
                result = run_angle(case, sweep.preset, sweep.ranks, settings)
            except Exception as exc:  # a bug must not lose the other angles
                logger.exception("%s failed", case)
                result = _unexpected(case, alpha, exc)
            results[sweep.root].append(result)
            bar.update()
            bar.set_postfix_str(f"{sweep.name} {alpha:g}: {result.status}")
    else:
        _run_dask(tasks, results, workers, scheduler, settings, bar)
    bar.close()
    for sweep in sweeps:
        done = {r.alpha for r in results[sweep.root]}
        rest = [analyse_case(sweep.case_dir(a), sweep.preset, a) for a in sweep.alphas if a not in done]
        results[sweep.root] = sorted(results[sweep.root] + rest, key=lambda r: r.alpha)
        write_report(sweep.root, results[sweep.root])
    return results


def _run_dask(tasks, results, workers, scheduler, settings, bar) -> None:
    try:
        from distributed import Client, LocalCluster, as_completed
    except ImportError:  # pragma: no cover - depends on the installation
        raise ValueError("running on more than one worker needs Dask: pip install 'dask[distributed]'") from None
    if scheduler:
        client = Client(scheduler)
        cluster = None
    else:
        # The work happens in OpenFOAM subprocesses, so threads are enough on this machine.
        cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=False,
                               dashboard_address=None)
        client = Client(cluster)
    try:
        futures = {}
        for sweep, alpha in tasks:
            case = sweep.case_dir(alpha)
            future = client.submit(run_angle, str(case), sweep.preset, sweep.ranks, settings,
                                   key=f"aero-{sweep.name}-{case.name}-{time.time_ns()}", pure=False)
            futures[future] = (sweep, alpha, case)
        for future in as_completed(list(futures)):
            sweep, alpha, case = futures[future]
            try:
                result = future.result()
            except Exception as exc:
                result = _unexpected(case, alpha, exc)
            results[sweep.root].append(result)
            bar.update()
            bar.set_postfix_str(f"{sweep.name} {alpha:g}: {result.status}")
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def sweep_results(sweep: SweepCase | str | os.PathLike) -> list[AngleResult]:
    """The current result of every angle of a sweep, from its files (nothing is run)."""
    sweep = sweep if isinstance(sweep, SweepCase) else load_sweep(sweep)
    return [analyse_case(sweep.case_dir(a), sweep.preset, a) for a in sweep.alphas]
