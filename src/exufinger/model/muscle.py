"""Hill-type musculotendon model of FDS and FDP: the one place for the muscle curves, the activation dynamics
and the recruitment curve of electrical stimulation.

Curves: De Groote, Kinney, Rao & Fregly (2016), Ann Biomed Eng 44:2922-2936, with the coefficients of
OpenSim's ``DeGrooteFregly2016Muscle`` (opensim-core, ``DeGrooteFregly2016Muscle.h``), which rescales them so
that f_L(1) = 1, f_V(0) = 1 and f_V(-1) = 0 exactly (docs/research/LITERATURE_NOTES.md, section 5).
Normalised quantities: fibre length l~ = l_M / l_opt, fibre velocity v~ = v_M / (v_max l_opt) (negative
while shortening), force f = F / F_max.

Tendon: rigid (the rope of the model is the tendon, with the rope's own axial stiffness), so the fibre
length follows from the musculotendon length, l_M cos(alpha) = l_MT - l_TS, with a pennation angle alpha
of constant fibre-bundle height l_opt sin(alpha_opt) (the usual constant-thickness assumption). See
docs/MUSCLE.md for what the rigid tendon neglects.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Callable

import numpy as np

# --- De Groote et al. 2016 curves (OpenSim DeGrooteFregly2016Muscle coefficients) ---------------------------

ACTIVE_FL = (
    (0.8150671134243542, 1.055033428970575, 0.162384573599574, 0.063303448465465),
    (0.433004984392647, 0.716775413397760, -0.029947116970696, 0.200356847296188),
    (0.1, 1.0, 0.353553390593274, 0.0),
)
"""(b1, b2, b3, b4) of each of the three Gaussians of the active force-length curve."""
FV = (-0.3211346127989808, -8.149, -0.374, 0.8825327733249912)
"""(d1, d2, d3, d4) of the force-velocity curve."""
PASSIVE_KPE = 4.0
"""Shape of the passive force-length curve."""
PASSIVE_E0 = 0.6
"""Fibre strain at which the passive force is F_max."""
MIN_FIBER_LENGTH = 0.2
"""Normalised fibre length below which the curves are not evaluated (OpenSim bounds it to [0.2, 1.8])."""
MAX_FIBER_LENGTH = 1.8


class _Floats:
    """The operations the curves use, on floats (:mod:`exufinger.model.symbolic` passes exudyn.symbolic's)."""

    exp, sqrt, asinh = staticmethod(math.exp), staticmethod(math.sqrt), staticmethod(math.asinh)
    min, max = staticmethod(min), staticmethod(max)


FLOATS = _Floats()


def active_force_length(lm: Any, ops: Any = FLOATS) -> Any:
    """Active force-length factor f_L at normalised fibre length ``lm`` (1 at l~ = 1)."""
    total = 0.0
    for b1, b2, b3, b4 in ACTIVE_FL:
        total = total + b1 * ops.exp(-0.5 * (lm - b2) ** 2 / (b3 + b4 * lm) ** 2)
    return total


def passive_force_length(lm: Any, ops: Any = FLOATS) -> Any:
    """Passive fibre force f_PE at normalised fibre length ``lm`` (0 at l~ = 0.2, 1 at l~ = 1 + e0)."""
    offset = math.exp(PASSIVE_KPE * (MIN_FIBER_LENGTH - 1.0) / PASSIVE_E0)
    return (ops.exp(PASSIVE_KPE * (lm - 1.0) / PASSIVE_E0) - offset) / (math.exp(PASSIVE_KPE) - offset)


def force_velocity(vm: Any, ops: Any = FLOATS) -> Any:
    """Force-velocity factor f_V at normalised fibre velocity ``vm`` (-1: maximal shortening, f_V = 0;
    0: isometric, 1; lengthening rises towards the eccentric plateau, 1.794 at +1)."""
    d1, d2, d3, d4 = FV
    return d1 * ops.asinh(d2 * vm + d3) + d4  # asinh(x) = ln(x + sqrt(x^2 + 1)), without its cancellation


# --- activation dynamics ------------------------------------------------------------------------------------

ACTIVATION_SMOOTHING = 0.1
"""b of the tanh switch between activation and deactivation (De Groote et al. 2016)."""


def activation_rate(excitation: float, activation: float, tau_act: float, tau_deact: float) -> float:
    """da/dt [1/s] of the first-order activation dynamics of De Groote et al. 2016 (a smooth form of Thelen
    2003's): time constant ``tau_act`` (0.5 + 1.5 a) [s] while a rises, ``tau_deact`` / (0.5 + 1.5 a) while it
    falls; steady state a = excitation."""
    f = 0.5 * math.tanh(ACTIVATION_SMOOTHING * (excitation - activation))
    z = 0.5 + 1.5 * activation
    return ((f + 0.5) / (tau_act * z) + (0.5 - f) * z / tau_deact) * (excitation - activation)


ACTIVATION_SUBSTEPS_PER_TAU = 15
"""RK4 substeps of the activation integration per shortest time constant it meets, min(tau_act, tau_deact)/2
(0.5 ms at the defaults; error below 1e-5, tests/test_muscle.py checks against a 1 us reference)."""


class Activation:
    """The activation a(t) of one muscle over the interval the solver steps next: integrated ahead from the
    excitation (RK4 substeps), then read linearly between the interval's ends (the Python and the symbolic
    muscle forces read the same). Excitation depends on time only, so a(t) does not depend on the mechanics
    and can be integrated ahead of the solver."""

    def __init__(self, tau_act: float, tau_deact: float, a0: float = 0.0, t0: float = 0.0):
        self.tau_act, self.tau_deact = tau_act, tau_deact
        self.substep = min(tau_act, tau_deact) / 2 / ACTIVATION_SUBSTEPS_PER_TAU
        """Largest RK4 step [s]."""
        self.t0, self.a0 = float(t0), float(a0)
        self.t, self.a = float(t0), float(a0)
        """End [s] of the interval and the activation there."""

    def _substeps(self, t1: float) -> tuple[int, float]:
        """Number and length [s] of the RK4 substeps from :attr:`t` to ``t1`` [s]."""
        n = max(1, math.ceil((t1 - self.t) / self.substep - 1e-9))
        return n, (t1 - self.t) / n

    def excitation_times(self, t1: float) -> list[float]:
        """The times [s] at which :meth:`advance` to ``t1`` reads the excitation: every half substep from
        :attr:`t` to ``t1``."""
        n, h = self._substeps(t1)
        t0, half = self.t, 0.5 * h
        return [t0 + half * k for k in range(2 * n + 1)]

    def advance(
        self, t1: float, excitation: float | list[float] | tuple[float, ...] | Callable[[np.ndarray], np.ndarray]
    ) -> None:
        """Integrate from :attr:`t` to ``t1`` [s] with ``excitation``: a constant, the excitations at the
        :meth:`excitation_times` (a list or tuple), or a function of an array of times [s] returning the
        excitations there; [t, t1] becomes the interval :meth:`at` reads."""
        t0, a = self.t, self.a
        n, h = self._substeps(t1)
        if callable(excitation):
            e = [float(v) for v in excitation(t0 + 0.5 * h * np.arange(2 * n + 1))]
        elif isinstance(excitation, (list, tuple)):
            e = [float(v) for v in excitation]
            if len(e) != 2 * n + 1:
                raise ValueError(f"{len(e)} excitations for {2 * n + 1} excitation times")
        else:
            e = [float(excitation)] * (2 * n + 1)
        ta, td = self.tau_act, self.tau_deact
        for k in range(n):
            e0, em, e1 = e[2 * k], e[2 * k + 1], e[2 * k + 2]
            k1 = activation_rate(e0, a, ta, td)
            k2 = activation_rate(em, a + h / 2 * k1, ta, td)
            k3 = activation_rate(em, a + h / 2 * k2, ta, td)
            k4 = activation_rate(e1, a + h * k3, ta, td)
            a = min(1.0, max(0.0, a + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)))
        self.t0, self.a0, self.t, self.a = t0, self.a, float(t1), a

    def at(self, t: float) -> float:
        """Activation at time ``t`` [s]: linear inside the interval, held at its ends outside."""
        if t >= self.t:
            return self.a
        if t <= self.t0:
            return self.a0
        return self.a0 + (self.a - self.a0) * (t - self.t0) / (self.t - self.t0)

    def state(self) -> list[float]:
        """The interval as [t0 [s], a0, t1 [s], a1] (what :meth:`restore` takes)."""
        return [self.t0, self.a0, self.t, self.a]

    def restore(self, state: list[float]) -> None:
        """Continue from a :meth:`state`."""
        self.t0, self.a0, self.t, self.a = (float(v) for v in state)


# --- recruitment ----------------------------------------------------------------------------------------------


def recruitment(current_mA: Any, threshold_mA: float, saturation_mA: float) -> Any:
    """Excitation (0..1) that a stimulation current ``current_mA`` [mA] gives (a number or an array): 0 up to
    ``threshold_mA``, 1 from ``saturation_mA`` on, a smooth S-curve (cubic smoothstep) between: the sigmoidal
    recruitment curve of electrically stimulated muscle (e.g. Durfee & MacLean 1989, J Biomech Eng 111:296)
    with a threshold and a saturation as its two documented parameters."""
    if isinstance(current_mA, (float, int)):  # the per-sample call: plain floats, the same arithmetic
        x = (float(current_mA) - threshold_mA) / (saturation_mA - threshold_mA)
        x = 0.0 if x < 0.0 else (1.0 if x > 1.0 else x)  # as np.clip: nan stays nan
        return x * x * (3.0 - 2.0 * x)
    x = np.clip((np.asarray(current_mA, dtype=float) - threshold_mA) / (saturation_mA - threshold_mA), 0.0, 1.0)
    y = x * x * (3.0 - 2.0 * x)
    return float(y) if y.ndim == 0 else y


# --- the musculotendon unit -----------------------------------------------------------------------------------


@dataclass(frozen=True)
class MuscleState:
    """One muscle's state at an instant: fibre length [m], fibre velocity [m/s, negative shortening], pennation
    [rad] and the force along the tendon [N]."""

    fiber_length: float
    fiber_velocity: float
    pennation: float
    force: float


@dataclass(frozen=True)
class Musculotendon:
    """A Hill-type muscle with a rigid tendon. SI units: forces N, lengths m, velocity ``max_velocity`` in
    optimal fibre lengths per s, pennation at optimal fibre length ``pennation`` rad."""

    max_force: float
    optimal_fiber_length: float
    tendon_slack_length: float
    pennation: float
    max_velocity: float
    passive_fiber: bool = False
    fiber_damping: float = 0.0
    """beta: a damping force beta F_max v~ while the fibres lengthen (none while they shorten)."""

    def fiber(self, length: Any, velocity: Any, ops: Any = FLOATS) -> tuple[Any, Any, Any]:
        """Fibre length [m], fibre velocity [m/s] and cos(pennation) at musculotendon length ``length`` [m]
        and lengthening rate ``velocity`` [m/s] (constant fibre-bundle height; cos = 0 once the musculotendon
        is no longer than its tendon)."""
        height = self.optimal_fiber_length * math.sin(self.pennation)
        along = length - self.tendon_slack_length
        lm = ops.sqrt(along * along + height * height + 1e-30)
        cos_a = ops.max(along, 0.0) / lm
        return lm, velocity * cos_a, cos_a

    def force(self, activation: Any, length: Any, velocity: Any, ops: Any = FLOATS) -> Any:
        """Force along the tendon [N] at ``activation`` (0..1), musculotendon length ``length`` [m] and
        lengthening rate ``velocity`` [m/s]: F_max (a f_L f_V + f_PE + beta max(v~, 0)) cos(alpha), tension
        only (f_PE with ``passive_fiber``, beta = ``fiber_damping``). ``ops``: the
        operations on floats (default) or exudyn.symbolic's (the same expression recorded)."""
        lopt = self.optimal_fiber_length
        lm, vm, cos_a = self.fiber(length, velocity, ops)
        lm_n = ops.min(MAX_FIBER_LENGTH, ops.max(MIN_FIBER_LENGTH, lm / lopt))
        vm_n = vm / (self.max_velocity * lopt)
        f = activation * active_force_length(lm_n, ops) * ops.max(0.0, force_velocity(vm_n, ops))
        if self.passive_fiber:
            f = f + passive_force_length(lm_n, ops)
        if self.fiber_damping:
            f = f + self.fiber_damping * ops.max(0.0, vm_n)
        return self.max_force * ops.max(0.0, f) * cos_a

    def state(self, activation: float, length: float, velocity: float) -> MuscleState:
        """The muscle at ``activation`` (0..1), musculotendon length ``length`` [m] and lengthening rate
        ``velocity`` [m/s] (floats)."""
        lm, vm, cos_a = self.fiber(length, velocity)
        return MuscleState(lm, vm, math.acos(min(1.0, cos_a)), self.force(activation, length, velocity))
