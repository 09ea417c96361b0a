"""Tendon moment arms of the model, -dL/dtheta, against anatomical values from the literature.

The path length L is the Exudyn reeving system's own ``Distance`` output, evaluated with the bodies
placed at the requested joint angles (no simulation), and differentiated by central differences. So
the arms are those the simulated ropes act with, whatever the routing: constant (the sheave radius)
while a joint's sheave is present, varying with the posture where a rope bowstrings.

``exufinger moment-arms [SCENARIO] [--json] [--out DIR]`` prints them over each joint's range (the other
joints at the initial posture) beside the literature values and writes a plot.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from exufinger.model.build import REEVING_GEOMETRY, build_model
from exufinger.params import JOINTS, ParameterError, Params, with_overrides
from exufinger.simulation.files import save_figure
from exufinger.studies.targets import LITERATURE, bounds

RANGE_DEG = (0.0, 80.0)
"""Flexion range over which the arms are tabulated and compared [deg]: the range of the MyoHand values."""

DELTA = 1e-5
"""Central-difference step [rad]."""


class PathLengths:
    """Exudyn path length of each tendon at given joint angles, from one built model. The palmar tendons are
    reeving systems in it whatever ``simulation.rope_model`` says, and so the phalanges rigid bodies whatever
    ``simulation.chain`` says: the arms are those of the routing's geometry (which the moment-arm ropes take
    as linear, and which only the reeving system shows leaving its wrap range)."""

    def __init__(self, params: Params):
        self.params = params
        self.model = build_model(with_overrides(params, REEVING_GEOMETRY))

    def length(self, tendon: str, angles_rad) -> float:
        """Path length [m] of ``tendon`` with joint flexion ``angles_rad`` (MCP, PIP, DIP) [rad]."""
        self.model.set_posture(angles_rad)
        return self.model.rope_length(tendon)


def moment_arms(
    params: Params, tendon: str, joint: str, angles, posture=None, lengths: PathLengths | None = None
) -> np.ndarray:
    """Moment arm -dL/dtheta [m] of ``tendon`` at ``joint`` for each flexion angle in ``angles`` [rad], the
    other joints at ``posture`` (MCP, PIP, DIP) [rad] (default: the initial posture of ``params``).

    Raises ValueError where the path length jumps (a sheave wrap passing through 2*pi: the posture is
    outside what the routing can represent)."""
    lengths = lengths or PathLengths(params)
    base = np.radians(params.initial.angles_deg()) if posture is None else np.array(posture, dtype=float)
    k = JOINTS.index(joint)
    smallest_radius = min([el.radius for el in lengths.model.paths[tendon] if el.radius > 0] or [math.inf])
    out = []
    for a in np.atleast_1d(np.asarray(angles, dtype=float)):
        lo, hi = base.copy(), base.copy()
        lo[k], hi[k] = a - DELTA, a + DELTA
        l_lo, l_hi = lengths.length(tendon, lo), lengths.length(tendon, hi)
        if abs(l_hi - l_lo) > math.pi * smallest_radius:
            raise ParameterError(
                [
                    f"{tendon} path length jumps at {joint} = {math.degrees(a):.1f} deg: the posture is outside "
                    f"the range its sheaves can wrap with these routing parameters (e.g. routing.clearance)"
                ]
            )
        out.append(-(l_hi - l_lo) / (2 * DELTA))
    return np.array(out)


def _literature_check(tendon: str, joint: str, values_mm: np.ndarray) -> dict[str, Any]:
    """The model's arms [mm] over the range against the literature values of (``tendon``, ``joint``); status
    'no literature' where data/targets.toml has none (a tendon added in the parameters)."""
    low, high = round(float(values_mm.min()), 6), round(float(values_mm.max()), 6)
    if (tendon, joint) not in LITERATURE:
        return {"min_mm": low, "max_mm": high, "bounds_mm": None, "inside": None, "status": "no literature",
                "literature": []}  # fmt: skip
    lo, hi = bounds(tendon, joint)
    inside = bool(values_mm.min() >= lo * 1e3 - 1e-6 and values_mm.max() <= hi * 1e3 + 1e-6)  # 1 nm: the quotient
    on_bound = min(abs(values_mm.min() - lo * 1e3), abs(values_mm.max() - hi * 1e3)) <= ON_BOUND_MM
    return {
        "min_mm": low,
        "max_mm": high,
        "bounds_mm": [round(lo * 1e3, 6), round(hi * 1e3, 6)],
        "inside": inside,
        "status": "OUTSIDE" if not inside else ("ON BOUND" if on_bound else "inside"),
        "literature": [
            {"source": v.source, "low_mm": round(v.low * 1e3, 6), "high_mm": round(v.high * 1e3, 6)}
            for v in LITERATURE[(tendon, joint)]
        ],
    }


ON_BOUND_MM = 0.01
"""An arm within this distance [mm] of a literature bound is reported as on the bound, not inside."""


def table(params: Params, n: int = 17) -> dict[str, Any]:
    """Every crossed joint's arm over :data:`RANGE_DEG` [mm], with the literature bounds and whether the
    model stays inside them (JSON-ready)."""
    angles_deg = np.linspace(RANGE_DEG[0], RANGE_DEG[1], n)
    lengths = PathLengths(params)
    arms: dict[str, dict[str, list[float]]] = {}
    check: dict[str, dict[str, Any]] = {}
    for tendon, t in params.tendon.items():
        arms[tendon], check[tendon] = {}, {}
        for joint in t.crossed():
            # an extensor's arm as the magnitude it extends with (-dL/dtheta is negative on the dorsal side)
            values = t.sign() * moment_arms(params, tendon, joint, np.radians(angles_deg), lengths=lengths) * 1e3
            arms[tendon][joint] = [round(float(v), 6) for v in values]
            check[tendon][joint] = _literature_check(tendon, joint, values)
    return {
        "angles_deg": [float(a) for a in angles_deg],
        "posture_deg": dict(zip(JOINTS, params.initial.angles_deg())),
        "moment_arm_mm": arms,
        "check": check,
    }


def plot(data: dict[str, Any], path: str | Path, title: str = "") -> Path:
    """One panel per tendon and joint: the model's arm over the range and the literature values (PNG)."""
    # a Figure without pyplot: no backend is chosen or changed for the caller
    from matplotlib.figure import Figure

    pairs = [(t, j) for t, joints in data["check"].items() for j in joints]
    fig = Figure(figsize=(3.0 * max(1, len(pairs)), 3.4))
    axes = fig.subplots(1, max(1, len(pairs)), sharey=True, squeeze=False)[0]
    angles = data["angles_deg"]
    sources = sorted({lit["source"] for t, j in pairs for lit in data["check"][t][j]["literature"]})
    palette = ("tab:green", "tab:purple", "tab:orange", "tab:brown", "tab:pink", "tab:olive", "tab:cyan")
    colors = {src: palette[k % len(palette)] for k, src in enumerate(sources)}
    for ax, (tendon, joint) in zip(axes, pairs):
        info = data["check"][tendon][joint]
        for lit in info["literature"]:
            color = colors[lit["source"]]
            if lit["high_mm"] > lit["low_mm"]:
                ax.axhspan(lit["low_mm"], lit["high_mm"], color=color, alpha=0.18, label=lit["source"])
            else:
                ax.axhline(lit["low_mm"], color=color, ls="--", lw=1.2, label=lit["source"])
        for b in info["bounds_mm"] or []:
            ax.axhline(b, color="0.4", ls=":", lw=1.0, label="bounds (min/max of the literature)")
        ax.plot(angles, data["moment_arm_mm"][tendon][joint], "k-", lw=2, label="model (-dL/dtheta)")
        ax.set_title(f"{tendon} at the {joint}" + (" (outside)" if info["inside"] is False else ""), fontsize=10)
        ax.set_xlabel(f"{joint} flexion [deg]")
        ax.set_xlim(angles[0], angles[-1])
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("moment arm [mm]")
    axes[0].set_ylim(0, None)
    handles, labels = axes[0].get_legend_handles_labels()
    unique = dict(zip(labels, handles))
    fig.legend(unique.values(), unique.keys(), loc="lower center", ncol=5, fontsize=8, frameon=False)
    fig.suptitle(title or "Tendon moment arms", fontsize=11)
    fig.tight_layout(rect=(0, 0.1, 1, 1))
    return save_figure(fig, path, dpi=110)
