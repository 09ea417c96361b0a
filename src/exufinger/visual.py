"""Pictures of the finger: posture drawings, angle plots, animations and Exudyn renderer images.

Drawings use the world frame of :mod:`exufinger.model.routing` (origin at the MCP centre, x distal along the
metacarpal, y dorsal), shown in mm. A tendon is drawn where a real tendon runs: straight between its
guides, wrapping a joint sheave only where it touches it. (Exudyn's reeving system closes the rope
around each concentric sheave the long way, which gives the constant moment arm; its renderer shows
those loops.) Removed pulleys stay visible as grey crosses and dashed circles.

The reeving geometry as Exudyn computes it and the routing monitor, which stops a posture the sheaves
cannot wrap, live in :mod:`exufinger.model.routing`.

matplotlib is imported inside the drawing functions, so that importing this module neither pays for it
nor fixes its backend.
"""

from __future__ import annotations

import math
import os
import sys
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from exufinger.model.colours import tendon_rgba
from exufinger.model.kinematics import joint_centres, segment_poses, to_world, world_points
from exufinger.model.routing import PathElement, tangent_normal, tendon_path
from exufinger.params import JOINTS, SEGMENTS, Params, with_overrides
from exufinger.simulation.files import replace_atomically
from exufinger.simulation.result import Result

ANGLE_STYLES = {"DIP": "-", "PIP": "-.", "MCP": ":"}
"""Line style per joint in angle plots, as in the paper's Figs. 5-7."""
REMOVED_COLOR = "0.55"
MM = 1e3
"""Drawings are in mm."""


class VisualError(RuntimeError):
    """A picture cannot be made (missing encoder, no display, time outside the run)."""


def _contact_points(p, c, r: float, q, side: float = 1.0, steps_per_rad: float = 8.0) -> list[tuple[float, float]]:
    """Where a rope from ``p`` to ``q`` touches the circle (``c``, ``r``) on its palmar side (the circle on
    the rope's left; ``side`` -1: the dorsal side, the mirror image), as a polyline; empty if the straight
    rope misses the circle."""
    if side < 0:
        m = lambda pt: (pt[0], -pt[1])  # noqa: E731
        return [m(pt) for pt in _contact_points(m(p), m(c), r, m(q), 1.0, steps_per_rad)]
    px, py = p
    cx, cy = c
    qx, qy = q
    dx, dy = qx - px, qy - py
    seg2 = dx * dx + dy * dy
    s = 0.0 if seg2 == 0.0 else min(1.0, max(0.0, ((cx - px) * dx + (cy - py) * dy) / seg2))
    if math.hypot(px + s * dx - cx, py + s * dy - cy) >= r:
        return []
    n1 = tangent_normal(p, 0.0, c, r)
    n2 = tangent_normal(c, r, q, 0.0)
    if n1 is None or n2 is None:
        return []
    a1 = math.atan2(-n1[1], -n1[0])
    sweep = (math.atan2(-n2[1], -n2[0]) - a1) % (2 * math.pi)
    if sweep > math.pi:
        return []
    k = max(2, int(math.ceil(sweep * steps_per_rad)) + 1)
    return [(cx + r * math.cos(a1 + sweep * f), cy + r * math.sin(a1 + sweep * f)) for f in np.linspace(0.0, 1.0, k)]


def tendon_polyline(params: Params, tendon: str, angles, path: Sequence[PathElement] | None = None) -> np.ndarray:
    """The drawn course of ``tendon`` [m], shape (n, 2), at joint angles ``angles`` (MCP, PIP, DIP) [rad]."""
    path = list(path) if path is not None else tendon_path(params, tendon)
    pts = world_points(params, angles, path)
    line = [pts[0]]
    for i in range(1, len(path)):
        if path[i].radius == 0.0:
            line.append(pts[i])
        else:
            line.extend(_contact_points(line[-1], pts[i], path[i].radius, pts[i + 1], path[i].axis_z))
    return np.array(line)


# ----------------------------------------------------------------------------------------------
# drawings


def angles_at(result: Result, t: float | None = None) -> np.ndarray:
    """Joint angles (MCP, PIP, DIP) [rad] of ``result`` at time ``t`` [s] (interpolated; None: the last sample)."""
    if t is None:
        return np.array([float(result[f"theta_{j}"][-1]) for j in JOINTS])
    return np.array([result.at(f"theta_{j}", t) for j in JOINTS])


def _angles_rad(angles) -> np.ndarray:
    if isinstance(angles, Mapping):
        angles = [angles[j] for j in JOINTS]
    a = np.asarray(angles, dtype=float)
    if a.shape != (3,) or not np.all(np.isfinite(a)):
        raise ValueError(f"angles must be three finite joint angles (MCP, PIP, DIP) in rad, got {angles!r}")
    return a


def removed_elements(params: Params) -> dict[str, list[PathElement]]:
    """Per tendon, the path elements the full routing has and ``params`` removes."""
    full = with_overrides(params, {f"routing.pulleys.{s}": True for s in SEGMENTS})
    out = {}
    for t in params.tendons:
        present = set(tendon_path(params, t))
        out[t] = [el for el in tendon_path(full, t) if el not in present]
    return out


def _view_limits(params: Params) -> tuple[tuple[float, float], tuple[float, float]]:
    """Fixed axis limits [mm] that hold every posture of the finger."""
    reach = 1e3 * sum(params.segment.phalanx(s).length for s in SEGMENTS[1:])
    back = 1e3 * max(params.segment.metacarpal.length, params.routing.anchor_distance)
    return (-back - 6.0, reach + 8.0), (-reach - 8.0, 0.45 * reach)


def _element_artist(ax, el: PathElement, color: Any) -> Any:
    """The artist of one path element: a sheave circle, the anchor's arrow (the pull, proximally), a guide
    dot or the insertion diamond."""
    from matplotlib.patches import Circle

    if el.kind == "sheave":
        return ax.add_patch(Circle((0.0, 0.0), MM * el.radius, fill=False, ec=color, lw=0.6, alpha=0.45, zorder=2))
    if el.kind == "anchor":
        return ax.annotate(
            "", xy=(0.0, 0.0), xytext=(0.0, 0.0), zorder=5, arrowprops=dict(arrowstyle="-|>", color=color, lw=1.2)
        )
    guide = el.kind == "guide"
    return ax.plot([], [], "o" if guide else "D", color=color, ms=3 if guide else 4, zorder=5)[0]


def _removed_artist(ax, el: PathElement) -> Any:
    """The artist of a removed pulley: a dashed circle for a sheave, a cross for a guide."""
    from matplotlib.patches import Circle

    if el.kind == "sheave":
        return ax.add_patch(Circle((0.0, 0.0), MM * el.radius, fill=False, ec=REMOVED_COLOR, lw=0.8, ls="--", zorder=2))
    return ax.plot([], [], "x", color=REMOVED_COLOR, ms=5, mew=1.2, zorder=5)[0]


class _PostureArtists:
    """The matplotlib artists of one finger drawing, created once and moved by :meth:`update`."""

    def __init__(self, ax, params: Params, removed: Mapping[str, list[PathElement]]):
        from matplotlib.lines import Line2D
        from matplotlib.patches import Circle

        self.ax, self.params, self.removed = ax, params, removed
        self.paths = {t: tendon_path(params, t) for t in params.tendons}
        bone = dict(color="0.78", lw=7, solid_capstyle="round", zorder=1)
        ax.plot([-MM * params.segment.metacarpal.length, 0.0], [0.0, 0.0], **bone)
        self.bones = ax.plot([], [], **bone)[0]
        joint_r = 0.09 * MM * params.segment.proximal.diameter_proximal
        self.joints = [
            ax.add_patch(Circle((0.0, 0.0), joint_r, fc="white", ec="0.2", lw=1.2, zorder=4)) for _ in JOINTS
        ]
        self.ropes, self.elements = {}, []  # elements: (segment, local position, artist)
        for t in params.tendons:
            color = tendon_rgba(t, params.tendons)
            self.ropes[t] = ax.plot([], [], color=color, lw=1.6, zorder=3)[0]
            for el in self.paths[t]:
                self.elements.append((el.segment, el.position, _element_artist(ax, el, color)))
            for el in removed.get(t, []):
                self.elements.append((el.segment, el.position, _removed_artist(ax, el)))
        handles = [Line2D([], [], color=tendon_rgba(t, params.tendons), lw=1.6, label=t) for t in params.tendons]
        if any(removed.values()):
            handles.append(Line2D([], [], color=REMOVED_COLOR, marker="x", ls="--", lw=0.8, label="removed pulley"))
        ax.legend(handles=handles, loc="upper right", fontsize=8, frameon=False)
        xlim, ylim = _view_limits(params)
        ax.set_xlim(*xlim)
        ax.set_ylim(*ylim)
        ax.set_aspect("equal")
        ax.set_xlabel("x [mm] (distal)")
        ax.set_ylabel("y [mm] (dorsal)")

    def update(self, angles: np.ndarray, slack: Mapping[str, bool] | None = None) -> None:
        """Move everything to joint angles ``angles`` (MCP, PIP, DIP) [rad]; ``slack`` tendons dashed."""
        poses = segment_poses(self.params, angles)
        centres = joint_centres(self.params, angles) * MM
        self.bones.set_data(centres[:, 0], centres[:, 1])
        for k, circle in enumerate(self.joints):
            circle.set_center(centres[k])
        for t in self.params.tendons:
            line = tendon_polyline(self.params, t, angles, self.paths[t]) * MM
            self.ropes[t].set_data(line[:, 0], line[:, 1])
            self.ropes[t].set_linestyle("--" if slack and slack.get(t) else "-")
        for segment, position, art in self.elements:
            x, y = to_world(poses[segment], position) * MM
            if hasattr(art, "set_center"):
                art.set_center((x, y))
            elif hasattr(art, "xyann"):
                art.xy, art.xyann = (x - 7.0, y), (x, y)
            else:
                art.set_data([x], [y])


def draw_posture(result_or_params: Result | Params, angles, ax=None, *, slack: Mapping[str, bool] | None = None):
    """Draw the finger at joint angles ``angles`` [rad]: (MCP, PIP, DIP) or a mapping by joint name.

    Segments, joint circles, each tendon's course with its guides, sheaves, anchor (arrow: pull
    direction) and insertion; removed pulleys in grey. ``slack``: tendons to draw dashed. Returns the
    matplotlib Axes (a new figure if ``ax`` is None); axes in mm.
    """
    import matplotlib.pyplot as plt

    params = result_or_params.params if isinstance(result_or_params, Result) else result_or_params
    if ax is None:
        _, ax = plt.subplots(figsize=(6, 4.5))
    _PostureArtists(ax, params, removed_elements(params)).update(_angles_rad(angles), slack)
    return ax


def plot_angles(result: Result, ax=None, *, color: str = "k", label: str | None = None):
    """Joint flexion [deg] against time [s] in the paper's style (DIP solid, PIP dash-dot, MCP dotted).

    ``label`` prefixes the legend entries (to overlay several runs, each with its ``color``). Returns
    the matplotlib Axes (a new figure if ``ax`` is None).
    """
    import matplotlib.pyplot as plt

    if ax is None:
        _, ax = plt.subplots(figsize=(6, 4))
    for j in ("DIP", "PIP", "MCP"):
        ax.plot(
            result.time,
            result[f"theta_{j}_deg"],
            ls=ANGLE_STYLES[j],
            color=color,
            lw=1.5,
            label=f"{label} {j}" if label else j,
        )
    ax.set_xlabel("time [s]")
    ax.set_ylabel("joint flexion [deg]")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    return ax


# ----------------------------------------------------------------------------------------------
# animation

ANIMATION_FORMATS = (".gif", ".mp4")


def animation_writer(out_path: str | Path, fps: float):
    """The matplotlib writer for ``out_path``: pillow for .gif, ffmpeg for .mp4 (VisualError if absent)."""
    from matplotlib import animation

    suffix = Path(out_path).suffix.lower()
    if suffix == ".gif":
        return animation.PillowWriter(fps=fps)  # type: ignore[arg-type]  # matplotlib's stub says int; floats work
    if suffix == ".mp4":
        if not animation.writers.is_available("ffmpeg"):
            raise VisualError(
                f"{out_path}: writing MP4 needs ffmpeg, which is not installed here; write a .gif instead"
            )
        return animation.FFMpegWriter(fps=fps)  # type: ignore[arg-type]
    raise VisualError(f"{out_path}: unsupported animation format {suffix or '(none)'!r} (allowed: .gif, .mp4)")


MAX_FRAMES = 20000
"""Most frames one animation may have (about 20 minutes of video at 15 fps)."""


def frame_times(result: Result, fps: float, slowdown: float) -> np.ndarray:
    """Simulation times [s] of the frames: ``fps`` frames per second of video, ``slowdown`` x slower than real
    time. VisualError if that makes more than :data:`MAX_FRAMES` frames."""
    t0, t1 = float(result.time[0]), result.t_stop
    n = (t1 - t0) * fps * slowdown
    if not (fps > 0 and slowdown > 0 and math.isfinite(n)) or n > MAX_FRAMES:
        raise VisualError(
            f"{t1 - t0:.3f} s of motion at {fps:g} frames/s and slowdown {slowdown:g} make {n:.3g} frames "
            f"(at most {MAX_FRAMES}): lower --fps or --slowdown"
        )
    dt = 1.0 / (fps * slowdown)
    times = t0 + dt * np.arange(int(math.floor((t1 - t0) / dt + 1e-9)) + 1)
    if t1 - times[-1] > 1e-9:
        times = np.append(times, t1)
    return times


def _animation_figure(result: Result, times: np.ndarray) -> tuple[Any, Callable[[int], None]]:
    """The animation's figure (the finger left, the angle traces right) and the function that draws frame k
    at ``times[k]`` [s]."""
    import matplotlib.pyplot as plt

    slack = [t for t in result.tendons if f"slack_{t}" in result.signals]
    fig, (ax_f, ax_a) = plt.subplots(1, 2, figsize=(10, 4.4), gridspec_kw={"width_ratios": [1.25, 1]})
    finger = _PostureArtists(ax_f, result.params, removed_elements(result.params))
    stamp = ax_f.text(0.02, 0.98, "", transform=ax_f.transAxes, va="top", fontsize=10)
    readout = ax_f.text(0.02, 0.91, "", transform=ax_f.transAxes, va="top", fontsize=8, family="monospace")
    plot_angles(result, ax=ax_a)
    ax_a.set_title(result.scenario, fontsize=10)
    cursor = ax_a.axvline(times[0], color="0.4", lw=0.8)
    dots = ax_a.plot([], [], "o", color="k", ms=4)[0]
    fig.tight_layout()

    def frame(k: int) -> None:
        t = float(times[k])
        angles = angles_at(result, t)
        finger.update(angles, {tn: result.at(f"slack_{tn}", t) > 0.5 for tn in slack})
        stamp.set_text(f"t = {t:.3f} s")
        readout.set_text("   ".join(f"{j} {math.degrees(a):5.1f}°" for j, a in zip(JOINTS, angles)))
        cursor.set_xdata([t, t])
        dots.set_data([t] * 3, np.degrees(angles))

    return fig, frame


def animate(
    result: Result,
    out_path: str | Path,
    fps: float = 15.0,
    slowdown: float = 8.0,
    dpi: int = 80,
    show_progress: bool = False,
) -> Path:
    """Write an animation of ``result`` to ``out_path`` (.gif with pillow, .mp4 with ffmpeg): the finger
    (left) with time stamp and joint angles, and the angle traces with a cursor (right).

    ``fps`` [1/s] frames per second of video; ``slowdown``: video seconds per simulated second (the
    paper's motions last about half a second). Written to a temporary file and moved into place.
    """
    import matplotlib.pyplot as plt
    from matplotlib.animation import FuncAnimation

    from exufinger.simulation.progress import Progress

    if not (math.isfinite(fps) and fps > 0 and math.isfinite(slowdown) and slowdown > 0):
        raise ValueError(f"fps = {fps!r} and slowdown = {slowdown!r} must be positive finite numbers")
    writer = animation_writer(out_path, fps)
    times = frame_times(result, fps, slowdown)
    fig, frame = _animation_figure(result, times)
    anim = FuncAnimation(fig, frame, frames=len(times), blit=False)
    bar = Progress(len(times), f"animate {result.scenario}", force=show_progress)
    try:
        return replace_atomically(
            Path(out_path),
            lambda tmp: anim.save(tmp, writer=writer, dpi=dpi, progress_callback=lambda i, n: bar.update()),
        )
    finally:
        bar.close()
        plt.close(fig)


# ----------------------------------------------------------------------------------------------
# Exudyn's renderer


def _renderer_settings(model, size: tuple[int, int]) -> None:
    vs = model.SC.visualizationSettings
    vs.view0.window.renderWindowSize = [int(size[0]), int(size[1])]
    vs.raytracer.numberOfThreads = 2
    vs.view0.scene.drawWorldBasis = False
    vs.view0.scene.drawCoordinateSystem = 0
    vs.general.showSolverInformation = False
    vs.nodes.show = False
    vs.markers.show = False
    vs.loads.show = False
    vs.bodies.kinematicTree.showJointFrames = False  # (simulation.chain = "tree": its bones only)


def _posed_model(result: Result, t: float | None):
    from exufinger.model.build import REEVING_GEOMETRY, build_model

    t_run = result.t_stop if t is None else float(t)
    t0 = float(result.time[0])
    if not (math.isfinite(t_run) and t0 - 1e-12 <= t_run <= result.t_stop + 1e-12):
        raise VisualError(f"time = {t_run!r} s: outside the run (allowed [{t0:g}, {result.t_stop:g}] s)")
    # a picture only: the reeving ropes, which Exudyn's renderer draws (the moment-arm element has no geometry)
    model = build_model(with_overrides(result.params, REEVING_GEOMETRY))
    shortening = {tn: result.at(f"shortening_{tn}", t_run) for tn in result.tendons}
    model.set_posture(_angles_rad(angles_at(result, t_run)), t_run, shortening)
    return model


def render_image(result: Result, time: float | None = None, size: tuple[int, int] = (800, 600)) -> np.ndarray:
    """An RGB image (height, width, 3) of ``result`` at ``time`` [s] (None: the end) from Exudyn's own
    renderer, with its software raytracer: no display or OpenGL needed."""
    model = _posed_model(result, time)
    _renderer_settings(model, size)
    model.SC.renderer.ZoomAll()
    return np.asarray(model.SC.renderer.RedrawAndGetImage(useRaytracer=True))


def render(result: Result, out_path: str | Path, time: float | None = None, size: tuple[int, int] = (800, 600)) -> Path:
    """Write :func:`render_image` of ``result`` at ``time`` [s] to the PNG file ``out_path`` (atomically)."""
    import matplotlib.image

    if Path(out_path).suffix.lower() != ".png":
        raise VisualError(f"{out_path}: the image is written as PNG; give a .png file name")
    image = render_image(result, time, size)
    return replace_atomically(Path(out_path), lambda tmp: matplotlib.image.imsave(tmp, image, format="png"))


def display_available() -> bool:
    """Whether a window can be opened (on Linux: an X11 or Wayland display is set)."""
    if sys.platform.startswith("linux"):
        return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))
    return True


def show_interactive(result: Result, time: float | None = None) -> None:
    """Open ``result`` at ``time`` [s] in Exudyn's interactive renderer and wait until its window is closed.

    Raises :class:`VisualError` when there is no display: Exudyn's renderer would end the process.
    """
    if not display_available():
        raise VisualError(
            "no display (DISPLAY / WAYLAND_DISPLAY not set): Exudyn's interactive renderer needs "
            "one; use `exufinger render` for a headless image"
        )
    model = _posed_model(result, time)
    _renderer_settings(model, (1024, 768))
    model.SC.renderer.Start()
    model.SC.renderer.DoIdleTasks()
    model.SC.renderer.Stop()


# ----------------------------------------------------------------------------------------------
# command line
