"""Eq. (1) and the tendon drive as ``exudyn.symbolic`` user functions: the fast variant of the model.

``simulation.user_functions = "symbolic"`` makes :mod:`exufinger.model.build` use these instead of its Python
user functions (which stay the readable reference and give the same trajectories, see
tests/test_performance.py). The arithmetic is recorded once into Exudyn expression trees that the solver
evaluates in C++, so a Newton iteration never calls Python.

Channels that carry the inputs of eq. (1) exactly:

- the joint angles and rates, including the proximal joint's angle of the 'relative' reading, come from
  the absolute rotations of the three phalanges. One ``ObjectGenericODE2`` over three one-coordinate
  nodes, each held equal to a phalanx rotation by a ``CoordinateConstraint``, sees all three at once
  and returns the generalized torques of all three joints (a torsional connector only sees its own
  joint). Its symbolic vectors have three entries: the rigid-body nodes themselves would need nine, and
  a named symbolic Vector of eight or more entries aborts the process in exudyn 1.13.6 ("free(): invalid
  pointer"). On the kinematic tree (``simulation.chain = "tree"``) the object is over the tree's node,
  whose three coordinates are the joint angles (negated), and returns minus the joint torques.
- theta(t - d), the 5 ms history, is a named ``symbolic.Real`` per joint that the solver's pre-step
  function sets once per step (:meth:`SymbolicPassive.set_delayed`), from the same history as the
  Python reference.
- the drive, s(t) = s0 + v*(t - t0) or a commanded force, reads named Reals that
  :meth:`SymbolicDrive.sync` copies from :class:`exufinger.model.build.Drive` before every chunk of steps.

Python ``if`` inside a recorded function records one branch only: the branches below depend on
parameters (the reading of the paper), never on the state.
"""

from __future__ import annotations

from typing import Any, Callable, Sequence

import exudyn as exu
from exudyn.advancedUtilities import userFunctionArgsDict

from exufinger.model.kinematics import flexion, tree_flexion
from exufinger.model.passive import joint_torques
from exufinger.params import JOINTS, Passive

esym = exu.symbolic

KEEP_ALIVE = "exufinger.symbolic"
"""Key in ``mbs.variables`` under which the recorded functions and their named Reals live as long as ``mbs``."""


def generalized_torques(passive: Passive, phi: Sequence[Any], phi_t: Sequence[Any], delayed: Sequence[Any]) -> list:
    """Eq. (1) as generalized torques [N m] about +z on the (proximal, middle, distal) phalanges.

    ``phi``: absolute rotations [rad] about +z, ``phi_t`` their rates [rad/s], ``delayed``: joint angles
    (MCP, PIP, DIP) one history delay ago [rad]. Works on floats and on ``exudyn.symbolic.Real``. A joint
    torque tau_j (positive flexes, i.e. about -z on the distal segment) acts -tau_j on its distal and
    +tau_j on its proximal segment.
    """
    tau = joint_torques(passive, flexion(phi), flexion(phi_t), delayed)
    return [tau[1] - tau[0], tau[2] - tau[1], -tau[2]]


def joint_torques_from_generalized(forces: Sequence[float]) -> list[float]:
    """Invert :func:`generalized_torques`: joint torques (MCP, PIP, DIP) [N m] from the generalized torques
    on the (proximal, middle, distal) phalanges."""
    dip = -forces[2]
    pip = dip - forces[1]
    return [pip - forces[0], pip, dip]


def _keep_alive(mbs: exu.MainSystem, obj: Any) -> None:
    kept = mbs.variables.setdefault(KEEP_ALIVE, [])
    if not any(k is obj for k in kept):
        kept.append(obj)


def bind(mbs: exu.MainSystem, item: int, item_type: str, name: str, function: Callable, vector_size: int = 0) -> None:
    """Record ``function`` (a user function with exudyn's argument list for ``item_type``/``name``, e.g.
    'ObjectGenericODE2'/'forceUserFunction') and set it as ``name`` of ``item``. Vector arguments get
    ``vector_size`` entries. The recorded function lives in ``mbs.variables`` (the solver calls into it as
    long as ``mbs`` exists; see :func:`bound_function`, :func:`release`)."""
    types, names, returns = userFunctionArgsDict[f"{item_type},{name}"][:3]
    args: list[Any] = []
    for arg_type, arg_name in zip(types, names):
        if arg_type == "MainSystem":
            args.append(mbs)
        elif arg_type in ("Real", "Index"):
            args.append(esym.Real(arg_name, 0.0))
        elif arg_type == "StdVector":
            args.append(esym.Vector(arg_name, [0.0] * vector_size))
        else:
            raise TypeError(f"{item_type}.{name}: argument type {arg_type} is not supported here")
    recording = esym.GetRecording()
    esym.SetRecording(True)
    try:
        value = function(*args)
    finally:
        esym.SetRecording(recording)
    if isinstance(value, list):
        value = esym.Vector(value)
    record = {
        "functionName": function.__name__,
        "argList": args,
        "argTypeList": list(types),
        "returnValue": value,
        "returnType": returns[0],
    }
    uf = esym.UserFunction()
    uf.SetUserFunctionFromDict(mbs, record, name, item, "None")
    # everything the expression tree points into, but not mbs itself (see release)
    _keep_alive(mbs, (item, name, item_type.startswith("Load"), uf, args[1:], value))
    if item_type.startswith("Load"):
        mbs.SetLoadParameter(item, name, uf)
    else:
        mbs.SetObjectParameter(item, name, uf)


def bound_function(mbs: exu.MainSystem, item: int, name: str):
    """The ``symbolic.UserFunction`` set as ``name`` of ``item`` by :func:`bind`; its
    ``Evaluate(mbs, t, item, ...)`` takes the user function's arguments."""
    for kept in mbs.variables.get(KEEP_ALIVE, []):
        if isinstance(kept, tuple) and kept[0] == item and kept[1] == name:
            return kept[3]
    raise KeyError(f"no symbolic {name} bound to item {item}")


def release(mbs: exu.MainSystem) -> None:
    """Unset every symbolic user function of ``mbs`` so that the system can be freed: a bound function
    holds ``mbs`` from inside an Exudyn item, a reference cycle the garbage collector cannot see (about
    0.1 MB per model otherwise stays allocated). The model cannot be stepped afterwards."""
    for kept in mbs.variables.pop(KEEP_ALIVE, []):
        if isinstance(kept, tuple):
            item, name, is_load = kept[:3]
            if is_load:
                mbs.SetLoadParameter(item, name, 0)
            else:
                mbs.SetObjectParameter(item, name, 0)


class SymbolicPassive:
    """The passive torques of all three joints as one symbolic ``ObjectGenericODE2`` force function."""

    def __init__(self, passive: Passive, reference_phi: Sequence[float], delayed0: Any, tree: bool = False):
        """``reference_phi``: reference rotations [rad] of the (proximal, middle, distal) phalanges, to
        which the one-coordinate nodes add their displacement (with ``tree``: the kinematic tree's joint
        coordinates, rotations relative to the proximal segment); ``delayed0``: initial joint angles [rad]."""
        self.tree = tree
        self.passive = passive
        self.reference_phi = tuple(float(p) for p in reference_phi)
        self.delayed = [esym.Real(f"theta_delayed_{j}", float(v)) for j, v in zip(JOINTS, delayed0)]

    def set_delayed(self, values: Sequence[float]) -> None:
        """Joint angles (MCP, PIP, DIP) one history delay before the coming step's end [rad]."""
        for real, v in zip(self.delayed, values):
            real.SetValue(float(v))

    def bind(self, mbs: exu.MainSystem, generic_ode2: int) -> None:
        """Set the recorded force function on ``generic_ode2`` (an ObjectGenericODE2 over the three
        rotation nodes, proximal to distal)."""
        ref, passive, delayed = self.reference_phi, self.passive, self.delayed
        _keep_alive(mbs, self)

        def passive_torques(mbs, t, itemNumber, q, q_t):
            phi = [ref[i] + q[i] for i in range(3)]
            return generalized_torques(passive, phi, [q_t[i] for i in range(3)], delayed)

        def tree_torques(mbs, t, itemNumber, q, q_t):
            # a joint torque tau_j (positive flexes) does work tau_j dtheta_j = -tau_j dq_j
            theta = tree_flexion([ref[i] + q[i] for i in range(3)])
            tau = joint_torques(passive, theta, tree_flexion([q_t[i] for i in range(3)]), delayed)
            return [-tau[0], -tau[1], -tau[2]]

        function = tree_torques if self.tree else passive_torques
        bind(mbs, generic_ode2, "ObjectGenericODE2", "forceUserFunction", function, 3)


class SymbolicDrive:
    """The tendon drive of :class:`exufinger.model.build.Drive` as symbolic offset (length) or load (force)
    functions; :meth:`sync` copies the Drive's numbers in."""

    def __init__(self, tendons: Sequence[str]):
        self.s0 = {t: esym.Real(f"s0_{t}", 0.0) for t in tendons}
        self.v = {t: esym.Real(f"v_{t}", 0.0) for t in tendons}
        self.force = {t: esym.Real(f"force_{t}", 0.0) for t in tendons}
        self.t0 = esym.Real("t0", 0.0)
        self._reals = (self.t0, *self.s0.values(), *self.v.values(), *self.force.values())
        """The symbolic values in the order :meth:`sync` reads the drive's."""
        self._synced: tuple | None = None
        """The drive's numbers at the last :meth:`sync`."""

    def sync(self, drive) -> None:
        """Copy ``drive`` (s0 [m], v [m/s], t0 [s], force [N] per tendon) into the recorded functions."""
        tendons = self.s0
        values = (
            drive.t0,
            *(drive.s0[t] for t in tendons),
            *(drive.v[t] for t in tendons),
            *(drive.force[t] for t in tendons),
        )
        synced = self._synced
        if values == synced:  # (once per chunk: most chunks of a run leave the drive as it was)
            return
        if synced is None:
            synced = (None,) * len(values)
        # only what changed (a length drive moves t0, s0 and v every chunk, never the forces)
        for real, value, last in zip(self._reals, values, synced):
            if value != last:
                real.SetValue(float(value))
        self._synced = values

    def bind_length(self, mbs: exu.MainSystem, constraint: int, tendon: str) -> None:
        """Offset s(t) [m] and its rate [m/s] of the CoordinateConstraint that holds ``tendon``'s drive coordinate."""
        s0, v, t0 = self.s0[tendon], self.v[tendon], self.t0
        _keep_alive(mbs, self)

        def shortening(mbs, t, itemNumber, lOffset):
            return s0 + v * (t - t0)

        def shortening_rate(mbs, t, itemNumber, lOffset):
            return v

        for name, fn in (("offsetUserFunction", shortening), ("offsetUserFunction_t", shortening_rate)):
            bind(mbs, constraint, "ObjectConnectorCoordinate", name, fn)

    def bind_force(self, mbs: exu.MainSystem, load: int, tendon: str) -> None:
        """Commanded rope force [N] of the LoadCoordinate on ``tendon``'s drive coordinate."""
        force = self.force[tendon]
        _keep_alive(mbs, self)

        def commanded_force(mbs, t, load):
            return force

        bind(mbs, load, "LoadCoordinate", "loadUserFunction", commanded_force)


class _SymbolicOps:
    """The operations of :mod:`exufinger.model.muscle`'s curves on exudyn.symbolic values."""

    exp, sqrt, asinh = staticmethod(esym.exp), staticmethod(esym.sqrt), staticmethod(esym.asinh)
    min, max = staticmethod(esym.min), staticmethod(esym.max)


SYMBOLIC_OPS = _SymbolicOps()


class SymbolicMuscles:
    """The muscle force of each muscle drive as the symbolic spring force of its CoordinateSpringDamper (the
    expression of :meth:`exufinger.model.muscle.Musculotendon.force`); :meth:`sync` copies each muscle's
    activation interval (start and end time [s] and activation) in."""

    def __init__(self, tendons: Sequence[str]):
        self.interval = {
            t: [esym.Real(f"{name}_{t}", 0.0) for name in ("act_t0", "act_a0", "act_t1", "act_a1")] for t in tendons
        }

    def sync(self, drive: Any) -> None:
        """Copy the activation intervals of ``drive.muscles`` (an exufinger.model.build.Drive) into the recorded
        functions."""
        for tn, muscle in drive.muscles.items():
            for var, value in zip(self.interval[tn], muscle.activation.state()):
                var.SetValue(value)

    def bind(self, mbs: exu.MainSystem, connector: int, tendon: str, muscle: Any) -> None:
        """Set the symbolic muscle force of ``muscle`` (a MuscleDrive) as ``connector``'s spring force."""
        t0, a0, t1, a1 = self.interval[tendon]
        law, length0 = muscle.law, muscle.length0
        _keep_alive(mbs, self)

        def muscle_force(mbs, t, itemNumber, displacement, velocity, stiffness, damping, offset):
            frac = esym.min(1.0, esym.max(0.0, (t - t0) / esym.max(t1 - t0, 1e-12)))
            activation = a0 + (a1 - a0) * frac
            return -law.force(activation, length0 - displacement, -velocity, ops=SYMBOLIC_OPS)

        bind(mbs, connector, "ObjectConnectorCoordinateSpringDamper", "springForceUserFunction", muscle_force)
