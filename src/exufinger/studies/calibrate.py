"""Calibration of what the paper does not give: the tendon moment arms (joint radii).

Procedure (``exufinger calibrate``): bounded least squares (scipy ``least_squares``, trust-region reflective)
over the five moment arms, each bounded by the literature range of
:data:`exufinger.studies.targets.LITERATURE`, fitted to the Fig. 6 results (net DIP and MCP change and the
time at which the first joint reaches the stop angle; the PIP change at that moment is fixed by the stop rule
itself), starting from Ketchum et al. (1978). A weak prior pulls each arm toward the middle of its literature
range so that the fit is unique. Every other result of the paper (Fig. 5, Fig. 7, pulley removal, the six
sensitivity runs) is then a prediction. ``--fit fig6-passive fig5-no-passive`` fits Fig. 5 as well
(docs/REPRODUCTION.md).
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import numpy as np

from exufinger.params import JOINTS, ParameterError, Params, default_params, with_overrides
from exufinger.simulation.files import write_atomic
from exufinger.studies.targets import LITERATURE, PAPER_FIG5, PAPER_FIG6, TOLERANCE, bounds


def literature_summary(tendon: str, joint: str) -> str:
    """The literature values of one moment arm in one line, e.g. 'Ketchum et al. 1978 12.1 mm; ...'."""
    return "; ".join(
        f"{v.source} {1e3 * v.low:g}" + (f"-{1e3 * v.high:g}" if v.high > v.low else "") + " mm"
        for v in LITERATURE[(tendon, joint)]
    )


START = {
    ("FDS", "MCP"): 12.1e-3,
    ("FDS", "PIP"): 8.3e-3,
    ("FDP", "MCP"): 10.1e-3,
    ("FDP", "PIP"): 9.8e-3,
    ("FDP", "DIP"): 6.5e-3,
}
"""The fixed start point of the fit [m]: Ketchum et al. (1978), so that a rerun does not depend on the
packaged values it regenerates."""

FREE = list(START)
"""The calibrated quantities, in order: the paper's two flexors' moment arms."""


ON_BOUND_M = 1e-5
"""A fitted arm within this distance [m] (0.01 mm) of a literature bound is reported as at that bound."""
ORDER_WEIGHT = 100.0
"""Weight of an ordering constraint's residual per 0.1 mm of violation: a violated order outweighs the
paper's targets (whose residuals are in units of their tolerance)."""
ORDER_SCALE_M = 1e-4


@dataclass(frozen=True)
class Order:
    """An ordering constraint of the fit: the moment arm of ``larger`` (tendon, joint) above the one of
    ``smaller`` by at least ``margin`` [m] (e.g. FDP above FDS at the PIP, as every anatomical source has it)."""

    larger: tuple[str, str]
    smaller: tuple[str, str]
    margin: float = 1e-4

    def __str__(self) -> str:
        return f"{'.'.join(self.larger)} > {'.'.join(self.smaller)}"


def parse_order(text: str) -> Order:
    """'FDP.PIP>FDS.PIP' -> Order; ParameterError naming the text for anything else."""
    parts = [p.strip() for p in str(text).split(">")]
    keys = [tuple(p.split(".")) for p in parts]
    if len(keys) != 2 or any(k not in FREE for k in keys) or keys[0] == keys[1]:
        known = ", ".join(f"{t}.{j}" for t, j in FREE)
        raise ParameterError([f"--order {text!r}: expected LARGER>SMALLER, two different arms of {known}"])
    return Order(keys[0], keys[1])  # type: ignore[arg-type]


def order_residuals(x: Any, orders: tuple[Order, ...]) -> list[float]:
    """One residual per ordering constraint: 0 when it holds, growing with its violation."""
    arm = dict(zip(FREE, x))
    return [ORDER_WEIGHT * max(0.0, arm[o.smaller] + o.margin - arm[o.larger]) / ORDER_SCALE_M for o in orders]


def at_bounds(arms: dict[str, dict[str, float]]) -> dict[str, str]:
    """The fitted arms at (within :data:`ON_BOUND_M` of) a literature bound: 'tendon.joint' -> 'lower' or
    'upper'."""
    out = {}
    for t, j in FREE:
        lo, hi = bounds(t, j)
        v = arms[t][j]
        if v - lo <= ON_BOUND_M:
            out[f"{t}.{j}"] = "lower"
        elif hi - v <= ON_BOUND_M:
            out[f"{t}.{j}"] = "upper"
    return out


@dataclass
class StopState:
    """The state at the first stop-angle crossing, interpolated between output samples."""

    t: float
    change_deg: dict[str, float]


def stop_state(result) -> StopState:
    """Interpolated time [s] and net joint changes [deg] at which the first watched joint reaches the stop angle
    (the last sample if none did): :meth:`exufinger.Result.stop_crossing`."""
    return StopState(*result.stop_crossing())


def arms_vector(params: Params) -> np.ndarray:
    return np.array([params.tendon[t].moment_arm[j] for t, j in FREE])


def with_arms(params: Params, x) -> Params:
    return with_overrides(params, {f"tendon.{t}.moment_arm.{j}": float(v) for (t, j), v in zip(FREE, x)})


TARGETS = {"fig6-passive": PAPER_FIG6, "fig5-no-passive": PAPER_FIG5}
"""Scenarios the calibration can fit: per scenario, the paper's net DIP and MCP changes and the stop time."""

DEFAULT_FIT = ("fig6-passive",)
"""What the packaged defaults were fitted to (Fig. 5 stays a prediction; docs/REPRODUCTION.md shows the
joint Fig. 5 + Fig. 6 fit and why it is not the default)."""


def scenario_residuals(params: Params, scenario: str) -> tuple[list[float], StopState]:
    """Scaled misfits (DIP, MCP, time) of one fitted scenario."""
    from exufinger.simulation.runner import run_params, scenario_params

    paper = TARGETS[scenario]
    result = run_params(scenario_params(scenario, params), scenario)
    if result.stop_reason != "stop_angle":  # the fitted quantities are those at the stop
        raise ParameterError(
            [
                f"calibrate: {scenario} did not reach the stop angle ({params.simulation.stop_angle_deg:g} deg) "
                f"before simulation.t_end = {params.simulation.t_end:g} s, so it has no stop to fit"
            ]
        )
    st = stop_state(result)
    return [
        (st.change_deg["DIP"] - paper["DIP"]) / TOLERANCE["angle"],
        (st.change_deg["MCP"] - paper["MCP"]) / TOLERANCE["angle"],
        (st.t - paper["t"]) / TOLERANCE["time"],
    ], st


def residuals(
    params: Params, prior_weight: float, scenarios: tuple[str, ...]
) -> tuple[np.ndarray, dict[str, StopState]]:
    r: list[float] = []
    states = {}
    for name in scenarios:
        ri, states[name] = scenario_residuals(params, name)
        r += ri
    for key, v in zip(FREE, arms_vector(params)):
        lo, hi = bounds(*key)
        r.append(prior_weight * (v - 0.5 * (lo + hi)) / (0.5 * (hi - lo)))
    return np.array(r), states


@dataclass
class Calibration:
    arms: dict[str, dict[str, float]]
    """Fitted moment arms [m] per tendon and joint."""
    stop: dict[str, StopState]
    """Per fitted scenario: the state at its stop."""
    scenarios: tuple[str, ...]
    residuals: list[float]
    nfev: int
    prior_weight: float
    start: dict[str, dict[str, float]]
    history: list[dict[str, Any]] = field(default_factory=list)
    orders: tuple[Order, ...] = ()

    def to_dict(self) -> dict[str, Any]:
        arm = {(t, j): self.arms[t][j] for t, j in FREE}
        return {
            "arms_m": self.arms,
            "at_bound": at_bounds(self.arms),
            "orders": {str(o): bool(arm[o.larger] >= arm[o.smaller] + o.margin - 1e-9) for o in self.orders},
            "scenarios": list(self.scenarios),
            "at_stop": {k: {"t": v.t, "change_deg": v.change_deg} for k, v in self.stop.items()},
            "paper": {k: TARGETS[k] for k in self.scenarios},
            "residuals": self.residuals,
            "nfev": self.nfev,
            "prior_weight": self.prior_weight,
            "start_m": self.start,
            "bounds_m": {f"{t}.{j}": list(bounds(t, j)) for t, j in FREE},
            "sources": {f"{t}.{j}": literature_summary(t, j) for t, j in FREE},
        }


def _nested(x) -> dict[str, dict[str, float]]:
    out: dict[str, dict[str, float]] = {}
    for (t, j), v in zip(FREE, x):
        out.setdefault(t, {})[j] = float(v)
    return out


def calibrate(
    params: Params | None = None,
    prior_weight: float = 0.1,
    max_nfev: int = 60,
    scenarios: tuple[str, ...] = DEFAULT_FIT,
    start: dict[tuple[str, str], float] | None = None,
    report: Callable[[int, np.ndarray, dict[str, StopState]], None] | None = None,
    orders: tuple[Order, ...] = (),
) -> Calibration:
    """Fit the five moment arms to the ``scenarios`` of :data:`TARGETS` (see the module docstring);
    ``params`` gives every other value (packaged defaults if None); ``start`` the start point
    (:data:`START` if None); ``orders``: ordering constraints (:class:`Order`), as penalty residuals."""
    from scipy.optimize import least_squares

    base = params if params is not None else default_params()
    x0, lo, hi = _start_and_bounds(start or START)
    history: list[dict[str, Any]] = []
    evaluated: dict[tuple[float, ...], tuple[np.ndarray, dict[str, StopState]]] = {}

    def fun(x):
        r, st = residuals(with_arms(base, x), prior_weight, scenarios)
        r = np.concatenate([r, order_residuals(x, orders)])
        evaluated[tuple(x)] = (r, st)
        history.append(
            {
                "arms_mm": [round(1e3 * v, 4) for v in x],
                "cost": float(0.5 * r @ r),
                **{k: {"t": v.t, "change_deg": v.change_deg} for k, v in st.items()},
            }
        )
        if report is not None:
            report(len(history), x, st)
        return r

    sol = least_squares(
        fun, x0, bounds=(lo, hi), x_scale=hi - lo, diff_step=2e-3, max_nfev=max_nfev, xtol=1e-4, ftol=1e-4
    )
    # the optimum was simulated during the fit: reuse it
    r, st = evaluated.get(tuple(sol.x)) or residuals(with_arms(base, sol.x), prior_weight, scenarios)
    return Calibration(
        orders=orders,
        arms=_nested(sol.x),
        stop=st,
        scenarios=scenarios,
        residuals=[float(v) for v in r],
        nfev=len(history),
        prior_weight=prior_weight,
        start=_nested(x0),
        history=history,
    )


def _start_and_bounds(start: dict[tuple[str, str], float]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The start point (strictly inside the bounds, for the trust-region method) and the literature bounds
    of the free moment arms [m]; a start point outside the bounds is a ParameterError."""
    x0 = np.array([start[k] for k in FREE])
    lo = np.array([bounds(*k)[0] for k in FREE])
    hi = np.array([bounds(*k)[1] for k in FREE])
    outside = [f"tendon.{t}.moment_arm.{j} = {v:g}" for (t, j), v, a, b in zip(FREE, x0, lo, hi) if not a <= v <= b]
    if outside:
        raise ParameterError(
            [f"calibrate: start point outside the literature bounds (data/targets.toml): {', '.join(outside)}"]
        )
    return np.clip(x0, lo + 1e-6, hi - 1e-6), lo, hi


def write_defaults(arms: dict[str, dict[str, float]], toml_path: Path) -> None:
    """Replace the ``moment_arm = {...}`` lines of the packaged defaults file with calibrated values [m]."""
    text = toml_path.read_text(encoding="utf-8")
    for tendon, values in arms.items():
        inner = ", ".join(f"{j} = {round(values[j], 6)!r}" for j in JOINTS if j in values)
        line = f"moment_arm = {{ {inner} }}"
        pattern = re.compile(rf"(\[tendon\.{tendon}\][^\[]*?)moment_arm = \{{[^}}]*\}}", re.S)
        text, n = pattern.subn(rf"\g<1>{line}", text, count=1)
        if n != 1:
            raise RuntimeError(f"moment_arm line of tendon {tendon} not found in {toml_path}")
    write_atomic(toml_path, text)
