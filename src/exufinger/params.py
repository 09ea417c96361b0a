"""Model parameters: frozen dataclasses, loading, overrides and validation.

Units are SI (m, kg, kg m^2, s, N, N m, rad) except fields whose name ends in ``_deg`` (degrees).
The packaged defaults (``data/kamper2002.toml``) cite their source, value by value.
"""

from __future__ import annotations

import collections.abc
import dataclasses
import functools
import json
import math
import os
import re
import tomllib
import typing
from dataclasses import dataclass, field, fields
from importlib import resources
from pathlib import Path
from typing import Any, Mapping

JOINTS = ("MCP", "PIP", "DIP")
"""Joint names, proximal to distal."""
SEGMENTS = ("metacarpal", "proximal", "middle", "distal")
"""Segment names, proximal to distal; joint ``JOINTS[i]`` connects ``SEGMENTS[i]`` and ``SEGMENTS[i+1]``."""
SIDES = ("palmar", "dorsal")
"""The side of the finger a tendon runs on: 'palmar' (a flexor: pulling it flexes the joints it crosses) or
'dorsal' (an extensor: pulling it extends them)."""
TENDON_NAME = re.compile(r"[A-Za-z][A-Za-z0-9_]{0,31}")
RESERVED_NAMES = ("mode", "tables")
"""Names no tendon may have: the drive table's own keys (``drive.mode``)."""
"""A tendon's name: a letter, then letters, digits or underscores (it becomes part of signal and FMU variable
names, e.g. ``tension_FDS``)."""

DEFAULTS_RESOURCE = "kamper2002.toml"


class ParameterError(ValueError):
    """Invalid parameters. ``problems`` lists one line per bad field: name, value, allowed range."""

    def __init__(self, problems: list[str]):
        self.problems = list(problems)
        super().__init__("; ".join(self.problems))

    def __reduce__(self):  # crosses process boundaries (sweep and reproduce workers) as itself
        return (type(self), (self.problems,))


def _num(lo: float, hi: float, unit: str, lo_open: bool = False) -> Any:
    """A float field with an allowed range [lo, hi] (or (lo, hi] when ``lo_open``)."""
    return field(metadata={"range": (lo, hi), "unit": unit, "lo_open": lo_open})


def _choice(*options: str) -> Any:
    return field(metadata={"choices": options})


@dataclass(frozen=True)
class Segment:
    """A phalanx. Frame: origin at its proximal joint centre, x along the bone, y dorsal."""

    length: float = _num(0.0, 0.2, "m", lo_open=True)
    """Joint centre to joint centre (tip for the distal segment) [m]."""
    mass: float = _num(0.0, 1.0, "kg", lo_open=True)
    inertia: float = _num(0.0, 1e-3, "kg m^2", lo_open=True)
    """Moment of inertia about the centre of mass, about the joint axes [kg m^2]."""
    com: float = _num(0.0, 0.2, "m")
    """Centre of mass on the segment axis, distance from the proximal joint centre [m]."""
    diameter_proximal: float = _num(0.0, 0.05, "m", lo_open=True)
    """Diameter at the proximal end, used only by :func:`exufinger.model.geometry.segment_properties` [m]."""
    diameter_distal: float = _num(0.0, 0.05, "m", lo_open=True)


@dataclass(frozen=True)
class Metacarpal:
    """The fixed metacarpal; its frame is the world frame (origin at the MCP centre, x distal, y dorsal)."""

    length: float = _num(0.0, 0.2, "m", lo_open=True)
    """Drawn length; the tendons' origins lie on it [m]."""


@dataclass(frozen=True)
class Segments:
    proximal: Segment
    middle: Segment
    distal: Segment
    metacarpal: Metacarpal

    def phalanx(self, name: str) -> Segment:
        return getattr(self, name)


@dataclass(frozen=True)
class Geometry:
    density: float = _num(100.0, 5000.0, "kg/m^3")
    """Tissue density for the geometric mass estimate [kg/m^3] (paper: 1100)."""


@dataclass(frozen=True)
class JointPassive:
    """Eq. (1) of the paper for one joint: tau = scale * (tau_s - B*omega - K(theta)*Delta_theta)."""

    static: tuple[float, ...] = field(metadata={"unit": "N m", "length": 4})
    """Static torque cubic in theta [rad], highest power first [N m]; positive = flexing."""
    stiffness: tuple[float, ...] = field(metadata={"unit": "N m/rad", "length": 3})
    """Dynamic stiffness quadratic in theta_j [rad], highest power first [N m/rad]."""
    damping: float = _num(0.0, 1.0, "N m s/rad")
    """Damping B [N m s/rad]."""
    scale: float = _num(0.0, 100.0, "1")
    """Multiplies the whole passive torque of this joint (1 = paper)."""


@dataclass(frozen=True)
class Passive:
    enabled: bool
    """False: no passive joint torque at all (paper Fig. 5)."""
    static_argument: str = _choice("relative", "own")
    """'relative': tau_s at (theta_j - theta_proximal), the paper's literal text; 'own': at theta_j."""
    history_sign: str = _choice("paper", "damping")
    """'paper': Delta = theta(t-d) - theta(t) (K term acts with the motion); 'damping': the opposite."""
    history_delay: float = _num(0.0, 0.1, "s")
    """Delay d of the Delta-theta term [s] (paper: 5 ms)."""
    MCP: JointPassive
    PIP: JointPassive
    DIP: JointPassive

    def joint(self, name: str) -> JointPassive:
        return getattr(self, name)


@dataclass(frozen=True)
class Tendon:
    """A tendon as data: a rope from its anchor on the metacarpal over the joints it crosses (the keys of
    ``moment_arm``: the MCP, then each joint distal of it in turn) to its insertion on the segment distal of
    the last of them, on the palmar or the dorsal side. The routing, the ropes, the muscles, the signals,
    the FMU variables and the drawings all read it; ``[tendon.NAME]`` in a parameter file adds one."""

    speed: float = _num(0.0, 1.0, "m/s")
    """Length drive: shortening speed of the proximal end [m/s] (``length_drive = 'shortened'``)."""
    slack: float = _num(0.0, 0.01, "m")
    """Initial slack: rope rest length minus path length at t = 0 [m]."""
    insertion_x: float = _num(0.0, 0.05, "m")
    """Insertion on its segment, distance from that segment's proximal joint centre [m]."""
    moment_arm: Mapping[str, float] = field(metadata={"unit": "m", "range": (0.001, 0.03)})
    """Joint radius per crossed joint: distance from the joint centre to the rope [m]."""
    side: str = _choice(*SIDES)
    """'palmar' (a flexor) or 'dorsal' (an extensor, always a moment-arm rope: see exufinger.model.ropes)."""
    length_drive: str = _choice("shortened", "free")
    """In the length drive: 'shortened' at ``speed`` (the paper's flexors) or 'free' (its proximal end is
    not held: the rope carries no tension beyond the drive coordinate's small inertia, an unloaded muscle)."""

    def crossed(self) -> tuple[str, ...]:
        """The joints it crosses, proximal to distal."""
        arms = self.moment_arm if isinstance(self.moment_arm, Mapping) else {}
        return tuple(j for j in JOINTS if j in arms)

    def insertion(self) -> str:
        """The segment it inserts on: the one distal of the last crossed joint."""
        return SEGMENTS[len(self.crossed())]

    def sign(self) -> float:
        """+1 for a palmar tendon (pulling it in flexes), -1 for a dorsal one."""
        return 1.0 if self.side == "palmar" else -1.0

    def flexion_arms(self) -> tuple[float, float, float]:
        """Path shortening per radian of flexion at (MCP, PIP, DIP) [m/rad]: the moment arm, negative on the
        dorsal side, 0 where it does not cross."""
        return tuple(self.sign() * float(self.moment_arm.get(j, 0.0)) for j in JOINTS)  # type: ignore[return-value]


@dataclass(frozen=True)
class Muscle:
    """A Hill-type muscle pulling a tendon's proximal end in the muscle drives (``drive.mode`` 'excitation' or
    'stimulation'; exufinger.model.muscle, docs/MUSCLE.md). Rigid tendon."""

    max_isometric_force: float = _num(0.0, 5000.0, "N", lo_open=True)
    """F_max: active force at optimal fibre length, isometric, full activation [N]."""
    optimal_fiber_length: float = _num(0.01, 0.5, "m")
    """l_opt [m]."""
    tendon_slack_length: float = _num(0.0, 1.0, "m")
    """l_TS: tendon length [m] (rigid: the musculotendon length minus it is the fibres' length along it)."""
    pennation_deg: float = _num(0.0, 45.0, "deg")
    """Pennation angle at optimal fibre length [deg]."""
    max_contraction_velocity: float = _num(1.0, 30.0, "1/s")
    """v_max: largest shortening velocity, in optimal fibre lengths per s."""
    length_at_zero_posture: float = _num(0.05, 1.0, "m")
    """Musculotendon length [m] with every finger joint at 0 deg and the wrist neutral; the length at the
    start is this minus the moment arms times the initial angles, and the drive coordinate shortens it."""
    activation_time: float = _num(0.001, 0.5, "s")
    """tau_act of the activation dynamics [s]."""
    deactivation_time: float = _num(0.001, 1.0, "s")
    """tau_deact of the activation dynamics [s]."""
    fiber_damping: float = _num(0.0, 1.0, "1")
    """beta: damping force beta F_max v~ while the fibres lengthen (v~: fibre velocity in v_max l_opt); none
    while they shorten, where the force-velocity curve alone sets the force."""
    passive_fiber: bool = False
    """Add the fibres' passive force-length force. Off by default: the passive joint torques of eq. (1) were
    measured in vivo with the muscles relaxed and already hold what the relaxed muscles resist."""


@dataclass(frozen=True)
class Stimulation:
    """Recruitment curve of electrical stimulation: excitation (0..1) from the stimulation current [mA] at the
    paper's pulse width and frequency (300 us, 30 Hz), a smooth S-curve between a threshold and a saturation
    current (exufinger.model.muscle.recruitment)."""

    threshold_mA: float = _num(0.0, 100.0, "mA")
    """Current below which no motor unit is recruited [mA]."""
    saturation_mA: float = _num(0.0, 100.0, "mA", lo_open=True)
    """Current from which every motor unit is recruited [mA]."""


DRIVE_MODES = ("length", "force", "excitation", "stimulation")
"""How the ropes are driven: 'length' (their proximal ends shortened as prescribed), 'force' (pulled with a
commanded tension), 'excitation' (pulled by a Hill-type muscle at a commanded excitation, 0..1) or
'stimulation' (the same, the excitation from a stimulation current through the recruitment curve)."""
MUSCLE_MODES = ("excitation", "stimulation")
"""The drive modes in which the muscles pull the ropes."""
DRIVE_TABLE_UNITS = {"force": "N", "excitation": "1", "stimulation": "mA"}
"""Unit of the ``drive.<tendon>`` table values per drive mode (the length drive does not read them)."""
DRIVE_TABLE_RANGE = {"force": (0.0, 1000.0), "excitation": (0.0, 1.0), "stimulation": (0.0, 100.0)}
"""Allowed range of the table values per drive mode."""


Table = tuple[tuple[float, float], ...]
NO_COMMAND: Table = ((0.0, 0.0),)
"""The table of a tendon the drive section does not list: 0 at all times."""


@dataclass(frozen=True)
class DriveSchedule:
    """What drives the ropes. ``mode``: 'length' (the paper: proximal ends shortened at ``tendon.*.speed``),
    'force' (tension per tendon [N]), 'excitation' (muscle excitation per muscle, 0..1) or 'stimulation'
    (stimulation current per muscle [mA], through the recruitment curve ``stimulation``). ``tables``: per
    tendon (the keys ``drive.<tendon>`` of a parameter file), the value of the last three modes as a
    function of time: [[t_s, value], ...] with increasing times, linear between the points, held before the
    first and after the last (one point: a constant); a tendon without a table gets 0."""

    mode: str = _choice(*DRIVE_MODES)
    tables: Mapping[str, Table] = field(default_factory=dict, metadata={"rest": True, "table": True})

    def table(self, tendon: str) -> Table:
        return self.tables.get(tendon, NO_COMMAND)


def musculotendon_start_length(muscle: Muscle, tendon: Tendon, angles_rad: Any) -> float:
    """Musculotendon length [m] at the posture ``angles_rad`` (MCP, PIP, DIP) [rad]: the length at the zero
    posture minus the tendon's path shortening, :meth:`Tendon.flexion_arms` times the angles."""
    return muscle.length_at_zero_posture - sum(a * float(q) for a, q in zip(tendon.flexion_arms(), angles_rad))


def drive_tables_from_csv(path: str | Path) -> dict[str, list[list[float]]]:
    """The drive tables in a CSV file with the header ``time,<tendon>,...`` (e.g. ``time,FDS,FDP``; time [s],
    values in the drive mode's unit), as overrides ``{"drive.FDS": [[t, v], ...], ...}``. Raises
    ParameterError naming the file, the line and the column for anything else (a column that names no
    tendon of the parameters is refused when the overrides are applied)."""
    import csv

    where = f"drive CSV {path}"
    expected = "expected the header time,<tendon>,..., e.g. time,FDS,FDP"
    try:
        if not os.path.isfile(path):
            raise ParameterError([f"{where}: not a regular file"])
        if os.path.getsize(path) > MAX_PARAMS_FILE:
            raise ParameterError([f"{where}: more than {MAX_PARAMS_FILE // 2**20} MiB"])
        with open(path, newline="", encoding="utf-8-sig") as f:  # (a spreadsheet's byte-order mark is fine)
            rows = list(csv.reader(f))
    except (OSError, UnicodeDecodeError) as exc:
        raise ParameterError([f"{where}: cannot be read ({getattr(exc, 'strerror', None) or exc})"]) from None
    if not rows:
        raise ParameterError([f"{where}: empty ({expected})"])
    header = [h.strip() for h in rows[0]]
    twice = sorted({c for c in header if header.count(c) > 1})
    if twice:
        raise ParameterError([f"{where}: column(s) {', '.join(twice)} given twice"])
    names = [c for c in header if c != "time"]
    bad = [c for c in names if not TENDON_NAME.fullmatch(c) or c in RESERVED_NAMES]
    if "time" not in header or not names or bad:
        problem = f"column(s) {', '.join(map(repr, bad))} are no tendon names" if bad else "missing columns"
        raise ParameterError([f"{where}: {problem} ({expected})"])
    if len(rows) - 1 > MAX_TABLE_POINTS:
        raise ParameterError([f"{where}: {len(rows) - 1} rows, more than {MAX_TABLE_POINTS}"])
    tables: dict[str, list[list[float]]] = {f"drive.{tn}": [] for tn in names}
    for line, row in enumerate(rows[1:], 2):
        if not row or all(not c.strip() for c in row):
            continue
        if len(row) != len(header):
            raise ParameterError([f"{where}, line {line}: {len(row)} values, expected {len(header)}"])
        values = {}
        for name, text in zip(header, row):
            try:
                values[name] = float(text)
            except ValueError:
                raise ParameterError(
                    [f"{where}, line {line}, column {name}: {text.strip()!r} is not a number"]
                ) from None
        for tn in names:
            tables[f"drive.{tn}"].append([values["time"], values[tn]])
    if not tables[f"drive.{names[0]}"]:
        raise ParameterError([f"{where}: no data rows"])
    return tables


@dataclass(frozen=True)
class Rope:
    axial_stiffness: float = _num(1.0, 1e9, "N")
    """EA [N]; the rope force is EA*(L - L0)/L0 + DA*(dL/dt - dL0/dt)/L0, tension only."""
    axial_damping: float = _num(0.0, 1e6, "N s")
    """DA [N s]."""
    regularization_force: float = _num(0.0, 1.0, "N", lo_open=True)
    """Largest compressive force a slack rope carries (Exudyn regularisation) [N]."""


@dataclass(frozen=True)
class Routing:
    """How tendon paths are built from the moment arms; see docs/MODEL.md for the drawing."""

    clearance: float = _num(0.0, 0.01, "m", lo_open=True)
    """Guides sit this far palmar of the joint sheave circle [m]."""
    guide_offset: float = _num(0.0, 0.02, "m", lo_open=True)
    """Guide distance from the joint centre along the segment [m]."""
    anchor_distance: float = _num(0.0, 0.2, "m", lo_open=True)
    """Tendon origin on the metacarpal, distance proximal of the MCP centre [m]."""
    sheave_segment: Mapping[str, str] = field(metadata={"choices_per_joint": True})
    """Per joint: the segment (proximal or distal of the joint) that carries its sheave."""
    pulleys: Mapping[str, bool] = field(metadata={"keys": SEGMENTS})
    """Per segment: whether its pulleys (guides and sheaves) are present."""


@dataclass(frozen=True)
class Initial:
    MCP_deg: float = _num(-60.0, 120.0, "deg")
    PIP_deg: float = _num(-60.0, 120.0, "deg")
    DIP_deg: float = _num(-60.0, 120.0, "deg")

    def angles_deg(self) -> tuple[float, float, float]:
        return (self.MCP_deg, self.PIP_deg, self.DIP_deg)


@dataclass(frozen=True)
class JointRange:
    """Anatomical range of one joint [deg, flexion positive]: past either end a stiff, damped passive limit
    torque acts (Exudyn limit stops, zero inside the range)."""

    extension_deg: float = _num(-90.0, 180.0, "deg")
    """Lower end: the largest extension [deg] (negative: hyperextension; positive: a flexion contracture)."""
    flexion_deg: float = _num(-90.0, 180.0, "deg")
    """Upper end: the largest flexion [deg], above ``extension_deg``."""


@dataclass(frozen=True)
class JointLimits:
    """The passive limit torque past each joint's range: tau = -stiffness*(theta - end) - damping*omega
    while theta is past an end, 0 inside the range."""

    enabled: bool
    """False: no joint-range limit (the paper's model, which has none)."""
    stiffness: float = _num(0.0, 1e7, "N m/rad", lo_open=True)
    """Limit stiffness past either end [N m/rad]."""
    damping: float = _num(0.0, 1e3, "N m s/rad")
    """Limit damping past either end [N m s/rad]."""
    MCP: JointRange
    PIP: JointRange
    DIP: JointRange

    def joint(self, name: str) -> JointRange:
        return getattr(self, name)


@dataclass(frozen=True)
class Simulation:
    step: float = _num(1e-6, 1e-2, "s")
    """Integration step [s]: the fixed step, or the smallest adaptive step (see ``step_control``)."""
    output_interval: float = _num(1e-5, 1.0, "s")
    """Spacing of the recorded samples [s]; a multiple of ``step``."""
    t_end: float = _num(0.0, 100.0, "s", lo_open=True)
    """Time limit [s]."""
    stop_angle_deg: float = _num(0.0, 180.0, "deg")
    """The run stops when the watched joint reaches this flexion [deg]."""
    stop_joint: str = _choice("any", "MCP", "PIP", "DIP")
    """Which joint the stop angle watches."""
    spectral_radius: float = _num(0.0, 1.0, "1")
    """Generalized-alpha spectral radius at infinity (1 = no numerical damping)."""
    user_functions: str = _choice("python", "symbolic")
    """Passive torques as Python user functions (the readable reference) or exudyn.symbolic ones (faster, the
    same trajectories)."""
    step_control: str = _choice("fixed", "adaptive")
    """'fixed': steps of ``step``; 'adaptive': steps from ``step`` up to a whole output interval (FMU:
    communication step), sized by a local error estimate (see exufinger.simulation.stepper.Stepper)."""
    step_tolerance: float = _num(0.0, 1e-2, "rad", lo_open=True)
    """Adaptive steps: local error estimate [rad] of the phalanx rotations (on the kinematic tree: the joint
    coordinates, see ``chain``) that the step size aims at."""
    newton_tolerance: float = _num(0.0, 1e-2, "1", lo_open=True)
    """Relative tolerance of each step's Newton iteration (Exudyn's ``newton.relativeTolerance``)."""
    rope_model: str = _choice("auto", "reeving", "moment_arm")
    """Exudyn element of the ropes: 'reeving' (``ObjectConnectorReevingSystemSprings`` over the path's
    guides and sheaves, the reference), 'moment_arm' (the same force law on the path length as the linear
    function of the joint angles that the joint sheaves give; faster, needs a sheave at every crossed
    joint; see exufinger.model.ropes) or 'auto' (moment-arm ropes for the tendons whose path allows them,
    reeving ropes for the others)."""
    chain: str = _choice("bodies", "tree", "auto")
    """Exudyn formulation of the phalanges: 'bodies' (one rigid body per phalanx held by revolute joints, the
    reference), 'tree' (one ``ObjectKinematicTree`` over the three joint angles: the same chain in minimal
    coordinates, faster; needs moment-arm ropes only, and symbolic user functions with the passive torques
    on) or 'auto' (the tree where it can be used, else the bodies). See exufinger.model.build."""

    def watched_joints(self) -> tuple[str, ...]:
        """The joints the stop angle watches."""
        return JOINTS if self.stop_joint == "any" else (self.stop_joint,)

    def stop_reached(self, theta) -> bool:
        """True if the joint angles ``theta`` (MCP, PIP, DIP) [rad] reach the stop angle at a watched joint."""
        limit = math.radians(self.stop_angle_deg)
        if self.stop_joint == "any":  # (once per sample: no generator)
            return theta[0] >= limit or theta[1] >= limit or theta[2] >= limit
        return theta[JOINTS.index(self.stop_joint)] >= limit


@dataclass(frozen=True)
class Params:
    """Everything the model uses. Build with :func:`default_params`, :func:`load_params`, :func:`with_overrides`."""

    segment: Segments
    geometry: Geometry
    passive: Passive
    tendon: Mapping[str, Tendon]
    """The tendons by name, in the order of the parameter file (paper preset: FDS, FDP)."""
    rope: Rope
    routing: Routing
    initial: Initial
    simulation: Simulation
    joint_limits: JointLimits
    muscle: Mapping[str, Muscle]
    """The muscle of each tendon by the tendon's name (needed in the muscle drives only)."""
    stimulation: Stimulation
    drive: DriveSchedule
    citation: str = ""

    @property
    def tendons(self) -> tuple[str, ...]:
        """The tendon names, in order."""
        return tuple(self.tendon)


# ----------------------------------------------------------------------------------------------
# dict <-> dataclass


def to_dict(params: Params) -> dict[str, Any]:
    """Plain nested dict (JSON/TOML friendly) of a parameter set; every tendon has its drive table."""

    def conv(obj: Any) -> Any:
        if dataclasses.is_dataclass(obj):
            out = {}
            for f in fields(obj):
                value = conv(getattr(obj, f.name))
                if f.metadata.get("rest"):
                    out.update(value)  # the table's other keys (drive.<tendon>)
                else:
                    out[f.name] = value
            return out
        if isinstance(obj, Mapping):
            return {k: conv(v) for k, v in obj.items()}
        if isinstance(obj, tuple):
            return [conv(v) for v in obj]
        return obj

    data = conv(params)
    if isinstance(params.tendon, Mapping) and isinstance(data.get("drive"), dict):
        for name in params.tendon:
            data["drive"].setdefault(name, conv(NO_COMMAND))
    return data


ADDED_LATER: dict[str, Any] = {
    "simulation.step_control": "fixed",
    "simulation.step_tolerance": 1e-6,
    "simulation.newton_tolerance": 1e-8,
    "simulation.rope_model": "reeving",
    "simulation.chain": "bodies",
    "joint_limits": {
        "enabled": False,
        "stiffness": 1e4,
        "damping": 0.2,
        **{j: {"extension_deg": -90.0, "flexion_deg": 180.0} for j in ("MCP", "PIP", "DIP")},
    },
    # the muscle drives came later; a file without them loads the packaged (paper preset) values
    "muscle": "packaged",
    "stimulation": "packaged",
    "drive": "packaged",
    # tendons as data: every tendon before was a flexor shortened in the length drive
    "tendon.*.side": "palmar",
    "tendon.*.length_drive": "shortened",
}
"""Keys added after parameter files (and FMUs, which pack one) were first written, with the value that
reproduces what the model did before the key existed ('packaged': the paper preset's value; '*' stands for
any tendon's name). A file without such a key loads with this value; every other key must be present."""


def _later_key(key: str) -> str | None:
    """The :data:`ADDED_LATER` entry for the dotted ``key`` (exact, or with its tendon name as '*'), or None."""
    if key in ADDED_LATER:
        return key
    parts = key.split(".")
    if len(parts) == 3 and parts[0] == "tendon" and f"tendon.*.{parts[2]}" in ADDED_LATER:
        return f"tendon.*.{parts[2]}"
    return None


def _added_later(key: str) -> Any:
    value = ADDED_LATER[key]
    if value == "packaged":
        node: Any = default_dict()
        for part in key.split("."):
            node = node[part]
        return node
    return value


class _FieldPlan(typing.NamedTuple):
    """What building and validating read of one field of a parameter dataclass, for every parameter set."""

    field: dataclasses.Field
    declared: Any
    """The resolved type annotation."""
    entries: type | None
    """For a ``Mapping[str, X]`` of parameter tables (the tendons, the muscles): X."""
    table: bool
    """The type is a parameter dataclass (one table)."""


_PLANS: dict[type, dict[str, _FieldPlan]] = {}


def _plan(cls: type) -> dict[str, _FieldPlan]:
    """The fields of the parameter dataclass ``cls`` by name, in order, worked out once per class."""
    plan = _PLANS.get(cls)
    if plan is None:
        plan = {}
        for f in fields(cls):
            ftype = _resolve_type(cls, f)
            table = isinstance(ftype, type) and dataclasses.is_dataclass(ftype)
            plan[f.name] = _FieldPlan(f, ftype, _named_tables(ftype), table)
        _PLANS[cls] = plan
    return plan


def _build(cls: type, data: Any, path: str) -> Any:
    if not isinstance(data, Mapping):
        raise ParameterError([f"{path or 'parameters'}: expected a table, got {data!r}"])
    known = _plan(cls)
    rest = next((name for name, fp in known.items() if fp.field.metadata.get("rest")), None)
    if rest is not None:  # a table whose other keys are one field (drive.<tendon>)
        data = {k: v for k, v in data.items() if k in known and k != rest} | {
            rest: {k: v for k, v in data.items() if k not in known or k == rest}  # ('tables' too: no tendon)
        }
    unknown = sorted(set(data) - set(known), key=str)
    if unknown:
        raise ParameterError([f"{_join(path, str(k))}: unknown key (known: {', '.join(known)})" for k in unknown])
    later = {}
    for k in known:
        if k not in data:
            entry = _later_key(_join(path, k))
            if entry is not None:
                later[k] = _added_later(entry)
    if later:
        data = {**data, **later}
    missing = [
        k
        for k, fp in known.items()
        if k not in data and fp.field.default is dataclasses.MISSING and fp.field.default_factory is dataclasses.MISSING
    ]
    if missing:
        raise ParameterError([f"{_join(path, k)}: missing" for k in missing])
    kwargs = {}
    for name, value in data.items():
        f, ftype, entries, table = known[name]
        if table:
            kwargs[name] = _build(ftype, value, _join(path, name))
        elif entries is not None:
            kwargs[name] = _build_named(entries, value, _join(path, name))
        elif isinstance(value, list):
            kwargs[name] = tuple(tuple(v) if isinstance(v, list) else v for v in value)
        elif isinstance(value, Mapping):
            kwargs[name] = {k: _tuples(v) for k, v in value.items()} if f.metadata.get("rest") else dict(value)
        else:
            kwargs[name] = value
    return cls(**kwargs)


def _tuples(value: Any) -> Any:
    """Nested lists as nested tuples (a drive table)."""
    return tuple(_tuples(v) for v in value) if isinstance(value, list) else value


def _named_tables(ftype: Any) -> type | None:
    """For a field typed ``Mapping[str, X]`` with X a parameter dataclass (the tendons, the muscles): X."""
    if typing.get_origin(ftype) is not collections.abc.Mapping:
        return None
    value_type = typing.get_args(ftype)[1]
    return value_type if isinstance(value_type, type) and dataclasses.is_dataclass(value_type) else None


def _build_named(cls: type, data: Any, path: str) -> dict[str, Any]:
    """A table of named ``cls`` tables (``[tendon.FDS]``, ``[tendon.FDP]``, ...), in the file's order."""
    if not isinstance(data, Mapping):
        raise ParameterError([f"{path}: expected a table of named {cls.__name__} tables, got {brief_repr(data)}"])
    bad = [k for k in data if not isinstance(k, str) or not TENDON_NAME.fullmatch(k) or k in RESERVED_NAMES]
    if bad:
        raise ParameterError(
            [
                f"{path}.{k}: not a tendon name (a letter, then up to 31 letters, digits or _; not "
                f"{' or '.join(RESERVED_NAMES)}, which the drive table uses)"
                for k in bad
            ]
        )
    return {k: _build(cls, v, f"{path}.{k}") for k, v in data.items()}


def _resolve_type(cls: type, f: dataclasses.Field) -> Any:
    hints = _TYPE_HINTS.get(cls)
    if hints is None:  # get_type_hints is slow: once per class
        hints = _TYPE_HINTS[cls] = typing.get_type_hints(cls)
    return hints[f.name]


_TYPE_HINTS: dict[type, dict[str, Any]] = {}


def _join(path: str, key: str) -> str:
    return f"{path}.{key}" if path else key


def from_dict(data: Mapping[str, Any]) -> Params:
    """Build and validate a :class:`Params` from a nested dict; raises :class:`ParameterError`."""
    params = _build(Params, data, "")
    problems = validate(params)
    if problems:
        raise ParameterError(problems)
    return params


# ----------------------------------------------------------------------------------------------
# validation


def _is_real(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _usable(v: Any) -> bool:
    """A number the cross-field checks can compare and print: real and finite (not beyond the float range)."""
    return _is_real(v) and _finite(v)


def _finite(v: Any) -> bool:
    try:
        return math.isfinite(v)
    except OverflowError:  # an integer beyond the float range (TOML integers are unbounded here)
        return False


def _check_number(path: str, v: Any, meta: Mapping[str, Any]) -> list[str]:
    lo, hi = meta["range"]
    unit = meta.get("unit", "")
    left = "(" if meta.get("lo_open") else "["
    allowed = f"allowed {left}{lo:g}, {hi:g}] {unit}".rstrip()
    if not _is_real(v):
        return [f"{path} = {brief_repr(v)}: not a number ({allowed})"]
    if not _finite(v):
        return [f"{path} = {brief_repr(v)}: not finite ({allowed})"]
    if v < lo or v > hi or (meta.get("lo_open") and v == lo):
        return [f"{path} = {brief_repr(v)}: out of range ({allowed})"]
    return []


def _validate_fields(obj: Any, path: str) -> list[str]:
    problems: list[str] = []
    for f, declared, entries, table in _plan(type(obj)).values():
        v = getattr(obj, f.name)
        p = _join(path, f.name)
        meta = f.metadata
        if table and not isinstance(v, declared):
            problems.append(f"{p} = {brief_repr(v)}: expected a table of {declared.__name__} parameters")
        elif entries is not None:
            if not isinstance(v, Mapping) or not all(isinstance(e, entries) for e in v.values()):
                problems.append(f"{p} = {brief_repr(v)}: expected a table of named {entries.__name__} tables")
            else:
                for name, e in v.items():
                    problems += _validate_fields(e, _join(p, str(name)))
        elif dataclasses.is_dataclass(v):
            problems += _validate_fields(v, p)
        elif "choices" in meta:
            if v not in meta["choices"]:
                problems.append(f"{p} = {brief_repr(v)}: not one of {', '.join(meta['choices'])}")
        elif "range" in meta and not str(f.type).startswith("Mapping"):  # per-joint mappings: see validate()
            problems += _check_number(p, v, meta)
        elif "length" in meta:
            if not isinstance(v, (tuple, list)) or len(v) != meta["length"]:
                problems.append(f"{p} = {brief_repr(v)}: expected a list of {meta['length']} numbers")
            else:
                for i, c in enumerate(v):
                    if not _is_real(c) or not _finite(c):
                        problems.append(f"{p}[{i}] = {brief_repr(c)}: not a finite number")
        elif f.type in ("bool",) or isinstance(f.default, bool):
            if not isinstance(v, bool):
                problems.append(f"{p} = {brief_repr(v)}: expected true or false")
        elif f.type == "str" and not isinstance(v, str):
            problems.append(f"{p} = {brief_repr(v)}: expected a string")
    return problems


def validate(params: Params) -> list[str]:
    """All problems of a parameter set, one line each (empty list: valid). ``params`` that is no
    :class:`Params` at all raises ParameterError."""
    if not isinstance(params, Params):
        raise ParameterError([f"params = {params!r}: expected exufinger.Params"])
    problems = _validate_fields(params, "")
    if any("expected a table of" in p for p in problems):
        return problems  # the cross-field checks need every table
    return (
        problems
        + _segment_problems(params)
        + _tendon_problems(params)
        + _routing_problems(params)
        + _step_problems(params)
        + _limit_problems(params)
        + _drive_problems(params)
        + _muscle_problems(params)
    )


MAX_TABLE_POINTS = 100_000
"""Most points a drive table may have."""


def _drive_problems(params: Params) -> list[str]:
    """The drive tables: [[t, value], ...] with finite, increasing times from 0 on and values in the range
    of the drive mode."""
    problems: list[str] = []
    drive = params.drive
    lo, hi = DRIVE_TABLE_RANGE.get(drive.mode, (-math.inf, math.inf))
    unit = DRIVE_TABLE_UNITS.get(drive.mode, "")
    if not isinstance(drive.tables, Mapping):
        return [f"drive.tables = {brief_repr(drive.tables)}: expected a table of drive tables by tendon"]
    for tn in drive.tables:
        if tn not in params.tendon:
            problems.append(f"drive.{tn}: no tendon {tn} (tendons: {', '.join(params.tendons)})")
    for tn in params.tendons:
        path = f"drive.{tn}"
        table = drive.table(tn)
        if not isinstance(table, (tuple, list)) or not table or len(table) > MAX_TABLE_POINTS:
            shown = f"a list of {len(table)} rows" if isinstance(table, (tuple, list)) and table else brief_repr(table)
            problems.append(f"{path} = {shown}: expected a list of 1 to {MAX_TABLE_POINTS} [time_s, value] pairs")
            continue
        last = None
        for i, row in enumerate(table):
            if not isinstance(row, (tuple, list)) or len(row) != 2 or not all(_usable(v) for v in row):
                problems.append(f"{path}[{i}] = {brief_repr(row)}: expected [time_s, value], two finite numbers")
                break
            t, v = row
            if t < 0 or (last is not None and t <= last):
                problems.append(
                    f"{path}[{i}] = {list(row)!r}: times must increase from 0 on"
                    + (f" (previous {last!r} s)" if last is not None else "")
                )
                break
            if drive.mode != "length" and not lo <= v <= hi:
                allowed = f"[{lo:g}, {hi:g}]" + ("" if unit == "1" else f" {unit}")
                problems.append(f"{path}[{i}] = {list(row)!r}: {drive.mode} {v!r} out of range (allowed {allowed})")
                break
            last = t
    stim = params.stimulation
    if _usable(stim.threshold_mA) and _usable(stim.saturation_mA) and stim.saturation_mA <= stim.threshold_mA:
        problems.append(
            f"stimulation.saturation_mA = {stim.saturation_mA!r}: must be above stimulation.threshold_mA "
            f"({stim.threshold_mA!r})"
        )
    return problems


def brief_repr(value: Any, limit: int = 80) -> str:
    """``value`` as it appears in a message: tuples as lists, texts longer than ``limit`` cut, an integer too
    long to print by its number of digits."""
    if isinstance(value, int) and not isinstance(value, bool) and abs(value).bit_length() > 3 * limit:
        return f"an integer of {len(format(abs(value), 'x')) * 1.2041:.0f} digits"  # (hex has no size limit)
    try:
        text = repr([list(v) if isinstance(v, tuple) else v for v in value] if isinstance(value, tuple) else value)
    except ValueError:  # e.g. an integer nested in a list, beyond Python's 4300-digit string limit
        return f"a {type(value).__name__} too long to print"
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _muscle_problems(params: Params) -> list[str]:
    """In the muscle drives, each muscle's fibres must have a length at the initial posture (musculotendon
    length above the tendon)."""
    problems = [
        f"muscle.{tn}: no tendon {tn} (tendons: {', '.join(params.tendons)})"
        for tn in params.muscle
        if tn not in params.tendon
    ]
    if params.drive.mode not in MUSCLE_MODES:
        return problems
    problems += [
        f"muscle.{tn}: missing (drive.mode = {params.drive.mode!r} pulls every tendon with its muscle)"
        for tn in params.tendons
        if tn not in params.muscle
    ]
    angles = params.initial.angles_deg()
    if problems or not all(_usable(a) for a in angles):
        return problems  # (bad angles are reported by the field checks)
    theta0 = [math.radians(a) for a in angles]
    for tn in params.tendons:
        m, tendon = params.muscle[tn], params.tendon[tn]
        if not isinstance(tendon.moment_arm, Mapping):
            continue
        values = (m.length_at_zero_posture, m.tendon_slack_length, *tendon.moment_arm.values())
        if not all(_usable(v) for v in values):
            continue
        start = musculotendon_start_length(m, tendon, theta0)
        if start <= m.tendon_slack_length:
            problems.append(
                f"muscle.{tn}.length_at_zero_posture = {m.length_at_zero_posture!r}: the musculotendon length at the "
                f"initial posture ({start:.4f} m) is not above muscle.{tn}.tendon_slack_length "
                f"({m.tendon_slack_length!r} m): the fibres would have no length"
            )
    return problems


def _segment_problems(params: Params) -> list[str]:
    problems: list[str] = []
    for name in SEGMENTS[1:]:
        seg = params.segment.phalanx(name)
        if _usable(seg.com) and _usable(seg.length) and seg.com > seg.length:
            problems.append(f"segment.{name}.com = {seg.com!r}: out of range (allowed [0, length={seg.length:g}] m)")
    return problems


def _tendon_problems(params: Params) -> list[str]:
    if not params.tendon:
        return ["tendon: no tendon (the model needs at least one)"]
    problems: list[str] = []
    for tname, t in params.tendon.items():
        arms = t.moment_arm
        crossed = t.crossed()
        contiguous = bool(crossed) and crossed == JOINTS[: len(crossed)]
        if not isinstance(arms, Mapping) or not contiguous or set(arms) != set(crossed):
            problems.append(
                f"tendon.{tname}.moment_arm = {brief_repr(arms)}: expected the joints it crosses, from the MCP on "
                f"({', '.join(' and '.join(JOINTS[:k]) for k in range(1, len(JOINTS) + 1))})"
            )
            continue
        meta = {"range": (0.001, 0.03), "unit": "m"}
        for j in crossed:
            problems += _check_number(f"tendon.{tname}.moment_arm.{j}", arms[j], meta)
        segment = t.insertion()
        seg_len = params.segment.phalanx(segment).length
        if _usable(t.insertion_x) and _usable(seg_len) and t.insertion_x > seg_len:
            problems.append(
                f"tendon.{tname}.insertion_x = {t.insertion_x!r}: out of range "
                f"(allowed [0, {seg_len:g}] m, the {segment} segment's length)"
            )
    return problems


def _routing_problems(params: Params) -> list[str]:
    problems: list[str] = []
    r = params.routing
    allowed_owner = {j: (SEGMENTS[i], SEGMENTS[i + 1]) for i, j in enumerate(JOINTS)}
    if not isinstance(r.sheave_segment, Mapping) or set(r.sheave_segment) != set(JOINTS):
        problems.append(f"routing.sheave_segment = {r.sheave_segment!r}: expected keys {', '.join(JOINTS)}")
    else:
        for j, owner in r.sheave_segment.items():
            if owner not in allowed_owner[j]:
                problems.append(f"routing.sheave_segment.{j} = {owner!r}: not one of {', '.join(allowed_owner[j])}")
    if not isinstance(r.pulleys, Mapping) or set(r.pulleys) != set(SEGMENTS):
        problems.append(f"routing.pulleys = {r.pulleys!r}: expected keys {', '.join(SEGMENTS)}")
    else:
        for s, v in r.pulleys.items():
            if not isinstance(v, bool):
                problems.append(f"routing.pulleys.{s} = {v!r}: expected true or false")
    return problems


def _step_problems(params: Params) -> list[str]:
    problems: list[str] = []
    sim = params.simulation
    if (
        _usable(sim.step)
        and _usable(sim.output_interval)
        and _finite(sim.step)
        and _finite(sim.output_interval)
        and sim.step > 0
    ):
        ratio = sim.output_interval / sim.step
        if math.isfinite(ratio) and (ratio < 1 - 1e-9 or abs(ratio - round(ratio)) > 1e-6):
            problems.append(
                f"simulation.output_interval = {sim.output_interval!r}: must be a whole multiple "
                f"of simulation.step = {sim.step!r}"
            )
    if _usable(sim.output_interval) and _usable(sim.t_end) and sim.output_interval > sim.t_end:
        problems.append(
            f"simulation.output_interval = {sim.output_interval!r}: must not exceed simulation.t_end = {sim.t_end!r} s"
        )
    return problems


def _limit_problems(params: Params) -> list[str]:
    problems: list[str] = []
    limits = params.joint_limits
    for j, initial in zip(JOINTS, params.initial.angles_deg()):
        rng = limits.joint(j)
        lo, hi = rng.extension_deg, rng.flexion_deg
        if not all(_usable(x) and _finite(x) for x in (lo, hi, initial)):
            continue
        if lo >= hi:
            problems.append(
                f"joint_limits.{j}.extension_deg = {lo!r}: must be below joint_limits.{j}.flexion_deg = {hi!r} deg"
            )
        elif limits.enabled is True and not lo <= initial <= hi:
            problems.append(
                f"initial.{j}_deg = {initial!r}: outside the joint's range (joint_limits.{j}: {lo:g} to {hi:g} deg)"
            )
    return problems


# ----------------------------------------------------------------------------------------------
# loading, overrides, export


@functools.lru_cache(maxsize=None)
def _packaged(resource: str) -> dict[str, Any]:
    """The packaged TOML file ``resource`` parsed (once: read only, see :func:`_fresh`)."""
    return tomllib.loads(resources.files("exufinger.data").joinpath(resource).read_text(encoding="utf-8"))


def _fresh(value: Any) -> Any:
    """A copy of parsed TOML: new tables and arrays, the same (immutable) scalars."""
    if isinstance(value, dict):
        return {k: _fresh(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_fresh(v) for v in value]
    return value


def default_dict() -> dict[str, Any]:
    """The packaged paper defaults as a nested dict (a fresh copy)."""
    data = _fresh(_packaged(DEFAULTS_RESOURCE))
    data.setdefault("citation", _CITATION)
    return data


_CITATION = (
    "Kamper DG, Hornby TG, Rymer WZ (2002). Extrinsic flexor muscles generate concurrent flexion "
    "of all three finger joints. Journal of Biomechanics 35(12), 1581-1589."
)


PRESETS: dict[str, str | None] = {"paper": None, "physiological": "physiological.toml"}
"""Named parameter presets -> the packaged file of their differences from the paper preset (None: the paper
preset itself, ``kamper2002.toml``). ``paper`` reproduces the publication; ``physiological`` changes what the
literature supports better, each choice cited in its file."""


def _merged(base: dict[str, Any], overlay: Mapping[str, Any]) -> dict[str, Any]:
    for key, value in overlay.items():
        if isinstance(value, Mapping) and isinstance(base.get(key), dict):
            _merged(base[key], value)
        else:
            base[key] = value
    return base


def preset_dict(preset: str = "paper") -> dict[str, Any]:
    """The packaged parameter preset ``preset`` as a nested dict (a fresh copy); ParameterError naming
    the known presets for any other name."""
    if not isinstance(preset, str) or preset not in PRESETS:
        raise ParameterError([f"preset = {preset!r}: unknown (known: {', '.join(PRESETS)})"])
    data = default_dict()
    resource = PRESETS[preset]
    if resource is not None:
        _merged(data, _fresh(_packaged(resource)))
    return data


def default_params(preset: str = "paper") -> Params:
    """The packaged defaults: the ``paper`` preset (paper values plus exufinger's documented choices) or
    another of :data:`PRESETS`, with the fast numerics (:data:`NUMERICS`)."""
    return from_dict(preset_dict(preset))


NUMERICS: dict[str, dict[str, Any]] = {
    "fast": {
        "simulation.user_functions": "symbolic",
        "simulation.step_control": "adaptive",
        "simulation.newton_tolerance": 1e-6,
        "simulation.rope_model": "auto",
        "simulation.chain": "auto",
    },
    "reference": {
        "simulation.user_functions": "python",
        "simulation.step_control": "fixed",
        "simulation.newton_tolerance": 1e-8,
        "simulation.rope_model": "reeving",
        "simulation.chain": "bodies",
    },
}
"""The two sets of numerics (the same model, docs/MODEL.md "Numerics"): ``fast``, the packaged default
(exudyn.symbolic user functions, adaptive steps, Newton tolerance 1e-6, moment-arm ropes wherever the
routing allows them, the kinematic tree wherever every rope is one), and ``reference`` (Python user
functions, fixed steps of ``simulation.step``, Exudyn's default Newton tolerance, the reeving system, rigid
bodies), against which the fast ones are verified (tests/test_numerics.py: every reproduction row within
0.01 deg and 1 ms)."""


def with_numerics(params: Params, numerics: str) -> Params:
    """``params`` with the numerics named ``numerics`` (a key of :data:`NUMERICS`)."""
    if not isinstance(numerics, str) or numerics not in NUMERICS:
        raise ParameterError([f"numerics = {brief_repr(numerics, 40)}: unknown (known: {', '.join(NUMERICS)})"])
    return with_overrides(params, NUMERICS[numerics])


MAX_PARAMS_FILE = 16 * 1024 * 1024
"""Largest parameter file [bytes] :func:`load_params` reads."""


def load_params(path: str | Path) -> Params:
    """Load a complete parameter set from a TOML or JSON file (the format of ``exufinger params``)."""
    if not isinstance(path, (str, os.PathLike)) or isinstance(path, bytes):
        raise ParameterError([f"parameter file {path!r}: expected a path (str or pathlib.Path)"])
    path = Path(path)
    try:
        irregular = path.exists() and not path.is_file()  # a FIFO or a device would block or never end
    except ValueError as exc:  # e.g. an embedded null byte
        raise ParameterError([f"{path!s}: cannot read ({exc})"]) from None
    if irregular:
        raise ParameterError([f"{path}: not a regular file"])
    try:
        with open(path, "rb") as f:
            raw = f.read(MAX_PARAMS_FILE + 1)  # a device such as /dev/zero never ends
        text = raw.decode("utf-8")
    except OSError as exc:
        raise ParameterError([f"{path}: cannot read ({exc.strerror or exc})"]) from None
    except UnicodeDecodeError:
        raise ParameterError([f"{path}: cannot read (not UTF-8 text)"]) from None
    except ValueError as exc:  # e.g. an embedded null byte
        raise ParameterError([f"{path!s}: cannot read ({exc})"]) from None
    if len(raw) > MAX_PARAMS_FILE:
        raise ParameterError(
            [f"{path}: more than {MAX_PARAMS_FILE // 1024} KiB, not a parameter file (a complete one is about 3 KiB)"]
        )
    try:
        data = json.loads(text) if path.suffix.lower() == ".json" else tomllib.loads(text)
    except (ValueError, tomllib.TOMLDecodeError, RecursionError) as exc:
        what = "nested too deeply" if isinstance(exc, RecursionError) else str(exc)
        raise ParameterError(
            [f"{path}: malformed {'JSON' if path.suffix.lower() == '.json' else 'TOML'} ({what})"]
        ) from None
    if isinstance(data, Mapping) and "params" in data and "tendon_paths" in data:
        data = data["params"]  # the resolved export of `exufinger params --json`
    return from_dict(data)


def parse_value(text: str) -> Any:
    """A ``--set`` value: TOML syntax (numbers, true/false, strings, [lists], {tables}); bare words as strings."""
    try:
        parsed = tomllib.loads(f"v = {text}")
    except (tomllib.TOMLDecodeError, ValueError):  # ValueError: an integer of more than 4300 digits
        return text
    return parsed["v"] if list(parsed) == ["v"] else text  # "1\nx = 2" is not one value


def set_in(data: dict[str, Any], key: str, value: Any) -> None:
    """Set a dotted ``key`` (e.g. ``tendon.FDS.speed``) in a nested dict; unknown keys raise ParameterError."""
    parts = key.split(".")
    node: Any = data
    for i, part in enumerate(parts):
        here = ".".join(parts[: i + 1])
        if not isinstance(node, dict) or part not in node:
            known = ", ".join(map(str, node)) if isinstance(node, dict) else "(none: not a table)"
            raise ParameterError([f"{here}: unknown key (known: {known})"])
        if i == len(parts) - 1:
            node[part] = value
        else:
            node = node[part]


def with_overrides(params: Params, overrides: Mapping[str, Any] | None = None) -> Params:
    """A copy of ``params`` with dotted-key overrides applied and validated. ``params`` may also be a nested
    mapping of a complete parameter set; numpy scalars count as the Python numbers they hold. Raises
    ParameterError for anything else."""
    params = as_params(params)
    overrides = checked_overrides(overrides)
    if not overrides:
        return params
    data = to_dict(params)  # (fresh containers throughout: to_dict copies every table and list)
    for key, value in overrides.items():
        set_in(data, key, _plain(value))
    return from_dict(data)


def checked_overrides(overrides: Any) -> Mapping[str, Any]:
    """``overrides`` if it is a mapping with dotted-name keys (None: an empty one); else ParameterError."""
    if overrides is None:
        return {}
    if not isinstance(overrides, Mapping):
        raise ParameterError(
            [
                f"overrides = {overrides!r}: expected a mapping of dotted keys to values, e.g. "
                f"{{'tendon.FDS.speed': 0.03}}"
            ]
        )
    for key in overrides:
        if not isinstance(key, str) or not key:
            raise ParameterError([f"overrides key {key!r}: expected a dotted parameter name, e.g. 'tendon.FDS.speed'"])
    return overrides


def as_params(params: Any) -> Params:
    """``params`` as :class:`Params`: itself, or a nested mapping of a complete parameter set built and
    validated with :func:`from_dict`. Raises ParameterError for anything else."""
    if isinstance(params, Params):
        return params
    if isinstance(params, Mapping):
        return from_dict(params)
    raise ParameterError(
        [
            f"params = {params!r}: expected exufinger.Params (e.g. exufinger.default_params() or "
            f"exufinger.load_params(FILE)) or a mapping of a complete parameter set"
        ]
    )


def _plain(value: Any) -> Any:
    """A numpy scalar as the Python number or bool it holds (``np.int64(2)`` -> 2), a numpy array as nested
    lists (a drive table); anything else as it is."""
    if type(value).__module__ == "numpy" and hasattr(value, "shape"):
        return value.item() if value.shape == () else value.tolist()
    return value


def parse_overrides(items: list[str]) -> dict[str, Any]:
    """``["tendon.FDS.speed=0.03", ...]`` -> ``{"tendon.FDS.speed": 0.03, ...}``."""
    out: dict[str, Any] = {}
    for item in items:
        key, sep, text = item.partition("=")
        if not sep or not key.strip():
            raise ParameterError([f"--set {item!r}: expected KEY=VALUE, e.g. tendon.FDS.speed=0.03"])
        out[key.strip()] = parse_value(text.strip())
    return out


def to_toml(params: Params) -> str:
    import tomli_w

    return tomli_w.dumps(to_dict(params))
