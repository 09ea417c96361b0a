"""Visual output: the reeving geometry against Exudyn, drawings, animation, Exudyn renderer images."""

import io
import math
import os
import stat
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402
from helpers import PAPER_TENDONS, hyperextension_limit_deg  # noqa: E402
from matplotlib import animation  # noqa: E402
from PIL import Image  # noqa: E402

import exufinger as ef  # noqa: E402
from exufinger import visual  # noqa: E402
from exufinger.cli.app import main  # noqa: E402
from exufinger.model import routing  # noqa: E402
from exufinger.model.kinematics import joint_centres, world_points  # noqa: E402
from exufinger.model.routing import tendon_path  # noqa: E402
from exufinger.params import SEGMENTS  # noqa: E402
from exufinger.simulation import progress as progress_module  # noqa: E402


@pytest.fixture
def fig5(run_cache):
    """A short complete run (about 0.25 s of motion)."""
    return run_cache("fig5-no-passive")


@pytest.fixture(autouse=True)
def close_figures():
    yield
    plt.close("all")


def _posture(params, angles_deg):
    return ef.with_overrides(params, {f"initial.{j}_deg": float(a) for j, a in zip(ef.JOINTS, angles_deg)})


@pytest.mark.parametrize("pulleys", ["all", "no-proximal", "none"])
def test_reeving_length_equals_exudyn_rope_length(pulleys):
    """routing.reeving reproduces the length Exudyn's reeving system computes, at random postures."""
    removed = {"all": [], "no-proximal": ["proximal"], "none": list(SEGMENTS)}[pulleys]
    base = ef.with_overrides(ef.default_params(), {f"routing.pulleys.{s}": False for s in removed})
    rng = np.random.default_rng(7)
    for angles in rng.uniform(-15.0, 100.0, size=(6, 3)):
        p = _posture(base, angles)
        model = ef.build_model(p)
        for t in PAPER_TENDONS:
            r = routing.reeving(p, t, np.radians(angles))
            assert r.length == pytest.approx(model.initial_path_length[t], abs=1e-12)
            assert set(r.wraps) == {el.joint for el in tendon_path(p, t) if el.kind == "sheave"}


def test_sheave_wrap_falls_one_degree_per_degree_of_flexion():
    """The concentric sheave gives the constant moment arm: its wrap changes exactly with the joint angle."""
    p = ef.default_params()
    a = routing.reeving(p, "FDP", np.radians([10.0, 20.0, 30.0])).wraps
    b = routing.reeving(p, "FDP", np.radians([11.0, 22.0, 33.0])).wraps
    for j, d in zip(ef.JOINTS, (1.0, 2.0, 3.0)):
        assert math.degrees(a[j] - b[j]) == pytest.approx(d, abs=1e-9)


def test_routing_monitor_flags_leaving_and_skipping():
    p = ef.default_params()
    mon = routing.RoutingMonitor(p)
    assert mon.check(np.radians(p.initial.angles_deg())) is None
    limit = math.radians(
        hyperextension_limit_deg(p)
    )  # MCP angle [rad] at which the larger MCP wrap reaches the upper limit
    where, text = routing.RoutingMonitor(p).check(np.array([limit - 0.01, 0.0, 0.0]))
    assert where.endswith("/MCP") and "MCP sheave" in text and "hyperextension" in text
    # beyond the 2*pi wrap-around the arc is small again: a jump between two checks is caught
    mon = routing.RoutingMonitor(p)
    assert mon.check(np.array([limit + 0.05, 0.0, 0.0])) is None
    where, text = mon.check(np.array([limit - math.radians(8.0), 0.0, 0.0]))
    assert where.endswith("/MCP") and "skipped around" in text
    assert mon.check(np.array([math.nan, 0.0, 0.0])) is None  # a diverged state is the caller's to report


def test_overlapping_path_elements_raise_with_the_tendon():
    p = ef.default_params()
    path = tendon_path(p, "FDS")
    sheave = next(el for el in path if el.kind == "sheave")
    inside = visual.PathElement(
        sheave.segment, (sheave.position[0] + 0.2 * sheave.radius, sheave.position[1]), 0.0, "guide"
    )
    bad = path[: path.index(sheave)] + [inside] + path[path.index(sheave) :]
    with pytest.raises(routing.PathGeometryError) as info:
        routing.reeving(p, "FDS", np.zeros(3), bad)
    assert info.value.where == "FDS" and "overlap" in str(info.value)


def test_tendon_polyline_runs_palmar_from_anchor_to_insertion():
    p = ef.default_params()
    for t in PAPER_TENDONS:
        path = tendon_path(p, t)
        world = world_points(p, np.zeros(3), path)
        line = visual.tendon_polyline(p, t, np.zeros(3))
        assert line[0] == pytest.approx(world[0]) and line[-1] == pytest.approx(world[-1])
        assert np.all(line[:, 1] < 0)  # flexors stay on the palmar side
        # the rope touches a sheave only from outside: no point inside any sheave circle
        for el, centre in zip(path, world):
            if el.kind == "sheave":
                assert np.min(np.hypot(line[:, 0] - centre[0], line[:, 1] - centre[1])) >= el.radius - 1e-12


def test_plot_angles_paper_style_and_units(fig5):
    ax = visual.plot_angles(fig5)
    assert ax.get_xlabel() == "time [s]" and "[deg]" in ax.get_ylabel()
    styles = {line.get_label(): line.get_linestyle() for line in ax.get_lines()}
    assert styles == {"DIP": "-", "PIP": "-.", "MCP": ":"}
    pip = next(line for line in ax.get_lines() if line.get_label() == "PIP")
    np.testing.assert_array_equal(pip.get_ydata(), fig5["theta_PIP_deg"])
    ax2 = visual.plot_angles(fig5, ax=ax, color="r", label="run 2")
    assert ax2 is ax and "run 2 DIP" in [line.get_label() for line in ax.get_lines()]


def test_draw_posture_shows_removed_pulleys(fig5):
    ax = visual.draw_posture(fig5, visual.angles_at(fig5))
    assert "[mm]" in ax.get_xlabel() and "[mm]" in ax.get_ylabel()
    assert "removed pulley" not in [t.get_text() for t in ax.get_legend().get_texts()]
    p7 = ef.scenario_params("fig7-no-proximal-pulleys")
    ax7 = visual.draw_posture(p7, {j: 0.3 for j in ef.JOINTS})
    assert "removed pulley" in [t.get_text() for t in ax7.get_legend().get_texts()]
    removed = visual.removed_elements(p7)
    assert {el.segment for t in PAPER_TENDONS for el in removed[t] if el.kind == "guide"} == {"proximal"}
    assert {el.joint for t in PAPER_TENDONS for el in removed[t] if el.kind == "sheave"} == {"PIP"}
    with pytest.raises(ValueError, match="three finite joint angles"):
        visual.draw_posture(p7, [0.1, 0.2])


def test_draw_posture_follows_the_angles(fig5):
    """The drawn joint circles sit at routing.joint_centres of the given angles."""
    angles = np.radians([30.0, 60.0, 40.0])
    ax = visual.draw_posture(fig5.params, angles)
    centres = sorted(tuple(np.round(c.center, 9)) for c in ax.patches if c.get_facecolor()[:3] == (1, 1, 1))
    expected = sorted(tuple(np.round(c, 9)) for c in 1e3 * joint_centres(fig5.params, angles)[:3])
    assert centres == expected


def _no_temp_files(directory):
    return [f for f in os.listdir(directory) if f.startswith(".")] == []


def test_animation_gif_has_the_frames(fig5, tmp_path):
    out = visual.animate(fig5, tmp_path / "sub" / "finger.gif", fps=10, slowdown=2, dpi=40)
    im = Image.open(out)
    times = visual.frame_times(fig5, 10, 2)
    assert im.n_frames == len(times) >= 5
    assert times[0] == 0.0 and times[-1] == pytest.approx(fig5.t_stop)
    first = np.asarray(im.convert("RGB"))
    im.seek(im.n_frames - 1)
    last = np.asarray(im.convert("RGB"))
    assert (np.abs(first.astype(int) - last).sum(axis=2) > 60).sum() > 200  # the finger moved
    assert stat.S_IMODE(os.stat(out).st_mode) & 0o044  # readable like any written file, not 0600
    assert _no_temp_files(tmp_path / "sub")


def test_animation_formats(fig5, tmp_path):
    with pytest.raises(visual.VisualError, match="unsupported animation format"):
        visual.animate(fig5, tmp_path / "finger.avi")
    if animation.writers.is_available("ffmpeg"):
        assert visual.animate(fig5, tmp_path / "finger.mp4", fps=5, slowdown=1, dpi=30).stat().st_size > 0
    else:
        with pytest.raises(visual.VisualError, match="ffmpeg"):
            visual.animate(fig5, tmp_path / "finger.mp4")
    assert list(tmp_path.iterdir()) == []


def test_render_png_from_exudyn_is_not_blank(fig5, tmp_path):
    out = visual.render(fig5, tmp_path / "finger.png", size=(320, 240))
    img = np.asarray(Image.open(out).convert("RGB")).astype(int)
    assert img.shape == (240, 320, 3)
    background = np.all(img > 245, axis=2)
    assert (~background).mean() > 0.05  # bones and ropes cover part of the image
    bluish = (img[:, :, 2] - img[:, :, 0] > 60).sum()  # FDS rope
    reddish = (img[:, :, 0] - img[:, :, 2] > 60).sum()  # FDP rope
    assert bluish > 20 and reddish > 20
    early = visual.render_image(fig5, time=0.0, size=(320, 240)).astype(int)
    assert (np.abs(early - img).sum(axis=2) > 60).sum() > 500  # another posture, another image
    assert _no_temp_files(tmp_path)


def test_render_rejects_time_outside_run_and_other_formats(fig5, tmp_path):
    with pytest.raises(visual.VisualError, match=r"outside the run \(allowed \[0"):
        visual.render_image(fig5, time=fig5.t_stop + 1.0)
    with pytest.raises(visual.VisualError, match="PNG"):
        visual.render(fig5, tmp_path / "finger.jpg")


def test_model_has_exudyn_graphics_for_bones():
    """On the rigid bodies (Exudyn returns no graphics data of a kinematic tree: the tree's are checked as a
    picture, tests/test_chain.py::test_the_renderer_draws_the_tree_as_it_draws_the_bodies)."""
    from exufinger.model.colours import BONE_RGBA as BONE_COLOR
    from exufinger.model.colours import JOINT_RGBA as JOINT_COLOR

    model = ef.build_model(ef.with_overrides(ef.default_params(), {"simulation.chain": "bodies"}))

    def colours(item):
        gfx = model.mbs.GetObject(item, addGraphicsData=True)["VgraphicsData"]
        return {tuple(round(float(x), 4) for x in c) for g in gfx for c in g["colors"]}

    for s in SEGMENTS[1:]:
        assert colours(model.bodies[s]) == {tuple(BONE_COLOR), tuple(JOINT_COLOR)}  # bone and joint disc
    assert colours(0) == {tuple(BONE_COLOR)}  # the metacarpal, on the ground


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="display detection by environment is Linux only")
def test_interactive_renderer_refused_without_display(fig5, monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    with pytest.raises(visual.VisualError, match="no display"):
        visual.show_interactive(fig5)


def test_cli_animate_and_render(tmp_path, capsys):
    gif, png = tmp_path / "f5.gif", tmp_path / "f5.png"
    assert main(["animate", "fig5-no-passive", "--out", str(gif), "--fps", "4", "--slowdown", "2", "--dpi", "30"]) == 0
    assert Image.open(gif).n_frames >= 2
    assert main(["render", "fig5-no-passive", "--time", "0.1", "--out", str(png), "--size", "200x150"]) == 0
    assert Image.open(png).size == (200, 150)
    captured = capsys.readouterr()
    out = captured.out
    assert f"wrote {gif}" in out and f"wrote {png}" in out and "t = 0.1000 s" in out
    assert main(["animate", "fig5-no-passive", "--out", str(gif), "--fps", "4", "--dpi", "30", "--progress"]) == 0
    err = capsys.readouterr().err  # what it is doing while it works, for a person watching
    assert "animate: simulating fig5-no-passive ..." in err and "animate: drawing" in err, err


@pytest.mark.parametrize(
    "args, fragment",
    [
        (["animate", "fig5-no-passive", "--out", "x.avi"], "unsupported animation format"),
        (["animate", "fig5-no-passive", "--fps", "0"], "argument --fps"),
        (["render", "fig5-no-passive", "--time", "nan"], "argument --time"),
        (["render", "fig5-no-passive", "--time", "50"], "--time 50: the run stopped at t ="),
        (["render", "fig5-no-passive", "--out", "x.jpg"], "PNG"),
        (["render", "fig5-no-passive", "--size", "9x9"], "argument --size"),
    ],
)
def test_cli_visual_bad_input_one_line(args, fragment, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)  # nothing may land in the working directory
    try:
        code = main(args)
    except SystemExit as exc:  # argparse usage errors
        code = exc.code
    err = capsys.readouterr().err
    assert code == 2 and fragment in err and len(err.strip().splitlines()) == 1, err
    assert list(tmp_path.iterdir()) == []


# ----------------------------------------------------------------------------------------------
# progress lines


class _Stream(io.StringIO):
    def __init__(self, tty: bool):
        super().__init__()
        self.tty = tty

    def isatty(self) -> bool:
        return self.tty


def test_progress_silent_unless_a_terminal_or_forced(monkeypatch):
    monkeypatch.delenv(progress_module.ENV_VAR, raising=False)
    quiet = _Stream(tty=False)
    assert list(progress_module.progress(3, "sweep", stream=quiet)) == [0, 1, 2]
    assert quiet.getvalue() == ""
    forced = _Stream(tty=False)
    assert list(progress_module.progress(["a", "b"], "sweep", stream=forced, force=True)) == ["a", "b"]
    lines = forced.getvalue().splitlines()
    assert lines[-1].startswith("sweep: 2/2 (100 %)") and "\r" not in forced.getvalue()
    monkeypatch.setenv(progress_module.ENV_VAR, "1")
    by_env = _Stream(tty=False)
    list(progress_module.progress(2, "calibrate", stream=by_env))
    assert "calibrate: 2/2" in by_env.getvalue()
    monkeypatch.setenv(progress_module.ENV_VAR, "0")
    off = _Stream(tty=True)
    list(progress_module.progress(2, "calibrate", stream=off))
    assert off.getvalue() == ""


def test_progress_redraws_in_place_on_a_terminal(monkeypatch):
    monkeypatch.delenv(progress_module.ENV_VAR, raising=False)
    tty = _Stream(tty=True)
    with progress_module.Progress(4, "reproduce", stream=tty, min_interval=0.0) as bar:
        for _ in range(4):
            bar.update()
    text = tty.getvalue()
    assert text.count("\r") == 4 and text.endswith("\n") and "reproduce: 4/4 (100 %)" in text
    assert "reproduce: 2/4 ( 50 %)" in text and "s left" in text
    unknown = _Stream(tty=True)
    list(progress_module.progress(iter("abc"), "frames", stream=unknown))
    assert "frames: 3 " in unknown.getvalue()  # no total for a plain iterator
