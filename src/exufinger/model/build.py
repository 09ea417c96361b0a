"""Model build: the only module that creates Exudyn items.

:func:`build_model` turns a :class:`~exufinger.params.Params` into a :class:`FingerModel`: an Exudyn
``SystemContainer``/``mbs`` with the planar chain, the passive-torque connectors and one
``ObjectConnectorReevingSystemSprings`` per palmar tendon and one ``ObjectGenericODE2`` for the moment-arm
ropes: every tendon's with ``simulation.rope_model = "moment_arm"``, else the dorsal ones' (see
:mod:`exufinger.model.ropes`).
:class:`exufinger.simulation.stepper.Stepper` advances it chunk by chunk with one persistent implicit solver;
the scenario runner and the FMU's co-simulation class both use it.
"""

from __future__ import annotations

import bisect
import functools
import math
from dataclasses import dataclass, field
from typing import Any, Callable, Sequence

import exudyn as exu
import exudyn.graphics as graphics
import numpy as np
from exudyn.itemInterface import (
    CoordinateConstraint,
    LoadCoordinate,
    MarkerBodyRigid,
    MarkerKinematicTreeRigid,
    MarkerNodeCoordinate,
    NodeGenericData,
    NodeGenericODE2,
    NodePointGround,
    NodeRigidBody2D,
    ObjectConnectorCoordinateSpringDamper,
    ObjectConnectorCoordinateSpringDamperExt,
    ObjectConnectorReevingSystemSprings,
    ObjectConnectorTorsionalSpringDamper,
    ObjectGenericODE2,
    ObjectGround,
    ObjectKinematicTree,
    ObjectMass1D,
    ObjectRigidBody2D,
    RevoluteJoint2D,
    VCoordinateConstraint,
    VObjectConnectorCoordinateSpringDamper,
    VObjectConnectorCoordinateSpringDamperExt,
    VObjectConnectorReevingSystemSprings,
    VObjectConnectorTorsionalSpringDamper,
    VObjectGenericODE2,
    VObjectGround,
    VObjectKinematicTree,
    VObjectMass1D,
    VObjectRigidBody2D,
    VRevoluteJoint2D,
)

from exufinger.model import passive as passive_torque
from exufinger.model.colours import BONE_RGBA, JOINT_RGBA, tendon_rgba
from exufinger.model.history import History
from exufinger.model.kinematics import flexion, segment_poses, to_world, tree_flexion
from exufinger.model.muscle import Activation, Musculotendon, recruitment
from exufinger.model.ropes import MomentArmRopes, moment_arm_tendons, rope_model_problems
from exufinger.model.routing import PathElement, path_problems, reeving, straight_length, tendon_path
from exufinger.model.symbolic import SymbolicDrive, SymbolicMuscles, SymbolicPassive
from exufinger.params import (
    DRIVE_MODES,
    JOINTS,
    MUSCLE_MODES,
    SEGMENTS,
    ParameterError,
    Params,
    as_params,
    musculotendon_start_length,
    validate,
)

REEVING_GEOMETRY: dict[str, str] = {"simulation.rope_model": "reeving", "simulation.chain": "bodies"}
"""Overrides that make every palmar tendon an Exudyn reeving system, and so the phalanges rigid bodies (a
reeving rope needs their markers): the model whose rope paths Exudyn's renderer draws and whose path lengths
the moment-arm and excursion studies measure, whatever the parameters' numerics."""

ROPE_COORDINATE_MASS = 1e-3
"""Mass [kg] of each rope's drive coordinate (held by a constraint in length drive; in force drive it is
the small inertia the commanded force accelerates)."""


class SimulationError(RuntimeError):
    """The simulation could not continue. ``time`` [s], ``where`` (joint/tendon) and ``partial`` (a Result)
    say what happened; ``partial`` may be None."""

    def __init__(self, message: str, time: float | None = None, where: str | None = None, partial=None):
        super().__init__(message)
        self.time = time
        self.where = where
        self.partial = partial


def check_drive_mode(mode: str) -> None:
    """Raise ValueError naming the known modes if ``mode`` is not one of :data:`DRIVE_MODES`."""
    if not isinstance(mode, str) or mode not in DRIVE_MODES:
        raise ParameterError([f"drive = {mode!r}: not one of {', '.join(DRIVE_MODES)}"])


@dataclass
class MuscleDrive:
    """One muscle on its rope's drive coordinate s [m] (the proximal end's shortening): musculotendon length
    ``length0 - s`` [m], activation integrated ahead by :meth:`Drive.prepare`."""

    law: Musculotendon
    activation: Activation
    length0: float
    """Musculotendon length [m] at s = 0 (the initial posture)."""
    excitation: float = 0.0
    """Excitation (0..1) held over the coming interval when the drive has no schedule (the FMU's input)."""

    def force(self, t: float, s: float, s_t: float) -> float:
        """The muscle force [N] at time ``t`` [s] with the drive coordinate at ``s`` [m] moving at ``s_t``
        [m/s]."""
        return self.law.force(self.activation.at(t), self.length0 - s, -s_t)


@dataclass
class Drive:
    """Shortening of each tendon's proximal end, s(t) = s0 + v*(t - t0) [m], commanded tension [N], or the
    muscles' excitation. In length drive :func:`build_model` starts it at the tendon speeds of the parameters
    (v [m/s]). ``schedule(tendon, t)``, if set, gives the tension [N] (force drive) or the excitation
    (muscle drives) at time t (the ``drive`` tables of the parameters); otherwise ``force`` and each muscle's
    ``excitation`` hold (set by a co-simulation master). ``free``: the tendons whose proximal end the length
    drive leaves free (``tendon.<name>.length_drive = 'free'``)."""

    mode: str = "length"
    free: frozenset[str] = frozenset()
    s0: dict[str, float] = field(default_factory=dict)
    v: dict[str, float] = field(default_factory=dict)
    t0: float = 0.0
    force: dict[str, float] = field(default_factory=dict)
    muscles: dict[str, MuscleDrive] = field(default_factory=dict)
    schedule: Callable[[str, Any], Any] | None = None

    def prescribed(self, tendon: str) -> bool:
        """True if the drive prescribes ``tendon``'s shortening (length drive, not free)."""
        return self.mode == "length" and tendon not in self.free

    def shortening(self, tendon: str, t: float) -> float:
        return self.s0[tendon] + self.v[tendon] * (t - self.t0)

    def shortening_rate(self, tendon: str, t: float) -> float:
        return self.v[tendon]

    def tension(self, tendon: str, t: float) -> float:
        """Commanded tension [N] of the force drive at time ``t`` [s]."""
        return float(self.schedule(tendon, t)) if self.schedule is not None else self.force[tendon]

    def excitation(self, tendon: str, t: float) -> float:
        """Excitation (0..1) of the muscle of ``tendon`` at time ``t`` [s] (0 outside the muscle drives)."""
        if self.mode not in MUSCLE_MODES:
            return 0.0
        return float(self.schedule(tendon, t)) if self.schedule is not None else self.muscles[tendon].excitation

    def prepare(self, t0: float, t1: float) -> None:
        """Integrate each muscle's activation over the coming interval [t0, t1] [s] (muscle drives only)."""
        if self.mode not in MUSCLE_MODES:
            return
        schedule = self.schedule
        for tn, muscle in self.muscles.items():
            if muscle.activation.t != t0:  # (the solver's time moved otherwise) start the interval where it is
                a = muscle.activation.at(t0)
                muscle.activation.restore([t0, a, t0, a])
            if schedule is not None:
                times = muscle.activation.excitation_times(t1)
                muscle.activation.advance(t1, [float(schedule(tn, t)) for t in times])
            else:
                muscle.activation.advance(t1, muscle.excitation)


@dataclass
class FingerModel:
    """An assembled Exudyn finger. ``mbs`` is open for additions before :meth:`Stepper` starts.

    To attach items of your own to a segment, use :meth:`marker`, which works on either chain. Item
    numbers: ``nodes``/``bodies`` per phalanx name, ``springs`` (passive-torque connectors) and
    ``joints`` per joint name, ``ropes`` (reeving systems), ``rope_nodes`` (drive coordinates),
    ``rope_constraints`` (length drive) and ``rope_loads`` (force drive: the loads; muscle drives: the muscle
    connectors) per tendon name. With
    ``simulation.user_functions = "symbolic"`` every joint's ``springs`` entry is the one ObjectGenericODE2
    that applies all passive torques, and ``symbolic_passive``/``symbolic_drive`` hold the recorded functions.
    The moment-arm ropes (every tendon's with ``simulation.rope_model = "moment_arm"``, else the dorsal
    ones') are not in ``ropes``: ``rope_forces`` is the one ObjectGenericODE2 that applies their forces, and
    ``moment_arm_ropes`` holds its force law (both None without such a rope).
    With ``tree`` (``simulation.chain``) the phalanges are one ``ObjectKinematicTree``: every phalanx's
    ``nodes``/``bodies`` entry is its node and object, ``joints`` is empty, and the three rotation
    coordinates are the joint coordinates (each phalanx's rotation relative to its proximal segment).
    """

    params: Params
    SC: exu.SystemContainer
    mbs: exu.MainSystem
    drive: Drive
    nodes: dict[str, int]
    bodies: dict[str, int]
    joints: dict[str, int]
    springs: dict[str, int]
    ropes: dict[str, int]
    rope_nodes: dict[str, int]
    rope_constraints: dict[str, int]
    rope_loads: dict[str, int]
    paths: dict[str, list[PathElement]]
    initial_path_length: dict[str, float]
    """Path length of each tendon at t = 0 [m]."""
    reference_phi: dict[str, float]
    history: History
    segment_body: dict[str, int] = field(default_factory=dict)
    """The Exudyn object carrying each segment, by segment name: the metacarpal's ground object, each
    phalanx's rigid body (with :attr:`tree`: the tree)."""
    tree: bool = False
    """The phalanges are one kinematic tree (see the class docstring), not three rigid bodies."""
    symbolic_passive: SymbolicPassive | None = None
    symbolic_drive: SymbolicDrive | None = None
    symbolic_muscles: SymbolicMuscles | None = None
    moment_arm_ropes: MomentArmRopes | None = None
    rope_forces: int | None = None
    joint_limits: dict[str, int] = field(default_factory=dict)
    """The limit-stop connector of each joint (``joint_limits.enabled``), by joint name."""
    _rotation_indices: tuple[int, int, int] | None = field(default=None, repr=False)
    _drive_indices: dict[str, int] = field(default_factory=dict, repr=False)
    _passive_kernels: list[Any] | None = field(default=None, repr=False)

    @property
    def tendons(self) -> tuple[str, ...]:
        """The tendon names (those of :attr:`params`), in order."""
        return self.params.tendons

    @property
    def flexion_of(self) -> Callable[[Sequence[Any]], list]:
        """Joint flexion angles (MCP, PIP, DIP) from the values of the three rotation coordinates (see
        :meth:`rotation_indices`; rates from rates): exufinger.model.kinematics.flexion, or on the tree
        tree_flexion."""
        return tree_flexion if self.tree else flexion

    @property
    def reference_rotations(self) -> tuple[float, float, float]:
        """Reference values [rad, about +z] of the rotation coordinates of the proximal, middle and distal
        phalanx: their absolute rotations, or with :attr:`tree` their rotations relative to the proximal
        segment."""
        r = self.reference_phi
        return r["proximal"], r["middle"], r["distal"]

    def marker(self, segment: str, point: Sequence[float] = (0.0, 0.0)) -> int:
        """Add a rigid marker fixed to ``segment`` (one of exufinger.params.SEGMENTS) at ``point`` [m] of its
        segment frame: origin at the segment's proximal joint centre (the metacarpal's: the MCP centre), x
        along the bone toward the distal end, y dorsal (exufinger.model.kinematics). Works on either chain
        (``simulation.chain``): a MarkerBodyRigid on the phalanx's body, or a MarkerKinematicTreeRigid on the
        tree's link; a rigid marker also serves connectors that need a position marker. Returns the marker
        number; call ``mbs.Assemble()`` after adding items."""
        if segment not in SEGMENTS:
            raise ValueError(f"unknown segment {segment!r}; the segments are {', '.join(SEGMENTS)}")
        try:
            x, y = (float(c) for c in point)
        except (TypeError, ValueError):
            x = y = math.nan
        if not (math.isfinite(x) and math.isfinite(y)):
            raise ValueError(f"point = {point!r}: expected two finite numbers (x, y) [m] in the {segment} frame")
        return _segment_marker(self.mbs, self.params, self.segment_body, self.tree, segment, (x, y))

    # -- state access ------------------------------------------------------------------------
    def rotation_indices(self) -> tuple[int, int, int]:
        """ODE2 indices of the rotation coordinates of the proximal, middle and distal phalanx (see
        :attr:`reference_rotations`)."""
        if self._rotation_indices is None:
            if self.tree:
                i = self.mbs.GetNodeODE2Index(self.nodes["proximal"])
                self._rotation_indices = (i, i + 1, i + 2)
            else:
                i0, i1, i2 = (self.mbs.GetNodeODE2Index(self.nodes[s]) + 2 for s in SEGMENTS[1:])
                self._rotation_indices = (i0, i1, i2)
        return self._rotation_indices

    def coordinates(self) -> tuple[list[float], list[float]]:
        """The ODE2 coordinates and their rates now (Exudyn's Current configuration), as float lists."""
        sd = self.mbs.systemData
        return sd.GetODE2Coordinates().tolist(), sd.GetODE2Coordinates_t().tolist()

    def joint_angles(
        self, coordinates: tuple[list[float], list[float]] | None = None
    ) -> tuple[list[float], list[float]]:
        """Joint flexion angles (MCP, PIP, DIP) [rad] and their rates [rad/s] as float lists, now or from
        :meth:`coordinates` already at hand."""
        q, v = coordinates if coordinates is not None else self.coordinates()
        i0, i1, i2 = self.rotation_indices()
        r0, r1, r2 = self.reference_rotations
        angles = self.flexion_of
        return angles((r0 + q[i0], r1 + q[i1], r2 + q[i2])), angles((v[i0], v[i1], v[i2]))

    def joint_state(self) -> tuple[np.ndarray, np.ndarray]:
        """Joint flexion angles (MCP, PIP, DIP) [rad] and their rates [rad/s] now."""
        theta, omega = self.joint_angles()
        return np.array(theta), np.array(omega)

    def set_posture(self, angles_rad, t: float = 0.0, shortening: dict[str, float] | None = None) -> None:
        """Put the state (the Current and the Visualization configuration, the latter being what Exudyn's
        renderer draws) at joint angles ``angles_rad`` (MCP, PIP, DIP) [rad], time ``t`` [s] and rope-end
        shortening [m] per tendon (0 if None). For reading geometry or drawing a model that is not
        simulated further."""
        mbs = self.mbs
        q = np.array(mbs.systemData.GetODE2Coordinates(configuration=exu.ConfigurationType.Initial))
        if self.tree:
            for i, a, r in zip(self.rotation_indices(), angles_rad, self.reference_rotations):
                q[i] = -float(a) - r
        else:
            poses = segment_poses(self.params, angles_rad)
            for s in SEGMENTS[1:]:
                ref = mbs.GetNodeParameter(self.nodes[s], "referenceCoordinates")
                com = to_world(poses[s], (self.params.segment.phalanx(s).com, 0.0))
                i = mbs.GetNodeODE2Index(self.nodes[s])
                q[i : i + 3] = [com[0] - ref[0], com[1] - ref[1], poses[s][1] - ref[2]]
        for tn in self.tendons:
            q[mbs.GetNodeODE2Index(self.rope_nodes[tn])] = (shortening or {}).get(tn, 0.0)
        for config in (exu.ConfigurationType.Current, exu.ConfigurationType.Visualization):
            mbs.systemData.SetODE2Coordinates(q.tolist(), configuration=config)
            mbs.systemData.SetTime(t, configurationType=config)

    def rope_length(self, tendon: str, state: tuple[Any, Any] | None = None) -> float:
        """Current tendon path length [m]; ``state``: the :meth:`joint_state` (or :meth:`joint_angles`) if
        already at hand."""
        if tendon not in self.ropes:  # a moment-arm rope
            assert self.moment_arm_ropes is not None
            theta = (state if state is not None else self.joint_state())[0]
            return float(self.moment_arm_ropes.length(tendon, theta))
        return float(self.mbs.GetObjectOutput(self.ropes[tendon], exu.OutputVariableType.Distance))

    def rope_tension(self, tendon: str, state: tuple[Any, Any] | None = None) -> float:
        """Current rope force [N] (positive = tension; a slack rope shows at most -regularization_force);
        ``state``: the :meth:`joint_state` (or :meth:`joint_angles`) if already at hand."""
        return self.rope_tensions(state)[tendon]

    def rope_tensions(
        self, state: tuple[Any, Any] | None = None, coordinates: tuple[list[float], list[float]] | None = None
    ) -> dict[str, float]:
        """The rope force [N] of every tendon (see :meth:`rope_tension`); ``state``: the :meth:`joint_state`
        (or :meth:`joint_angles`) and ``coordinates``: the :meth:`coordinates`, if already at hand."""
        theta, omega = state if state is not None else self.joint_angles(coordinates)
        ropes = self.moment_arm_ropes
        out: dict[str, float] = {}
        if ropes is not None:
            q, v = coordinates if coordinates is not None else self.coordinates()
            for tn in ropes.tendons:
                k = self.drive_index(tn)
                out[tn] = float(ropes.tension(tn, theta, omega, q[k], v[k]))
        for tn in self.tendons:
            if tn not in out:
                out[tn] = float(self.mbs.GetObjectOutput(self.ropes[tn], exu.OutputVariableType.ForceLocal))
        return {tn: out[tn] for tn in self.tendons}

    def drive_index(self, tendon: str) -> int:
        """ODE2 index of ``tendon``'s drive coordinate."""
        index = self._drive_indices.get(tendon)
        if index is None:
            index = self._drive_indices[tendon] = self.mbs.GetNodeODE2Index(self.rope_nodes[tendon])
        return index

    def drive_coordinate(
        self, tendon: str, t: float, coordinates: tuple[list[float], list[float]] | None = None
    ) -> tuple[float, float]:
        """Shortening [m] of ``tendon``'s proximal end and its rate [m/s] at time ``t`` [s] (now): prescribed
        in length drive, the drive coordinate's state otherwise (from :meth:`coordinates`, if already at hand)."""
        if self.drive.prescribed(tendon):
            return self.drive.shortening(tendon, t), self.drive.shortening_rate(tendon, t)
        q, v = coordinates if coordinates is not None else self.coordinates()
        k = self.drive_index(tendon)
        return q[k], v[k]

    def rope_rest_length(
        self, tendon: str, t: float, coordinates: tuple[list[float], list[float]] | None = None
    ) -> float:
        """Rest length of the rope [m] at time ``t`` (prescribed in the length drive) or now (from
        :meth:`coordinates`, if already at hand)."""
        if self.drive.prescribed(tendon):
            s = self.drive.shortening(tendon, t)
        else:
            s = self.drive_coordinate(tendon, t, coordinates)[0]
        return self.initial_path_length[tendon] + self.params.tendon[tendon].slack - s

    def passive_torques(self, t: float, state: tuple[Any, Any] | None = None) -> np.ndarray:
        """Passive torque of each joint [N m] now (as the connectors compute it); ``state``: the
        :meth:`joint_state` (or :meth:`joint_angles`) if already at hand."""
        return np.array(self.passive_torque_list(t, state))

    def passive_torque_list(self, t: float, state: tuple[Any, Any] | None = None) -> list[float]:
        """:meth:`passive_torques` as a list of floats."""
        passive = self.params.passive
        if not passive.enabled:
            return [0.0, 0.0, 0.0]
        theta, omega = state if state is not None else self.joint_angles()
        delayed = self.history.delayed(t)
        kernels = self._passive_kernels
        if kernels is None:
            sign = passive.history_sign
            kernels = self._passive_kernels = [passive_torque.joint_kernel(passive.joint(j), sign) for j in JOINTS]
        angles = [float(a) for a in theta]
        args = passive_torque.static_arguments(passive, angles)
        return [
            float(kernel(args[i], angles[i], float(omega[i]), float(delayed[i]))) for i, kernel in enumerate(kernels)
        ]


@functools.lru_cache(maxsize=64)
def _bone_graphics(x0: float, x1: float, radius: float, joint: bool) -> list:
    """Exudyn graphics of a bone along local x from ``x0`` to ``x1`` [m], with a joint disc at ``x0``.
    Static graphics data: drawn only by a renderer, no cost per step. Made once per geometry (meshing the
    cylinders costs more than the rest of a build) and read only: Exudyn copies it into each body."""
    gfx = [graphics.Cylinder(pAxis=[x0, 0.0, 0.0], vAxis=[x1 - x0, 0.0, 0.0], radius=radius, color=BONE_RGBA)]
    if joint:
        gfx.append(
            graphics.Cylinder(
                pAxis=[x0, 0.0, -1.5 * radius],
                vAxis=[0.0, 0.0, 3.0 * radius],
                radius=1.4 * radius,
                color=JOINT_RGBA,
                nTiles=24,
            )
        )
    return gfx


def _rigid_marker(mbs, body: int, local) -> int:
    return mbs.AddMarker(MarkerBodyRigid(bodyNumber=body, localPosition=[local[0], local[1], 0.0]))


def _segment_marker(mbs, params: Params, segment_body: dict[str, int], tree: bool, segment: str, p) -> int:
    """A rigid marker at the segment-frame point ``p`` [m] of ``segment``: on the tree's link (whose frame is the
    segment frame), on the phalanx's body (referenced at its centre of mass) or on the metacarpal's ground."""
    if segment == "metacarpal":
        return _rigid_marker(mbs, segment_body[segment], (p[0], p[1]))
    if tree:
        link = SEGMENTS.index(segment) - 1
        return mbs.AddMarker(
            MarkerKinematicTreeRigid(
                objectNumber=segment_body[segment], linkNumber=link, localPosition=[p[0], p[1], 0.0]
            )
        )
    return _rigid_marker(mbs, segment_body[segment], (p[0] - params.segment.phalanx(segment).com, p[1]))


def build_problems(params: Params) -> list[str]:
    """Everything that keeps :func:`build_model` from building ``params``, one line each (empty: none):
    invalid values, path geometry, a rope model the routing cannot use."""
    problems = validate(as_params(params))
    return problems or path_problems(params) + rope_model_problems(params) + chain_problems(params)


def uses_tree(params: Params) -> bool:
    """True if the phalanges are one kinematic tree (``simulation.chain`` 'tree', or 'auto' where the tree can be
    used: every rope a moment-arm rope, and symbolic user functions if the passive torques are on), False for
    rigid bodies."""
    chain = params.simulation.chain
    if chain == "auto":
        return not _tree_obstacles(params)
    return chain == "tree"


def _tree_obstacles(params: Params) -> list[str]:
    out = []
    if params.simulation.user_functions != "symbolic" and params.passive.enabled:
        out.append(
            "simulation.user_functions = 'symbolic' with the passive torques on (their Python reference is a "
            "torsional connector between two bodies)"
        )
    reeving_ropes = [t for t in params.tendons if t not in moment_arm_tendons(params)]
    if reeving_ropes:
        which = f"the {reeving_ropes[0]} rope is a reeving system, which needs"
        if len(reeving_ropes) > 1:
            which = f"the {' and '.join(reeving_ropes)} ropes are reeving systems, which need"
        out.append(
            f"moment-arm ropes only ({which} the bodies' markers; simulation.rope_model = "
            f"{params.simulation.rope_model!r})"
        )
    return out


def chain_problems(params: Params) -> list[str]:
    """Why ``simulation.chain = 'tree'`` cannot be used with these parameters (empty list: it can, or another
    chain is asked for)."""
    if params.simulation.chain != "tree":
        return []
    return [
        f"simulation.chain = 'tree' needs {need}; use simulation.chain = 'bodies' (or 'auto')"
        for need in _tree_obstacles(params)
    ]


@dataclass
class _Chain:
    """The bodies of a model under construction: node and body numbers per phalanx, the body carrying each
    segment (the ground for the metacarpal) and the reference value [rad] of each phalanx's rotation
    coordinate: its absolute rotation, or with ``tree`` its rotation relative to the proximal segment (every
    phalanx then has the tree's one node and object)."""

    params: Params
    nodes: dict[str, int]
    bodies: dict[str, int]
    segment_body: dict[str, int]
    reference_phi: dict[str, float]
    tree: bool = False

    def marker(self, mbs, segment: str, p) -> int:
        """A rigid marker at the segment-frame point ``p`` [m] (see :func:`_segment_marker`)."""
        return _segment_marker(mbs, self.params, self.segment_body, self.tree, segment, p)


def build_model(params: Params, drive: str | None = None) -> FingerModel:
    """Build the Exudyn model for ``params``. ``drive``: None (default) drives the model as the parameters
    say (``drive.mode`` with its tables, the length drive at ``tendon.*.speed``); a mode of
    :data:`DRIVE_MODES` leaves the inputs to the caller (a co-simulation master): 'length' (ropes shortened
    as ``model.drive`` prescribes), 'force' (pulled with ``model.drive.force`` [N]), 'excitation' or
    'stimulation' (pulled by the muscles at each one's ``model.drive.muscles[t].excitation``)."""
    params = as_params(params)
    problems = build_problems(params)
    if problems:
        raise ParameterError(problems)
    scheduled = drive is None
    drive = params.drive.mode if drive is None else drive
    check_drive_mode(drive)

    SC = exu.SystemContainer()
    mbs = SC.AddSystem()
    theta0 = np.radians(params.initial.angles_deg())
    if uses_tree(params):
        chain = _add_tree(mbs, params, theta0)
        joints: dict[str, int] = {}
        joint_markers: dict[str, tuple[int, int]] = {}
    else:
        chain = _add_segments(mbs, params, theta0)
        joints, joint_markers = _add_joints(mbs, params, chain)
    history = History(params.passive.history_delay, theta0)
    symbolic = params.simulation.user_functions == "symbolic"
    if chain.tree:  # the ObjectGenericODE2 force functions act on the tree's three joint coordinates
        rotation_nodes = [chain.nodes["proximal"]]
    else:  # on one-coordinate copies of the phalanx rotations
        copies = bool(moment_arm_tendons(params)) or (symbolic and params.passive.enabled)
        rotation_nodes = _rotation_copies(mbs, chain.nodes) if copies else []
    sym_passive, springs = _add_passive(mbs, params, chain, joint_markers, history, rotation_nodes, theta0)

    ground_node = mbs.AddNode(NodePointGround())
    ground_coord = mbs.AddMarker(MarkerNodeCoordinate(nodeNumber=ground_node, coordinate=0))
    model_drive = _make_drive(params, drive, scheduled, theta0)
    sym_drive = SymbolicDrive(params.tendons) if symbolic else None
    sym_muscles = SymbolicMuscles(params.tendons) if symbolic and drive in MUSCLE_MODES else None
    ropes = _add_ropes(mbs, params, chain, theta0, model_drive, sym_drive, sym_muscles, ground_coord, rotation_nodes)
    limits = _add_joint_limits(mbs, params, chain, ground_coord, theta0) if params.joint_limits.enabled else {}
    mbs.Assemble()
    if ropes.reeving:
        reeving_lengths = _set_rope_reference_lengths(mbs, params, ropes.reeving)
        lengths = {**ropes.initial_length, **reeving_lengths}
        ropes.initial_length = {t: lengths[t] for t in params.tendons}

    return FingerModel(
        params=params,
        SC=SC,
        mbs=mbs,
        drive=model_drive,
        nodes=chain.nodes,
        bodies=chain.bodies,
        joints=joints,
        springs=springs,
        **ropes.model_fields(),
        reference_phi=chain.reference_phi,
        segment_body=chain.segment_body,
        tree=chain.tree,
        history=history,
        symbolic_passive=sym_passive,
        symbolic_drive=sym_drive,
        symbolic_muscles=sym_muscles,
        joint_limits=limits,
    )


def _add_passive(
    mbs, params: Params, chain: _Chain, joint_markers, history: History, rotation_nodes: list[int], theta0
) -> tuple[SymbolicPassive | None, dict[str, int]]:
    """The passive joint torques of eq. (1) if enabled: their recorded symbolic functions (or None) and the
    connector of each joint."""
    if not params.passive.enabled:
        return None, {}
    sym_passive = None
    if params.simulation.user_functions == "symbolic":
        reference = [chain.reference_phi[s] for s in SEGMENTS[1:]]
        sym_passive = SymbolicPassive(params.passive, reference, theta0, tree=chain.tree)
    return sym_passive, _add_passive_torques(mbs, params, joint_markers, history, rotation_nodes, sym_passive)


def _make_drive(params: Params, mode: str, scheduled: bool, theta0) -> Drive:
    """The drive of the ropes: the paper's constant-speed shortening in length drive (a co-simulation master
    replaces it), the parameters' tables when ``scheduled``, else inputs left to the caller."""
    tendons = params.tendons
    model_drive = Drive(
        mode=mode,
        free=frozenset(t for t in tendons if params.tendon[t].length_drive == "free"),
        s0={t: 0.0 for t in tendons},
        v={t: 0.0 for t in tendons},
        force={t: 0.0 for t in tendons},
        muscles=_muscle_drives(params, theta0),
    )
    if mode == "length":
        model_drive.v = {t: params.tendon[t].speed if model_drive.prescribed(t) else 0.0 for t in tendons}
    elif scheduled:
        model_drive.schedule = _schedule(params)
    return model_drive


@dataclass
class _Ropes:
    """The rope items :func:`_add_ropes` adds, by tendon name (see :class:`FingerModel`)."""

    paths: dict[str, list[PathElement]]
    nodes: dict[str, int] = field(default_factory=dict)
    constraints: dict[str, int] = field(default_factory=dict)
    loads: dict[str, int] = field(default_factory=dict)
    reeving: dict[str, int] = field(default_factory=dict)
    initial_length: dict[str, float] = field(default_factory=dict)
    moment_arm: MomentArmRopes | None = None
    moment_arm_forces: int | None = None

    def model_fields(self) -> dict[str, Any]:
        """These items under their :class:`FingerModel` field names."""
        return {
            "ropes": self.reeving,
            "rope_nodes": self.nodes,
            "rope_constraints": self.constraints,
            "rope_loads": self.loads,
            "paths": self.paths,
            "initial_path_length": self.initial_length,
            "moment_arm_ropes": self.moment_arm,
            "rope_forces": self.moment_arm_forces,
        }


def _add_ropes(
    mbs,
    params: Params,
    chain: _Chain,
    theta0,
    drive: Drive,
    sym_drive: SymbolicDrive | None,
    sym_muscles: SymbolicMuscles | None,
    ground_coord: int,
    rotation_nodes: list[int],
) -> _Ropes:
    """Each tendon's drive coordinate and rope: a reeving system per tendon, or one moment-arm element for
    all (``simulation.rope_model``). Reeving ropes get their initial lengths after Assemble."""
    out = _Ropes(paths={t: tendon_path(params, t) for t in params.tendons})
    arm_tendons = moment_arm_tendons(params)
    for tname in params.tendons:
        out.nodes[tname], coord, item = _add_drive_coordinate(mbs, tname, drive, sym_drive, ground_coord, sym_muscles)
        (out.constraints if drive.prescribed(tname) else out.loads)[tname] = item
        if tname not in arm_tendons:
            out.reeving[tname] = _add_reeving_rope(mbs, params, chain, tname, out.paths[tname], coord, ground_coord)
    if arm_tendons:
        out.moment_arm, out.moment_arm_forces = _add_moment_arm_ropes(
            mbs, params, chain, theta0, out.paths, rotation_nodes, out.nodes, arm_tendons
        )
        out.initial_length = dict(out.moment_arm.initial_length)
    return out


def _bone_radius(params: Params) -> dict[str, float]:
    return {s: 0.25 * params.segment.phalanx(s).diameter_proximal for s in SEGMENTS[1:]}


def _add_metacarpal(mbs, params: Params) -> int:
    """The metacarpal: the ground, drawn as its bone."""
    radius = _bone_radius(params)["proximal"]
    graphics_data = _bone_graphics(-params.segment.metacarpal.length, 0.0, radius, joint=False)
    return mbs.AddObject(ObjectGround(visualization=VObjectGround(graphicsData=graphics_data)))


def _add_tree(mbs, params: Params, theta0) -> _Chain:
    """The metacarpal (on the ground) and the phalanges as one ``ObjectKinematicTree`` at the initial posture
    ``theta0`` [rad]: three revolute joints about z, each coordinate a phalanx's rotation relative to its
    proximal segment (minus the joint's flexion), link frames the segment frames of
    exufinger.model.kinematics (origin at the proximal joint centre, x along the bone)."""
    ground = _add_metacarpal(mbs, params)
    phalanges = [params.segment.phalanx(s) for s in SEGMENTS[1:]]
    radius = _bone_radius(params)
    reference = [-float(a) for a in theta0]
    node = mbs.AddNode(
        NodeGenericODE2(
            referenceCoordinates=reference,
            initialCoordinates=[0.0, 0.0, 0.0],
            initialCoordinates_t=[0.0, 0.0, 0.0],
            numberOfODE2Coordinates=3,
        )
    )
    tree = mbs.AddObject(
        ObjectKinematicTree(
            nodeNumber=node,
            jointTypes=[exu.JointType.RevoluteZ] * 3,
            linkParents=[-1, 0, 1],
            jointTransformations=exu.Matrix3DList([np.eye(3)] * 3),
            jointOffsets=exu.Vector3DList([[0.0, 0.0, 0.0]] + [[seg.length, 0.0, 0.0] for seg in phalanges[:2]]),
            # only the inertia about z acts in the plane
            linkInertiasCOM=exu.Matrix3DList([np.eye(3) * seg.inertia for seg in phalanges]),
            linkCOMs=exu.Vector3DList([[seg.com, 0.0, 0.0] for seg in phalanges]),
            linkMasses=[seg.mass for seg in phalanges],
            gravity=[0.0, 0.0, 0.0],
            visualization=VObjectKinematicTree(
                graphicsDataList=[
                    _bone_graphics(0.0, seg.length, radius[s], joint=True) for s, seg in zip(SEGMENTS[1:], phalanges)
                ]
            ),
        )
    )
    chain = _Chain(params, {}, {}, {"metacarpal": ground}, {}, tree=True)
    for s, ref in zip(SEGMENTS[1:], reference):
        chain.nodes[s], chain.bodies[s], chain.segment_body[s] = node, tree, tree
        chain.reference_phi[s] = ref
    return chain


def _add_segments(mbs, params: Params, theta0) -> _Chain:
    """The metacarpal (on the ground) and one rigid body per phalanx at the initial posture ``theta0`` [rad]."""
    poses = segment_poses(params, theta0)
    bone_radius = _bone_radius(params)
    ground = _add_metacarpal(mbs, params)
    chain = _Chain(params, {}, {}, {"metacarpal": ground}, {})
    for s in SEGMENTS[1:]:
        seg = params.segment.phalanx(s)
        com = to_world(poses[s], (seg.com, 0.0))
        phi = poses[s][1]
        chain.nodes[s] = mbs.AddNode(NodeRigidBody2D(referenceCoordinates=[com[0], com[1], phi]))
        chain.bodies[s] = mbs.AddObject(
            ObjectRigidBody2D(
                nodeNumber=chain.nodes[s],
                mass=seg.mass,
                inertia=seg.inertia,
                visualization=VObjectRigidBody2D(
                    graphicsData=_bone_graphics(-seg.com, seg.length - seg.com, bone_radius[s], joint=True)
                ),
            )
        )
        chain.segment_body[s] = chain.bodies[s]
        chain.reference_phi[s] = phi
    return chain


def _add_joints(mbs, params: Params, chain: _Chain) -> tuple[dict[str, int], dict[str, tuple[int, int]]]:
    """A revolute joint per joint at the distal end of its proximal segment; the joints and their
    (proximal, distal) markers by joint name."""
    joints, joint_markers = {}, {}
    for i, j in enumerate(JOINTS):
        prox, dist = SEGMENTS[i], SEGMENTS[i + 1]
        centre_prox = (0.0, 0.0) if prox == "metacarpal" else (params.segment.phalanx(prox).length, 0.0)
        m0, m1 = chain.marker(mbs, prox, centre_prox), chain.marker(mbs, dist, (0.0, 0.0))
        joint_markers[j] = (m0, m1)
        joints[j] = mbs.AddObject(RevoluteJoint2D(markerNumbers=[m0, m1], visualization=VRevoluteJoint2D(show=False)))
    return joints, joint_markers


def _muscle_drives(params: Params, theta0) -> dict[str, MuscleDrive]:
    """Each tendon's muscle (``params.muscle``; a tendon without one has none), its musculotendon length at
    the initial posture ``theta0`` [rad]: the length at the zero posture minus the path shortening."""
    out = {}
    for tn in (t for t in params.tendons if t in params.muscle):
        m = params.muscle[tn]
        law = Musculotendon(
            max_force=m.max_isometric_force,
            optimal_fiber_length=m.optimal_fiber_length,
            tendon_slack_length=m.tendon_slack_length,
            pennation=math.radians(m.pennation_deg),
            max_velocity=m.max_contraction_velocity,
            passive_fiber=m.passive_fiber,
            fiber_damping=m.fiber_damping,
        )
        length0 = musculotendon_start_length(m, params.tendon[tn], theta0)
        out[tn] = MuscleDrive(law, Activation(m.activation_time, m.deactivation_time), length0)
    return out


def interpolate(times: Sequence[float], values: Sequence[float], t: float) -> float:
    """``np.interp(t, times, values)`` for one float ``t`` [s] in the same arithmetic, without numpy's cost
    per call: linear between the points (``times`` ascending), held outside, the value of the last of
    equal times at a step."""
    n = len(times)
    if n == 1:
        return float(values[0])
    if t != t:  # nan
        return t
    if t < times[0]:
        return float(values[0])
    if t > times[-1]:
        return float(values[-1])
    j = bisect.bisect_right(times, t) - 1
    if j >= n - 1 or times[j] == t:
        return float(values[j])
    slope = (values[j + 1] - values[j]) / (times[j + 1] - times[j])
    v = slope * (t - times[j]) + values[j]
    if v != v:  # as numpy: from the other end, then the equal ends
        v = slope * (t - times[j + 1]) + values[j + 1]
        if v != v and values[j] == values[j + 1]:
            v = values[j]
    return float(v)


def _schedule(params: Params) -> Callable[[str, Any], Any]:
    """The drive tables of ``params`` as ``f(tendon, t)`` for a time or an array of times [s]: tension [N]
    (force drive) or excitation (muscle drives; the stimulation current [mA] through the recruitment curve)."""
    drive = params.drive
    tables = {tn: np.array(drive.table(tn), dtype=float) for tn in params.tendons}

    columns = {tn: (table[:, 0].copy(), table[:, 1].copy()) for tn, table in tables.items()}
    lists = {tn: (times.tolist(), values.tolist()) for tn, (times, values) in columns.items()}

    def value(tn: str, t: Any) -> Any:
        if isinstance(t, float):  # (once per sample and activation substep)
            return interpolate(*lists[tn], t)
        times, values = columns[tn]
        return np.interp(t, times, values)  # linear between the points, held outside

    if drive.mode == "stimulation":
        stim = params.stimulation
        return lambda tn, t: recruitment(value(tn, t), stim.threshold_mA, stim.saturation_mA)
    return value


def _add_drive_coordinate(
    mbs,
    tname: str,
    drive: Drive,
    sym_drive: SymbolicDrive | None,
    ground_coord: int,
    sym_muscles: SymbolicMuscles | None = None,
) -> tuple[int, int, int]:
    """The coordinate of a rope's proximal end with its small mass, held by the prescribed shortening
    (length drive: a CoordinateConstraint), pulled by the commanded force (a LoadCoordinate) or by its
    muscle (a CoordinateSpringDamper whose force is the muscle's; the solver's Jacobian then holds the
    muscle's dependence on fibre length and velocity). Returns the node, its coordinate marker and the
    constraint, load or connector."""
    # the drive coordinate starts with the velocity its constraint prescribes (consistent initial state)
    v0 = drive.shortening_rate(tname, 0.0) if drive.prescribed(tname) else 0.0
    node = mbs.AddNode(
        NodeGenericODE2(
            referenceCoordinates=[0.0], initialCoordinates=[0.0], initialCoordinates_t=[v0], numberOfODE2Coordinates=1
        )
    )
    coord = mbs.AddMarker(MarkerNodeCoordinate(nodeNumber=node, coordinate=0))
    mbs.AddObject(ObjectMass1D(nodeNumber=node, mass=ROPE_COORDINATE_MASS, visualization=VObjectMass1D(show=False)))
    item = _add_drive_item(mbs, tname, drive, sym_drive, ground_coord, coord, sym_muscles)
    return node, coord, item


def _add_drive_item(
    mbs,
    tname: str,
    drive: Drive,
    sym_drive: SymbolicDrive | None,
    ground_coord: int,
    coord: int,
    sym_muscles: SymbolicMuscles | None,
) -> int:
    """What moves the drive coordinate ``coord``: the length drive's constraint, the force drive's load or
    the muscle's connector (Python or exudyn.symbolic user functions); a free tendon of the length drive gets
    a load of 0 N."""
    if drive.mode == "length" and not drive.prescribed(tname):
        item = mbs.AddLoad(LoadCoordinate(markerNumber=coord, load=0.0))
    elif drive.mode == "length" and sym_drive is not None:
        item = mbs.AddObject(
            CoordinateConstraint(markerNumbers=[ground_coord, coord], visualization=VCoordinateConstraint(show=False))
        )
        sym_drive.bind_length(mbs, item, tname)
    elif drive.mode == "length":
        item = mbs.AddObject(
            CoordinateConstraint(
                markerNumbers=[ground_coord, coord],
                offsetUserFunction=lambda mbs_, t, item, lOffset: drive.shortening(tname, t),
                offsetUserFunction_t=lambda mbs_, t, item, lOffset: drive.shortening_rate(tname, t),
                visualization=VCoordinateConstraint(show=False),
            )
        )
    elif drive.mode in MUSCLE_MODES:
        muscle = drive.muscles[tname]

        def muscle_force(mbs_, t, item, s, s_t, stiffness, damping, offset):
            return -muscle.force(t, s, s_t)  # a negative spring force pulls s up: the rope in

        item = mbs.AddObject(
            ObjectConnectorCoordinateSpringDamper(
                markerNumbers=[ground_coord, coord], visualization=VObjectConnectorCoordinateSpringDamper(show=False)
            )
        )
        if sym_muscles is not None:
            sym_muscles.bind(mbs, item, tname, muscle)
        else:
            mbs.SetObjectParameter(item, "springForceUserFunction", muscle_force)
    elif sym_drive is not None and drive.schedule is None:
        item = mbs.AddLoad(LoadCoordinate(markerNumber=coord, load=0.0))
        sym_drive.bind_force(mbs, item, tname)
    else:
        item = mbs.AddLoad(
            LoadCoordinate(markerNumber=coord, load=0.0, loadUserFunction=lambda mbs_, t, load: drive.tension(tname, t))
        )
    return item


def _add_reeving_rope(
    mbs, params: Params, chain: _Chain, tname: str, path: list[PathElement], coord: int, ground_coord: int
) -> int:
    """Exudyn's reeving system over the tendon's guides and sheaves, ending at its drive coordinate."""
    markers = [chain.marker(mbs, el.segment, el.position) for el in path]
    axes = exu.Vector3DList()
    for el in path:
        axes.Append([0.0, 0.0, el.axis_z])
    return mbs.AddObject(
        ObjectConnectorReevingSystemSprings(
            markerNumbers=markers + [coord, ground_coord],
            hasCoordinateMarkers=True,
            coordinateFactors=[-1.0, 0.0],
            stiffnessPerLength=params.rope.axial_stiffness,
            dampingPerLength=params.rope.axial_damping,
            regularizationForce=params.rope.regularization_force,
            referenceLength=1.0,
            sheavesAxes=axes,
            sheavesRadii=[el.radius for el in path],
            visualization=VObjectConnectorReevingSystemSprings(
                show=True, ropeRadius=0.0004, color=list(tendon_rgba(tname, params.tendons))
            ),
        )
    )


def _add_moment_arm_ropes(
    mbs,
    params: Params,
    chain: _Chain,
    theta0,
    paths: dict[str, list[PathElement]],
    rotation_nodes: list[int],
    rope_nodes: dict[str, int],
    tendons: tuple[str, ...],
) -> tuple[MomentArmRopes, int]:
    """The ropes of ``tendons`` as one ObjectGenericODE2 over the phalanx rotation copies (or the kinematic
    tree's joint coordinates) and their drive coordinates, with the reeving system's force law on the linear
    path length (see exufinger.model.ropes)."""
    initial_length = {t: _initial_length(params, t, theta0, paths[t]) for t in tendons}
    reference = [chain.reference_phi[s] for s in SEGMENTS[1:]]
    arm_ropes = MomentArmRopes(params, reference, theta0, initial_length, tendons, tree=chain.tree)
    n = 3 + len(tendons)
    rope_forces = mbs.AddObject(
        ObjectGenericODE2(
            nodeNumbers=rotation_nodes + [rope_nodes[t] for t in tendons],
            massMatrix=np.zeros((n, n)),
            visualization=VObjectGenericODE2(show=False),
        )
    )
    arm_ropes.bind(mbs, rope_forces, params.simulation.user_functions == "symbolic")
    return arm_ropes, rope_forces


def _initial_length(params: Params, tendon: str, theta0, path: list[PathElement]) -> float:
    """Path length [m] at the initial posture: Exudyn's reeving length rule as exufinger.model.routing
    computes it (tests/test_visual.py ties the two together) for a palmar tendon; for a dorsal one, the
    straight path at the zero posture lengthened by its moment arms times the angles."""
    t = params.tendon[tendon]
    if t.side == "palmar":
        return reeving(params, tendon, theta0, path).length
    return straight_length(params, tendon) - sum(a * float(q) for a, q in zip(t.flexion_arms(), theta0))


def _set_rope_reference_lengths(mbs, params: Params, ropes: dict[str, int]) -> dict[str, float]:
    """Each reeving rope's reference length: its initial path length plus the tendon's slack [m]. Called
    after Assemble, when the current configuration is the initial one; returns the initial lengths."""
    initial_length = {}
    for tname, rope in ropes.items():
        initial_length[tname] = float(mbs.GetObjectOutput(rope, exu.OutputVariableType.Distance))
        mbs.SetObjectParameter(rope, "referenceLength", initial_length[tname] + params.tendon[tname].slack)
    return initial_length


def _add_joint_limits(mbs, params: Params, chain: _Chain, ground_coord: int, theta0) -> dict[str, int]:
    """A limit stop past each joint's range (``params.joint_limits``). Each acts on theta_j - theta0_j: with
    bodies q_proximal - q_distal, the displacement coordinates of the phalanx rotations about +z (flexion is a
    rotation about -z; the metacarpal's is ``ground_coord``, 0), with the tree 0 - q_j, the displacement of
    the joint coordinate: zero inside the range, stiffness times the overshoot plus damping times the rate
    past either end."""
    lim = params.joint_limits
    if chain.tree:
        node = chain.nodes["proximal"]
        joint = [mbs.AddMarker(MarkerNodeCoordinate(nodeNumber=node, coordinate=i)) for i in range(3)]
        pairs = [(joint[i], ground_coord) for i in range(3)]
    else:
        rotation = {
            s: mbs.AddMarker(MarkerNodeCoordinate(nodeNumber=chain.nodes[s], coordinate=2)) for s in SEGMENTS[1:]
        }
        rotation["metacarpal"] = ground_coord
        pairs = [(rotation[SEGMENTS[i + 1]], rotation[SEGMENTS[i]]) for i in range(3)]
    connectors = {}
    for i, j in enumerate(JOINTS):
        rng = lim.joint(j)
        contact = mbs.AddNode(NodeGenericData(numberOfDataCoordinates=3, initialCoordinates=[0.0, 0.0, 0.0]))
        connectors[j] = mbs.AddObject(
            ObjectConnectorCoordinateSpringDamperExt(
                markerNumbers=list(pairs[i]),
                nodeNumber=contact,
                stiffness=0.0,
                damping=0.0,
                useLimitStops=True,
                limitStopsLower=math.radians(rng.extension_deg) - theta0[i],
                limitStopsUpper=math.radians(rng.flexion_deg) - theta0[i],
                limitStopsStiffness=lim.stiffness,
                limitStopsDamping=lim.damping,
                visualization=VObjectConnectorCoordinateSpringDamperExt(show=False),
            )
        )
    return connectors


def _add_passive_torques(
    mbs,
    params: Params,
    joint_markers,
    history: History,
    rotation_nodes: list[int],
    symbolic: SymbolicPassive | None = None,
) -> dict[str, int]:
    """One torsional connector per joint whose user function is eq. (1) (see exufinger.model.passive), or with
    ``symbolic`` the symbolic variant of exufinger.model.symbolic on the ``rotation_nodes``."""
    if symbolic is not None:
        return _add_symbolic_passive_torques(mbs, rotation_nodes, symbolic)
    pas = params.passive
    springs: dict[str, int] = {}
    reading = [False]  # True while a user function reads the proximal connector's rotation (see below)
    # the relative reading needs the proximal joint's angle; connectors are created MCP first and the
    # user function reads the proximal connector's current rotation
    for i, j in enumerate(JOINTS):
        prox_spring = springs.get(JOINTS[i - 1]) if i > 0 else None
        relative = pas.static_argument == "relative" and prox_spring is not None
        kernel = passive_torque.joint_kernel(pas.joint(j), pas.history_sign)
        uf = _passive_user_function(i, kernel, prox_spring if relative else None, history, reading)
        springs[j] = mbs.AddObject(
            ObjectConnectorTorsionalSpringDamper(
                markerNumbers=list(joint_markers[j]),
                springTorqueUserFunction=uf,
                visualization=VObjectConnectorTorsionalSpringDamper(show=False),
            )
        )
    return springs


def _rotation_copies(mbs, nodes: dict[str, int]) -> list[int]:
    """Three one-coordinate nodes held equal to the rotation displacements of the (proximal, middle, distal)
    phalanx by constraints (see exufinger.model.symbolic for why)."""
    rotation_nodes = []
    for s in SEGMENTS[1:]:
        node = mbs.AddNode(
            NodeGenericODE2(
                referenceCoordinates=[0.0],
                initialCoordinates=[0.0],
                initialCoordinates_t=[0.0],
                numberOfODE2Coordinates=1,
            )
        )
        phi = mbs.AddMarker(MarkerNodeCoordinate(nodeNumber=nodes[s], coordinate=2))
        copy = mbs.AddMarker(MarkerNodeCoordinate(nodeNumber=node, coordinate=0))
        mbs.AddObject(CoordinateConstraint(markerNumbers=[phi, copy], visualization=VCoordinateConstraint(show=False)))
        rotation_nodes.append(node)
    return rotation_nodes


def _add_symbolic_passive_torques(mbs, rotation_nodes: list[int], symbolic: SymbolicPassive) -> dict[str, int]:
    """One ObjectGenericODE2 over the rotation copies; its symbolic force function applies eq. (1) of all
    joints (see exufinger.model.symbolic)."""
    torques = mbs.AddObject(
        ObjectGenericODE2(
            nodeNumbers=rotation_nodes, massMatrix=np.zeros((3, 3)), visualization=VObjectGenericODE2(show=False)
        )
    )
    symbolic.bind(mbs, torques)
    return {j: torques for j in JOINTS}


def _passive_user_function(
    i: int, kernel: passive_torque.Kernel, prox_spring: int | None, history: History, reading: list[bool]
):
    """Eq. (1) of joint ``i`` (``kernel``, see exufinger.model.passive) as an Exudyn torsional spring-damper
    user function; ``prox_spring``: the proximal joint's connector in the 'relative' reading, else None.
    ``reading[0]`` is True while a user function reads the proximal connector's rotation: Exudyn computes
    that output with the connector's torque, so it calls the proximal user function again, whose torque
    nobody reads then (it returns 0 at once: the same rotation, half the work of the relative reading)."""

    def uf(mbs, t, itemNumber, rotation, angularVelocity, stiffness, damping, offset):
        if reading[0]:
            return 0.0
        theta = -rotation  # flexion is a rotation about -z
        arg = theta
        if prox_spring is not None:
            reading[0] = True
            try:
                arg = theta + mbs.GetObjectOutput(prox_spring, exu.OutputVariableType.Rotation)
            finally:
                reading[0] = False
        # a positive return is a flexing (about -z) torque on the distal body
        return kernel(arg, theta, -angularVelocity, history.current_delayed[i])

    return uf
