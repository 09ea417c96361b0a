"""Simulation results: time plus named signal arrays with units, summaries and CSV/JSON output."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from exufinger.params import JOINTS
from exufinger.simulation.files import write_atomic
from exufinger.simulation.signals import SIGNAL_UNITS


@dataclass
class Result:
    """One simulation run. ``signals[name]`` is an array over ``time`` [s]; units in :data:`SIGNAL_UNITS`."""

    scenario: str
    time: np.ndarray
    signals: dict[str, np.ndarray]
    stop_reason: str
    """'stop_angle' (a joint reached the stop angle), 't_end' (time limit) or 'error'."""
    params: Any = None
    meta: dict[str, Any] = field(default_factory=dict)

    def __getitem__(self, name: str) -> np.ndarray:
        if name == "time":
            return self.time
        try:
            return self.signals[name]
        except KeyError:
            raise KeyError(f"unknown signal {name!r}; known: time, {', '.join(self.signals)}") from None

    @property
    def t_stop(self) -> float:
        return float(self.time[-1])

    @property
    def tendons(self) -> tuple[str, ...]:
        """The tendons of the run (those with a ``tension_<tendon>`` signal), in order."""
        return tuple(n[len("tension_") :] for n in self.signals if n.startswith("tension_"))

    def angles_deg(self, index: int = -1) -> dict[str, float]:
        return {j: float(self.signals[f"theta_{j}_deg"][index]) for j in JOINTS}

    def change_deg(self) -> dict[str, float]:
        a0, a1 = self.angles_deg(0), self.angles_deg(-1)
        return {j: a1[j] - a0[j] for j in JOINTS}

    def at(self, name: str, t: float) -> float:
        """Signal ``name`` linearly interpolated at time ``t`` [s]."""
        return float(np.interp(t, self.time, self[name]))

    def crossing(self, signal: str, level: float) -> float | None:
        """First time [s] at which ``signal`` reaches ``level`` (linear interpolation between samples), or None."""
        y = self[signal]
        above = np.nonzero(y >= level)[0]
        if len(above) == 0:
            return None
        k = int(above[0])
        if k == 0:
            return float(self.time[0])
        t0, t1, y0, y1 = self.time[k - 1], self.time[k], y[k - 1], y[k]
        return float(t0 + (level - y0) / (y1 - y0) * (t1 - t0))

    def stop_crossing(self) -> tuple[float, dict[str, float]]:
        """Time [s] and net change of each joint [deg] where the first watched joint reaches the stop angle,
        interpolated between the output samples (the reproduction report's numbers); the last sample if no
        joint reached it."""
        sim = self.params.simulation
        times = [self.crossing(f"theta_{j}_deg", sim.stop_angle_deg) for j in sim.watched_joints()]
        reached = [t for t in times if t is not None]
        t = min(reached) if reached else self.t_stop
        a0 = self.angles_deg(0)
        return t, {j: self.at(f"theta_{j}_deg", t) - a0[j] for j in JOINTS}

    def summary(self) -> dict[str, Any]:
        """The JSON summary of ``exufinger run --json``: angles in deg, time in s, tensions in N. ``t_stop``
        and ``final_deg`` are the last output sample (at or past the stop angle); ``stop_crossing`` the
        crossing interpolated between samples (see :meth:`stop_crossing`), as in the reproduction report."""
        crossing = None
        if self.stop_reason == "stop_angle" and self.params is not None:
            t_cross, change_cross = self.stop_crossing()
            crossing = {"t": round(t_cross, 6), "change_deg": _rounded(change_cross)}
        return {
            "scenario": self.scenario,
            "t_stop": round(self.t_stop, 6),
            "stop_reason": self.stop_reason,
            "initial_deg": _rounded(self.angles_deg(0)),
            "final_deg": _rounded(self.angles_deg(-1)),
            "change_deg": _rounded(self.change_deg()),
            "stop_crossing": crossing,
            "max_tension_N": {t: _tension(float(np.max(self.signals[f"tension_{t}"]))) for t in self.tendons},
        }

    def to_csv(self, path: str | Path) -> Path:
        """Write :meth:`csv_text` atomically."""
        return write_atomic(path, self.csv_text())

    def csv_text(self) -> str:
        """Time and every signal as CSV, one row per sample, units in the header."""
        names = list(self.signals)
        header = ",".join(["time [s]"] + [f"{n} [{SIGNAL_UNITS.get(n, '')}]" for n in names])
        data = np.column_stack([self.time] + [self.signals[n] for n in names])
        row_format = ",".join(["%.9g"] * data.shape[1])  # one format per row: the text of f"{v:.9g}", faster
        lines = [header] + [row_format % tuple(row) for row in data.tolist()]
        return "\n".join(lines) + "\n"

    def to_json(self, path: str | Path) -> Path:
        return write_atomic(path, json.dumps(self.summary(), indent=2) + "\n")


def _rounded(d: dict[str, float]) -> dict[str, float]:
    return {k: round(v, 4) for k, v in d.items()}


def _tension(value: float) -> float:
    """A rope tension for reports [N]: 6 decimals, and a slack rope's regularization (a tiny negative
    force) as 0."""
    return max(0.0, round(value, 6)) + 0.0
