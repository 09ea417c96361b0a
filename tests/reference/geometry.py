"""Planar kinematics and tendon path geometry of the reference, from the exported JSON only.

Joint coordinates theta = (MCP, PIP, DIP) [rad], positive = flexion = rotation about -z. Segment k
(proximal, middle, distal) has absolute rotation phi_k = -(theta_1 + ... + theta_k) and its frame origin
at its proximal joint centre; the metacarpal frame is the world frame.

A tendon path is a list of elements (point or sheave). Between consecutive elements the rope follows
the common tangent whose contact points lie at ``s * R * n`` from each centre, ``n`` the right-hand
normal of the span direction and ``s`` the element's ``axis_z`` (Exudyn's CommonTangentOf2Circles,
which starts its Newton iteration on that side). On an interior sheave the rope wraps the arc from the
incoming to the outgoing contact point, measured about the sheave axis and taken in [0, 2*pi) as in
ObjectConnectorReevingSystemSprings.
"""

from __future__ import annotations

import math

import numpy as np

JOINTS = ("MCP", "PIP", "DIP")
PHALANGES = ("proximal", "middle", "distal")
SEGMENT_INDEX = {"metacarpal": 0, "proximal": 1, "middle": 2, "distal": 3}


def segment_frames(export: dict, theta) -> list[tuple[np.ndarray, float]]:
    """Origin [m] and absolute rotation [rad] of the metacarpal, proximal, middle and distal frames."""
    lengths = [export["params"]["segment"][name]["length"] for name in PHALANGES]
    return [(np.array(origin), phi) for origin, phi in _frames(lengths, theta)]


def _frames(lengths, theta) -> list[tuple[tuple[float, float], float]]:
    """:func:`segment_frames` on floats: ((x, y), phi) of the four frames."""
    frames = [((0.0, 0.0), 0.0)]
    x = y = phi = 0.0
    for k in range(3):
        phi -= float(theta[k])
        frames.append(((x, y), phi))
        x, y = x + lengths[k] * math.cos(phi), y + lengths[k] * math.sin(phi)
    return frames


def _world(frame, local) -> tuple[float, float]:
    (ox, oy), phi = frame
    c, s = math.cos(phi), math.sin(phi)
    return ox + (c * local[0] - s * local[1]), oy + (s * local[0] + c * local[1])


def _tangent(a, ra: float, sa: float, b, rb: float, sb: float):
    """Contact points on circles (a, ra) and (b, rb) of the common tangent with the contact offsets
    ``s*r*n`` (n = right-hand normal of the direction a -> b)."""
    if ra == 0.0 and rb == 0.0:
        return a, b
    cx, cy = b[0] - a[0], b[1] - a[1]
    dist = math.hypot(cx, cy)
    delta = sa * ra - sb * rb
    if dist == 0.0 or abs(delta) >= dist:
        raise ValueError(f"no common tangent: centres {a} and {b}, radii {ra} and {rb}")
    beta = math.atan2(cy, cx) + math.asin(delta / dist)
    nx, ny = math.sin(beta), -math.cos(beta)
    return (a[0] + sa * ra * nx, a[1] + sa * ra * ny), (b[0] + sb * rb * nx, b[1] + sb * rb * ny)


class TendonPath:
    """One tendon's path elements from the export, ready for :meth:`geometry` (the integrator evaluates it
    at every right-hand side)."""

    def __init__(self, export: dict, tendon: str):
        self.lengths = tuple(float(export["params"]["segment"][name]["length"]) for name in PHALANGES)
        self.elements = tuple(
            (
                SEGMENT_INDEX[e["segment"]],
                tuple(float(v) for v in e["position"]),
                float(e["radius"]),
                float(e["axis_z"]),
            )
            for e in export["tendon_paths"][tendon]
        )

    def geometry(self, theta) -> tuple[float, np.ndarray]:
        """See :func:`path_geometry`."""
        frames = _frames(self.lengths, theta)
        elements = self.elements
        centres = [_world(frames[seg], pos) for seg, pos, _, _ in elements]
        length = 0.0
        grad = [0.0, 0.0, 0.0]
        incoming = (0.0, 0.0)  # contact point of the previous span on the current element
        for i in range(len(elements) - 1):
            seg_a, _, ra, sa = elements[i]
            seg_b, _, rb, sb = elements[i + 1]
            pa, pb = _tangent(centres[i], ra, sa, centres[i + 1], rb, sb)
            if i > 0 and ra > 0.0:
                c = centres[i]
                ux, uy = (incoming[0] - c[0]) / ra, (incoming[1] - c[1]) / ra
                vx, vy = (pa[0] - c[0]) / ra, (pa[1] - c[1]) / ra
                phi = math.atan2(sa * (ux * vy - uy * vx), ux * vx + uy * vy)
                if phi < 0.0:
                    phi += 2.0 * math.pi
                length += ra * phi
            span_x, span_y = pb[0] - pa[0], pb[1] - pa[1]
            span_length = math.hypot(span_x, span_y)
            length += span_length
            if span_length > 0.0:
                dx, dy = span_x / span_length, span_y / span_length
                # d(direction . point)/d(theta_j) of a point fixed to segment k, for the joints j < k: flexing
                # joint j moves the point by -z x (point - O_j) per radian (O_j, the joint centre, is the
                # origin of segment j + 1), whose component along the direction is direction x (point - O_j)
                for point, seg, sign in ((pb, seg_b, 1.0), (pa, seg_a, -1.0)):
                    for j in range(seg):
                        ox, oy = frames[j + 1][0]
                        grad[j] += sign * (dx * (point[1] - oy) - dy * (point[0] - ox))
            incoming = pb
        return length, np.array(grad)


def path_geometry(export: dict, tendon: str, theta) -> tuple[float, np.ndarray]:
    """Length L [m] of ``tendon``'s path at joint angles ``theta`` [rad] and its gradient dL/dtheta [m/rad].

    The gradient projects the motion of the contact points, taken as points fixed to their segments,
    onto the spans. Sliding of a contact point along its sheave changes the span and the arc by equal
    and opposite amounts, so this is the exact gradient of L including the arcs; Exudyn computes its
    dL/dt the same way (span directions times the contact points' material velocities) and adds no
    separate arc rate. tests/test_reference.py checks both claims."""
    return TendonPath(export, tendon).geometry(theta)


def moment_arm(export: dict, tendon: str, theta) -> np.ndarray:
    """-dL/dtheta [m] of ``tendon`` at each joint (0 at a joint it does not cross)."""
    return -path_geometry(export, tendon, theta)[1]
