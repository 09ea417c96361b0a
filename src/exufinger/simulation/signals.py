"""The one table of signals: every quantity a run records, with its unit and meaning, and which of them
the FMU outputs. A signal is per joint (``theta_MCP``), per tendon (``tension_FDS``: every tendon of the
parameters), per muscle (``activation_FDS``: every tendon with a muscle) or of the finger (``tip_x``).
:data:`SIGNAL_UNITS`, the FMU's outputs (:data:`exufinger.cosim.variables.OUTPUTS`) and the signal table of
docs/MODEL.md are derived from it (tests/test_docs.py keeps the docs in step)."""

from __future__ import annotations

import itertools
import re
from dataclasses import dataclass, replace
from typing import Iterator, Mapping, Sequence

from exufinger.params import JOINTS


@dataclass(frozen=True)
class Signal:
    name: str
    """The name, with ``{j}`` for a joint's name or ``{t}`` for a tendon's in :data:`TEMPLATES`."""
    unit: str
    """SI unit as written in CSV headers ('N m'); :func:`fmi_unit` gives the FMI spelling ('N.m')."""
    description: str
    fmu: str = ""
    """FMI type of the FMU output of the same name ('Real', 'Boolean'); '' when the FMU has no such output."""
    per: str = ""
    """'joint', 'tendon', 'muscle' (a tendon with a muscle) or '' (one signal)."""


TEMPLATES: tuple[Signal, ...] = (
    Signal("theta_{j}", "rad", "{j} flexion angle", "Real", "joint"),
    Signal("theta_{j}_deg", "deg", "{j} flexion angle", "", "joint"),
    Signal("omega_{j}", "rad/s", "{j} flexion rate", "Real", "joint"),
    Signal(
        "tension_{t}", "N", "{t} rope tension (a slack rope shows at most -rope.regularization_force)", "Real", "tendon"
    ),
    Signal("path_length_{t}", "m", "{t} tendon path length from its proximal guide to its insertion", "", "tendon"),
    Signal(
        "excursion_{t}", "m", "{t} excursion: initial path length minus path length (positive when pulled in)", "Real",
        "tendon",
    ),
    Signal("shortening_{t}", "m", "shortening of the {t} rope's proximal end (prescribed in the length drive)", "",
           "tendon"),
    Signal("slack_{t}", "1", "true while the {t} rope carries no tension", "Boolean", "tendon"),
    Signal("tip_x", "m", "fingertip x (along the metacarpal, distal positive; origin at the MCP centre)", "Real"),
    Signal("tip_y", "m", "fingertip y (dorsal positive; origin at the MCP centre)", "Real"),
    Signal("torque_passive_{j}", "N m", "{j} passive joint torque of eq. (1), positive flexes", "Real", "joint"),
    Signal("excitation_{t}", "1", "{t} muscle excitation, 0..1 (0 outside the muscle drives)", "", "muscle"),
    Signal("activation_{t}", "1", "{t} muscle activation, 0..1 (0 outside the muscle drives)", "Real", "muscle"),
    Signal(
        "fiber_length_{t}", "m",
        "{t} muscle fibre length (rigid tendon: from the musculotendon length; in every drive)", "Real", "muscle",
    ),
    Signal("fiber_velocity_{t}", "m/s", "{t} muscle fibre velocity, negative while shortening", "Real", "muscle"),
    Signal(
        "muscle_force_{t}", "N",
        "{t} muscle force along its tendon (0 outside the muscle drives, where the drive sets the rope)", "Real",
        "muscle",
    ),
)  # fmt: skip
"""Every signal, per joint, tendon or muscle as a template."""


def signals(tendons: Sequence[str], muscles: Sequence[str] | None = None) -> tuple[Signal, ...]:
    """The signals of a model with ``tendons`` and, among them, ``muscles`` (default: all), in table order."""
    muscles = tendons if muscles is None else muscles
    names = {"joint": ("j", JOINTS), "tendon": ("t", tendons), "muscle": ("t", muscles)}
    out = []
    for s in TEMPLATES:
        if not s.per:
            out.append(s)
            continue
        key, items = names[s.per]
        for x in items:
            out.append(replace(s, name=s.name.format(**{key: x}), description=s.description.format(**{key: x})))
    return tuple(out)


def row_names(tendons: Sequence[str], muscles: Sequence[str]) -> tuple[str, ...]:
    """The signal names of a model with ``tendons`` and, among them, ``muscles`` in the order a recorded sample
    holds them (the columns of a result): the table's consecutive templates of one kind item by item
    (``theta_MCP, theta_MCP_deg, omega_MCP, theta_PIP, ...``), then the next kind."""
    names = {"joint": ("j", JOINTS), "tendon": ("t", tendons), "muscle": ("t", muscles)}
    out: list[str] = []
    for per, run in itertools.groupby(TEMPLATES, key=lambda s: s.per):
        group = list(run)
        if not per:
            out += [s.name for s in group]
            continue
        key, items = names[per]
        out += [s.name.format(**{key: x}) for x in items for s in group]
    return tuple(out)


def _pattern(template: str) -> re.Pattern[str]:
    return re.compile(re.escape(template).replace(r"\{j\}", "(MCP|PIP|DIP)").replace(r"\{t\}", "[A-Za-z][A-Za-z0-9_]*"))


_PATTERNS = tuple((_pattern(s.name), s) for s in TEMPLATES)


def signal_template(name: str) -> Signal | None:
    """The template row of the signal ``name`` (e.g. ``tension_EDC``), or None for no signal."""
    return next((s for p, s in _PATTERNS if p.fullmatch(name)), None)


def template_name(s: Signal) -> str:
    """A template's name as the docs write it: ``tension_<tendon>``, ``theta_<joint>``."""
    return s.name.replace("{j}", "<joint>").replace("{t}", "<tendon>")


class _SignalUnits(Mapping[str, str]):
    """Signal name -> unit, for every signal of any tendon (``SIGNAL_UNITS["tension_EDC"]`` is 'N'). It
    lists the templates (``tension_<tendon>``), which it also answers: ``dict(SIGNAL_UNITS)`` is the table of
    templates and units."""

    def __getitem__(self, name: str) -> str:
        s = signal_template(name) if isinstance(name, str) else None
        if s is None:
            s = next((t for t in TEMPLATES if template_name(t) == name), None)
        if s is None:
            raise KeyError(name)
        return s.unit

    def __iter__(self) -> Iterator[str]:
        return (template_name(s) for s in TEMPLATES)

    def __len__(self) -> int:
        return len(TEMPLATES)


SIGNAL_UNITS: Mapping[str, str] = _SignalUnits()
"""Every recorded signal's unit, by name."""


def fmi_unit(unit: str) -> str:
    """The FMI spelling of a unit ('N m' -> 'N.m')."""
    return unit.replace(" ", ".")


def signal_table_markdown() -> str:
    """The signal table of docs/MODEL.md (Markdown): one row per template."""
    lines = ["| signal | unit | meaning | FMU output |", "|---|---|---|---|"]
    for s in TEMPLATES:
        name = template_name(s)
        text = s.description.replace("{j}", "<joint>").replace("{t}", "<tendon>")
        lines.append(f"| `{name}` | {s.unit} | {text} | {s.fmu or '-'} |")
    return "\n".join(lines) + "\n"
