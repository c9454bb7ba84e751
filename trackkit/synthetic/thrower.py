"""Thrower kinematics: the body, the pull that carries the disc into its release, the follow-through.

The thrower is a set of capsules (sphere-swept segments: torso, head, limbs) posed at any time
``t`` (s, field time, 0 = release). Before release the throwing hand holds the disc at its rim
and carries it along a pull whose end point, velocity and attitude are exactly those of the
release; after release the arm follows through around the body and the disc flies on its own.

The pull (``-T <= t <= 0``, ``s = (t + T) / T``)::

    c(t) = p1 + v1_hat * v1 T / (k + 1) * (s**(k + 1) - 1) + L0 * (1 - 3 s**2 + 2 s**3)

starts at rest at the reach-back point ``p1 - D v1_hat + L0`` (``D = v1 T / (k + 1)``) and ends at
the release point ``p1`` with velocity ``v1`` (the Hermite term has zero slope at both ends), its
speed growing like ``s**k``: the late "hit" of a real pull. Before the pull the hand moves the
disc from a carry position in front of the chest to the reach-back point (minimum jerk).

Frames: field frame throughout (x downrange, y left, z up, m). ``s_hand = +1`` for a right-handed
thrower, ``-1`` for a left-handed one; the "throwing side" is to the thrower's right for
``s_hand = +1``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["ThrowerBody", "ThrowerMotion", "HANDEDNESS", "STYLES"]

HANDEDNESS = ("right", "left")
STYLES = ("backhand", "forehand")

_SHIRTS = np.array([[200, 40, 40], [40, 70, 160], [235, 235, 235], [30, 30, 35], [60, 140, 80],
                    [230, 180, 40], [120, 60, 150]], dtype=float)
_PANTS = np.array([[40, 45, 60], [30, 30, 30], [90, 80, 70], [170, 160, 140]], dtype=float)
_HAIR = np.array([[60, 45, 35], [25, 22, 20], [150, 110, 60], [110, 110, 105]], dtype=float)
_SKIN = np.array([[224, 172, 140], [198, 134, 96], [141, 85, 60], [236, 192, 165]], dtype=float)


def _unit(v: np.ndarray) -> np.ndarray:
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return v / np.where(n > 1e-12, n, 1.0)


def _rot_z(v: np.ndarray, angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([c * v[0] - s * v[1], s * v[0] + c * v[1], v[2]])


def _smoothstep(x):
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3 - 2 * x)


def _minimum_jerk(x):
    x = np.clip(x, 0.0, 1.0)
    return x ** 3 * (10 - 15 * x + 6 * x * x)


def _two_link(root: np.ndarray, end: np.ndarray, upper: float, lower: float, pole: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Middle joint of a two-segment limb reaching from ``root`` to ``end``.

    Returns the joint (3,) and the end actually reached (3,): ``end`` itself unless it is out of
    reach, in which case the limb is straight toward it.
    """
    along = end - root
    d = float(np.linalg.norm(along))
    reach = upper + lower
    a = along / d if d > 1e-9 else np.array([0.0, 0.0, -1.0])
    d_eff = min(max(d, abs(upper - lower) + 1e-3), reach * 0.9999)
    x = (d_eff ** 2 + upper ** 2 - lower ** 2) / (2 * d_eff)
    h = math.sqrt(max(upper ** 2 - x ** 2, 0.0))
    bend = pole - (pole @ a) * a
    if np.linalg.norm(bend) < 1e-9:
        bend = np.cross(a, [0.0, 0.0, 1.0])
    bend = _unit(bend)
    joint = root + x * a + h * bend
    reached = root + d_eff * a if d > reach * 0.9999 else end
    return joint, reached


@dataclass(frozen=True)
class ThrowerBody:
    """Body dimensions (m) and colours (0-255) of a thrower.

    Attributes
    ----------
    height : float
        Standing height, m; every segment scales with it.
    shirt, pants, skin, shoes, hair : tuple of 3 float
        Colours.
    """

    height: float = 1.80
    shirt: tuple[float, float, float] = (40.0, 70.0, 160.0)
    pants: tuple[float, float, float] = (40.0, 45.0, 60.0)
    skin: tuple[float, float, float] = (224.0, 172.0, 140.0)
    shoes: tuple[float, float, float] = (230.0, 230.0, 230.0)
    hair: tuple[float, float, float] = (60.0, 45.0, 35.0)

    @classmethod
    def random(cls, rng: np.random.Generator) -> "ThrowerBody":
        """A thrower of random height (1.68-1.92 m) and clothing."""
        return cls(
            height=float(rng.uniform(1.68, 1.92)),
            shirt=tuple(_SHIRTS[rng.integers(len(_SHIRTS))]),
            pants=tuple(_PANTS[rng.integers(len(_PANTS))]),
            skin=tuple(_SKIN[rng.integers(len(_SKIN))]),
            hair=tuple(_HAIR[rng.integers(len(_HAIR))]),
        )

    @property
    def upper_arm(self) -> float:
        return 0.186 * self.height

    @property
    def forearm(self) -> float:
        # forearm plus the hand up to the grip
        return 0.205 * self.height

    @property
    def shoulder_height(self) -> float:
        return 0.818 * self.height


@dataclass(frozen=True, eq=False)
class ThrowerMotion:
    """A thrower's motion for one throw.

    Parameters
    ----------
    release_point : array_like, shape (3,)
        Disc centre at release, field m.
    release_velocity : array_like, shape (3,)
        Disc velocity at release, field m/s.
    disc_axes : array_like, shape (3, 3)
        Disc body axes at release (rows, field frame; row 2 = top normal), as from
        ``simcore.frames.body_axes(simcore.release_attitude(release))``.
    disc_radius : float
        m.
    handedness : {"right", "left"}
    style : {"backhand", "forehand"}
    body : ThrowerBody
    pull_time : float
        Duration ``T`` of the pull, s (0.3-0.4 s).
    carry_time : float
        Duration of the move from the carry position to the reach-back, s.
    """

    release_point: np.ndarray
    release_velocity: np.ndarray
    disc_axes: np.ndarray
    disc_radius: float
    handedness: str = "right"
    style: str = "backhand"
    body: ThrowerBody = ThrowerBody()
    pull_time: float = 0.34
    carry_time: float = 0.5

    def __post_init__(self) -> None:
        if self.handedness not in HANDEDNESS:
            raise ValueError(f"handedness: expected one of {HANDEDNESS}, got {self.handedness!r}")
        if self.style not in STYLES:
            raise ValueError(f"style: expected one of {STYLES}, got {self.style!r}")
        if not 0.15 <= self.pull_time <= 1.0:
            raise ValueError(f"pull_time: expected 0.15-1.0 s, got {self.pull_time!r}")
        p1 = np.asarray(self.release_point, dtype=float).reshape(3)
        v1 = np.asarray(self.release_velocity, dtype=float).reshape(3)
        axes = np.asarray(self.disc_axes, dtype=float).reshape(3, 3)
        object.__setattr__(self, "release_point", p1)
        object.__setattr__(self, "release_velocity", v1)
        object.__setattr__(self, "disc_axes", axes)
        speed = float(np.linalg.norm(v1))
        if speed <= 0:
            raise ValueError("release_velocity: must be non-zero")
        heading = math.atan2(v1[1], v1[0])
        forward = np.array([math.cos(heading), math.sin(heading), 0.0])
        left = np.array([-math.sin(heading), math.cos(heading), 0.0])
        hand = 1.0 if self.handedness == "right" else -1.0
        throwing_side = -hand * left  # the thrower's right for a right-handed thrower
        backhand = self.style == "backhand"
        k = 4.0 if backhand else 5.5
        distance = speed * self.pull_time / (k + 1)
        v_hat = v1 / speed
        # the reach-back lies behind the release, toward the body (backhand) or away (forehand)
        lateral = (0.30 if backhand else 0.18) * throwing_side - 0.12 * np.array([0, 0, 1.0])
        # grip at the rim, trailing the disc along its motion
        in_plane = v_hat - (v_hat @ axes[2]) * axes[2]
        grip_dir = _unit(in_plane) if np.linalg.norm(in_plane) > 1e-6 else axes[0]
        grip_offset = -(self.disc_radius - 0.012) * grip_dir
        h = self.body.height
        # the body root (pelvis) at release, beside the release point
        if backhand:
            root = p1 + (0.34 + 0.04 * (h - 1.8)) * throwing_side - 0.22 * forward
        else:
            root = p1 - 0.42 * throwing_side - 0.12 * forward
        root = np.array([root[0], root[1], 0.53 * h])
        chest = (-throwing_side if backhand else forward)
        feet_axis = forward
        stance = 0.42 * h / 1.8
        feet = np.array([root + 0.55 * stance * feet_axis - 0.11 * chest,
                         root - 0.45 * stance * feet_axis + 0.09 * chest])
        feet[:, 2] = 0.05
        object.__setattr__(self, "_k", k)
        object.__setattr__(self, "_distance", distance)
        object.__setattr__(self, "_v_hat", v_hat)
        object.__setattr__(self, "_lateral", lateral)
        object.__setattr__(self, "_grip_offset", grip_offset)
        object.__setattr__(self, "_forward", forward)
        object.__setattr__(self, "_side", throwing_side)
        object.__setattr__(self, "_hand", hand)
        object.__setattr__(self, "_root", root)
        object.__setattr__(self, "_chest", chest)
        object.__setattr__(self, "_feet", feet)
        object.__setattr__(self, "_carry", root + np.array([0, 0, 0.72 * h - root[2]]) + 0.32 * chest
                           + 0.12 * forward + grip_offset * 0.0)

    # ------------------------------------------------------------------ disc before release
    @property
    def pull_start(self) -> float:
        """Field time the pull starts, s (negative)."""
        return -self.pull_time

    @property
    def motion_start(self) -> float:
        """Field time the disc starts to move (carry -> reach-back), s."""
        return -self.pull_time - self.carry_time

    @property
    def reach_back_point(self) -> np.ndarray:
        """Disc centre at the start of the pull, (3,) field m."""
        return self.release_point - self._distance * self._v_hat + self._lateral

    def disc_centre(self, t) -> np.ndarray:
        """Disc centre while held (``t <= 0``), shape (N, 3), field m."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        T = self.pull_time
        s = np.clip((t + T) / T, 0.0, 1.0)[:, None]
        speed = float(np.linalg.norm(self.release_velocity))
        along = speed * T / (self._k + 1) * (s ** (self._k + 1) - 1.0)
        blend = 1 - 3 * s ** 2 + 2 * s ** 3
        pull = self.release_point + self._v_hat * along + self._lateral * blend
        carry = self._carry + np.array([0.0, 0.0, 0.0])
        reach = self.reach_back_point
        w = _minimum_jerk((t - self.motion_start) / self.carry_time)[:, None]
        early = carry + (reach - carry) * w
        return np.where((t < self.pull_start)[:, None], early, pull)

    def disc_velocity(self, t) -> np.ndarray:
        """Disc velocity while held, shape (N, 3), field m/s (central differences)."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        dt = 1e-5
        return (self.disc_centre(np.minimum(t + dt, 0.0)) - self.disc_centre(t - dt)) / (
            np.minimum(t + dt, 0.0) - (t - dt))[:, None]

    # ------------------------------------------------------------------ body pose
    def _twist(self, t: float) -> float:
        backhand = self.style == "backhand"
        back = math.radians(55.0 if backhand else -35.0) * self._hand
        follow = math.radians(-45.0 if backhand else 40.0) * self._hand
        if t < self.motion_start:
            return back * 0.3
        if t < self.pull_start:
            return back * (0.3 + 0.7 * float(_minimum_jerk((t - self.motion_start) / self.carry_time)))
        if t < 0.0:
            return back * (1.0 - float(_smoothstep((t + self.pull_time) / self.pull_time)))
        return follow * (1.0 - math.exp(-t / 0.12))

    def _root_at(self, t: float) -> np.ndarray:
        # the x-step: the pelvis travels ~0.5 m along the throw around release
        return self._root + 0.25 * math.tanh(t / 0.25) * self._forward

    def hand(self, t: float) -> np.ndarray:
        """Grip point of the throwing hand at time ``t`` (s), shape (3,), field m."""
        if t <= 0.0:
            return self.disc_centre(t)[0] + self._grip_offset
        shoulder0 = self._shoulders(0.0)[0]
        hand0 = self.release_point + self._grip_offset
        arm = hand0 - shoulder0
        sweep = (-1.0 if self.style == "backhand" else 1.0) * self._hand
        angle = sweep * math.radians(150.0) * (1.0 - math.exp(-t / 0.09))
        drop = 0.35 * (1.0 - math.exp(-t / 0.15))
        return self._shoulders(t)[0] + _rot_z(arm, angle) + np.array([0.0, 0.0, -drop])

    def _shoulders(self, t: float) -> np.ndarray:
        twist = self._twist(t)
        line = _rot_z(self._forward if self.style == "backhand" else self._side, twist)
        top = self._root_at(t).copy()
        top[2] = self.body.shoulder_height
        half = 0.19 * self.body.height / 1.8
        return np.array([top + half * line, top - half * line])

    def capsules(self, t: float) -> np.ndarray:
        """The thrower's capsules at time ``t``.

        Parameters
        ----------
        t : float
            Field time, s (0 = release).

        Returns
        -------
        ndarray, shape (M, 10)
            Rows ``(ax, ay, az, bx, by, bz, radius, r, g, b)``: segment end points (field m),
            radius (m) and colour (0-255), as :data:`trackkit.synthetic.raster.CAPSULE_FIELDS`.
        """
        b = self.body
        h = b.height
        scale = h / 1.8
        shirt, pants, skin, shoes = b.shirt, b.pants, b.skin, b.shoes
        root = self._root_at(t)
        throw_sh, other_sh = self._shoulders(t)
        hand = self.hand(t)
        up = np.array([0.0, 0.0, 1.0])
        pole = -up * 0.7 + 0.5 * (self._side if self.style == "backhand" else -self._forward)
        # the shoulder follows a hand out of reach (the body leans into the pull)
        reach = b.upper_arm + b.forearm
        gap = hand - throw_sh
        dist = float(np.linalg.norm(gap))
        if dist > reach * 0.98:
            throw_sh = hand - gap / dist * reach * 0.98
        elbow, hand = _two_link(throw_sh, hand, b.upper_arm, b.forearm, pole)
        # the other arm swings opposite, hanging from its shoulder
        twist = self._twist(t)
        away = _rot_z(-self._forward if self.style == "backhand" else -self._side, twist)
        other_hand = other_sh + 0.5 * h * _unit(0.75 * away - 0.65 * up + 0.15 * self._chest)
        other_elbow, other_hand = _two_link(other_sh, other_hand, b.upper_arm, b.forearm, -up + 0.3 * self._chest)
        neck = (throw_sh + other_sh) / 2
        chest_top = neck - np.array([0, 0, 0.06 * scale])
        pelvis = root
        head = neck + np.array([0, 0, 0.15 * scale]) + 0.02 * self._chest
        hips = np.array([pelvis + 0.09 * scale * self._forward, pelvis - 0.09 * scale * self._forward])
        hips[:, 2] -= 0.04 * scale
        legs = []
        for hip, foot in zip(hips, self._feet):
            knee, reached = _two_link(hip, foot + np.array([0, 0, 0.03]), 0.245 * h, 0.25 * h, self._forward * 0.8 + 0.2 * self._chest)
            legs.append((hip, knee, reached))
        rows = [
            (pelvis + np.array([0, 0, 0.02]), chest_top, 0.15 * scale, shirt),
            (pelvis - np.array([0, 0, 0.04 * scale]), pelvis + np.array([0, 0, 0.02]), 0.14 * scale, pants),
            (throw_sh, other_sh, 0.075 * scale, shirt),
            (neck, head - np.array([0, 0, 0.05 * scale]), 0.05 * scale, skin),
            (head, head + np.array([0, 0, 0.03 * scale]), 0.1 * scale, skin),
            (head + np.array([0, 0, 0.045 * scale]) - 0.03 * scale * self._chest,
             head + np.array([0, 0, 0.06 * scale]) - 0.035 * scale * self._chest, 0.085 * scale, b.hair),
            (throw_sh, elbow, 0.048 * scale, shirt),
            (elbow, hand, 0.038 * scale, skin),
            (hand, hand, 0.042 * scale, skin),
            (other_sh, other_elbow, 0.048 * scale, shirt),
            (other_elbow, other_hand, 0.038 * scale, skin),
        ]
        for hip, knee, foot in legs:
            rows.append((hip, knee, 0.075 * scale, pants))
            rows.append((knee, foot, 0.055 * scale, pants))
            toe = foot + 0.16 * scale * self._forward - np.array([0, 0, 0.04])
            rows.append((foot - np.array([0, 0, 0.04]), toe, 0.045 * scale, shoes))
        out = np.empty((len(rows), 10))
        for i, (a, bb, r, colour) in enumerate(rows):
            out[i, :3] = a
            out[i, 3:6] = bb
            out[i, 6] = r
            out[i, 7:] = colour
        return out
