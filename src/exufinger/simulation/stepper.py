"""The stepper: advances a built finger chunk by chunk with one persistent implicit solver (the scenario
runner and the co-simulation engine both use it)."""

from __future__ import annotations

import math
import weakref

import exudyn as exu

from exufinger.model.build import FingerModel, SimulationError
from exufinger.params import MUSCLE_MODES
from exufinger.simulation import interrupts

LIMIT_SWITCH_TOLERANCE = 1e-6
"""Largest torque error [N m] a switching joint-limit stop may leave in a step (see :class:`Stepper`)."""


MUSCLE_CHUNK = 1e-3
"""Longest chunk [s] in the muscle drives: each chunk reads the activation linearly between its ends
(exufinger.model.muscle.Activation), so a longer communication step is split and the result does not depend
on it (tests/test_fmu_muscle.py: steps of 5, 10 and 20 ms give the 1 ms result within 1e-6 rad)."""

JACOBIAN_REUSE_ITERATIONS = 4.0
"""The Newton Jacobian is kept from one :meth:`Stepper.advance` to the next while the previous one needed
at most this many Newton iterations per step on average (with adaptive steps also while it needed at most
:data:`JACOBIAN_STALE_ITERATIONS` more than the last chunk that started with a new Jacobian: a run whose
steps need as many iterations with a new Jacobian gains nothing from one) and the step size stays the
same (Exudyn's modified Newton still updates it within a step whenever convergence is poor). A Jacobian
costs about ten Newton iterations with the reeving ropes, five with the moment-arm ropes. It pays with
adaptive steps (about one step per chunk); chunks of ten fixed 0.1 ms steps average more iterations than
this, so there it rarely applies."""
JACOBIAN_STALE_ITERATIONS = 1.0
"""Newton iterations per step a kept Jacobian may cost above a new one (see :data:`JACOBIAN_REUSE_ITERATIONS`)."""

STEP_SAFETY = 0.9
"""Adaptive steps: factor on the step size the error estimate proposes."""
STEP_GROWTH = 2.0
"""Adaptive steps: largest growth of the step size from one advance to the next."""


def solver_settings(model: FingerModel) -> exu.SimulationSettings:
    """Exudyn's settings for one step of ``simulation.step`` with the parameters' Newton tolerance and
    spectral radius; the stepper changes the step size and count per chunk."""
    p = model.params.simulation
    s = exu.SimulationSettings()
    ti = s.timeIntegration
    ti.numberOfSteps = 1
    ti.endTime = p.step
    ti.verboseMode = 0
    ti.generalizedAlpha.spectralRadius = p.spectral_radius
    ti.newton.useModifiedNewton = True
    ti.newton.relativeTolerance = p.newton_tolerance
    ti.adaptiveStep = True
    ti.minimumStepSize = p.step * 1e-3
    if model.joint_limits:
        # the joint-limit stops switch on and off between Newton solves: redo a step whose switch changed
        # the torque by more than this [N m] (Exudyn's default, 1, is a finger's whole torque)
        ti.discontinuous.iterationTolerance = LIMIT_SWITCH_TOLERANCE
    s.solution.file.write = False
    return s


class Stepper:
    """Advances a :class:`FingerModel` in chunks with one persistent generalized-alpha solver.

    ``simulation.step_control = "fixed"``: every chunk is split into equal steps of at most
    ``simulation.step``. ``"adaptive"``: each chunk is split into equal steps of the size the local error
    estimate of the previous chunk proposes, between ``simulation.step`` and the whole chunk. The estimate
    is the Zienkiewicz-Xie one for Newmark-type integrators, |beta - 1/6| h^2 |a(t+h) - a(t)| [rad], the
    largest over the steps of the chunk and the three rotation coordinates (the phalanx rotations; on the
    kinematic tree the joint coordinates, ``FingerModel.rotation_indices``); the step size aims at
    ``simulation.step_tolerance``. A chunk is not repeated when its estimate exceeds the tolerance: the
    next one is refined.
    """

    def __init__(self, model: FingerModel, reuse_jacobian: bool = True):
        """``reuse_jacobian``: keep the Newton Jacobian across chunks (see
        :data:`JACOBIAN_REUSE_ITERATIONS`); False computes a new one at the start of every chunk."""
        if not isinstance(model, FingerModel):
            from exufinger.params import ParameterError

            raise ParameterError([f"model = {model!r}: expected an exufinger.FingerModel (exufinger.build_model)"])
        self.model = model
        self.reuse_jacobian = reuse_jacobian
        p = model.params.simulation
        mbs = model.mbs
        s = self.settings = solver_settings(model)
        self.h = p.step
        """Largest step [s] (fixed step control) or the step size the next chunk starts from (adaptive)."""
        self.t = 0.0
        self.adaptive = p.step_control == "adaptive"
        self._muscles = model.drive.mode in MUSCLE_MODES
        """A muscle drive: chunks of at most MUSCLE_CHUNK, each with its activation interval."""
        self.error = 0.0
        """Adaptive steps: local error estimate [rad] of the last chunk."""
        self.keep_jacobian = False
        """True when the next chunk reuses the Newton Jacobian of the last one."""
        self._fresh_iterations = 0.0
        """Newton iterations per step of the last chunk that started with a new Jacobian."""
        self.steps = 0
        """Steps taken so far."""
        self._first_step = False
        self._h_last = 0.0
        self._h_set = math.nan
        """The step size last given to the solver's step-size fields (nan: set them at the next chunk)."""
        self._acc_previous: tuple[float, float, float] | None = None
        self._da_max = 0.0
        sd = mbs.systemData
        mbs.SetPreStepUserFunction(self._pre_step_function())
        self._sync_symbolic()
        self.solver = exu.MainSolverImplicitSecondOrder()
        try:
            self.solver.InitializeSolver(mbs, s)
        except exu.ExudynError as exc:  # e.g. initial accelerations that cannot be computed
            raise SimulationError(
                f"solver initialisation failed at t = 0 ({' '.join(str(exc).split())})", time=0.0
            ) from None
        self._zx = abs(self.solver.newmarkBeta - 1.0 / 6.0)
        self._it = self.solver.it
        self._sd = sd
        self._h_min, self._tolerance = p.step, p.step_tolerance

    def _pre_step_function(self):
        """The solver's pre-step function: Jacobian reuse, the acceleration track of the error estimate and
        the history of eq. (1), once per step."""
        model = self.model
        history = model.history
        sd = model.mbs.systemData
        start = exu.ConfigurationType.StartOfStep
        rotation = model.rotation_indices()
        self._rotation = rotation
        ref = model.reference_rotations
        symbolic = model.symbolic_passive
        passive = model.params.passive.enabled
        adaptive = self.adaptive
        angles = model.flexion_of

        # the pre-step function lives in mbs and must not keep this Stepper (and its solver) alive: a
        # solver that outlives its system crashes the process when both are freed at exit
        stepper = weakref.ref(self)

        i0, i1, i2 = rotation

        def pre_step(mbs_, t):
            # one Python call per step
            me = stepper()
            if me._first_step:
                me._first_step = False
                if me.keep_jacobian:  # SolveSteps has just requested a new Jacobian: withdraw the request
                    me.solver.conv.jacobianUpdateRequested = False
            if adaptive:
                a = sd.GetODE2Coordinates_tt(start).tolist()
                me._track_acceleration((a[i0], a[i1], a[i2]))
            if passive:
                # record the state this step starts from (where the previous step ended; the same numbers
                # as FingerModel.joint_state), then look up t - delay for the coming step
                q = sd.GetODE2Coordinates(start).tolist()
                history.record(sd.GetTime(start), angles((ref[0] + q[i0], ref[1] + q[i1], ref[2] + q[i2])))
                delayed = history.current_delayed = history.delayed(t)
                if symbolic is not None:
                    symbolic.set_delayed(delayed)
            return True

        return pre_step

    def _track_acceleration(self, acc) -> None:
        prev = self._acc_previous
        if prev is not None:
            da = max(abs(acc[0] - prev[0]), abs(acc[1] - prev[1]), abs(acc[2] - prev[2]))
            if da > self._da_max:
                self._da_max = da
        self._acc_previous = acc

    def _sync_symbolic(self) -> None:
        """Copy the drive and the delayed angles into their symbolic mirrors (symbolic user functions)."""
        model = self.model
        if model.symbolic_drive is not None:
            model.symbolic_drive.sync(model.drive)
        if model.symbolic_muscles is not None:
            model.symbolic_muscles.sync(model.drive)
        if model.symbolic_passive is not None:
            model.symbolic_passive.set_delayed(model.history.current_delayed)

    def recompute_accelerations(self) -> None:
        """Recompute the accelerations from the current state and drive (at t = 0, once the inputs of
        t = 0 are known; the solver's initialisation computed them without). Copies the Initial
        configuration to the Current one, so only valid while they are the same. The next chunk computes
        a new Newton Jacobian."""
        self._sync_symbolic()
        self.solver.InitializeSolverInitialConditions(self.model.mbs, self.settings)
        self.keep_jacobian = False
        self._acc_previous = None
        self._h_set = math.nan

    def advance(self, t_target: float) -> None:
        """Integrate from the current time to ``t_target`` [s] (see the class docstring for the steps). In the
        muscle drives in chunks of at most :data:`MUSCLE_CHUNK`, each with its own activation interval."""
        number = type(t_target) is float or (isinstance(t_target, (int, float)) and not isinstance(t_target, bool))
        if not number or not math.isfinite(t_target):
            from exufinger.params import ParameterError

            raise ParameterError([f"t_target = {t_target!r}: expected a finite time in s"])
        span = t_target - self.t
        if span <= 1e-12:
            return
        if self._muscles and span > MUSCLE_CHUNK * (1 + 1e-9):
            start, parts = self.t, math.ceil(span / MUSCLE_CHUNK - 1e-9)
            for k in range(1, parts):
                self._advance(start + span * k / parts)
        self._advance(t_target)

    def _advance(self, t_target: float) -> None:
        span = t_target - self.t
        n = max(1, math.ceil(span / self.h - 1e-6))
        h = span / n
        it = self._it
        # (the solver's adaptive time stepping reads neither it.startTime nor it.numberOfSteps: it goes from
        # it.currentTime to it.endTime in steps of it.currentStepSize)
        it.endTime = t_target
        # the solver changes its step size when it must reduce a step: then set all three again (or a
        # restored state would not continue bit for bit)
        if h != self._h_set or it.currentStepSize != h:
            it.currentStepSize = it.maxStepSize = it.initialStepSize = h
            self._h_set = h
        if abs(h - self._h_last) > 1e-9 * h:
            self.keep_jacobian = False  # the Jacobian depends on the step size (not on its last bits)
        model = self.model
        if model.symbolic_drive is not None:  # the delayed angles are set by the pre-step function
            model.symbolic_drive.sync(model.drive)
        if self._muscles:
            model.drive.prepare(self.t, t_target)  # the muscles' activation over the chunk
            if model.symbolic_muscles is not None:
                model.symbolic_muscles.sync(model.drive)
        iterations = it.newtonStepsCount
        kept = self.keep_jacobian
        self._first_step = True
        self._da_max = 0.0
        # an interrupt waits for the solver: raised in a Python user function, Exudyn would call it a failure
        with interrupts.deferred():
            try:
                ok = self.solver.SolveSteps(model.mbs, self.settings)
                detail = "" if ok else self.solver.GetErrorString()
            except exu.ExudynError as exc:  # e.g. a rope geometry the reeving system cannot evaluate
                ok, detail = False, str(exc)
        if not ok:
            self.keep_jacobian = False
            raise SimulationError(
                f"solver did not converge between t = {self.t:.6f} s and {it.endTime:.6f} s "
                f"({' '.join(detail.split())})",
                time=self.t,
            )
        self.t = t_target
        self.steps += n
        self._h_last = h
        per_step = (it.newtonStepsCount - iterations) / n
        if not kept:
            self._fresh_iterations = per_step
        bound = JACOBIAN_REUSE_ITERATIONS
        if self.adaptive:
            bound = max(bound, self._fresh_iterations + JACOBIAN_STALE_ITERATIONS)
        self.keep_jacobian = self.reuse_jacobian and per_step <= bound
        if self.adaptive:
            a = self._sd.GetODE2Coordinates_tt().tolist()
            r = self._rotation
            self._track_acceleration((a[r[0]], a[r[1]], a[r[2]]))
            self.error = self._zx * h * h * self._da_max
            factor = STEP_GROWTH
            if self.error > 0.0:
                factor = min(STEP_GROWTH, STEP_SAFETY * (self._tolerance / self.error) ** (1.0 / 3.0))
            self.h = max(self._h_min, h * factor)

    def get_state(self) -> dict:
        """Step control state as plain data. The stored Jacobian cannot be saved in its factorised form, so
        saving ends its reuse: the next chunk computes a new one, whether it continues from here or from a
        restored copy, and both continuations are the same."""
        self.keep_jacobian = False
        acc = self._acc_previous
        return {"h": self.h, "error": self.error, "acc_previous": None if acc is None else [float(a) for a in acc]}

    def set_state(self, state: dict) -> None:
        """Restore :meth:`get_state` (after the solver state itself was restored)."""
        self.h, self.error = state["h"], state["error"]
        acc = state["acc_previous"]
        self._acc_previous = None if acc is None else tuple(acc)
        self.keep_jacobian = False
        self._h_set = math.nan

    def finalize(self) -> None:
        self.solver.FinalizeSolver(self.model.mbs, self.settings)
