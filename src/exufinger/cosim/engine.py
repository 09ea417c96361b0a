"""Co-simulation of the finger, the layer under the FMU.

:class:`FingerCoSim` wraps one :func:`~exufinger.model.build.build_model` and one persistent
:class:`~exufinger.simulation.stepper.Stepper`: set inputs, :meth:`~FingerCoSim.do_step` from one communication point
to the next, read outputs, save and restore the complete state. The FMU instance on top of it is
:class:`exufinger.cosim.instance.FmuCore`; the FMU's variables are listed in :mod:`exufinger.cosim.variables`.

Length drive, input reconstruction. The master samples the shortening u_k [m] at communication point
t_k. Inside the step [t_k, t_k + dt] the prescribed shortening moves linearly from its current value
s(t_k) to the backward-difference extrapolation

    s(t_k + dt) = u_k + slope_k * dt + ramp,    slope_k = (u_k - u_{k-1}) / (t_k - t_{k-1})  (0 at the first step)

(plus the internal ramp, the integral of the ``tendon.<T>.speed`` parameters). s(t) is continuous (a jump
in a stiff rope's rest length would be a force impulse) and, for an input ramp u = v*t sampled at any
communication step, equals v*t exactly from the third step on: during the first two steps it lags by at
most v*dt, which the 0.3 mm initial slack absorbs. A step in u is followed with a one-step overshoot of
the same size (the price of extrapolating); feed smooth signals or use the force drive for steps.

Force drive: the commanded tension is held constant over the step; negative commands act as 0 (a rope
cannot push). Excitation and stimulation drives: the excitation (from the stimulation current through the
recruitment curve) is held constant over the step, and the activation dynamics integrated over it before
the step (exufinger.model.muscle.Activation).
"""

from __future__ import annotations

import bisect
import math
import operator
from typing import Any, Mapping

import exudyn as exu
import numpy as np

from exufinger.cosim.variables import OUTPUTS, TIME_TOLERANCE, input_descriptions
from exufinger.model.build import build_model, check_drive_mode
from exufinger.model.muscle import recruitment
from exufinger.params import Params
from exufinger.simulation.runner import Sampler
from exufinger.simulation.stepper import Stepper


class FingerCoSim:
    """The finger as a co-simulation unit: one model, one persistent solver advanced step by step.

    ``inputs`` holds the current input values (the inputs of its tendons, named as
    :data:`~exufinger.cosim.variables.INPUTS`), ``speed`` the internal
    shortening speed per tendon [m/s] (initially ``params.tendon.<T>.speed``, length drive only).
    See the module docstring for how the length input is reconstructed inside a step.
    """

    def __init__(self, params: Params, drive: str = "length"):
        check_drive_mode(drive)
        self.params = params
        self.drive = drive
        self._stepper: Stepper | None = None
        self.reset()

    def reset(self) -> None:
        """Back to t = 0: a freshly built model, inputs zero, speeds from the parameters."""
        if self._stepper is not None:
            self._stepper.finalize()
        self.model = build_model(self.params, self.drive)
        self._stepper = Stepper(self.model)
        self.tendons = self.params.tendons
        self.inputs: dict[str, float] = {name: 0.0 for name in input_descriptions(self.tendons)}
        prefix = {"length": "shortening", "force": "force"}.get(self.drive, self.drive)
        self._input_names = {tn: f"{prefix}_{tn}" for tn in self.tendons}
        """Per tendon, the input the drive reads."""
        self._shortening_names = {tn: f"shortening_{tn}" for tn in self.tendons}
        self.speed: dict[str, float] = {t: self.params.tendon[t].speed for t in self.tendons}
        self._ramp = {t: 0.0 for t in self.tendons}
        self._previous: tuple[float, dict[str, float]] | None = None
        self._sampler = Sampler(self.model)
        position = {name: i for i, name in enumerate(self._sampler.names)}
        absent = len(self._sampler.names)  # the 0.0 appended to the values
        self._output_names = tuple(OUTPUTS)
        self._output_values = operator.itemgetter(*(position.get(name, absent) for name in OUTPUTS))
        """The outputs' values, in :data:`OUTPUTS` order, from the sampler's values with a 0.0 appended (the
        value of every output that is not a signal of these parameters)."""
        self._output_booleans = tuple(name for name, (kind, _, _) in OUTPUTS.items() if kind == "Boolean")
        self._after_step()

    @property
    def stepper(self) -> Stepper:
        """The persistent stepper (RuntimeError before the model is built)."""
        if self._stepper is None:
            raise RuntimeError("the co-simulation has no model yet")
        return self._stepper

    @property
    def time(self) -> float:
        """Current time [s]."""
        return self.stepper.t

    def set_input(self, name: str, value: float) -> None:
        """Set input ``name`` (one of :attr:`inputs`) for the coming steps."""
        if name not in self.inputs:
            raise KeyError(f"unknown input {name!r}; known: {', '.join(self.inputs)}")
        value = float(value)
        if not math.isfinite(value):
            raise ValueError(f"input {name} = {value!r}: not finite")
        self.inputs[name] = value

    @property
    def stop_reached(self) -> bool:
        """True once the watched joint (``simulation.stop_joint``) reached ``simulation.stop_angle_deg``."""
        return self.params.simulation.stop_reached(self._state[0])

    def check_step(self, t: float, dt: float) -> None:
        """Raise ValueError if :meth:`do_step` would refuse ``(t, dt)`` (it then changes nothing)."""
        if not abs(t - self.time) <= TIME_TOLERANCE:
            raise ValueError(f"doStep from t = {t!r} s, but the finger is at t = {self.time!r} s")
        if not (dt > 0 and math.isfinite(dt)):
            raise ValueError(f"communication step must be positive and finite, got {dt!r} s")

    def do_step(self, t: float, dt: float) -> None:
        """Advance from communication point ``t`` [s] by ``dt`` [s] with the current inputs. A ValueError
        (see :meth:`check_step`) leaves the finger unchanged; a :class:`~exufinger.model.build.SimulationError`
        or any other failure during the integration leaves it in an undefined state (restore a saved
        state or :meth:`reset`)."""
        self.check_step(t, dt)
        if dt < TIME_TOLERANCE:
            # below the time resolution (a master's rounding remainder): nothing to compute; the next
            # communication point, t + dt, is within the tolerance of the finger's time
            return
        drive = self.model.drive
        stepper = self.stepper
        t_now = stepper.t
        inputs, names = self.inputs, self._input_names
        if self.drive == "length":
            previous = self._previous
            for tn in self.tendons:
                u = inputs[names[tn]]
                slope = 0.0
                if previous is not None:
                    t_prev, u_prev = previous
                    slope = (u - u_prev[tn]) / (t_now - t_prev)
                target = u + slope * dt + self._ramp[tn] + self.speed[tn] * dt
                s_now = drive.shortening(tn, t_now)
                drive.s0[tn], drive.v[tn] = s_now, (target - s_now) / dt
            drive.t0 = t_now
        elif self.drive == "force":
            for tn in self.tendons:
                drive.force[tn] = max(0.0, inputs[names[tn]])
        elif self.drive == "excitation":
            for tn in self.tendons:
                drive.muscles[tn].excitation = min(1.0, max(0.0, inputs[names[tn]]))
        else:  # stimulation
            stim = self.params.stimulation
            for tn in self.tendons:
                current = max(0.0, inputs[names[tn]])
                drive.muscles[tn].excitation = recruitment(current, stim.threshold_mA, stim.saturation_mA)
        if self._previous is None:
            # the solver's initial accelerations were computed without the inputs of t = 0: redo them
            # (at t = 0 the Initial configuration is the current one)
            stepper.recompute_accelerations()
        stepper.advance(t_now + dt)
        ramp, speed = self._ramp, self.speed
        for tn in self.tendons:
            ramp[tn] += speed[tn] * dt
        shortening = self._shortening_names
        self._previous = (t_now, {tn: inputs[shortening[tn]] for tn in self.tendons})
        self._after_step()

    def _after_step(self) -> None:
        # the fault checks run every step; the outputs are computed when first read
        self._state = self._sampler.check(self.time)
        self._outputs: dict[str, float | bool] | None = None

    @property
    def outputs(self) -> dict[str, float | bool]:
        """The outputs of :data:`OUTPUTS` now, by name (computed once per communication point)."""
        if self._outputs is None:
            self._outputs = self._compute_outputs()
        return self._outputs

    def _compute_outputs(self) -> dict[str, float | bool]:
        # the outputs are signals of the same name, the Boolean ones recorded as 1.0 / 0.0; a tendon (or
        # muscle) the parameters lack outputs 0 (false), see FMU_TENDONS
        values = self._sampler.values(self.time, self._state)
        values.append(0.0)
        out: dict[str, float | bool] = dict(zip(self._output_names, self._output_values(values)))
        for name in self._output_booleans:
            out[name] = out[name] == 1.0
        return out

    # -- state ---------------------------------------------------------------------------------
    def get_state(self) -> dict[str, Any]:
        """The complete state as plain JSON-serialisable data: Exudyn coordinates, velocities,
        accelerations, algebraic coordinates and the generalized-alpha algorithmic accelerations, the
        reachable part of the 5 ms history, drive, inputs and the input-reconstruction memory."""
        sd = self.model.mbs.systemData
        history = self.model.history
        # entries older than the one before t - delay are never read again
        k = max(0, bisect.bisect_right(history.times, self.time - history.delay) - 1)
        drive = self.model.drive
        return {
            "time": self.time,
            "exudyn": {
                "system": [np.asarray(v).tolist() for v in sd.GetSystemState()],
                "ode2_tt": np.asarray(sd.GetODE2Coordinates_tt()).tolist(),
                "a_algorithmic": np.asarray(self.stepper.solver.GetAAlgorithmic()).tolist(),
                "time": sd.GetTime(),
                "solver_time": self.stepper.solver.it.currentTime,
            },
            "history": {
                "times": history.times[k:],
                "values": [list(v) for v in history.values[k:]],
                "current_delayed": list(history.current_delayed),
            },
            "drive": {
                "s0": dict(drive.s0),
                "v": dict(drive.v),
                "t0": drive.t0,
                "force": dict(drive.force),
                "muscles": {
                    tn: {"excitation": m.excitation, "activation": m.activation.state()}
                    for tn, m in drive.muscles.items()
                },
            },
            "inputs": dict(self.inputs),
            "speed": dict(self.speed),
            "ramp": dict(self._ramp),
            "previous": None if self._previous is None else [self._previous[0], dict(self._previous[1])],
            "stepper": self.stepper.get_state(),
            "last_length": dict(self._sampler.last_length),
            "joint_state": [list(v) for v in self._state],
            "outputs": dict(self.outputs),
        }

    def set_state(self, state: Mapping[str, Any]) -> None:
        """Restore a state of :meth:`get_state` of a finger with the same parameters and drive."""
        self._restore_exudyn(state["exudyn"], state["time"])
        history = self.model.history
        history.times = list(state["history"]["times"])
        history.values = [(float(v[0]), float(v[1]), float(v[2])) for v in state["history"]["values"]]
        d = state["history"]["current_delayed"]
        history.current_delayed = (float(d[0]), float(d[1]), float(d[2]))
        drive = self.model.drive
        drive.s0, drive.v = dict(state["drive"]["s0"]), dict(state["drive"]["v"])
        drive.t0, drive.force = state["drive"]["t0"], dict(state["drive"]["force"])
        for tn, m in state["drive"].get("muscles", {}).items():  # (states of FMUs before the muscles: none)
            drive.muscles[tn].excitation = float(m["excitation"])
            drive.muscles[tn].activation.restore(m["activation"])
        self.inputs = dict(state["inputs"])
        self.speed = dict(state["speed"])
        self._ramp = dict(state["ramp"])
        prev = state["previous"]
        self._previous = None if prev is None else (prev[0], dict(prev[1]))
        self.stepper.set_state(state["stepper"])
        self._sampler.last_length = dict(state["last_length"])
        theta, omega = state["joint_state"]
        self._state = ([float(a) for a in theta], [float(w) for w in omega])
        self._outputs = dict(state["outputs"])

    def _restore_exudyn(self, ex: Mapping[str, Any], t: float) -> None:
        sd = self.model.mbs.systemData
        stepper = self.stepper
        system = [np.array(v, dtype=float) for v in ex["system"]]
        a_alg = np.array(ex["a_algorithmic"], dtype=float)
        # Exudyn has no setter for the algorithmic accelerations: InitializeSolverInitialConditions without
        # computing accelerations copies the Initial configuration to the Current one and takes the
        # accelerations as algorithmic accelerations. Put the state there, then put Initial back.
        initial = exu.ConfigurationType.Initial
        saved_initial = [np.array(v) for v in sd.GetSystemState(initial)]
        saved_initial_tt = np.array(sd.GetODE2Coordinates_tt(initial))
        sd.SetSystemState(system, initial)
        sd.SetODE2Coordinates_tt(a_alg, initial)
        alpha = stepper.settings.timeIntegration.generalizedAlpha
        compute = alpha.computeInitialAccelerations
        alpha.computeInitialAccelerations = False
        try:
            stepper.solver.InitializeSolverInitialConditions(self.model.mbs, stepper.settings)
        finally:
            alpha.computeInitialAccelerations = compute
        sd.SetSystemState(saved_initial, initial)
        sd.SetODE2Coordinates_tt(saved_initial_tt, initial)
        sd.SetSystemState(system)  # the algebraic coordinates were zeroed
        sd.SetODE2Coordinates_tt(np.array(ex["ode2_tt"], dtype=float))
        sd.SetTime(ex["time"])
        # the solver accumulates its own time step by step; it continues from there, not from stepper.t
        stepper.solver.it.currentTime = ex["solver_time"]
        stepper.t = t
