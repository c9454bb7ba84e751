"""Synthetic throw sessions with ground truth: the renderer behind ``trackkit sample``.

>>> from trackkit.synthetic import write_session
>>> truth = write_session("out/sample", seed=0, throws=2, preset="sample")   # doctest: +SKIP

Modules: :mod:`~trackkit.synthetic.presets` (sizes, rates, bitrates), :mod:`~.scene` (sky,
trees, grass, cones), :mod:`~.rig` (the study's four cameras), :mod:`~.thrower` (body, pull,
follow-through), :mod:`~.disc` (mesh, appearance, pose, sprite), :mod:`~.raster` (numba
kernels), :mod:`~.render` (frames and camera effects), :mod:`~.throws` (random throws),
:mod:`~.session` (the session writer). The folder format is documented in ``docs/session.md``.
"""

from trackkit.synthetic.presets import PRESETS, CameraMode, RenderPreset, get_preset
from trackkit.synthetic.session import CAMERA_ROLES, SessionTruth, ThrowTruth, write_session

__all__ = ["write_session", "SessionTruth", "ThrowTruth", "PRESETS", "CameraMode", "RenderPreset", "get_preset",
           "CAMERA_ROLES"]
