"""Equations of motion of the reference: the planar three-link chain in joint coordinates.

With theta = (MCP, PIP, DIP) [rad] and phi_k = -(theta_1 + ... + theta_k), the centre of mass of
phalanx k is  p_k = sum_{m<k} l_m e(phi_m) + c_k e(phi_k),  e(phi) = (cos phi, sin phi). Flexing joint i
turns phalanx k (k >= i) about the joint centre O_i by -d(theta_i), so the Jacobian J_k = dp_k/dtheta has
the columns -z x (p_k - O_i) for i <= k (0 beyond), and a_k = dphi_k/dtheta has entries -1 up to k:

    M(theta) = sum_k m_k J_k^T J_k + I_k a_k^T a_k,
    M theta'' = Q - sum_k m_k J_k^T g_k,   g_k = -(sum_{m<k} l_m e(phi_m) phi_m'^2 + c_k e(phi_k) phi_k'^2),

g_k being the centripetal part of p_k'' (d'Alembert / Kane). Q holds the passive joint torques of
eq. (1) (a positive torque flexes its joint) and the rope forces -F dL/dtheta. No gravity (as the
Exudyn model).
"""

from __future__ import annotations

import math

import numpy as np

from .geometry import JOINTS, PHALANGES


class Chain:
    """Mass properties of the three phalanges, read from the export."""

    def __init__(self, export: dict):
        seg = export["params"]["segment"]
        self.length = np.array([seg[s]["length"] for s in PHALANGES])
        self.mass = np.array([seg[s]["mass"] for s in PHALANGES])
        self.inertia = np.array([seg[s]["inertia"] for s in PHALANGES])
        self.com = np.array([seg[s]["com"] for s in PHALANGES])
        self._floats = tuple(tuple(a.tolist()) for a in (self.mass, self.inertia, self.com, self.length))
        """mass, inertia, com, length as float tuples (what the right-hand side reads)."""

    def mass_matrix_and_bias(self, theta, omega) -> tuple[np.ndarray, np.ndarray]:
        """M(theta) [kg m^2] and the velocity term sum_k m_k J_k^T g_k [N m]."""
        mass, inertia, com, length = self._floats
        M = [[0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]]
        bias = [0.0, 0.0, 0.0]
        origins = []  # joint centres, proximal to distal
        x = y = phi = phi_t = 0.0
        gx = gy = 0.0  # centripetal acceleration of the current joint centre
        for k in range(3):
            origins.append((x, y))
            phi -= float(theta[k])
            phi_t -= float(omega[k])
            c, s = math.cos(phi), math.sin(phi)
            px, py = x + com[k] * c, y + com[k] * s
            g = (gx - com[k] * c * phi_t**2, gy - com[k] * s * phi_t**2)
            # d p_k / d theta_i = -z x (p_k - O_i) for i <= k: flexing joint i turns phalanx k about O_i
            J = [(py - oy, -(px - ox)) for ox, oy in origins]
            for i in range(k + 1):
                bias[i] += mass[k] * (J[i][0] * g[0] + J[i][1] * g[1])
                row = M[i]
                for j in range(k + 1):
                    row[j] += mass[k] * (J[i][0] * J[j][0] + J[i][1] * J[j][1]) + inertia[k]
            x, y = x + length[k] * c, y + length[k] * s
            gx, gy = gx - length[k] * c * phi_t**2, gy - length[k] * s * phi_t**2
        return np.array(M), np.array(bias)

    def kinetic_energy(self, theta, omega) -> float:
        """Kinetic energy [J]."""
        M, _ = self.mass_matrix_and_bias(theta, omega)
        return 0.5 * float(omega @ M @ omega)


def _poly(coefficients, x: float) -> float:
    y = 0.0
    for c in coefficients:
        y = y * x + c
    return y


class PassiveTorques:
    """Eq. (1) of Kamper et al. (2002): tau_j = scale_j (tau_s(arg_j) - B_j omega_j - K_j(theta_j) Delta_j).

    arg_j = theta_j - theta_{j-1} ('relative', theta_MCP for the MCP) or theta_j ('own');
    Delta_j = theta_j(t - d) - theta_j(t) ('paper') or theta_j(t) - theta_j(t - d) ('damping')."""

    def __init__(self, export: dict):
        passive = export["params"]["passive"]
        self.enabled = bool(passive["enabled"])
        self.relative = passive["static_argument"] == "relative"
        if passive["history_sign"] not in ("paper", "damping"):
            raise ValueError(f"unknown history_sign {passive['history_sign']!r}")
        self.sign = 1.0 if passive["history_sign"] == "paper" else -1.0
        self.delay = float(passive["history_delay"])
        self.joints = [passive[j] for j in JOINTS]

    def static_argument(self, theta, j: int) -> float:
        return float(theta[j] - theta[j - 1]) if self.relative and j > 0 else float(theta[j])

    def parts(self, theta, omega, theta_delayed) -> np.ndarray:
        """Per joint (rows) the static, damping and history terms [N m] (scale applied), shape (3, 3)."""
        out = np.zeros((3, 3))
        if not self.enabled:
            return out
        for j, jp in enumerate(self.joints):
            delta = self.sign * (theta_delayed[j] - theta[j])
            out[j] = jp["scale"] * np.array(
                [
                    _poly(jp["static"], self.static_argument(theta, j)),
                    -jp["damping"] * omega[j],
                    -_poly(jp["stiffness"], theta[j]) * delta,
                ]
            )
        return out

    def torques(self, theta, omega, theta_delayed) -> np.ndarray:
        """Passive torque of each joint [N m], positive flexing: the sum of :meth:`parts` (on floats)."""
        if not self.enabled:
            return np.zeros(3)
        out = []
        for j, jp in enumerate(self.joints):
            scale = jp["scale"]
            delta = self.sign * (float(theta_delayed[j]) - float(theta[j]))
            static = scale * _poly(jp["static"], self.static_argument(theta, j))
            damping = scale * (-jp["damping"] * float(omega[j]))
            history = scale * (-_poly(jp["stiffness"], float(theta[j])) * delta)
            out.append(static + damping + history)
        return np.array(out)


class Rope:
    """Tension-only rope: F = (EA (L - L0) + DA (L_t - L0_t)) / L0, a negative F replaced by
    reg * tanh(F / reg) (Exudyn's regularisation)."""

    def __init__(self, export: dict):
        rope = export["params"]["rope"]
        self.EA = float(rope["axial_stiffness"])
        self.DA = float(rope["axial_damping"])
        self.reg = float(rope["regularization_force"])

    def force(self, L: float, L_t: float, L0: float, L0_t: float) -> float:
        F = (self.EA * (L - L0) + self.DA * (L_t - L0_t)) / L0
        if self.reg > 0.0 and F < 0.0:
            F = self.reg * math.tanh(F / self.reg)
        return F

    def strain_energy(self, L: float, L0: float) -> float:
        """Potential of the elastic part [J] (DA = 0): EA (L - L0)^2 / (2 L0) when stretched; when slack,
        the integral of the regularised force, reg^2 L0/EA * log(cosh(EA (L - L0) / (L0 reg)))."""
        x = self.EA * (L - L0) / L0
        if x >= 0.0 or self.reg == 0.0:
            return 0.5 * self.EA * (L - L0) ** 2 / L0
        z = abs(x) / self.reg
        log_cosh = z + math.log1p(math.exp(-2.0 * z)) - math.log(2.0)
        return self.reg**2 * L0 / self.EA * log_cosh
