"""Run a scenario: parameters -> model -> stepping with the stop rule ->
:class:`~exufinger.simulation.result.Result`."""

from __future__ import annotations

import math
from typing import Any, Callable, Mapping, Sequence

import exudyn as exu
import numpy as np

from exufinger.model.build import FingerModel, SimulationError, build_model, build_problems
from exufinger.model.kinematics import fingertip_xy
from exufinger.model.routing import RoutingMonitor, beyond_range
from exufinger.params import (
    JOINTS,
    MUSCLE_MODES,
    ParameterError,
    Params,
    as_params,
    brief_repr,
    checked_overrides,
    default_params,
    with_numerics,
    with_overrides,
)
from exufinger.simulation import scenarios
from exufinger.simulation.result import Result
from exufinger.simulation.signals import row_names
from exufinger.simulation.stepper import Stepper

SLACK_TENSION = 0.0
"""A rope whose force is at or below this [N] is reported slack."""


def scenario_params(name: str, params: Params | None = None, overrides: Mapping[str, Any] | None = None) -> Params:
    """The resolved parameters of scenario ``name``: base params (the scenario's packaged preset if None), then
    ``overrides``, then the scenario's own overrides computed from those (so that e.g. a +50 % radius
    scenario scales your radius). A key the scenario sets cannot be overridden (ParameterError): it is
    the experiment."""
    scenario = scenarios.get(name)
    base = with_overrides(params if params is not None else default_params(scenario.preset), overrides)
    own = scenario.overrides(base)
    clashes = [
        f"{key}: {set_key} is set by scenario {name} (to {brief_repr(own[set_key], 60)}); to change it, write the "
        f"scenario's parameters (`exufinger params {name} --json > p.json`) and run them with a scenario that sets no "
        f"parameter (`exufinger run fig6-passive --params p.json --set ...`)"
        for key in (overrides or {})
        for set_key in own
        if key == set_key or set_key.startswith(key + ".") or key.startswith(set_key + ".")
    ]
    if clashes:
        raise ParameterError(clashes)
    return with_overrides(base, own)


def _kwargs_to_overrides(kw: Mapping[str, Any]) -> dict[str, Any]:
    return {k.replace("__", "."): v for k, v in kw.items()}


MAX_JOINT_RATE_DEG_S = 10000.0
"""Fastest joint rate [deg/s] a run may reach before it is refused as unphysical: 30 times the fastest of the
paper's runs (327 deg/s, Fig. 5) and above the few thousand deg/s of the fastest human finger motions."""
RANGE_MARGIN_DEG = 20.0
"""With ``joint_limits``, how far [deg] a joint may be pressed past its range before the run is refused as
unphysical (a length drive pulling on up to the 1 kN tension bound presses them less than 1 deg past)."""


UNLIMITED_MARGIN_DEG = 45.0
"""Without ``joint_limits``, how far [deg] past the anatomical ends of the ``joint_limits`` table a joint may
go before the run is refused as a posture no finger can take (e.g. a PIP folded to 180 deg)."""
MAX_TENSION_N = 1000.0
"""Largest rope tension [N] a run may reach before it is refused: a plausibility bound, not a physiological
value (the paper's runs stay below 5 N, the strongest human pinch is some tens of N); beyond it the drive
asks more of a tendon than it can carry."""
STOP_OVERSHOOT_DEG = 5.0
"""Largest overshoot [deg] of the stop angle within one output interval: beyond it the stop is not resolved
(the paper's runs overshoot by about 0.1 deg)."""


class Sampler:
    """Reads every signal of :data:`~exufinger.simulation.signals.SIGNAL_UNITS` from a model, after checking that the
    posture is inside the range the tendon routing can wrap and that no rope length jumped. The scenario
    runner (:class:`Recorder`) and the co-simulation class share it."""

    def __init__(self, model: FingerModel):
        self.model = model
        self.tendons = model.tendons
        self._routing = RoutingMonitor(model.params, model.paths)
        watched = self._routing.tendons
        self.last_length: dict[str, float | None] = {t: model.initial_path_length[t] for t in watched}
        """Path length [m] of each palmar rope at the previous check, None if that check passed by the routing
        monitor's intervals (part of a co-simulation state)."""
        radii = [el.radius for t in watched for el in model.paths[t] if el.radius > 0]
        # a rope that jumps over a sheave changes its length by 2*pi*r at once
        self._jump = math.pi * min(radii) if radii else math.inf
        self.muscles = tuple(t for t in self.tendons if t in model.drive.muscles)
        """The tendons with a muscle (their muscle signals are recorded)."""
        self._checked: tuple[list[float], list[float]] | None = None
        self._tensions: dict[str, float] = {}
        """The state :meth:`check` returned last and its rope tensions (reused by :meth:`signals`)."""
        lim = model.params.joint_limits
        margin = RANGE_MARGIN_DEG if lim.enabled else UNLIMITED_MARGIN_DEG
        self._bounds = (
            tuple(math.radians(lim.joint(j).extension_deg - margin) for j in JOINTS),
            tuple(math.radians(lim.joint(j).flexion_deg + margin) for j in JOINTS),
            math.radians(MAX_JOINT_RATE_DEG_S),
        )
        """(lowest angles, highest angles, fastest rate) [rad, rad/s] of a plausible state."""
        self._tendon_plan = tuple(
            (tn, model.drive.prescribed(tn), model.initial_path_length[tn], model.params.tendon[tn].slack)
            for tn in self.tendons
        )
        """Per tendon: name, shortening prescribed by the drive, initial path length [m], slack [m]."""
        self._coordinates: tuple[list[float], list[float]] = ([], [])
        """The coordinates :meth:`check` read last."""
        self.names = row_names(self.tendons, self.muscles)
        """The signal names, in the order of :meth:`values`."""

    def check(self, t: float) -> tuple[list[float], list[float]]:
        """The joint angles (MCP, PIP, DIP) [rad] and rates [rad/s] now, time ``t`` [s], as float lists, after
        the fault checks: the posture inside the range the routing can wrap, no rope length jump, a finite
        state, no rope tension above :data:`MAX_TENSION_N`, a plausible posture and rate. Raises
        SimulationError on a fault."""
        m = self.model
        coordinates = self._coordinates = m.coordinates()
        theta, omega = m.joint_angles(coordinates)
        problem = self._routing.check(theta)
        if problem is not None:
            hint = " (the initial posture: see initial.MCP_deg, initial.PIP_deg, initial.DIP_deg)" if t == 0.0 else ""
            raise SimulationError(f"{problem[1]} at t = {t:.4f} s{hint}", time=t, where=problem[0])
        if self._routing.passed_by_intervals:
            # every wrap stayed in range: no length jump is possible, and none is looked for
            if any(v is not None for v in self.last_length.values()):
                self.last_length = {tn: None for tn in self.last_length}
        else:
            # (the moment-arm ropes' length is linear in the angles and cannot jump; the routing check above
            # is what stops them)
            for tn in self.last_length:
                length = m.rope_length(tn, (theta, omega))
                last = self.last_length[tn]
                if last is not None and abs(length - last) > self._jump:
                    raise SimulationError(
                        f"tendon {tn}: path length jumped by {1e3 * (length - last):.2f} mm at "
                        f"t = {t:.4f} s: the posture (MCP {math.degrees(theta[0]):.1f}, "
                        f"PIP {math.degrees(theta[1]):.1f}, "
                        f"DIP {math.degrees(theta[2]):.1f} deg) left the range its sheaves can wrap "
                        f"({beyond_range(m.params, theta)})",
                        time=t,
                        where=tn,
                    )
                self.last_length[tn] = length
        if not math.isfinite(theta[0] + theta[1] + theta[2] + omega[0] + omega[1] + omega[2]):  # nan and inf propagate
            raise SimulationError(f"non-finite state at t = {t:.4f} s (solver diverged)", time=t)
        self._check_tensions(t, theta, omega, coordinates)
        lo, hi, rate = self._bounds
        self._checked = (theta, omega)
        if (
            abs(omega[0]) > rate
            or abs(omega[1]) > rate
            or abs(omega[2]) > rate
            or not lo[0] <= theta[0] <= hi[0]
            or not lo[1] <= theta[1] <= hi[1]
            or not lo[2] <= theta[2] <= hi[2]
        ):
            self._refuse_unphysical(t, theta, omega)
        return self._checked

    def _check_tensions(self, t: float, theta, omega, coordinates) -> None:
        """SimulationError if a rope carries more than :data:`MAX_TENSION_N`; keeps the tensions for
        :meth:`signals` of the same instant."""
        self._tensions = self.model.rope_tensions((theta, omega), coordinates)
        for tn, tension in self._tensions.items():
            if tension > MAX_TENSION_N:
                raise SimulationError(
                    f"tendon {tn}: tension {tension:.4g} N at t = {t:.4f} s, more than a tendon can carry "
                    f"(limit {MAX_TENSION_N:g} N): check the tendon speeds or forces, rope.axial_stiffness and "
                    f"rope.axial_damping",
                    time=t,
                    where=tn,
                )

    def _refuse_unphysical(self, t: float, theta, omega) -> None:
        """SimulationError for a state no finger can be in: a joint faster than :data:`MAX_JOINT_RATE_DEG_S`,
        or further past its range than :data:`RANGE_MARGIN_DEG` (:data:`UNLIMITED_MARGIN_DEG` without the limits)."""
        m = self.model
        tensions = ", ".join(f"{tn} {f:.4g}" for tn, f in m.rope_tensions((theta, omega)).items())
        hint = (
            f"(rope tensions {tensions} N): the drive is more than the model resolves or a finger can take; "
            f"check the tendon speeds or forces, rope.axial_stiffness and rope.axial_damping"
        )
        k = max(range(3), key=lambda i: abs(omega[i]))
        if abs(omega[k]) > self._bounds[2]:
            raise SimulationError(
                f"{JOINTS[k]} moves at {math.degrees(omega[k]):.0f} deg/s at t = {t:.4f} s, faster than any finger "
                f"joint (limit {MAX_JOINT_RATE_DEG_S:.0f} deg/s) {hint}",
                time=t,
                where=JOINTS[k],
            )
        lim = m.params.joint_limits
        lowest, highest, _ = self._bounds  # the very test check() made
        for i, j in enumerate(JOINTS):
            if not lowest[i] <= theta[i] <= highest[i]:
                angle = math.degrees(theta[i])
                lo, hi = lim.joint(j).extension_deg, lim.joint(j).flexion_deg
                end, side = (hi, "flexion") if angle > hi else (lo, "extension")
                raise SimulationError(
                    f"{j} at {angle:.1f} deg at t = {t:.4f} s, {abs(angle - end):.1f} deg past its {side} end "
                    f"({end:g} deg, joint_limits.{j}): a posture no finger can take {hint}",
                    time=t,
                    where=j,
                )

    def signals(self, t: float, state: tuple[Sequence[float], Sequence[float]]) -> dict[str, float]:
        """Every signal now, time ``t`` [s], from the :meth:`check` result ``state`` of this instant."""
        return dict(zip(self.names, self.values(t, state)))

    def values(self, t: float, state: tuple[Sequence[float], Sequence[float]]) -> list[float]:
        """The signals of :meth:`signals` as a list in the order of :attr:`names` (what the recorder keeps:
        this runs once per sample)."""
        m = self.model
        if state is self._checked:
            th, om = state
            tensions = self._tensions
            q, v = self._coordinates
        else:
            th, om = [float(a) for a in state[0]], [float(w) for w in state[1]]
            tensions = m.rope_tensions((th, om))
            state = (th, om)
            q, v = m.coordinates()
        degrees = math.degrees
        row = [th[0], degrees(th[0]), om[0], th[1], degrees(th[1]), om[1], th[2], degrees(th[2]), om[2]]
        drive = m.drive
        coordinates = (q, v)
        for tn, prescribed, initial, slack in self._tendon_plan:
            length = m.rope_length(tn, state)
            tension = tensions[tn]
            if prescribed:
                shortening = drive.shortening(tn, t)
            else:
                shortening = initial + slack - m.rope_rest_length(tn, t, coordinates)
            row += (tension, length, initial - length, shortening, 1.0 if tension <= SLACK_TENSION else 0.0)
        row += fingertip_xy(m.params, th)
        row += m.passive_torque_list(t, state)
        if self.muscles:
            pulling = drive.mode in MUSCLE_MODES
            for tn in self.muscles:
                muscle = drive.muscles[tn]
                s, s_t = m.drive_coordinate(tn, t, coordinates)
                # the fibres follow the rope's end in every drive; the muscle pulls only in the muscle drives
                lm, vm, _ = muscle.law.fiber(muscle.length0 - s, -s_t)
                row += (
                    drive.excitation(tn, t),
                    muscle.activation.at(t) if pulling else 0.0,
                    lm,
                    vm,
                    muscle.force(t, s, s_t) if pulling else 0.0,
                )
        # (nan and inf propagate through the sum; it overflows only where a value is near the float range)
        if not math.isfinite(sum(row)) and not all(math.isfinite(v) for v in row):
            raise SimulationError(f"non-finite state at t = {t:.4f} s (solver diverged)", time=t)
        return row


class Recorder:
    """Samples a model's signals (:class:`Sampler`) into a list of rows."""

    def __init__(self, model: FingerModel):
        self.model = model
        self.sampler = Sampler(model)
        self.time: list[float] = []
        self.rows: list[list[float]] = []
        """One row of signals per sample, in the order of the sampler's ``names``."""
        self._index = {name: i for i, name in enumerate(self.sampler.names)}

    def sample(self, t: float) -> list[float]:
        """Check and record the signals at time ``t`` [s] (:meth:`Sampler.check`); the row recorded."""
        sampler = self.sampler
        row = sampler.values(t, sampler.check(t))
        self.time.append(t)
        self.rows.append(row)
        return row

    def index(self, name: str) -> int:
        """Position of signal ``name`` in a recorded row."""
        return self._index[name]

    def column(self, name: str) -> list[float]:
        """Signal ``name`` at every recorded sample."""
        i = self._index[name]
        return [row[i] for row in self.rows]

    def result(self, scenario: str, stop_reason: str, params: Params, meta: dict | None = None) -> Result:
        names = self.sampler.names
        table = np.array(self.rows, dtype=float).reshape(len(self.rows), len(names)).T.copy()
        return Result(
            scenario=scenario,
            time=np.array(self.time),
            signals=dict(zip(names, table)),
            stop_reason=stop_reason,
            params=params,
            meta=meta or {},
        )


def run_params(
    params: Params, scenario: str = "custom", customize: Callable[[FingerModel], None] | None = None
) -> Result:
    """Simulate ``params`` with the constant-speed shortening of the paper until the stop rule.

    ``customize(model)`` may add Exudyn items to ``model.mbs`` before the solver starts (it must
    call ``model.mbs.Assemble()`` again if it adds any); :meth:`FingerModel.marker` attaches them to a
    segment on either chain (``simulation.chain``).
    """
    model = build_model(as_params(params))
    if customize is not None:
        try:
            customize(model)
        except exu.ModelError as e:
            if model.tree and "KinematicTree" in str(e):
                raise exu.ModelError(
                    f"{e}\nThe phalanges of this model are one ObjectKinematicTree (simulation.chain = "
                    f"{model.params.simulation.chain!r}), which takes no body markers: attach items with "
                    f"model.marker(segment, point), or set simulation.chain = 'bodies'"
                ) from e
            raise
    return run_model(model, scenario)


def _last_state(rec: Recorder) -> str:
    """The last recorded sample in words, for a failure that names no joint or tendon itself."""
    last = rec.rows[-1]
    angles = ", ".join(f"{j} {last[rec.index(f'theta_{j}_deg')]:.1f}" for j in JOINTS)
    # a slack rope carries at most the regularisation force in compression: shown as 0
    tensions = ", ".join(f"{tn} {max(0.0, last[rec.index(f'tension_{tn}')]):.3g}" for tn in rec.sampler.tendons)
    return f"last sample at t = {rec.time[-1]:.4f} s: {angles} deg, tension {tensions} N"


def _check_overshoot(rec: Recorder, sim: Any) -> None:
    """SimulationError if a watched joint passed the stop angle by more than :data:`STOP_OVERSHOOT_DEG` in
    the last output interval (the stop time is then not resolved)."""
    for j in sim.watched_joints():
        angles = rec.column(f"theta_{j}_deg")
        past = angles[-1] - sim.stop_angle_deg
        if past > STOP_OVERSHOOT_DEG and (len(angles) < 2 or angles[-2] < sim.stop_angle_deg):
            raise SimulationError(
                f"{j} passed the stop angle ({sim.stop_angle_deg:g} deg) by {past:.1f} deg within one output "
                f"interval (t = {rec.time[-1]:.4f} s): the drive is too fast for the stop to be resolved; lower "
                f"the tendon speeds or simulation.output_interval",
                time=rec.time[-1],
                where=j,
            )


def run_problems(params: Params) -> list[str]:
    """What keeps a run with the stop rule from meaning anything, one line each: a watched joint that starts
    at or past the stop angle (the run would stop at t = 0)."""
    sim = params.simulation
    return [
        f"simulation.stop_angle_deg = {sim.stop_angle_deg!r}: not above the initial {j} angle "
        f"(initial.{j}_deg = {a!r}): the run would stop at t = 0"
        for j, a in zip(JOINTS, params.initial.angles_deg())
        if j in sim.watched_joints() and a >= sim.stop_angle_deg
    ]


def start_problems(params: Params) -> list[str]:
    """Why a run of ``params`` cannot start, checked before any build: what the model refuses
    (:func:`~exufinger.model.build.build_problems`) or, if nothing, what the stop rule refuses
    (:func:`run_problems`)."""
    return build_problems(params) or run_problems(params)


def run_model(model: FingerModel, scenario: str = "custom") -> Result:
    """Step an already built model (length drive set up in ``model.drive``) until the stop rule."""
    params = model.params
    sim = params.simulation
    stepper = Stepper(model)
    rec = Recorder(model)
    n_out = int(math.floor(sim.t_end / sim.output_interval + 1e-9))
    reason = "t_end"
    problems = run_problems(params)
    if problems:
        stepper.finalize()
        raise ParameterError(problems)
    try:
        rec.sample(0.0)
        angle = [rec.index(f"theta_{j}") for j in JOINTS]
        for k in range(1, n_out + 1):
            t = k * sim.output_interval
            stepper.advance(t)
            row = rec.sample(stepper.t)
            if sim.stop_reached([row[angle[0]], row[angle[1]], row[angle[2]]]):
                reason = "stop_angle"
                _check_overshoot(rec, sim)
                break
        # one slack rope in a run cut short is a result (FDS stays slack for a while in Fig. 6); no rope
        # ever taut means nothing pulled the finger
        # (in the force and muscle drives a run without tension is a result: the commands were zero)
        shortened = [tn for tn in model.tendons if model.drive.prescribed(tn)]
        if (
            shortened
            and reason == "t_end"
            and all(max(rec.column(f"tension_{tn}")) <= SLACK_TENSION for tn in shortened)
        ):
            ropes = ", ".join(
                f"{tn} (slack {1e3 * params.tendon[tn].slack:g} mm, shortening speed {params.tendon[tn].speed:g} m/s)"
                for tn in shortened
            )
            raise SimulationError(
                f"no tendon became taut before the time limit simulation.t_end = {sim.t_end:g} s: {ropes}",
                time=stepper.t,
                where=",".join(shortened),
            )
    except SimulationError as exc:
        if exc.where is None and rec.time:
            exc.args = (f"{exc}; {_last_state(rec)}",)
        exc.partial = rec.result(scenario, "error", params, {"error": str(exc)}) if rec.time else None
        raise
    finally:
        stepper.finalize()
    return rec.result(scenario, reason, params, {"model": model})


def simulate(
    scenario: str = "fig6-passive",
    params: Params | None = None,
    overrides: Mapping[str, Any] | None = None,
    *,
    preset: str | None = None,
    numerics: str | None = None,
    **kw: Any,
) -> Result:
    """Run a registered scenario and return its :class:`Result`.

    ``params``: the starting parameters, or ``preset``: the name of a packaged preset
    (:data:`exufinger.params.PRESETS`; default: the scenario's), not both. ``numerics``: 'fast' or 'reference'
    (:data:`exufinger.params.NUMERICS`) on top of them (None: as they are; the packaged presets have the fast
    ones). ``overrides`` are dotted keys (``{"tendon.FDS.speed": 0.03}``), applied after ``numerics``;
    keyword arguments use ``__`` for the dots (``tendon__FDS__speed=0.03``).
    """
    if preset is not None:
        if params is not None:
            raise ParameterError([f"preset = {preset!r} and params: give one of them"])
        params = default_params(preset)
    if numerics is not None:
        params = with_numerics(
            params if params is not None else default_params(scenarios.get(scenario).preset), numerics
        )
    merged = dict(checked_overrides(overrides))
    keywords = _kwargs_to_overrides(kw)
    twice = sorted(set(merged) & set(keywords))
    if twice:
        raise ParameterError([f"{k}: given both in overrides and as a keyword argument; give it once" for k in twice])
    merged.update(keywords)
    resolved = scenario_params(scenario, params, merged)
    return run_params(resolved, scenario)
