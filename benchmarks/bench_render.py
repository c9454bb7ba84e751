"""Rendering speed of synthetic sessions: seconds per throw per preset, and the kernels.

Prints one JSON document::

    {"presets": {"sample": {"session_seconds": ..., "setup_seconds": ..., "seconds_per_throw": ...,
                            "max_seconds_per_throw": ..., "cpu_seconds_session": ..., "megabytes": ...,
                            "target_seconds_per_throw": 30}},
     "kernels": {"disc_sprite_ms": ..., "capsules_ms": ...}, "load_average": ...}

``setup_seconds`` is the per-session work (backgrounds, field texture, calibration footage);
``seconds_per_throw`` the mean wall time of rendering and encoding one throw (four videos and
its truth), as recorded by :func:`trackkit.synthetic.write_session`. Wall times depend on the
machine's load (``load_average`` is printed). ``full`` is skipped unless ``--full``.

Usage: ``.venv/bin/python benchmarks/bench_render.py [--throws 2] [--full]``
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
import time
from pathlib import Path

import numpy as np


def _size_mb(folder: Path) -> float:
    return sum(p.stat().st_size for p in folder.rglob("*") if p.is_file()) / 1e6


def _session(preset: str, throws: int) -> dict:
    from trackkit.synthetic import write_session

    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp) / preset
        wall, cpu = time.perf_counter(), time.process_time()
        truth = write_session(folder, seed=1, throws=throws, preset=preset)
        wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
        megabytes = _size_mb(folder)
    per_throw = truth.timings["throws"]
    return {"throws": throws, "session_seconds": round(wall, 2), "setup_seconds": round(truth.timings["setup"], 2),
            "seconds_per_throw": round(float(np.mean(per_throw)), 2), "max_seconds_per_throw": round(max(per_throw), 2),
            "cpu_seconds_session": round(cpu, 2), "megabytes": round(megabytes, 2),
            "flight_times": [round(t.trajectory.flight_time, 2) for t in truth.throws],
            "target_seconds_per_throw": 30}


def _kernels() -> dict:
    import simcore
    from trackkit.synthetic.disc import DiscModel, render_disc, spin_axes
    from trackkit.synthetic.render import CapsuleLayer, pixel_grid_rays
    from trackkit.synthetic.rig import study_cameras
    from trackkit.synthetic.thrower import ThrowerMotion

    cams = study_cameras((960, 540), (1280, 720), np.random.default_rng(0))
    release = simcore.ReleaseParameters.from_degrees(speed=24, spin=130, pitch=10, roll=15)
    axes = simcore.frames.body_axes(simcore.release_attitude(release))
    model = DiscModel.build(0.211)
    sun = np.array([0.3, 0.2, 0.93]) / np.linalg.norm([0.3, 0.2, 0.93])
    camera = cams["ground"]
    centres = np.array([[0.0, 0.0, 1.5]]) + np.linspace(0, 0.015, 4)[:, None] * [1.0, 0.0, 0.2]
    spun = spin_axes(np.repeat(axes[None], 4, 0), np.linspace(0, 0.08, 4))
    render_disc(camera, model, centres, spun, sun)  # compile
    start = time.perf_counter()
    for _ in range(20):
        render_disc(camera, model, centres, spun, sun, supersample=3)
    disc_ms = (time.perf_counter() - start) / 20 * 1e3
    thrower = ThrowerMotion(np.array([0, 0, 1.5]), simcore.release_velocity(release), axes, 0.1055)
    origin, dirs, angle = pixel_grid_rays(camera)
    layer = CapsuleLayer(camera, origin, dirs, angle)
    layer.render(thrower.capsules(0.0), sun)
    start = time.perf_counter()
    for k in range(20):
        layer.render(thrower.capsules(-0.2 + 0.01 * k), sun)
    capsule_ms = (time.perf_counter() - start) / 20 * 1e3
    return {"disc_sprite_ms": round(disc_ms, 2), "capsules_ms": round(capsule_ms, 2),
            "note": "ground camera 960x540, disc 1.5 m above it (largest sprite), 4 sub-frames, 3x3 samples"}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--throws", type=int, default=2)
    parser.add_argument("--full", action="store_true", help="also time the full preset (slow)")
    args = parser.parse_args()
    presets = ["tiny", "sample"] + (["full"] if args.full else [])
    result = {"presets": {name: _session(name, args.throws) for name in presets}, "kernels": _kernels(),
              "load_average": round(os.getloadavg()[0], 2), "cpus": os.cpu_count()}
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
