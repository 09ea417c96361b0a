"""Tendon paths: the ordered list of points and sheaves each rope passes, derived from the parameters.

Frames (docs/MODEL.md): every segment has its origin at its proximal joint centre, x along the bone
toward the tip, y dorsal, z = x cross y. The metacarpal frame is the world frame, origin at the MCP
centre. Flexion is a rotation about -z, so the palmar side (where the flexors run) is -y.

A path element is a point (radius 0) or a sheave: a circle of ``radius`` around ``position`` that the
rope wraps. Every joint the tendon crosses gets a sheave concentric with the joint whose radius is the
moment arm, so that, while the sheave is present, the path length changes by exactly
``-moment_arm * d(theta)`` (a constant moment arm, the paper's "joint radius"). Guides slightly palmar
of the sheave circle, on both sides of the joint, keep the wrap angle away from Exudyn's 2*pi jump for
a margin of hyperextension. Removing a segment's pulleys removes its guides and the sheaves it
carries; the rope then spans straight between the remaining elements and bowstrings.

A dorsal tendon (an extensor, ``tendon.<name>.side = "dorsal"``) has the mirror-image path on the dorsal
side (+y). It is always a moment-arm rope (exufinger.model.ropes): its path serves the drawings and its
length at the zero posture (:func:`straight_length`); the reeving geometry and the routing monitor are for
the palmar tendons.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Mapping, Sequence

from exufinger.model.kinematics import world_points
from exufinger.params import JOINTS, SEGMENTS, Params, to_dict


@dataclass(frozen=True)
class PathElement:
    """One element of a tendon path."""

    segment: str
    """Segment carrying it (one of ``SEGMENTS``)."""
    position: tuple[float, float]
    """Point or sheave centre in the segment frame [m]."""
    radius: float
    """Sheave radius [m]; 0 for a point."""
    kind: str
    """'anchor' (proximal end, where the rope is shortened), 'guide', 'sheave' or 'insertion'."""
    joint: str | None = None
    """For a sheave: the joint it is concentric with."""
    axis_z: float = 1.0
    """Sheave axis z component in the segment frame (Exudyn ``sheavesAxes``); +1 wraps the palmar side
    the way that gives a constant flexion moment arm (see module docstring)."""


def tendon_path(params: Params, tendon: str) -> list[PathElement]:
    """The ordered path of the tendon named ``tendon`` from anchor to insertion."""
    t = params.tendon[tendon]
    r = params.routing
    arms = t.moment_arm
    crossed = t.crossed()
    side = t.sign()  # +1 palmar: the path lies at -y
    seg_len = {s: params.segment.phalanx(s).length for s in SEGMENTS[1:]}
    c, g = r.clearance, r.guide_offset

    def present(segment: str) -> bool:
        return bool(r.pulleys[segment])

    path = [PathElement("metacarpal", (-r.anchor_distance, -side * (arms["MCP"] + c)), 0.0, "anchor")]
    for i, joint in enumerate(crossed):
        before, after = SEGMENTS[i], SEGMENTS[i + 1]
        depth = -side * (arms[joint] + c)
        # guide on the segment proximal of the joint, measured back from the joint centre
        x_before = -g if before == "metacarpal" else seg_len[before] - g
        if present(before):
            path.append(PathElement(before, (x_before, depth), 0.0, "guide"))
        owner = r.sheave_segment[joint]
        if present(owner):
            # the joint centre in the owner's frame: its origin, or the far end of the proximal phalanx
            centre = (0.0, 0.0) if owner in (after, "metacarpal") else (seg_len[owner], 0.0)
            path.append(PathElement(owner, centre, arms[joint], "sheave", joint=joint, axis_z=side))
        if present(after):
            path.append(PathElement(after, (g, depth), 0.0, "guide"))
    depth = -side * (arms[crossed[-1]] + c)
    path.append(PathElement(t.insertion(), (t.insertion_x, depth), 0.0, "insertion"))
    return path


def straight_length(params: Params, tendon: str) -> float:
    """Length [m] of the tendon's path with every joint at 0 deg, through its points (sheaves excluded): the
    length at the zero posture of a dorsal tendon's moment-arm rope."""
    points = [el for el in tendon_path(params, tendon) if el.radius == 0.0]
    pts = world_points(params, (0.0, 0.0, 0.0), points)
    return sum(math.dist(pts[i], pts[i + 1]) for i in range(len(pts) - 1))


def palmar_tendons(params: Params) -> tuple[str, ...]:
    """The palmar tendons (the ones with reeving geometry), in order."""
    return tuple(t for t in params.tendons if params.tendon[t].side == "palmar")


def path_problems(params: Params) -> list[str]:
    """Geometric problems of the paths (a guide inside its sheave circle, a guide beyond the insertion)."""
    problems = []
    for tendon, t in params.tendon.items():
        ins_seg = t.insertion()
        if t.insertion_x < params.routing.guide_offset:
            problems.append(
                f"tendon.{tendon}.insertion_x = {t.insertion_x!r}: must not be proximal of the "
                f"guide at routing.guide_offset = {params.routing.guide_offset!r} m on the {ins_seg} segment"
            )
    for s in SEGMENTS[1:]:
        if params.segment.phalanx(s).length <= 2 * params.routing.guide_offset:
            problems.append(
                f"segment.{s}.length = {params.segment.phalanx(s).length!r}: must exceed "
                f"2 * routing.guide_offset = {2 * params.routing.guide_offset!r} m"
            )
    return problems


def path_to_dict(el: PathElement) -> dict:
    return {
        "segment": el.segment,
        "position": list(el.position),
        "radius": el.radius,
        "kind": el.kind,
        "joint": el.joint,
        "axis_z": el.axis_z,
    }


# ----------------------------------------------------------------------------------------------
# reeving geometry as Exudyn computes it (pure; no matplotlib, no Exudyn), and the routing-range monitor

WRAP_RANGE = (math.pi / 2, 2 * math.pi - math.radians(2.0))
"""Wrap angles [rad] of a joint sheave inside which a posture is valid. Exudyn measures each arc in
[0, 2*pi): at 2*pi (hyperextension beyond the guides' margin) the rope length jumps by 2*pi*r. The
wrap falls by one degree per degree of flexion from about 335 deg at 0 deg (default routing), so a wrap
below pi/2 means the arc has already wrapped around (or an impossible flexion of about 240 deg)."""


class PathGeometryError(ValueError):
    """The reeving system cannot be evaluated at this posture; ``where`` names the tendon (and joint)."""

    def __init__(self, message: str, where: str):
        super().__init__(message)
        self.where = where


@dataclass(frozen=True)
class Reeving:
    """A tendon's rope as Exudyn's reeving system computes it at one posture."""

    length: float
    """Path length [m]: tangent spans plus arcs."""
    wraps: dict[str, float]
    """Wrap angle [rad, in [0, 2*pi)] on each joint sheave of the path, by joint name."""


def _describe(el: PathElement) -> str:
    if el.kind == "sheave":
        return f"{el.joint} sheave"
    return f"{el.kind} on the {el.segment} segment"


def _posture(angles) -> str:
    return "(" + ", ".join(f"{j} {math.degrees(a):.1f}" for j, a in zip(JOINTS, angles)) + " deg)"


def _arc(n_in: tuple[float, float], n_out: tuple[float, float], axis_z: float) -> float:
    """Wrap angle [rad, in [0, 2*pi)] of a sheave between the normals of its incoming and outgoing
    tangents, measured about its axis (Exudyn's rule)."""
    ang = axis_z * math.atan2(n_in[0] * n_out[1] - n_in[1] * n_out[0], n_in[0] * n_out[0] + n_in[1] * n_out[1])
    return ang % (2 * math.pi)


def tangent_normal(p0, r0: float, p1, r1: float) -> tuple[float, float] | None:
    """Left normal of the common tangent running from circle (``p0``, ``r0``) to circle (``p1``, ``r1``),
    each circle on the rope's left for a positive (signed) radius; None if one lies inside the other."""
    dx, dy = p1[0] - p0[0], p1[1] - p0[1]
    d = math.hypot(dx, dy)
    if d <= abs(r1 - r0):
        return None
    a = (r1 - r0) / d
    b = math.sqrt(1.0 - a * a)
    ux, uy = dx / d, dy / d
    return a * ux - b * uy, a * uy + b * ux


def reeving(params: Params, tendon: str, angles, path: Sequence[PathElement] | None = None) -> Reeving:
    """Length and sheave wrap angles of ``tendon`` at joint angles ``angles`` (MCP, PIP, DIP) [rad], by
    Exudyn's rule: common tangents with each sheave on the left of the rope for axis +z (right for -z),
    arcs measured about the axis in [0, 2*pi). Raises :class:`PathGeometryError` where it is undefined."""
    path = list(path) if path is not None else tendon_path(params, tendon)
    pts = world_points(params, angles, path)
    signed_r = [el.axis_z * el.radius for el in path]
    normals: list[tuple[float, float] | None] = []
    length = 0.0
    for i in range(len(path) - 1):
        if pts[i] == pts[i + 1] and signed_r[i] == signed_r[i + 1] == 0.0:
            normals.append(None)  # two coincident points: an empty span
            continue
        n = tangent_normal(pts[i], signed_r[i], pts[i + 1], signed_r[i + 1])
        if n is None:
            raise PathGeometryError(
                f"tendon {tendon}: the {_describe(path[i])} and the {_describe(path[i + 1])} "
                f"overlap at the posture {_posture(angles)}",
                where=tendon,
            )
        normals.append(n)
        length += math.sqrt(math.dist(pts[i], pts[i + 1]) ** 2 - (signed_r[i + 1] - signed_r[i]) ** 2)
    wraps: dict[str, float] = {}
    for i, el in enumerate(path):
        if el.radius == 0.0:
            continue
        n_in, n_out = normals[i - 1], normals[i]  # a sheave is never first or last, nor next to an empty span
        assert n_in is not None and n_out is not None and el.joint is not None
        ang = _arc(n_in, n_out, el.axis_z)
        wraps[el.joint] = ang
        length += el.radius * ang
    return Reeving(length=length, wraps=wraps)


def _local_sheaves(path: Sequence[PathElement]) -> list[int] | None:
    """Indices of the sheaves of ``path`` if every span that crosses a joint ends at a sheave whose
    neighbours lie on the two segments of its joint (its wrap then depends on that joint's angle
    alone), else None."""
    sheaves = []
    for i in range(len(path) - 1):
        a, b = path[i], path[i + 1]
        if a.segment == b.segment:
            continue
        if not ((a.radius > 0 and _is_local(path, i)) or (b.radius > 0 and _is_local(path, i + 1))):
            return None
    for i, el in enumerate(path):
        if el.radius > 0:
            if not _is_local(path, i):
                return None
            sheaves.append(i)
    return sheaves


def has_linear_length(path: Sequence[PathElement], crossed: Sequence[str]) -> bool:
    """True if the length of ``path`` (crossing the joints ``crossed``) is, wherever every sheave wraps,
    L(theta0) - sum_j r_j (theta_j - theta0_j): every span that crosses a joint ends at that joint's
    sheave, whose neighbours lie on the joint's two segments, and every crossed joint has its sheave.
    (Conservative: a span between the sheaves of two joints also keeps its length, but is refused.)"""
    sheaves = {el.joint for el in path if el.kind == "sheave"}
    return _local_sheaves(path) is not None and sheaves == set(crossed)


def _is_local(path: Sequence[PathElement], i: int) -> bool:
    k = JOINTS.index(path[i].joint)
    own = {SEGMENTS[k], SEGMENTS[k + 1]}
    return 0 < i < len(path) - 1 and {path[i - 1].segment, path[i].segment, path[i + 1].segment} <= own


def _sheave_wrap(params: Params, angles, path: Sequence[PathElement], i: int) -> float | None:
    """Wrap [rad] of the sheave ``path[i]`` (the rule of :func:`reeving`), None where undefined."""
    pts = world_points(params, angles, path[i - 1 : i + 2])
    r = [el.axis_z * el.radius for el in path[i - 1 : i + 2]]
    n_in, n_out = tangent_normal(pts[0], r[0], pts[1], r[1]), tangent_normal(pts[1], r[1], pts[2], r[2])
    if n_in is None or n_out is None:
        return None
    return _arc(n_in, n_out, path[i].axis_z)


def _valid_interval(params: Params, path: Sequence[PathElement], i: int, angles0) -> tuple[float, float] | None:
    """The interval [rad] of the sheave's joint angle around ``angles0`` (MCP, PIP, DIP) inside which its
    wrap stays in :data:`WRAP_RANGE`: scanned in 2 degree steps up to half a turn either way, each end then
    bisected to 1e-10 rad on the valid side. None if ``angles0`` itself is outside."""
    k = JOINTS.index(path[i].joint)
    lo, hi = WRAP_RANGE

    def valid(theta: float) -> bool:
        angles = list(angles0)
        angles[k] = theta
        w = _sheave_wrap(params, angles, path, i)
        return w is not None and lo <= w <= hi

    theta0 = float(angles0[k])
    if not valid(theta0):
        return None
    ends = []
    for direction in (-1.0, 1.0):
        inside, outside = theta0, None
        for n in range(1, 91):
            theta = theta0 + direction * math.radians(2.0 * n)
            if not valid(theta):
                outside = theta
                break
            inside = theta
        if outside is not None:
            while abs(outside - inside) > 1e-10:
                mid = 0.5 * (inside + outside)
                inside, outside = (mid, outside) if valid(mid) else (inside, mid)
        ends.append(inside)
    return ends[0], ends[1]


def beyond_range(params: Params, angles, joint: str | None = None) -> str:
    """Which way the posture ``angles`` (MCP, PIP, DIP) [rad] left the routing's range at ``joint`` (None:
    the joint furthest from its initial angle): 'flexion beyond ...' if it is flexed past its initial angle,
    else 'hyperextension beyond the guide margin'."""
    initial = [math.radians(a) for a in params.initial.angles_deg()]
    if joint is None:
        joint = max(JOINTS, key=lambda j: abs(angles[JOINTS.index(j)] - initial[JOINTS.index(j)]))
    k = JOINTS.index(joint)
    if angles[k] > initial[k]:
        return f"{joint} flexion beyond the range the sheaves can wrap"
    return f"{joint} hyperextension beyond the guide margin"


_INTERVALS: dict[Any, dict[int, tuple[float, float]] | None] = {}
"""The joint-angle intervals of :class:`RoutingMonitor` by routing (paths, segment lengths, initial posture)."""


class RoutingMonitor:
    """Watches successive postures of a run for the fault of the tendon routing: a sheave wrap leaving
    :data:`WRAP_RANGE`, or jumping between two checks (the rope skipping around a sheave).

    With the usual routing each sheave's wrap depends on its own joint's angle only; the monitor then
    computes once the joint-angle interval around the initial posture inside which every wrap is valid,
    and a posture inside all intervals passes without evaluating the paths. Every other posture (and
    every posture of a routing without that property, e.g. with pulleys removed) gets the full check,
    which alone reports faults."""

    def __init__(self, params: Params, paths: Mapping[str, Sequence[PathElement]] | None = None):
        self.params = params
        self.tendons = palmar_tendons(params)
        """The tendons it watches: the palmar ones (a dorsal tendon has no sheave wrap: see the module docstring)."""
        self.paths = {t: list(paths[t]) if paths is not None else tendon_path(params, t) for t in self.tendons}
        self.last: dict[tuple[str, str], float] = {}
        self._last_angles: tuple[float, float, float] | None = None
        """Angles of the last check if it passed by the intervals (``last`` then holds no wraps)."""
        self.passed_by_intervals = False
        """True if the last check passed by the intervals (every wrap continuous and in range since the
        previous check that did so: no rope can have skipped around a sheave)."""
        self.intervals: dict[int, tuple[float, float]] | None = self._intervals()
        """Joint index -> valid angle interval [rad] (the intersection over its sheaves), or None: every
        check is a full check."""

    def _intervals(self) -> dict[int, tuple[float, float]] | None:
        # the intervals depend on the paths, the segment lengths and the initial posture only: computed
        # once per such routing (a sweep or a reproduction builds many models of one routing)
        lengths = tuple(self.params.segment.phalanx(s).length for s in SEGMENTS[1:])
        key = (tuple((t, tuple(self.paths[t])) for t in self.tendons), lengths, self.params.initial.angles_deg())
        if key not in _INTERVALS:
            if len(_INTERVALS) >= 256:
                _INTERVALS.clear()
            _INTERVALS[key] = self._scan_intervals()
        cached = _INTERVALS[key]
        return None if cached is None else dict(cached)

    def _scan_intervals(self) -> dict[int, tuple[float, float]] | None:
        angles0 = [math.radians(a) for a in self.params.initial.angles_deg()]
        out: dict[int, tuple[float, float]] = {}
        for tendon in self.tendons:
            path = self.paths[tendon]
            sheaves = _local_sheaves(path)
            if sheaves is None:
                return None
            for i in sheaves:
                interval = _valid_interval(self.params, path, i, angles0)
                if interval is None:
                    return None
                k = JOINTS.index(path[i].joint)
                lo, hi = out.get(k, (-math.inf, math.inf))
                out[k] = (max(lo, interval[0]), min(hi, interval[1]))
        return out

    def check(self, angles) -> tuple[str, str] | None:
        """None if the posture ``angles`` (MCP, PIP, DIP) [rad] is valid, else (where, what happened).
        Non-finite angles are not judged: that is a diverged solver, for the caller to report."""
        intervals = self.intervals
        if intervals is not None:
            for k, (lo, hi) in intervals.items():  # (a loop, not all(): this runs at every sample)
                if not lo <= angles[k] <= hi:
                    break
            else:
                self._last_angles = (float(angles[0]), float(angles[1]), float(angles[2]))
                if self.last:
                    self.last = {}
                self.passed_by_intervals = True
                return None
        self.passed_by_intervals = False
        if not all(math.isfinite(a) for a in angles):
            return None
        if self._last_angles is not None:
            # the last check passed by the intervals: its wraps, for the jump test
            self.last = {
                (t, j): w
                for t in self.tendons
                for j, w in reeving(self.params, t, self._last_angles, self.paths[t]).wraps.items()
            }
            self._last_angles = None
        return self._full_check(angles)

    def judge(self, angles, full: bool = False) -> tuple[str, str] | None:
        """A one-off check of the posture ``angles`` [rad] that neither uses nor changes this monitor's
        history (so no jump test): by the joint intervals where they decide it, else, or with ``full``,
        by evaluating the reeving geometry of every path. None if valid, else (where, what happened)."""
        if not full and self.intervals is not None:
            if all(lo <= angles[k] <= hi for k, (lo, hi) in self.intervals.items()):
                return None
        saved, self.last = self.last, {}
        try:
            return self._full_check(angles)
        finally:
            self.last = saved

    def _full_check(self, angles) -> tuple[str, str] | None:
        lo, hi = WRAP_RANGE
        wraps: dict[tuple[str, str], float] = {}
        for tendon in self.tendons:
            try:
                r = reeving(self.params, tendon, angles, self.paths[tendon])
            except PathGeometryError as exc:
                return exc.where, str(exc)
            for joint, w in r.wraps.items():
                prev = self.last.get((tendon, joint))
                where = f"{tendon}/{joint}"
                if prev is not None and abs(w - prev) > math.pi:
                    return where, (
                        f"tendon {tendon}: the rope skipped around its {joint} sheave (wrap "
                        f"{math.degrees(prev):.1f} -> {math.degrees(w):.1f} deg): the posture "
                        f"{_posture(angles)} left the range the tendon routing can wrap "
                        f"({beyond_range(self.params, angles, joint)})"
                    )
                if not lo <= w <= hi:
                    return where, (
                        f"tendon {tendon}: the posture {_posture(angles)} is outside the range its "
                        f"{joint} sheave can wrap (wrap {math.degrees(w):.1f} deg, valid "
                        f"{math.degrees(lo):.0f} to {math.degrees(hi):.0f} deg: "
                        f"{beyond_range(self.params, angles, joint)})"
                    )
                wraps[(tendon, joint)] = w
        self.last = wraps
        return None


__all__ = [
    "PathElement",
    "tendon_path",
    "path_problems",
    "straight_length",
    "palmar_tendons",
    "has_linear_length",
    "WRAP_RANGE",
    "PathGeometryError",
    "Reeving",
    "reeving",
    "RoutingMonitor",
    "beyond_range",
]


def resolved_export(params: Params) -> dict[str, Any]:
    """Every number the model uses, with each tendon's ordered path (schema: docs/PARAMS.md)."""
    return {
        "schema": "exufinger-params/1",
        "frames": (
            "segment frames: origin at the proximal joint centre, x along the bone to the tip, y dorsal; "
            "the metacarpal frame is the world frame with origin at the MCP centre; flexion is a "
            "rotation about -z; SI units except keys ending in _deg"
        ),
        "params": to_dict(params),
        "tendon_paths": {t: [path_to_dict(el) for el in tendon_path(params, t)] for t in params.tendons},
    }
