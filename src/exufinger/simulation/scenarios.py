"""The registry of named scenarios: one entry per experiment of Kamper et al. (2002).

Each scenario is the packaged defaults plus a few overrides. Use :func:`get` / :func:`names`;
unknown names raise :class:`UnknownScenario` listing the known ones. Three groups (:data:`GROUPS`):
'reproduction', the paper's simulations (length drive, the reproduction report), 'stimulation', the
paper's electrical-stimulation experiment (Fig. 8) and its single-muscle parts, driven by the muscles, and
'extensor', active extension by the extensor of the physiological preset.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable

from exufinger.model.passive import rest_posture_deg
from exufinger.params import JOINTS, Params

GROUPS = ("reproduction", "stimulation", "extensor")
"""Scenario groups: the paper's simulations, its stimulation experiment with the muscle model, and active
extension by an extensor."""


class UnknownScenario(KeyError):
    def __init__(self, name: str):
        self.name = name
        super().__init__(name)

    def __str__(self) -> str:
        if not isinstance(self.name, str):  # e.g. a Params given where the name goes: not its whole repr
            kind = type(self.name).__name__
            hint = "; give parameters as params=..." if kind == "Params" else ""
            return f"scenario: expected a scenario name, got a {kind}{hint}; known: {', '.join(names())}"
        return f"unknown scenario {self.name!r}; known: {', '.join(names())}"


@dataclass(frozen=True)
class Scenario:
    name: str
    description: str
    paper: str
    """Where the paper reports this experiment."""
    overrides: Callable[[Params], dict[str, Any]]
    """Dotted-key overrides, computed from the base parameters (e.g. a radius scaled by 1.5)."""
    group: str = "reproduction"
    """One of :data:`GROUPS`."""
    preset: str = "paper"
    """The packaged preset it starts from when no parameters are given (:data:`exufinger.params.PRESETS`)."""


_REGISTRY: dict[str, Scenario] = {}


def register(s: Scenario) -> Scenario:
    if s.name in _REGISTRY:
        raise ValueError(f"scenario {s.name!r} registered twice")
    _REGISTRY[s.name] = s
    return s


def names(group: str | None = None) -> list[str]:
    """Registered scenario names, all or those of ``group`` (:data:`GROUPS`)."""
    if group is not None and group not in GROUPS:
        raise ValueError(f"unknown scenario group {group!r}; known: {', '.join(GROUPS)}")
    return [n for n, s in _REGISTRY.items() if group is None or s.group == group]


def get(name: str) -> Scenario:
    """The registered scenario ``name``; UnknownScenario (listing the known ones) for anything else."""
    if isinstance(name, str) and name in _REGISTRY:
        return _REGISTRY[name]
    raise UnknownScenario(name)


def all_scenarios() -> list[Scenario]:
    return list(_REGISTRY.values())


def _const(d: dict[str, Any]) -> Callable[[Params], dict[str, Any]]:
    return lambda params: dict(d)


register(
    Scenario(
        "fig6-passive",
        "FDS and FDP shortened with the physiological passive joint torques of Table 2; all pulleys present.",
        "Fig. 6: at 0.63 s net changes DIP 63, PIP 75, MCP 43 deg",
        _const({}),
    )
)

register(
    Scenario(
        "fig5-no-passive",
        "As fig6-passive but without any passive joint torque.",
        "Fig. 5: at 0.25 s PIP flexes ~75 deg while DIP (~-8 deg) and MCP (~-7 deg) extend",
        _const({"passive.enabled": False}),
    )
)

register(
    Scenario(
        "fig7-no-proximal-pulleys",
        "Passive torques on; the pulleys carried by the proximal phalanx removed (A2 avulsion).",
        "Fig. 7: final angles similar to Fig. 6, DIP and PIP slower, stop at 0.69 s",
        _const({"routing.pulleys.proximal": False}),
    )
)

_NO_PULLEYS = {f"routing.pulleys.{s}": False for s in ("metacarpal", "proximal", "middle", "distal")}

register(
    Scenario(
        "no-pulleys",
        "Passive torques on, all pulleys removed, FDP shortening speed doubled (so that FDP stays taut).",
        "Section 3: with all pulleys removed and FDP twice as fast, net MCP flexion ~10 deg below Fig. 6",
        lambda params: {**_NO_PULLEYS, "tendon.FDP.speed": 2.0 * params.tendon["FDP"].speed},
    )
)

register(
    Scenario(
        "no-pulleys-1x",
        "Passive torques on, all pulleys removed, FDP at its normal speed: the FDP rope goes slack.",
        "Section 3: removal of all pulleys made FDP slack unless its speed was doubled",
        _const(dict(_NO_PULLEYS)),
    )
)


def _sens_torque(joint: str) -> Callable[[Params], dict[str, Any]]:
    return lambda params: {
        f"passive.{joint}.scale": 1.5 * params.passive.joint(joint).scale,
        "simulation.stop_joint": "PIP",
    }


def _sens_radius(joint: str) -> Callable[[Params], dict[str, Any]]:
    def overrides(params: Params) -> dict[str, Any]:
        out: dict[str, Any] = {"simulation.stop_joint": "PIP"}
        for tendon, t in params.tendon.items():
            if joint in t.crossed():
                out[f"tendon.{tendon}.moment_arm.{joint}"] = 1.5 * t.moment_arm[joint]
        return out

    return overrides


for _j in reversed(JOINTS):
    register(
        Scenario(
            f"sens-{_j.lower()}-torque",
            f"Sensitivity: {_j} passive torque coefficients (tau_s, K, B) +50 %; stop when the PIP reaches the "
            f"stop angle.",
            "Section 3 sensitivity: % change of MCP flexion (DIP ~0, PIP +11, MCP -15 %)",
            _sens_torque(_j),
        )
    )
    register(
        Scenario(
            f"sens-{_j.lower()}-radius",
            f"Sensitivity: {_j} joint radius (tendon moment arms at the {_j}) +50 %; stop when the PIP reaches "
            f"the stop angle.",
            "Section 3 sensitivity: % change of MCP flexion (DIP ~0, PIP -14, MCP +10 %)",
            _sens_radius(_j),
        )
    )

register(
    Scenario(
        "baseline-pip-stop",
        "fig6-passive stopped when the PIP reaches the stop angle: the reference of the sensitivity runs.",
        "Section 3 sensitivity: runs terminated when the PIP reached 80 deg",
        _const({"simulation.stop_joint": "PIP"}),
    )
)


FIG8_CURRENT_MA = ((0.0, 0.0), (3.0, 2.0), (4.0, 2.0), (7.0, 0.0))
"""Paper Fig. 8 caption: stimulation current [mA] ramped linearly to 2 mA over 3 s, held 1 s, ramped down over
3 s (30 Hz, 300 us pulses; section 2.3)."""


def rest_within_ranges(params: Params) -> list[float]:
    """The relaxed posture [deg]: where the static passive torques of eq. (1) vanish
    (:func:`~exufinger.model.passive.rest_posture_deg`); a joint that would rest past its range (with the joint
    limits on) rests at its end."""
    rest = rest_posture_deg(params.passive, params.initial.angles_deg())
    if params.joint_limits.enabled:
        ends = [params.joint_limits.joint(j) for j in JOINTS]
        rest = [min(e.flexion_deg, max(e.extension_deg, a)) for e, a in zip(ends, rest)]
    return rest


def relaxed_run(params: Params, mode: str, tables: dict[str, Any], t_end: float) -> dict[str, Any]:
    """Overrides of a run from the relaxed posture (:func:`rest_within_ranges`), driven in ``mode`` by
    ``tables`` (tendon -> [[t, value], ...]) for the whole ``t_end`` [s] (no stop at 80 deg)."""
    return {
        "drive.mode": mode,
        **{f"drive.{tn}": [list(row) for row in table] for tn, table in tables.items()},
        **{f"initial.{j}_deg": a for j, a in zip(JOINTS, rest_within_ranges(params))},
        "simulation.t_end": float(t_end),
        "simulation.stop_angle_deg": 180.0,
    }


def _stimulation(muscles: tuple[str, ...]) -> Callable[[Params], dict[str, Any]]:
    def overrides(params: Params) -> dict[str, Any]:
        tables = {tn: FIG8_CURRENT_MA if tn in muscles else ((0.0, 0.0),) for tn in params.tendons}
        return relaxed_run(params, "stimulation", tables, FIG8_CURRENT_MA[-1][0])

    return overrides


register(
    Scenario(
        "fig8-stimulation",
        "FDS and FDP driven by their muscles, stimulated with the Fig. 8 protocol (0 to 2 mA in 3 s, 1 s held, "
        "down in 3 s) through the recruitment curve, from the relaxed posture; passive torques, all pulleys.",
        "Fig. 8: concurrent flexion of all three joints; PIP flexes most; DIP and PIP faster than MCP",
        _stimulation(("FDS", "FDP")),
        group="stimulation",
    )
)

for _m in ("FDS", "FDP"):
    register(
        Scenario(
            f"{_m.lower()}-stimulation",
            f"As fig8-stimulation with only {_m} stimulated (the other muscle relaxed).",
            "not in the paper: what each muscle does alone",
            _stimulation((_m,)),
            group="stimulation",
        )
    )


FLEX_EXTEND_N = {
    "flexors": ((0.0, 0.0), (0.5, 1.5), (1.0, 1.5), (1.2, 0.0)),
    "extensors": ((0.0, 0.0), (1.2, 0.0), (1.7, 1.5), (2.5, 1.5)),
}
"""Force drive of the flex-extend scenario [s, N]: the flexors pulled to 1.5 N over 0.5 s, held, released by
1.2 s; then the extensors pulled to 1.5 N by 1.7 s and held to the end (2.5 s)."""


def _flex_extend(params: Params) -> dict[str, Any]:
    dorsal = [t for t in params.tendons if params.tendon[t].side == "dorsal"]
    if not dorsal:
        from exufinger.params import ParameterError

        raise ParameterError(
            [
                "scenario flex-extend: the parameters have no dorsal tendon (an extensor); start from the "
                "physiological preset (--preset physiological), which has EDC"
            ]
        )
    tables = {t: FLEX_EXTEND_N["extensors" if t in dorsal else "flexors"] for t in params.tendons}
    return relaxed_run(params, "force", tables, FLEX_EXTEND_N["extensors"][-1][0])


register(
    Scenario(
        "flex-extend",
        "Force drive from the relaxed posture: the flexors (FDS, FDP) pulled to 1.5 N and released, then the "
        "extensor (EDC) pulled to 1.5 N: active flexion, then active extension past the relaxed posture.",
        "not in the paper (its model has no extensor): the physiological preset's EDC",
        _flex_extend,
        group="extensor",
        preset="physiological",
    )
)
