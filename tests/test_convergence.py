"""Numerical convergence: halving the integration step and making the rope 10 times stiffer must change the
results (stop time and net joint changes, interpolated at the stop-angle crossing) by less than
2 ms / 0.2 deg, on the reference numerics (fixed steps, which the step halving refers to).

Measured numbers are printed (run with -s) and asserted as docs/VERIFICATION.md types them. To check candidate
defaults, set EXUFINGER_VERIFY_SET="KEY=VALUE ..." (applied to every run, e.g. "rope.axial_damping=200"; the
page's numbers are then not compared).
"""

import copy
import math
import os

import numpy as np
import pytest
import reference
from helpers import assert_documented

import exufinger as ef
from exufinger.params import parse_overrides, with_overrides
from exufinger.simulation import scenarios

FAST = ("fig6-passive", "fig5-no-passive", "fig7-no-proximal-pulleys")
TIME_TOLERANCE = 2e-3
"""[s]"""
ANGLE_TOLERANCE = 0.2
"""[deg]"""

CANDIDATE = os.environ.get("EXUFINGER_VERIFY_SET", "").split()
"""Overrides applied to every run (none by default: the packaged defaults are verified)."""

VARIANTS = {
    "step/2": lambda p: {"simulation.step": p.simulation.step / 2},
    "EAx10": lambda p: {"rope.axial_stiffness": 10 * p.rope.axial_stiffness},
}


def documented(*texts: str) -> None:
    """``texts`` are in docs/VERIFICATION.md, as measured with the packaged defaults (not for candidates)."""
    if not CANDIDATE:
        assert_documented("VERIFICATION.md", *texts)


def stop_state(time, angles_deg, sim) -> tuple[float, np.ndarray]:
    """Time [s] at which the first watched joint reaches the stop angle (linear interpolation between
    samples; the last sample if none does) and the net changes (MCP, PIP, DIP) [deg] at that time."""
    watched = range(3) if sim["stop_joint"] == "any" else [ef.JOINTS.index(sim["stop_joint"])]
    times = []
    for i in watched:
        above = np.nonzero(angles_deg[:, i] >= sim["stop_angle_deg"])[0]
        if len(above) and above[0] > 0:
            k = above[0]
            a0, a1 = angles_deg[k - 1, i], angles_deg[k, i]
            times.append(time[k - 1] + (sim["stop_angle_deg"] - a0) / (a1 - a0) * (time[k] - time[k - 1]))
    t = min(times) if times else time[-1]
    return t, np.array([np.interp(t, time, angles_deg[:, i]) - angles_deg[0, i] for i in range(3)])


def result_state(r: ef.Result) -> tuple[float, np.ndarray]:
    angles = np.column_stack([r[f"theta_{j}_deg"] for j in ef.JOINTS])
    return stop_state(r.time, angles, ef.to_dict(r.params)["simulation"])


@pytest.fixture(scope="module")
def baseline():
    cache: dict[str, ef.Result] = {}

    def get(name: str) -> ef.Result:
        if name not in cache:
            cache[name] = ef.simulate(name, numerics="reference", overrides=parse_overrides(CANDIDATE))
        return cache[name]

    return get


@pytest.mark.parametrize("variant", list(VARIANTS))
@pytest.mark.parametrize(
    "name", [pytest.param(n, marks=() if n in FAST else pytest.mark.slow) for n in scenarios.names("reproduction")]
)
def test_results_converged(name, variant, baseline):
    r0 = baseline(name)
    r1 = ef.run_params(with_overrides(r0.params, VARIANTS[variant](r0.params)), name)
    (t0, c0), (t1, c1) = result_state(r0), result_state(r1)
    dt, dc = t1 - t0, c1 - c0
    raw = [r1.change_deg()[j] - r0.change_deg()[j] for j in ef.JOINTS]
    print(
        f"\n{name} {variant}: stop {t0 * 1e3:.3f} -> {t1 * 1e3:.3f} ms ({dt * 1e3:+.3f}); net changes "
        f"{c0[0]:.3f} / {c0[1]:.3f} / {c0[2]:.3f} deg change by MCP "
        f"{dc[0]:+.3f}, PIP {dc[1]:+.3f}, DIP {dc[2]:+.3f} deg (at the last samples: t_stop {r0.t_stop:.3f} -> "
        f"{r1.t_stop:.3f} s, {raw[0]:+.3f} / {raw[1]:+.3f} / {raw[2]:+.3f} deg)"
    )
    assert r1.stop_reason == r0.stop_reason
    assert abs(dt) < TIME_TOLERANCE and np.abs(dc).max() < ANGLE_TOLERANCE, (
        f"{name}, {variant}: stop time changes by {dt * 1e3:+.2f} ms (tolerance {TIME_TOLERANCE * 1e3:g} ms), net "
        f"changes by {np.round(dc, 3)} deg (tolerance {ANGLE_TOLERANCE} deg); see docs/VERIFICATION.md"
    )
    if variant == "step/2":  # the same sentence for every scenario
        documented(f"at the printed precision ({abs(dt) * 1e3:.3f} ms / {np.abs(dc).max():.3f} deg)")
    else:
        documented(f"| {name} | {dt * 1e3:+.3f} ms / {np.abs(dc).max():.3f} deg |")
    if name == "fig5-no-passive":  # what `exufinger run fig5-no-passive` shows: the stop sample
        ch = r0.change_deg()
        documented(
            f"stops at {r0.t_stop:.3f} s with the net changes MCP / PIP / DIP {ch['MCP']:.2f} / {ch['PIP']:.2f} / "
            f"{ch['DIP']:+.2f} deg"
        )


def test_rope_limit_at_constant_damping_ratio():
    """The physics behind the Fig. 5 sensitivity, with the reference's error-controlled integration: a rope
    10 times stiffer whose damping keeps the damping ratio (DA x sqrt(10)) gives the same run; only a
    rope whose damping ratio falls (DA fixed) takes the slack up differently."""
    base = reference.load_export("fig5-no-passive", CANDIDATE)
    rope = base["params"]["rope"]
    sim = base["params"]["simulation"]

    def run(EA, DA):
        data = copy.deepcopy(base)
        data["params"]["rope"].update(axial_stiffness=EA, axial_damping=DA)
        r = reference.simulate(data)
        return stop_state(r.time, r.theta_deg, sim)

    EA, DA = rope["axial_stiffness"], rope["axial_damping"]
    t0, c0 = run(EA, DA)
    t1, c1 = run(10 * EA, math.sqrt(10) * DA)
    t2, c2 = run(10 * EA, DA)
    print(
        f"\nreference fig5-no-passive: EA {EA:g} N, DA {DA:g} N s: stop {t0 * 1e3:.2f} ms, "
        f"changes {np.round(c0, 3)} deg; "
        f"EA x10, DA x sqrt(10): {(t1 - t0) * 1e3:+.2f} ms, {np.round(c1 - c0, 3)} deg; "
        f"EA x10, DA fixed: {(t2 - t0) * 1e3:+.2f} ms, {np.round(c2 - c0, 3)} deg"
    )
    assert abs(t1 - t0) < TIME_TOLERANCE and np.abs(c1 - c0).max() < ANGLE_TOLERANCE
    documented(
        f"(stop {t0 * 1e3:.2f} ms)",
        f"the same damping ratio, changes the run by {(t1 - t0) * 1e3:+.2f} ms / {np.abs(c1 - c0).max():.3f} deg",
        f"EA x 10 with DA fixed by {(t2 - t0) * 1e3:+.2f} ms / {np.abs(c2 - c0).max():.3f} deg",
    )
