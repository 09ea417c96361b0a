"""The rope force law and the moment-arm rope element (``simulation.rope_model = "moment_arm"``).

With the pulleys present each joint the tendon crosses carries a joint-concentric sheave whose radius is
the moment arm (:mod:`exufinger.model.routing`). While every sheave wraps, the tendon's path length is then the
linear function of the joint angles

    L(theta) = L(theta0) - sum_j r_j * (theta_j - theta0_j)        [m]

exactly: the spans on one segment keep their length, a span that crosses a joint turns about the joint
centre, and only the arc on the sheave changes. The moment-arm element applies Exudyn's reeving-system force
law (:func:`rope_force`) to that length, as one ``ObjectGenericODE2`` over the three phalanx rotations
(copied onto one-coordinate nodes, see :mod:`exufinger.model.symbolic`; with ``simulation.chain = "tree"``
the kinematic tree's three joint coordinates) and the drive coordinates.
It gives the reeving system's trajectories (tests/test_rope_model.py) at a fraction of its cost: the
reeving system computes its tangents by a Newton iteration at every evaluation and has no analytic Jacobian.

Where a sheave stops wrapping the formula no longer holds; the routing monitor
(:class:`exufinger.model.routing.RoutingMonitor`), which checks the posture with the reeving geometry at every
sample (every communication step in the FMU), ends the run there with the same fault as for the reeving
model. A routing without a sheave at every crossed joint (pulleys removed, the bowstringing experiments)
has no such formula: :func:`rope_model_problems` refuses it.

A dorsal tendon (an extensor) is always a moment-arm rope, whatever ``simulation.rope_model`` says for the
palmar ones: its length grows by its moment arm times the flexion of each joint it crosses (the simplified
extensor mechanism of docs/MODEL.md).
"""

from __future__ import annotations

import math
from typing import Any, Sequence

import exudyn as exu

from exufinger.model.kinematics import flexion, tree_flexion
from exufinger.model.routing import has_linear_length, palmar_tendons, tendon_path
from exufinger.params import Params, Rope

esym = exu.symbolic


def rope_force(rope: Rope, length: Any, length_t: Any, rest: Any, rest_t: Any) -> Any:
    """Rope force [N] (positive = tension) of Exudyn's ``ObjectConnectorReevingSystemSprings``:
    F_lin = (L - L0) EA/L0 + (dL/dt - dL0/dt) DA/L0, and a slack rope (F_lin <= 0) regularised to
    F_reg tanh(F_lin/F_reg). ``length`` L and ``rest`` L0 [m], their rates [m/s]. Works on floats and on
    ``exudyn.symbolic.Real``."""
    f = (length - rest) * rope.axial_stiffness / rest + (length_t - rest_t) * rope.axial_damping / rest
    reg = rope.regularization_force
    if isinstance(f, esym.Real):
        return esym.IfThenElse(f > 0.0, f, reg * esym.tanh(f / reg))
    return f if f > 0.0 else reg * math.tanh(f / reg)


def rope_model_problems(params: Params) -> list[str]:
    """Why ``simulation.rope_model`` cannot be used with this routing (empty list: it can)."""
    if params.simulation.rope_model != "moment_arm":
        return []
    linear = _linear_palmar(params)
    refused = [t for t in palmar_tendons(params) if t not in linear]
    if not refused:
        return []
    removed = [s for s, present in params.routing.pulleys.items() if not present]
    return [
        f"simulation.rope_model = 'moment_arm': the {' and '.join(refused)} path does not cross every joint "
        f"over that joint's sheave (pulleys removed on: {', '.join(removed)}), so its length is not linear "
        f"in the joint angles; use simulation.rope_model = 'reeving' (or 'auto': reeving only where needed)"
    ]


def moment_arm_tendons(params: Params) -> tuple[str, ...]:
    """The tendons whose ropes are moment-arm ropes: every one with ``simulation.rope_model = 'moment_arm'``;
    with 'auto' the dorsal ones and every palmar one whose path length is linear in the joint angles (a sheave
    at every crossed joint); with 'reeving' the dorsal ones."""
    model = params.simulation.rope_model
    if model == "moment_arm":
        return params.tendons
    linear = set(_linear_palmar(params)) if model == "auto" else set()
    return tuple(t for t in params.tendons if params.tendon[t].side == "dorsal" or t in linear)


def _linear_palmar(params: Params) -> list[str]:
    return [t for t in palmar_tendons(params) if has_linear_length(tendon_path(params, t), params.tendon[t].crossed())]


class MomentArmRopes:
    """Ropes as generalized forces on the phalanx rotations and the drive coordinates."""

    def __init__(
        self,
        params: Params,
        reference_phi: Sequence[float],
        theta0: Any,
        initial_length: dict[str, float],
        tendons: Sequence[str] | None = None,
        tree: bool = False,
    ) -> None:
        """``reference_phi``: reference rotations [rad] of the (proximal, middle, distal) phalanges, to which
        the rotation coordinates add their displacement (absolute rotations, or with ``tree`` the kinematic
        tree's joint coordinates: rotations relative to the proximal segment); ``theta0``: initial joint
        angles (MCP, PIP, DIP) [rad]; ``initial_length``: each tendon's path length at ``theta0`` [m];
        ``tendons``: the ropes it carries (default :func:`moment_arm_tendons`)."""
        self.tree = tree
        self._flexion = tree_flexion if tree else flexion
        """Joint flexion angles (or rates) from the rotation coordinates (or rates)."""
        self.tendons = tuple(tendons) if tendons is not None else moment_arm_tendons(params)
        self.rope = params.rope
        self.reference_phi = tuple(float(p) for p in reference_phi)
        self.theta0 = tuple(float(a) for a in theta0)
        self.arms = {t: params.tendon[t].flexion_arms() for t in self.tendons}
        """Path shortening per radian of flexion [m] of each tendon at (MCP, PIP, DIP): the moment arm,
        negative for a dorsal tendon, 0 where it does not cross."""
        self.initial_length = {t: float(initial_length[t]) for t in self.tendons}
        self.reference_length = {t: self.initial_length[t] + params.tendon[t].slack for t in self.tendons}
        """Rest length [m] at zero shortening: L0 = reference_length - s."""

    def length(self, tendon: str, theta: Any) -> Any:
        """Path length [m] at joint angles ``theta`` (MCP, PIP, DIP) [rad]."""
        r, th0 = self.arms[tendon], self.theta0
        return self.initial_length[tendon] - (
            r[0] * (theta[0] - th0[0]) + r[1] * (theta[1] - th0[1]) + r[2] * (theta[2] - th0[2])
        )

    def length_rate(self, tendon: str, omega: Any) -> Any:
        """Path length rate [m/s] at joint rates ``omega`` [rad/s]."""
        r = self.arms[tendon]
        return -(r[0] * omega[0] + r[1] * omega[1] + r[2] * omega[2])

    def tension(self, tendon: str, theta: Any, omega: Any, s: Any, s_t: Any) -> Any:
        """Rope force [N] at joint angles/rates and drive coordinate ``s`` [m] (shortening) and its rate [m/s]."""
        return rope_force(
            self.rope,
            self.length(tendon, theta),
            self.length_rate(tendon, omega),
            self.reference_length[tendon] - s,
            -s_t,
        )

    def generalized_forces(self, q: Sequence[Any], q_t: Sequence[Any]) -> list:
        """Generalized forces on the coordinates (proximal, middle, distal rotation displacement [rad], then
        the drive coordinate [m] of each of :attr:`tendons`): -F dL/dq on the rotations [N m], -F on the drive
        coordinates [N]."""
        ref = self.reference_phi
        tree, flex = self.tree, self._flexion
        theta = flex([ref[0] + q[0], ref[1] + q[1], ref[2] + q[2]])
        omega = flex(q_t)
        out: list = [0.0] * (3 + len(self.tendons))
        for k, tendon in enumerate(self.tendons):
            f = self.tension(tendon, theta, omega, q[3 + k], q_t[3 + k])
            r = self.arms[tendon]
            if tree:
                # dL/dq_j = r_j from theta_j = -q_j and dL/dtheta_j = -r_j; a joint the tendon does not cross
                # adds no term (a shorter symbolic expression)
                for j in range(3):
                    if r[j] != 0.0:
                        out[j] = out[j] - f * r[j]
            else:
                # dL/dphi from theta = flexion(phi) = (-phi0, phi0 - phi1, phi1 - phi2) and dL/dtheta_j = -r_j
                out[0] = out[0] + f * (r[1] - r[0])
                out[1] = out[1] + f * (r[2] - r[1])
                out[2] = out[2] - f * r[2]
            out[3 + k] = -f
        return out

    def bind(self, mbs: exu.MainSystem, generic_ode2: int, symbolic: bool) -> None:
        """Set :meth:`generalized_forces` as the force function of ``generic_ode2`` (an ObjectGenericODE2 over
        the three rotation nodes and the drive nodes of :attr:`tendons`): recorded as an exudyn.symbolic
        function with ``symbolic``, else as a Python user function."""

        def rope_forces(mbs, t, itemNumber, q, q_t):
            return self.generalized_forces(q, q_t)

        if symbolic:
            from exufinger.model.symbolic import bind

            bind(mbs, generic_ode2, "ObjectGenericODE2", "forceUserFunction", rope_forces, 3 + len(self.tendons))
        else:
            mbs.SetObjectParameter(generic_ode2, "forceUserFunction", rope_forces)
