"""Time integration of the reference with scipy, the delayed angle of eq. (1) from a history buffer.

The delay term makes eq. (1) a delay differential equation. The integrator is stepped by hand
(scipy's OdeSolver interface) with steps no longer than half the delay, and each accepted step's
dense output is kept: theta(t - d) is then always inside an accepted step (method of steps), or
before t = 0, where it is the initial posture.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass

import numpy as np
from scipy import integrate

from .dynamics import Chain, PassiveTorques, Rope
from .geometry import JOINTS, TendonPath

TENDONS = ("FDS", "FDP")


class History:
    """Dense output of the accepted steps; :meth:`delayed` gives theta(t - delay) [rad]."""

    def __init__(self, theta0, delay: float):
        self.theta0 = np.array(theta0, dtype=float)
        self.delay = delay
        self.ends: list[float] = []
        self.pieces: list = []

    def add(self, t_end: float, dense) -> None:
        self.ends.append(t_end)
        self.pieces.append(dense)
        # a piece ending before the oldest time any delayed lookup can still reach is never read again
        while len(self.ends) > 2 and self.ends[1] < t_end - 2.0 * self.delay:
            del self.ends[0], self.pieces[0]

    def delayed(self, t: float) -> np.ndarray:
        td = t - self.delay
        if td <= 0.0 or not self.pieces:
            return self.theta0
        k = bisect.bisect_left(self.ends, td)
        if k == len(self.ends):
            raise RuntimeError(f"delayed time {td} s is not yet integrated (step longer than the delay?)")
        return self.pieces[k](td)[:3]


class Finger:
    """Right-hand side of the reference model for one exported parameter set (length drive)."""

    def __init__(self, export: dict):
        p = export["params"]
        self.export = export
        self.chain = Chain(export)
        self.passive = PassiveTorques(export)
        self.rope = Rope(export)
        self.theta0 = np.radians([p["initial"][f"{j}_deg"] for j in JOINTS])
        self.speed = {t: float(p["tendon"][t]["speed"]) for t in TENDONS}
        self.slack = {t: float(p["tendon"][t]["slack"]) for t in TENDONS}
        self.paths = {t: TendonPath(export, t) for t in TENDONS}
        self.initial_length = {t: self.paths[t].geometry(self.theta0)[0] for t in TENDONS}
        self.history = History(self.theta0, self.passive.delay)

    def rest_length(self, tendon: str, t: float) -> float:
        """L0(t) = L_path(0) + slack - speed * t [m]."""
        return self.initial_length[tendon] + self.slack[tendon] - self.speed[tendon] * t

    def tendon_state(self, tendon: str, t: float, theta, omega) -> tuple[float, float, np.ndarray]:
        """Path length [m], rope force [N] and dL/dtheta [m/rad] of ``tendon``."""
        L, grad = self.paths[tendon].geometry(theta)
        F = self.rope.force(L, float(grad @ omega), self.rest_length(tendon, t), -self.speed[tendon])
        return L, F, grad

    def rhs(self, t: float, y: np.ndarray) -> np.ndarray:
        theta, omega = y[:3], y[3:]
        M, bias = self.chain.mass_matrix_and_bias(theta, omega)
        Q = self.passive.torques(theta, omega, self.history.delayed(t))
        for tendon in TENDONS:
            _, F, grad = self.tendon_state(tendon, t, theta, omega)
            Q = Q - F * grad
        return np.concatenate([omega, np.linalg.solve(M, Q - bias)])


@dataclass
class ReferenceResult:
    """Samples on the output grid: ``time`` [s], ``theta``/``omega`` (n, 3) [rad, rad/s] in the order
    MCP, PIP, DIP, per tendon ``tension`` [N] and ``path_length`` [m]."""

    time: np.ndarray
    theta: np.ndarray
    omega: np.ndarray
    tension: dict[str, np.ndarray]
    path_length: dict[str, np.ndarray]
    stop_reason: str

    @property
    def theta_deg(self) -> np.ndarray:
        return np.degrees(self.theta)

    @property
    def t_stop(self) -> float:
        return float(self.time[-1])


def simulate(
    export: dict, method: str = "LSODA", rtol: float = 1e-8, atol: float = 1e-10, t_end: float | None = None
) -> ReferenceResult:
    """Integrate from the initial posture at rest, sampling every ``simulation.output_interval``, until
    the stop rule (the watched joint at or beyond ``stop_angle_deg`` at a sample) or ``t_end``."""
    sim = export["params"]["simulation"]
    finger = Finger(export)
    t_end = float(sim["t_end"]) if t_end is None else t_end
    dt = float(sim["output_interval"])
    watched = range(3) if sim["stop_joint"] == "any" else [JOINTS.index(sim["stop_joint"])]
    stop = math.radians(sim["stop_angle_deg"])
    max_step = 0.5 * finger.passive.delay if finger.passive.delay > 0 else np.inf
    y0 = np.concatenate([finger.theta0, np.zeros(3)])
    solver = getattr(integrate, method)(finger.rhs, 0.0, y0, t_end, rtol=rtol, atol=atol, max_step=max_step)
    samples = [(0.0, y0)]
    reason = "t_end"
    k = 1
    n_out = int(math.floor(t_end / dt + 1e-9))
    while k <= n_out and reason == "t_end":
        message = solver.step()
        if solver.status == "failed":
            raise RuntimeError(f"reference integration failed at t = {solver.t:.6f} s: {message}")
        dense = solver.dense_output()
        finger.history.add(solver.t, dense)
        while k <= n_out and k * dt <= solver.t + 1e-12:
            y = dense(k * dt)
            samples.append((k * dt, y))
            k += 1
            if any(y[i] >= stop for i in watched):
                reason = "stop_angle"
                break
    time = np.array([s[0] for s in samples])
    states = np.array([s[1] for s in samples])
    tension = {t: np.zeros(len(time)) for t in TENDONS}
    length = {t: np.zeros(len(time)) for t in TENDONS}
    for n, (t, y) in enumerate(samples):
        for tendon in TENDONS:
            length[tendon][n], tension[tendon][n], _ = finger.tendon_state(tendon, t, y[:3], y[3:])
    return ReferenceResult(
        time=time, theta=states[:, :3], omega=states[:, 3:], tension=tension, path_length=length, stop_reason=reason
    )
