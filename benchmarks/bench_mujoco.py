"""The same finger in MuJoCo, the peer a user would pick instead, built from exufinger's resolved parameters.

:func:`mujoco_model` turns the export of ``exufinger params SCENARIO --json`` (``exufinger.model.routing.
resolved_export``) into MJCF: three hinge joints (flexion positive), the Table 1 segments, one fixed tendon
per exufinger tendon whose length is linear in the joint angles with the tendon's moment arms (what
exufinger's moment-arm ropes use, exact while every pulley is present), and per tendon a general actuator on
it with an affine bias: Exudyn's rope law ``F = EA (L - L0)/L0 + DA (dL/dt - dL0/dt)/L0`` with the rest
length ``L0 = L(0) + slack - speed t`` of the length drive, a slack rope held at the regularization force by
the actuator's force range. Eq. (1): its damping term ``-B omega`` is the joints' own damping (MuJoCo treats it
implicitly: applied from Python, explicitly, it makes the light distal phalanx unstable at 0.1 ms), and the
rest (the static torque and the delayed ``K`` term) is applied from Python before every step as
``qfrc_applied``, with the 5 ms history of exufinger.model.passive / history (the same functions on
floats). There are no joint limits (the paper's runs stay far inside the ranges) and no gravity (exufinger
has none).

:func:`run` integrates until a joint reaches the stop angle and returns the joint angles on a 1 ms grid
and the wall time of the loop. mujoco is a benchmark extra (``pip install -e ".[bench]"``), not a
dependency of exufinger.
"""

from __future__ import annotations

import math
import time
from typing import Any, Mapping

import numpy as np

JOINTS = ("MCP", "PIP", "DIP")
PHALANGES = ("proximal", "middle", "distal")


def _tendon_offsets(export: Mapping[str, Any]) -> dict[str, float]:
    """Each tendon's path length [m] at the initial posture, as exufinger computes it."""
    import exufinger as ef
    from exufinger.model.build import build_model

    params = ef.params.from_dict(export["params"])
    return dict(build_model(params).initial_path_length)


def mujoco_model(export: Mapping[str, Any], timestep: float) -> tuple[Any, dict[str, Any]]:
    """The MuJoCo model (``mujoco.MjModel``) of the resolved parameters ``export``, and what :func:`run`
    needs beside it (tendon names, rope data, initial angles)."""
    import mujoco

    p = export["params"]
    seg = p["segment"]
    body = ""
    for k, (s, j) in enumerate(zip(PHALANGES, JOINTS)):
        pos = 0.0 if k == 0 else seg[PHALANGES[k - 1]]["length"]
        m, inertia, com = seg[s]["mass"], seg[s]["inertia"], seg[s]["com"]
        jp = p["passive"][j]
        damping = jp["scale"] * jp["damping"] if p["passive"]["enabled"] else 0.0
        body += (
            f'<body name="{s}" pos="{pos!r} 0 0"><joint name="{j}" type="hinge" axis="0 0 -1" damping="{damping!r}"/>'
            f'<inertial pos="{com!r} 0 0" mass="{m!r}" diaginertia="{inertia!r} {inertia!r} {inertia!r}"/>'
        )
    body += "</body>" * 3
    tendons = list(p["tendon"])
    fixed, actuators = "", ""
    for t in tendons:
        td = p["tendon"][t]
        sign = 1.0 if td.get("side", "palmar") == "palmar" else -1.0
        coefs = "".join(f'<joint joint="{j}" coef="{-sign * a!r}"/>' for j, a in td["moment_arm"].items())
        fixed += f'<fixed name="{t}">{coefs}</fixed>'
        reg = p["rope"]["regularization_force"]
        # force = ctrl + b1 L + b2 dL/dt; a tension pulls the tendon shorter: force = -F, at most +reg
        actuators += (
            f'<general name="{t}" tendon="{t}" gaintype="fixed" gainprm="1" biastype="affine" biasprm="0 0 0" '
            f'ctrllimited="false" forcelimited="true" forcerange="-1e9 {reg!r}"/>'
        )
    xml = (
        f'<mujoco model="exufinger-peer"><option timestep="{timestep!r}" integrator="implicitfast" gravity="0 0 0"/>'
        f"<worldbody>{body}</worldbody><tendon>{fixed}</tendon><actuator>{actuators}</actuator></mujoco>"
    )
    model = mujoco.MjModel.from_xml_string(xml)
    theta0 = np.radians([p["initial"][f"{j}_deg"] for j in JOINTS])
    offsets = _tendon_offsets(export)
    info = {"tendons": tendons, "theta0": theta0, "offsets": offsets, "xml": xml}
    return model, info


def run(export: Mapping[str, Any], timestep: float = 1e-4, sample: float = 1e-3) -> dict[str, Any]:
    """Integrate the length-drive run of ``export`` until a joint reaches the stop angle (or t_end): the
    joint angles [deg] every ``sample`` s, the stop time [s], and the wall time [s] of the stepping loop."""
    import mujoco

    import exufinger as ef
    from exufinger.model.history import History
    from exufinger.model.passive import joint_torques

    params = ef.params.from_dict(export["params"])
    model, info = mujoco_model(export, timestep)
    data = mujoco.MjData(model)
    data.qpos[:] = info["theta0"]
    mujoco.mj_forward(model, data)
    tendons = info["tendons"]
    rope, sim = params.rope, params.simulation
    # the tendon length MuJoCo reports is sum(coef q); exufinger's path length is that plus an offset
    offset = {t: info["offsets"][t] - float(data.ten_length[k]) for k, t in enumerate(tendons)}
    speed = {t: params.tendon[t].speed if params.tendon[t].length_drive == "shortened" else None for t in tendons}
    slack = {t: params.tendon[t].slack for t in tendons}
    history = History(params.passive.history_delay, info["theta0"])
    stop = math.radians(sim.stop_angle_deg)
    n_sub = round(sample / timestep)
    times, angles = [0.0], [np.degrees(data.qpos.copy())]
    t0 = time.perf_counter()
    while data.time < sim.t_end - 1e-12:
        for _ in range(n_sub):
            t = data.time
            for k, tn in enumerate(tendons):
                if speed[tn] is None:  # a free tendon: no rope force
                    model.actuator_biasprm[k, 1:3] = 0.0
                    data.ctrl[k] = 0.0
                    continue
                rest = info["offsets"][tn] + slack[tn] - speed[tn] * t
                stiff, damp = rope.axial_stiffness / rest, rope.axial_damping / rest
                model.actuator_biasprm[k, 1] = -stiff
                model.actuator_biasprm[k, 2] = -damp
                data.ctrl[k] = stiff * (rest - offset[tn]) + damp * (-speed[tn])
            theta = (float(data.qpos[0]), float(data.qpos[1]), float(data.qpos[2]))
            history.record(t, theta)
            delayed = history.delayed(t)
            if params.passive.enabled:  # (the damping term is the joints' damping: omega = 0 here)
                data.qfrc_applied[:] = joint_torques(params.passive, theta, (0.0, 0.0, 0.0), delayed)
            mujoco.mj_step(model, data)
        times.append(float(data.time))
        angles.append(np.degrees(data.qpos.copy()))
        if max(data.qpos) >= stop:
            break
    wall = time.perf_counter() - t0
    return {"time": np.array(times), "angles_deg": np.array(angles), "t_stop": times[-1], "wall_s": wall}


def compare(scenario: str = "fig6-passive", timestep: float = 1e-4, repeat: int = 3) -> dict[str, Any]:
    """MuJoCo at ``timestep`` against exufinger's reference run of ``scenario`` (largest joint-angle deviation
    [deg] on the common samples, stop times) and the cost per simulated second of each: MuJoCo's stepping loop,
    and exufinger's whole ``simulate`` on the packaged defaults (the fast numerics) and on the reference
    numerics. Fastest of ``repeat``; MuJoCo and the defaults take turns in each repeat."""
    import exufinger as ef
    from exufinger.model.routing import resolved_export
    from exufinger.params import NUMERICS

    params = ef.scenario_params(scenario)
    export = resolved_export(params)
    reference = ef.simulate(scenario, numerics="reference")
    peers, fast_walls = [], []
    fast_run: ef.Result | None = None
    for _ in range(repeat):  # MuJoCo and exufinger's defaults take turns, so that a slow phase hits both alike
        peers.append(run(export, timestep))
        t0 = time.perf_counter()
        fast_run = ef.simulate(scenario)
        fast_walls.append(time.perf_counter() - t0)
    assert fast_run is not None
    peer = min(peers, key=lambda r: r["wall_s"])
    n = min(len(peer["time"]), len(reference.time))
    ref_deg = np.column_stack([reference[f"theta_{j}_deg"][:n] for j in JOINTS])
    deviation = float(np.abs(peer["angles_deg"][:n] - ref_deg).max())

    def cost(overrides: dict[str, Any]) -> tuple[float, float, ef.Result]:
        """Cost per simulated second [s/s] of the fastest of ``repeat`` runs and of the first (which also
        meshes the bone graphics and scans the routing, both kept for later runs of the same geometry)."""
        walls, last = [], None
        for _ in range(repeat):
            t0 = time.perf_counter()
            last = ef.simulate(scenario, overrides=overrides)
            walls.append(time.perf_counter() - t0)
        assert last is not None
        return min(walls) / last.t_stop, walls[0] / last.t_stop, last

    fast_cost, fast_first = min(fast_walls) / fast_run.t_stop, fast_walls[0] / fast_run.t_stop
    reference_cost, _, _ = cost(NUMERICS["reference"])
    m = min(len(fast_run.time), len(reference.time))
    fast_dev = float(
        max(np.abs(fast_run[f"theta_{j}_deg"][:m] - reference[f"theta_{j}_deg"][:m]).max() for j in JOINTS)
    )
    peer_cost = peer["wall_s"] / peer["t_stop"]
    return {
        "scenario": scenario,
        "mujoco_timestep_s": timestep,
        "mujoco_cost_s_per_simulated_s": peer_cost,
        "mujoco_t_stop_s": peer["t_stop"],
        "mujoco_max_deviation_deg": deviation,
        "exufinger_t_stop_s": reference.t_stop,
        "exufinger_fast_cost_s_per_simulated_s": fast_cost,
        "exufinger_fast_first_run_cost_s_per_simulated_s": fast_first,
        "exufinger_fast_max_deviation_deg": fast_dev,
        "exufinger_reference_cost_s_per_simulated_s": reference_cost,
        "ratio_fast_to_mujoco": fast_cost / peer_cost,
        "ratio_reference_to_mujoco": reference_cost / peer_cost,
    }


def peer_section(repeat: int, quick: bool) -> dict[str, Any]:
    """The ``peer`` section of run.py: :func:`compare` at MuJoCo steps of 0.1 ms and 1 ms (skipped without
    mujoco)."""
    try:
        import mujoco
    except ImportError:
        return {"skipped": 'mujoco is not installed (pip install -e ".[bench]")'}
    out: dict[str, Any] = {"mujoco": mujoco.__version__}
    for label, step in (("step_0.1ms", 1e-4), ("step_1ms", 1e-3)):
        out[label] = compare("fig6-passive", step, 1 if quick else repeat)
    return out


if __name__ == "__main__":
    import json

    print(json.dumps(peer_section(3, False), indent=1))
