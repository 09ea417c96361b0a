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
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .params import JOINTS, SEGMENTS, TENDON_INSERTION, TENDON_JOINTS, Params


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
    """The ordered path of ``tendon`` ('FDS' or 'FDP') from anchor to insertion."""
    t = params.tendon.get(tendon)
    r = params.routing
    arms = t.moment_arm
    crossed = TENDON_JOINTS[tendon]
    seg_len = {s: params.segment.phalanx(s).length for s in SEGMENTS[1:]}
    c, g = r.clearance, r.guide_offset

    def present(segment: str) -> bool:
        return bool(r.pulleys[segment])

    path = [PathElement("metacarpal", (-r.anchor_distance, -(arms["MCP"] + c)), 0.0, "anchor")]
    for i, joint in enumerate(crossed):
        before, after = SEGMENTS[i], SEGMENTS[i + 1]
        depth = -(arms[joint] + c)
        # guide on the segment proximal of the joint, measured back from the joint centre
        x_before = -g if before == "metacarpal" else seg_len[before] - g
        if present(before):
            path.append(PathElement(before, (x_before, depth), 0.0, "guide"))
        owner = r.sheave_segment[joint]
        if present(owner):
            # the joint centre in the owner's frame: its origin, or the far end of the proximal phalanx
            centre = (0.0, 0.0) if owner in (after, "metacarpal") else (seg_len[owner], 0.0)
            path.append(PathElement(owner, centre, arms[joint], "sheave", joint=joint))
        if present(after):
            path.append(PathElement(after, (g, depth), 0.0, "guide"))
    ins_seg = TENDON_INSERTION[tendon]
    last_joint = crossed[-1]
    path.append(PathElement(ins_seg, (t.insertion_x, -(arms[last_joint] + c)), 0.0, "insertion"))
    return path


def path_problems(params: Params) -> list[str]:
    """Geometric problems of the paths (a guide inside its sheave circle, a guide beyond the insertion)."""
    problems = []
    for tendon in TENDON_JOINTS:
        t = params.tendon.get(tendon)
        ins_seg = TENDON_INSERTION[tendon]
        if t.insertion_x < params.routing.guide_offset:
            problems.append(f"tendon.{tendon}.insertion_x = {t.insertion_x!r}: must not be proximal of the "
                            f"guide at routing.guide_offset = {params.routing.guide_offset!r} m on the {ins_seg} segment")
    for s in SEGMENTS[1:]:
        if params.segment.phalanx(s).length <= 2 * params.routing.guide_offset:
            problems.append(f"segment.{s}.length = {params.segment.phalanx(s).length!r}: must exceed "
                            f"2 * routing.guide_offset = {2 * params.routing.guide_offset!r} m")
    return problems


# ----------------------------------------------------------------------------------------------
# planar kinematics shared by the model build, drawings and reports (no Exudyn)

def segment_poses(params: Params, angles_rad) -> dict[str, tuple[np.ndarray, float]]:
    """World origin [m] and absolute rotation [rad, about +z] of each segment frame for joint flexion
    angles ``(MCP, PIP, DIP)`` [rad]."""
    poses = {"metacarpal": (np.zeros(2), 0.0)}
    origin = np.zeros(2)
    phi = 0.0
    for i, seg in enumerate(SEGMENTS[1:]):
        phi -= float(angles_rad[i])
        poses[seg] = (origin.copy(), phi)
        origin = origin + params.segment.phalanx(seg).length * np.array([math.cos(phi), math.sin(phi)])
    return poses


def to_world(pose: tuple[np.ndarray, float], local) -> np.ndarray:
    origin, phi = pose
    c, s = math.cos(phi), math.sin(phi)
    return origin + np.array([c * local[0] - s * local[1], s * local[0] + c * local[1]])


def fingertip(params: Params, angles_rad) -> np.ndarray:
    """Fingertip (distal segment's end on its axis) in world coordinates [m]."""
    poses = segment_poses(params, angles_rad)
    return to_world(poses["distal"], (params.segment.distal.length, 0.0))


def joint_centres(params: Params, angles_rad) -> np.ndarray:
    """World positions [m] of MCP, PIP, DIP and the tip, shape (4, 2)."""
    poses = segment_poses(params, angles_rad)
    pts = [poses[s][0] for s in SEGMENTS[1:]]
    pts.append(to_world(poses["distal"], (params.segment.distal.length, 0.0)))
    return np.array(pts)


def path_to_dict(el: PathElement) -> dict:
    return {"segment": el.segment, "position": list(el.position), "radius": el.radius, "kind": el.kind,
            "joint": el.joint, "axis_z": el.axis_z}


__all__ = ["PathElement", "tendon_path", "path_problems", "segment_poses", "to_world", "fingertip",
           "joint_centres", "JOINTS"]
