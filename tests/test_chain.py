"""The kinematic tree (``simulation.chain = "tree"``, exufinger.model.build): the phalanges as one
``ObjectKinematicTree`` over the three joint angles give the trajectories of the rigid bodies, wherever the
tree can be used; elsewhere it is refused with the reason, and 'auto' falls back to the bodies."""

import math

import numpy as np
import pytest
from helpers import PAPER_TENDONS

import exufinger as ef
from exufinger.cli.app import main
from exufinger.cosim.engine import FingerCoSim
from exufinger.cosim.variables import FMU_NUMERICS, fmu_default_params
from exufinger.model import routing
from exufinger.model.build import build_problems, uses_tree
from exufinger.params import SEGMENTS, ParameterError
from exufinger.simulation import scenarios

TREE = {"simulation.chain": "tree"}
BODIES = {"simulation.chain": "bodies"}
FIXED = {"simulation.rope_model": "moment_arm", "simulation.step_control": "fixed", "simulation.newton_tolerance": 1e-8}
"""Fixed 0.1 ms steps converged to 1e-8: both formulations then integrate the same equations with the same steps."""
ANGLE_TOLERANCE_DEG = 2e-5  # measured up to 4.3e-6 deg (sens-dip-radius)
TENSION_TOLERANCE_N = 1e-4  # measured up to 1.2e-5 N (sens-pip-torque)
DEFAULT_RUN = ("fig6-passive", "sens-pip-torque")


def _tree_usable(name: str) -> bool:
    return not build_problems(ef.scenario_params(name, overrides={**FIXED, **TREE}))


USABLE = [n for n in scenarios.names("reproduction") if _tree_usable(n)]


def _assert_same(a: ef.Result, b: ef.Result, angle_deg: float, tension_n: float) -> None:
    assert a.stop_reason == b.stop_reason and len(a.time) == len(b.time), (a.summary(), b.summary())
    assert a.tendons == b.tendons
    np.testing.assert_array_equal(a.time, b.time)
    for j in ef.JOINTS:
        dev = np.max(np.abs(a[f"theta_{j}_deg"] - b[f"theta_{j}_deg"]))
        assert dev < angle_deg, (j, dev)
    for t in a.tendons:
        dev = np.max(np.abs(a[f"tension_{t}"] - b[f"tension_{t}"]))
        assert dev < tension_n, (t, dev)


def test_the_tree_runs_every_paper_scenario_but_the_pulley_removals():
    refused = set(scenarios.names("reproduction")) - set(USABLE)
    assert refused == {"fig7-no-proximal-pulleys", "no-pulleys", "no-pulleys-1x"}


@pytest.mark.parametrize("name", [n if n in DEFAULT_RUN else pytest.param(n, marks=pytest.mark.slow) for n in USABLE])
def test_the_tree_gives_the_bodies_trajectories(name):
    """Every joint angle and rope tension of every sample, the same samples and the same stop."""
    tree = ef.simulate(name, overrides={**FIXED, **TREE})
    bodies = ef.simulate(name, overrides={**FIXED, **BODIES})
    _assert_same(tree, bodies, ANGLE_TOLERANCE_DEG, TENSION_TOLERANCE_N)


OTHER_GROUPS = [n for g in ("stimulation", "extensor") for n in scenarios.names(g)]


@pytest.mark.slow
@pytest.mark.parametrize("name", OTHER_GROUPS)
def test_the_muscles_and_the_extensor_give_the_bodies_trajectories_on_the_tree(name):
    """The stimulation runs (muscle drive, joints at their limits) and the flex-extend run (force drive, the
    extensor's negative moment arms): fixed steps, as above (measured 2.4e-7 deg and 3.6e-6 N on
    flex-extend, 8.8e-8 deg on fds-stimulation)."""
    tree = ef.simulate(name, overrides={**FIXED, **TREE})
    bodies = ef.simulate(name, overrides={**FIXED, **BODIES})
    _assert_same(tree, bodies, ANGLE_TOLERANCE_DEG, TENSION_TOLERANCE_N)


@pytest.mark.parametrize("name", ["flex-extend", "fds-stimulation"])
def test_the_muscles_and_the_extensor_on_the_fast_numerics(name):
    """The same on adaptive steps, within their accuracy (measured 4.8e-4 deg and 0.10 N on flex-extend,
    7.7e-7 deg and 3.3e-4 N on fds-stimulation)."""
    tree = ef.simulate(name, overrides={"simulation.rope_model": "moment_arm", **TREE})
    bodies = ef.simulate(name, overrides={"simulation.rope_model": "moment_arm", **BODIES})
    assert uses_tree(tree.params)
    _assert_same(tree, bodies, 2e-3, 0.3)


def test_on_the_fast_numerics_the_tree_stays_within_their_accuracy():
    """Adaptive steps: each formulation has its own step sizes, so the two differ by the integration error
    (measured 4.7e-4 deg, 0.016 N at the tension peak), far inside the 0.01 deg the fast numerics are held to."""
    tree = ef.simulate("fig6-passive", overrides=TREE)
    bodies = ef.simulate("fig6-passive", overrides={**BODIES, "simulation.rope_model": "moment_arm"})
    _assert_same(tree, bodies, 2e-3, 0.05)


@pytest.mark.parametrize(
    "overrides, reason",
    [
        ({"simulation.rope_model": "reeving"}, "moment-arm ropes only (the FDS and FDP ropes are reeving systems"),
        ({"simulation.user_functions": "python"}, "simulation.user_functions = 'symbolic' with the passive torques on"),
    ],
)
def test_the_tree_is_refused_where_it_cannot_be_used_and_auto_takes_the_bodies(overrides, reason):
    params = ef.with_overrides(ef.default_params(), {**overrides, **TREE})
    problems = build_problems(params)
    assert len(problems) == 1 and problems[0].startswith("simulation.chain = 'tree' needs ") and reason in problems[0]
    assert "use simulation.chain = 'bodies' (or 'auto')" in problems[0]
    with pytest.raises(ParameterError, match="simulation.chain = 'tree'"):
        ef.build_model(params)
    auto = ef.with_overrides(params, {"simulation.chain": "auto"})
    assert not build_problems(auto) and not uses_tree(auto) and not ef.build_model(auto).tree


def test_without_passive_torques_the_python_user_functions_run_on_the_tree_too():
    """Fig. 5 has no passive torque, so nothing needs the bodies' connectors: the Python drive and rope
    functions on the tree give the symbolic ones' trajectories to the bit."""
    python = ef.simulate("fig5-no-passive", overrides={**FIXED, **TREE, "simulation.user_functions": "python"})
    symbolic = ef.simulate("fig5-no-passive", overrides={**FIXED, **TREE})
    for signal in [f"theta_{j}_deg" for j in ef.JOINTS] + [f"tension_{t}" for t in PAPER_TENDONS]:
        np.testing.assert_array_equal(python[signal], symbolic[signal], err_msg=signal)


def test_a_pulley_removal_is_refused_by_the_tree_and_runs_on_the_bodies_with_auto():
    params = ef.scenario_params("no-pulleys", overrides=TREE)
    assert any("reeving system" in p for p in build_problems(params))
    assert not uses_tree(ef.with_overrides(params, {"simulation.chain": "auto"}))


def test_the_cli_prints_the_refusal_in_one_line(capsys):
    code = main(["run", "fig6-passive", "--set", "simulation.chain=tree", "--set", "simulation.rope_model=reeving"])
    err = capsys.readouterr().err
    assert code == 2 and "simulation.chain = 'tree' needs moment-arm ropes only" in err and "Traceback" not in err


def test_the_fast_numerics_use_the_tree_wherever_they_can_and_the_reference_ones_the_bodies():
    assert FMU_NUMERICS["simulation.chain"] == "auto" and ef.NUMERICS["fast"]["simulation.chain"] == "auto"
    assert uses_tree(fmu_default_params()) and uses_tree(fmu_default_params("physiological"))
    assert uses_tree(ef.default_params()) and uses_tree(ef.default_params("physiological"))
    assert not uses_tree(ef.with_numerics(fmu_default_params(), "reference"))
    assert not uses_tree(ef.with_numerics(ef.default_params(), "reference"))
    assert FingerCoSim(fmu_default_params(), "length").model.tree
    on_tree = {n for n in scenarios.names() if uses_tree(ef.scenario_params(n))}
    assert set(scenarios.names()) - on_tree == {"fig7-no-proximal-pulleys", "no-pulleys", "no-pulleys-1x"}


@pytest.mark.parametrize("drive", ["length", "excitation"])
def test_the_fmus_co_simulation_gives_the_same_outputs_on_both(drive):
    """300 communication steps of 1 ms on the FMU's numerics (adaptive steps): the tree and the bodies
    within the integration error (measured 1.1e-3 deg in the length drive)."""
    runs = {}
    for chain in ("tree", "bodies"):
        cosim = FingerCoSim(ef.with_overrides(fmu_default_params(), {"simulation.chain": chain}), drive)
        if drive == "excitation":
            cosim.inputs.update({"excitation_FDS": 0.03, "excitation_FDP": 0.03})
        for k in range(300):
            cosim.do_step(k * 1e-3, 1e-3)
        runs[chain] = cosim.outputs
    for j in ef.JOINTS:
        assert math.degrees(abs(runs["tree"][f"theta_{j}"] - runs["bodies"][f"theta_{j}"])) < 0.01, j
    for t in PAPER_TENDONS:
        assert abs(runs["tree"][f"tension_{t}"] - runs["bodies"][f"tension_{t}"]) < 0.05, t


def test_the_tree_has_5_coordinates_and_2_constraint_equations_where_the_bodies_have_14_and_11():
    from helpers import assert_documented

    for chain, sizes in (("tree", (5, 2)), ("bodies", (14, 11))):
        sd = ef.build_model(ef.with_overrides(fmu_default_params(), {"simulation.chain": chain})).mbs.systemData
        assert (sd.GetODE2Coordinates().size, sd.GetAECoordinates().size) == sizes, chain
    assert_documented(
        "MODEL.md", "14 coordinates and 11 constraint equations", "5 coordinates and 2 constraint equations"
    )


def test_the_tree_needs_less_than_0_6_times_the_newton_iterations_of_the_bodies():
    """What makes it faster: no joint multipliers to find afresh in each step (measured 1.2 against 2.8
    iterations per step over 300 communication steps of the FMU's numerics)."""
    iterations = {}
    for chain in ("tree", "bodies"):
        cosim = FingerCoSim(ef.with_overrides(fmu_default_params(), {"simulation.chain": chain}), "length")
        for k in range(300):
            cosim.do_step(k * 1e-3, 1e-3)
        iterations[chain] = cosim.stepper.solver.it.newtonStepsCount / cosim.stepper.steps
    assert iterations["tree"] < 0.6 * iterations["bodies"], iterations


def test_set_posture_on_the_tree_puts_the_joints_and_the_ropes_there():
    params = ef.with_overrides(fmu_default_params(), {"joint_limits.enabled": False})
    model = ef.build_model(params)
    assert model.tree and model.joints == {} and len({model.nodes[s] for s in SEGMENTS[1:]}) == 1
    angles = np.radians([40.0, 55.0, 30.0])
    model.set_posture(angles, shortening={"FDS": 0.002})
    theta, omega = model.joint_state()
    np.testing.assert_allclose(theta, angles, rtol=0, atol=1e-15)
    assert not omega.any()
    for t in PAPER_TENDONS:
        assert model.rope_length(t) == pytest.approx(routing.reeving(params, t, angles).length, abs=1e-12)
    assert model.drive_coordinate("FDP", 0.0)[0] == 0.0


def test_the_renderer_draws_the_tree_as_it_draws_the_bodies():
    """Exudyn's raytraced picture of the same posture is the same image, pixel for pixel (the bones in the
    link frames; the tree's joint frames are switched off)."""
    from exufinger.visual import _renderer_settings

    images = {}
    for chain in ("tree", "bodies"):
        model = ef.build_model(ef.with_overrides(fmu_default_params(), {"simulation.chain": chain}))
        model.set_posture(np.radians([30.0, 40.0, 20.0]))
        _renderer_settings(model, (160, 120))
        model.SC.renderer.ZoomAll()
        images[chain] = np.asarray(model.SC.renderer.RedrawAndGetImage(useRaytracer=True))
    background = images["bodies"][0, 0].astype(int)
    assert (np.abs(images["bodies"].astype(int) - background).sum(axis=2) > 30).sum() > 1000  # bones drawn
    np.testing.assert_array_equal(images["tree"], images["bodies"])


def test_a_picture_of_a_tree_run_is_drawn_with_the_bodies_and_reeving_ropes():
    from exufinger.visual import render_image

    run = ef.simulate("fig5-no-passive", params=fmu_default_params(), overrides={"simulation.chain": "tree"})
    assert run.params.simulation.chain == "tree"
    image = render_image(run, size=(160, 120))
    assert image.shape == (120, 160, 3)


def test_leaving_the_routing_range_is_the_same_fault_on_the_tree():
    """Past the wrap range the routing monitor stops the tree at the sample, and with the message, it stops
    the bodies at."""
    from helpers import hyperextension_limit_deg

    start = hyperextension_limit_deg(ef.scenario_params("fig5-no-passive"), "MCP") + 2.0
    errors = []
    for chain in ("bodies", "tree"):
        overrides = {**FIXED, "simulation.chain": chain, "initial.MCP_deg": start}
        with pytest.raises(ef.SimulationError) as info:
            ef.simulate("fig5-no-passive", overrides=overrides)
        errors.append(info.value)
    assert errors[0].where == errors[1].where and errors[0].where.endswith("/MCP")
    assert errors[0].time == errors[1].time and str(errors[0]) == str(errors[1])


def test_an_fmu_asked_for_the_tree_with_a_pulley_removed_says_what_to_set():
    """The FMU's 'auto' gives the bodies when the FMU parameters ask for the reeving ropes; 'tree' set as an
    FMU parameter with them is an error state naming simulation.chain."""
    from exufinger.cosim.instance import FmuCore, FmuError

    core = FmuCore()
    for key, value in (("routing.pulleys.proximal", False), ("simulation.rope_model", "auto")):
        core.set(key, value)
    core.exit_initialization_mode()
    core.do_step(0.0, 1e-3)
    assert not core.cosim.model.tree and core.get("theta_MCP") > 0
    core = FmuCore()
    for key, value in (("routing.pulleys.proximal", False), ("simulation.rope_model", "auto")):
        core.set(key, value)
    core.set("simulation.chain", "tree")
    with pytest.raises(FmuError, match="simulation.chain = 'tree' needs moment-arm ropes only"):
        core.exit_initialization_mode()


def test_the_path_geometry_studies_read_the_bodies_whatever_the_chain():
    """`exufinger moment-arms` and `validate`'s excursions measure the reeving geometry: with the tree asked for
    they measure the same lengths, not a refusal of the reeving ropes the user never set."""
    from exufinger.studies.moment_arms import PathLengths

    angles = np.radians([30.0, 45.0, 20.0])
    tree, bodies = (
        PathLengths(ef.with_overrides(fmu_default_params(), {"simulation.chain": c})) for c in ("tree", "bodies")
    )
    for t in PAPER_TENDONS:
        assert tree.length(t, angles) == bodies.length(t, angles)


@pytest.mark.parametrize("segment", SEGMENTS)
def test_a_marker_sits_at_its_segment_point_on_either_chain(segment):
    """FingerModel.marker: the same world point on the bodies and on the tree, where the segment frames
    of exufinger.model.kinematics put it, at a posture away from the initial one."""
    from exudyn import ConfigurationType, OutputVariableType

    from exufinger.model.kinematics import segment_poses, to_world

    point = (0.012, -0.003)
    angles = np.radians([35.0, 50.0, 25.0])
    for chain in ("tree", "bodies"):
        model = ef.build_model(ef.with_overrides(fmu_default_params(), {"simulation.chain": chain}))
        assert model.tree == (chain == "tree")
        m = model.marker(segment, point)
        model.mbs.Assemble()
        model.set_posture(angles)
        got = model.mbs.GetMarkerOutput(m, OutputVariableType.Position, ConfigurationType.Current)
        want = to_world(segment_poses(model.params, angles)[segment], point)
        np.testing.assert_allclose(got[:2], want, rtol=0, atol=1e-14, err_msg=chain)


def test_a_marker_on_an_unknown_segment_or_at_no_point_is_refused_with_what_is_expected():
    model = ef.build_model(fmu_default_params())
    with pytest.raises(ValueError, match="unknown segment 'hand'; the segments are metacarpal, proximal"):
        model.marker("hand")
    for point in [(math.nan, 0.0), (0.01,), (0.0, 0.0, 0.0), "tip", None, (0.01, math.inf)]:
        with pytest.raises(ValueError, match=r"expected two finite numbers \(x, y\) \[m\] in the distal frame"):
            model.marker("distal", point)


def test_items_added_through_marker_give_the_same_run_on_either_chain():
    """examples/custom_exudyn.py's pad (a vertical spring under the fingertip) on the tree and on the bodies, the
    fast numerics: within their accuracy (measured 4.6e-4 deg, and 2.7e-3 N of tensions up to about 24 N while
    the pad pushes back)."""
    import functools
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "examples" / "custom_exudyn.py"
    spec = importlib.util.spec_from_file_location("custom_exudyn", path)
    example = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(example)
    pad = functools.partial(example.add_pad, stiffness=200.0)
    runs = {
        chain: ef.run_params(ef.scenario_params("fig6-passive", overrides={"simulation.chain": chain}), customize=pad)
        for chain in ("tree", "bodies")
    }
    assert runs["tree"].meta["model"].tree and not runs["bodies"].meta["model"].tree
    free = ef.simulate("fig6-passive")
    assert runs["tree"].change_deg()["MCP"] < free.change_deg()["MCP"] - 10.0  # the pad acts
    _assert_same(runs["tree"], runs["bodies"], 2e-3, 0.05)


def test_a_body_marker_on_the_tree_is_refused_with_the_way_out():
    """A script written for the bodies (MarkerBodyPosition on FingerModel.bodies) meets the tree: Exudyn's
    error at Assemble, and what to use instead."""
    from exudyn import ModelError
    from exudyn.itemInterface import MarkerBodyPosition

    def old_script(model):
        model.mbs.AddMarker(MarkerBodyPosition(bodyNumber=model.bodies["distal"], localPosition=[0.0, 0.0, 0.0]))
        model.mbs.Assemble()

    params = ef.scenario_params("fig6-passive", overrides={"simulation.chain": "auto"})
    with pytest.raises(ModelError, match=r"(?s)cannot be attached.*model\.marker\(segment, point\).*'bodies'"):
        ef.run_params(params, customize=old_script)
    result = ef.run_params(ef.with_overrides(params, BODIES), customize=old_script)  # the bodies take it
    assert result.stop_reason == "stop_angle"
