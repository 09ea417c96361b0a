"""Planar forward kinematics of the finger, the one chain every other module uses (no Exudyn).

Segment frames: origin at the proximal joint centre, x along the bone toward the tip, y dorsal; the
metacarpal frame is the world frame with its origin at the MCP centre. Flexion is a rotation about -z,
so the absolute rotation of a phalanx is minus the sum of the flexion angles proximal to it. Lengths in
m, angles in rad.
"""

from __future__ import annotations

import math
from typing import Any, Sequence

import numpy as np

from exufinger.params import SEGMENTS, Params


def flexion(phi: Sequence) -> list:
    """Joint flexion angles (MCP, PIP, DIP) [rad] from the absolute rotations of the (proximal, middle,
    distal) phalanges [rad, about +z]; rates from rates alike. Floats or ``exudyn.symbolic.Real``."""
    return [-phi[0], phi[0] - phi[1], phi[1] - phi[2]]


def tree_flexion(rotation: Sequence) -> list:
    """Joint flexion angles (MCP, PIP, DIP) [rad] from the rotations of the (proximal, middle, distal)
    phalanges relative to their proximal segments [rad, about +z], the joint coordinates of a kinematic tree;
    rates from rates alike. Floats or ``exudyn.symbolic.Real``."""
    return [-rotation[0], -rotation[1], -rotation[2]]


def chain(params: Params, angles_rad) -> list[tuple[float, float, float]]:
    """Origin x, y [m] and absolute rotation [rad, about +z] of the proximal, middle and distal phalanx
    frames, then the fingertip (the distal segment's end on its axis) with the distal rotation, for joint
    flexion angles ``(MCP, PIP, DIP)`` [rad]."""
    x = y = phi = 0.0
    out = []
    for i, seg in enumerate(SEGMENTS[1:]):
        phi -= float(angles_rad[i])
        out.append((x, y, phi))
        length = params.segment.phalanx(seg).length
        x, y = x + length * math.cos(phi), y + length * math.sin(phi)
    out.append((x, y, phi))
    return out


def segment_poses(params: Params, angles_rad) -> dict[str, tuple[np.ndarray, float]]:
    """World origin [m] and absolute rotation [rad, about +z] of each segment frame for joint flexion
    angles ``(MCP, PIP, DIP)`` [rad]."""
    poses: dict[str, tuple[np.ndarray, float]] = {"metacarpal": (np.zeros(2), 0.0)}
    for seg, (x, y, phi) in zip(SEGMENTS[1:], chain(params, angles_rad)):
        poses[seg] = (np.array([x, y]), phi)
    return poses


def to_world(pose: tuple[Any, float], local) -> np.ndarray:
    """A point given in a segment frame (``local`` [m]) in world coordinates [m]; ``pose`` as of
    :func:`segment_poses`."""
    origin, phi = pose
    c, s = math.cos(phi), math.sin(phi)
    return origin + np.array([c * local[0] - s * local[1], s * local[0] + c * local[1]])


def world_points(params: Params, angles_rad, points: Sequence[Any]) -> list[tuple[float, float]]:
    """World coordinates [m] of path points (anything with ``segment`` and ``position`` [m] in that
    segment's frame, e.g. :class:`exufinger.model.routing.PathElement`) at joint angles ``angles_rad``."""
    poses = segment_poses(params, angles_rad)
    out = []
    for el in points:
        (ox, oy), phi = poses[el.segment]
        c, s = math.cos(phi), math.sin(phi)
        x, y = el.position
        out.append((ox + c * x - s * y, oy + s * x + c * y))
    return out


def fingertip_xy(params: Params, angles_rad) -> tuple[float, float]:
    """The fingertip in world coordinates [m], as two floats (for per-step outputs)."""
    x, y, _ = chain(params, angles_rad)[-1]
    return x, y


def fingertip(params: Params, angles_rad) -> np.ndarray:
    """The fingertip in world coordinates [m]."""
    return np.array(fingertip_xy(params, angles_rad))


def joint_centres(params: Params, angles_rad) -> np.ndarray:
    """World positions [m] of MCP, PIP, DIP and the tip, shape (4, 2)."""
    return np.array([(x, y) for x, y, _ in chain(params, angles_rad)])
