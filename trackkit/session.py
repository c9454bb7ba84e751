"""Loading a session folder: ``session.toml`` (beyond the calibration keys), throws, wind, disc.

The calibration keys (``[board]``, ``[cameras.<name>]`` calibration entries, ``[[ground_control]]``)
belong to :mod:`calibration.session` (docs/calibration.md); this module reads the rest and finds the
throws (docs/session.md, docs/process.md):

```toml
[session]   name = "session01"                         # optional; the folder name otherwise
[thrower]   handedness = "right"  style = "backhand"  release_height = 1.5   # m
[disc]      name = "dd2"  mass = 0.175                 # kg; library name, alias or YAML path
[wind]      speed = 4.8  direction_deg = 0.0  profile = "log"  reference_height = 1.5
            speed_unc = 1.0  direction_unc_deg = 2.0   # optional Monte Carlo half-widths
[cameras.back]  role = "back"  video = "back.mp4"  fps = 240.0   # video file inside a throw folder
[[throws]]  id = "01"  folder = "throws/01"  disc = "dd2"          # optional; else throws/*/ folders
            # per throw, optional: mass, release_height, wind = {speed, direction_deg}
```

A throw folder holds the videos named by ``[cameras.<name>].video`` (default ``<name>.mp4``),
optionally ``tracker.txt`` (a Tracker export of the measured path, used when there is no drone
video) and, for synthetic sessions, ``truth/``.
"""

from __future__ import annotations

import logging
import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

from calibration.session import SESSION_FILE, key_error, read_session_document
from simcore import DEFAULT_MASS, DEFAULT_RELEASE_HEIGHT, Disc, Wind, load_disc

logger = logging.getLogger(__name__)

__all__ = ["CameraEntry", "Session", "Throw", "load_session", "select_throws", "SESSION_FILE", "TRACKER_FILE"]

TRACKER_FILE = "tracker.txt"
ROLES = ("back", "side", "ground", "drone")


@dataclass(frozen=True)
class CameraEntry:
    """A camera of the session as far as the pipeline needs it.

    Attributes
    ----------
    name : str
        Table name in ``[cameras.<name>]`` (also the camera's name in cameras.toml).
    role : str
        back, side, ground or drone.
    video : str
        File name of its video inside each throw folder.
    fps : float
        Nominal frame rate (0 if not given); the videos' own timestamps are what is used.
    height : float or None
        Drone height above the ground, m (drone only).
    """

    name: str
    role: str
    video: str
    fps: float = 0.0
    height: float | None = None


@dataclass(frozen=True)
class Throw:
    """One throw of a session.

    Attributes
    ----------
    id : str
        Throw id (``"01"``), used in file names of the outputs.
    folder : pathlib.Path
    videos : dict of str to pathlib.Path
        Role -> video file, for the videos that exist.
    missing : dict of str to str
        Role -> why there is no video.
    tracker : pathlib.Path or None
        A Tracker export of the measured path (``tracker.txt``), if present.
    disc : str
        Disc name or file (the session's unless the throw says otherwise).
    mass : float
        kg.
    release_height : float
        m.
    wind : simcore.Wind
    wind_unc : (float, float)
        Half-widths for the Monte Carlo: speed m/s, direction rad.
    truth : pathlib.Path or None
        ``truth/`` folder of a synthetic throw.
    """

    id: str
    folder: Path
    videos: Mapping[str, Path]
    missing: Mapping[str, str]
    tracker: Path | None
    disc: str
    mass: float
    release_height: float
    wind: Wind
    wind_unc: tuple[float, float]
    truth: Path | None = None

    def input_files(self) -> list[Path]:
        """Every file whose content the throw's results depend on (videos, tracker export)."""
        files = [self.videos[r] for r in sorted(self.videos)]
        if self.tracker is not None:
            files.append(self.tracker)
        return files

    def load_disc(self) -> Disc:
        """The simcore disc record with this throw's mass."""
        return load_disc(self.disc, mass=self.mass)


@dataclass(frozen=True)
class Session:
    """A session folder (``session.toml`` + throws).

    Attributes
    ----------
    folder : pathlib.Path
    name : str
    handedness, style : str
    release_height : float
        m, default release height of the throws.
    disc : str
    mass : float
        kg.
    disc_colour : tuple of int or None
        RGB 0-255, when the session says.
    wind : simcore.Wind
    cameras : dict of str to CameraEntry
        By name.
    throws : tuple of Throw
    synthetic : bool
        Written by ``trackkit sample`` (truth available).
    document : dict
        The parsed session.toml.
    """

    folder: Path
    name: str
    handedness: str
    style: str
    release_height: float
    disc: str
    mass: float
    disc_colour: tuple[int, int, int] | None
    wind: Wind
    cameras: Mapping[str, CameraEntry]
    throws: tuple[Throw, ...]
    synthetic: bool = False
    document: Mapping[str, Any] = field(default_factory=dict, repr=False)

    @property
    def toml(self) -> Path:
        return self.folder / SESSION_FILE

    @property
    def cameras_toml(self) -> Path:
        """Where ``trackkit calibrate`` writes the cameras (``calibration/cameras.toml``)."""
        return self.folder / "calibration" / "cameras.toml"

    def camera_for_role(self, role: str) -> CameraEntry | None:
        for entry in self.cameras.values():
            if entry.role == role:
                return entry
        return None

    def throw(self, throw_id: str) -> Throw:
        for throw in self.throws:
            if throw.id == throw_id:
                return throw
        raise ValueError(f"{self.toml}: no throw {throw_id!r} (throws: {', '.join(t.id for t in self.throws)})")


def _number(path: Path, key: str, value: Any, *, positive: bool = False, minimum: float | None = None) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise key_error(path, key, f"expected a number, got {value!r}")
    if positive and value <= 0:
        raise key_error(path, key, f"expected a positive number, got {value!r}")
    if minimum is not None and value < minimum:
        raise key_error(path, key, f"expected a number >= {minimum}, got {value!r}")
    return float(value)


def _table(path: Path, document: Mapping[str, Any], key: str) -> Mapping[str, Any]:
    value = document.get(key, {})
    if not isinstance(value, Mapping):
        raise key_error(path, key, f"expected a table [{key}], got {type(value).__name__}")
    return value


def _wind(path: Path, key: str, table: Mapping[str, Any], base: Wind | None = None,
          base_unc: tuple[float, float] = (1.0, math.radians(2.0))) -> tuple[Wind, tuple[float, float]]:
    speed = _number(path, f"{key}.speed", table["speed"], minimum=0.0) if "speed" in table else (base.speed if base else 0.0)
    if "direction_deg" in table:
        direction = math.radians(_number(path, f"{key}.direction_deg", table["direction_deg"]))
    elif "direction" in table:
        raise key_error(path, f"{key}.direction", "give the direction in degrees as direction_deg")
    else:
        direction = base.direction if base else 0.0
    profile = table.get("profile", base.profile if base else "log")
    if profile not in ("log", "uniform"):
        raise key_error(path, f"{key}.profile", f"expected 'log' or 'uniform', got {profile!r}")
    kwargs = {}
    if "reference_height" in table:
        kwargs["reference_height"] = _number(path, f"{key}.reference_height", table["reference_height"], positive=True)
    elif base is not None:
        kwargs["reference_height"] = base.reference_height
    try:
        wind = Wind(speed=speed, direction=direction, profile=profile, **kwargs)
    except (TypeError, ValueError) as exc:
        raise key_error(path, key, str(exc)) from exc
    unc = (
        _number(path, f"{key}.speed_unc", table["speed_unc"], minimum=0.0) if "speed_unc" in table else base_unc[0],
        math.radians(_number(path, f"{key}.direction_unc_deg", table["direction_unc_deg"], minimum=0.0))
        if "direction_unc_deg" in table else base_unc[1],
    )
    return wind, unc


def _cameras(path: Path, document: Mapping[str, Any]) -> dict[str, CameraEntry]:
    table = _table(path, document, "cameras")
    cameras = {}
    for name, entry in table.items():
        key = f"cameras.{name}"
        if not isinstance(entry, Mapping):
            raise key_error(path, key, "expected a table")
        role = entry.get("role", name if name in ROLES else None)
        if role not in ROLES:
            raise key_error(path, f"{key}.role", f"expected one of {ROLES}, got {role!r}")
        video = entry.get("video", f"{name}.mp4")
        if not isinstance(video, str) or not video or Path(video).is_absolute() or ".." in Path(video).parts:
            raise key_error(path, f"{key}.video", f"expected a file name inside the throw folder, got {video!r}")
        fps = _number(path, f"{key}.fps", entry["fps"], positive=True) if "fps" in entry else 0.0
        height = _number(path, f"{key}.height", entry["height"], positive=True) if "height" in entry else None
        cameras[name] = CameraEntry(name=name, role=role, video=video, fps=fps, height=height)
    return cameras


def _throw_entries(path: Path, folder: Path, document: Mapping[str, Any]) -> list[dict]:
    entries = document.get("throws")
    if entries is None:
        root = folder / "throws"
        if not root.is_dir():
            raise ValueError(f"{path}: no [[throws]] entries and no throws/ folder in {folder}")
        found = sorted(p for p in root.iterdir() if p.is_dir() and not p.name.startswith("."))
        if not found:
            raise ValueError(f"{root}: no throw folders")
        return [{"id": p.name, "folder": str(p.relative_to(folder))} for p in found]
    if not isinstance(entries, list):
        raise key_error(path, "throws", "expected an array of tables [[throws]] with id and folder")
    out = []
    seen = set()
    for i, entry in enumerate(entries):
        key = f"throws[{i}]"
        if not isinstance(entry, Mapping) or "id" not in entry:
            raise key_error(path, key, f"expected a table with id (and folder), got {entry!r}")
        throw_id = str(entry["id"])
        if not throw_id or "/" in throw_id or throw_id in seen:
            raise key_error(path, f"{key}.id", f"expected a unique id without '/', got {throw_id!r}")
        seen.add(throw_id)
        out.append({**entry, "id": throw_id, "folder": str(entry.get("folder", f"throws/{throw_id}")), "_key": key})
    return out


def load_session(folder: str | Path) -> Session:
    """Read ``FOLDER/session.toml`` and find the throws.

    Parameters
    ----------
    folder : str or os.PathLike
        The session folder.

    Returns
    -------
    Session

    Raises
    ------
    ValueError
        Missing folder or session.toml, invalid TOML, a key of the wrong type (the message names
        the file and key), an unknown disc, no throws.
    """
    folder = Path(folder)
    if not folder.is_dir():
        raise ValueError(f"{folder}: session folder not found")
    path = folder / SESSION_FILE
    document = read_session_document(path)
    session_table = _table(path, document, "session")
    thrower = _table(path, document, "thrower")
    disc_table = _table(path, document, "disc")
    handedness = thrower.get("handedness", "right")
    if handedness not in ("right", "left"):
        raise key_error(path, "thrower.handedness", f"expected 'right' or 'left', got {handedness!r}")
    style = thrower.get("style", "backhand")
    if style not in ("backhand", "forehand"):
        raise key_error(path, "thrower.style", f"expected 'backhand' or 'forehand', got {style!r}")
    release_height = (_number(path, "thrower.release_height", thrower["release_height"], positive=True)
                      if "release_height" in thrower else DEFAULT_RELEASE_HEIGHT)
    disc = disc_table.get("name", disc_table.get("model", "dd2"))
    if not isinstance(disc, str) or not disc:
        raise key_error(path, "disc.name", f"expected a disc name or YAML file, got {disc!r}")
    mass = _number(path, "disc.mass", disc_table["mass"], positive=True) if "mass" in disc_table else DEFAULT_MASS
    colour = None
    if "color" in disc_table:
        value = disc_table["color"]
        if not (isinstance(value, list) and len(value) == 3 and all(isinstance(c, int) for c in value)):
            raise key_error(path, "disc.color", f"expected [r, g, b] integers 0-255, got {value!r}")
        colour = tuple(int(c) for c in value)
    wind, wind_unc = _wind(path, "wind", _table(path, document, "wind"))
    cameras = _cameras(path, document)
    if not cameras:
        cameras = {role: CameraEntry(role, role, f"{role}.mp4") for role in ROLES}
    throws = []
    for entry in _throw_entries(path, folder, document):
        key = entry.get("_key", f"throws/{entry['id']}")
        throw_folder = folder / entry["folder"]
        if not throw_folder.is_dir():
            raise key_error(path, f"{key}.folder", f"throw folder {throw_folder} not found")
        videos, missing = {}, {}
        for entry_cam in cameras.values():
            video = throw_folder / entry_cam.video
            if video.is_file():
                videos[entry_cam.role] = video
            else:
                missing[entry_cam.role] = f"no {entry_cam.video} in {throw_folder}"
        throw_disc = entry.get("disc", disc)
        if not isinstance(throw_disc, str) or not throw_disc:
            raise key_error(path, f"{key}.disc", f"expected a disc name, got {throw_disc!r}")
        throw_mass = _number(path, f"{key}.mass", entry["mass"], positive=True) if "mass" in entry else mass
        throw_height = (_number(path, f"{key}.release_height", entry["release_height"], positive=True)
                        if "release_height" in entry else release_height)
        throw_wind, throw_unc = wind, wind_unc
        if "wind" in entry:
            if not isinstance(entry["wind"], Mapping):
                raise key_error(path, f"{key}.wind", "expected a table {speed = ..., direction_deg = ...}")
            throw_wind, throw_unc = _wind(path, f"{key}.wind", entry["wind"], wind, wind_unc)
        tracker = throw_folder / TRACKER_FILE
        truth = throw_folder / "truth"
        throws.append(Throw(
            id=entry["id"], folder=throw_folder, videos=videos, missing=missing,
            tracker=tracker if tracker.is_file() else None, disc=throw_disc, mass=throw_mass,
            release_height=throw_height, wind=throw_wind, wind_unc=throw_unc,
            truth=truth if truth.is_dir() else None))
    for throw in throws:  # the disc names are checked once, up front, with the key that names them
        try:
            throw.load_disc()
        except (ValueError, FileNotFoundError, OSError) as exc:
            raise key_error(path, "disc.name", f"throw {throw.id}: {exc}") from exc
    return Session(
        folder=folder, name=str(session_table.get("name", folder.name)), handedness=handedness, style=style,
        release_height=release_height, disc=disc, mass=mass, disc_colour=colour, wind=wind, cameras=cameras,
        throws=tuple(throws), synthetic=bool(session_table.get("synthetic", False)), document=document)


def select_throws(session: Session, wanted: list[str] | None) -> list[Throw]:
    """The throws named in ``wanted`` (``["1", "03"]`` match ``01`` and ``03``), all if None.

    Raises
    ------
    ValueError
        A wanted id matches no throw (the message lists the session's throws).
    """
    if not wanted:
        return list(session.throws)
    out = []
    for item in wanted:
        item = str(item).strip()
        match = [t for t in session.throws if t.id == item]
        if not match and re.fullmatch(r"\d+", item):
            match = [t for t in session.throws if re.fullmatch(r"\d+", t.id) and int(t.id) == int(item)]
        if not match:
            raise ValueError(f"--throws: no throw {item!r} in {session.toml} (throws: {', '.join(t.id for t in session.throws)})")
        for throw in match:
            if throw not in out:
                out.append(throw)
    return out
