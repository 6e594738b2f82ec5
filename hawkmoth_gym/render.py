"""3-D drawing of the moth: body ellipsoids, the two wing planforms at their current angles,
and a short trail of the centre of mass. Used by the environments' render modes:

- ``"rgb_array"``: one frame, at the current instant (the end of the last control step).
  ``gymnasium.wrappers.RecordVideo`` records one per step; ``metadata["render_fps"]`` is
  then the control steps per simulated second, so such a video plays in **real time**. At
  the default control period (a half-stroke) every frame lands at a stroke reversal: the
  wings are seen at alternate ends of the stroke, never in between.
- ``"rgb_array_list"``: the frames of ``render_substeps`` evenly spaced instants inside
  every control step (default 10: 20 per wingbeat) since the last ``render()`` or reset —
  videos that show the wings flap. ``metadata["render_fps"]`` is the frames per simulated
  second divided by ``render_slow_motion`` (default 20: **slow motion**, ~30 fps), and
  ``metadata["render_slow_motion"]`` says by how much; ``1`` plays in real time.

The default camera looks at the moth from behind and above, on its plane of symmetry
(elevation 40°, azimuth 180°: from −X), so both wings appear symmetrically.

Drawn in a right-handed frame with z up: (X, −Y, −Z) of the inertial NED frame, metres.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import numpy.typing as npt

from .errors import config_error, config_type_error

TRAIL = 60
#: Default camera: elevation and azimuth (matplotlib's, degrees): behind and above the moth
#: on its plane of symmetry, looking forward (+X).
CAMERA_ELEVATION_DEG = 40.0
CAMERA_AZIMUTH_DEG = 180.0
#: ``(render_substeps, render_slow_motion)`` defaults of each render mode.
RENDER_DEFAULTS: dict[str, tuple[int, float]] = {
    "rgb_array": (1, 1.0),
    "human": (1, 1.0),
    "rgb_array_list": (10, 20.0),
}


def render_timing(
    render_mode: str | None,
    control_period_s: float,
    steps_per_control: int,
    substeps: int | None,
    slow_motion: float | None,
) -> tuple[int, float, float]:
    """``(substeps, slow_motion, fps)`` of a render mode: frames per control step (must
    divide the RK4 steps of a control step; only ``rgb_array_list`` shows them), the slow
    motion factor, and the video frame rate that plays at that factor."""
    default_k, default_slow = RENDER_DEFAULTS.get(render_mode or "rgb_array", (1, 1.0))
    if substeps is None:
        # the mode's default, or the largest count below it that divides the control step
        # (18 RK4 steps on the environments' reversal grid: 9 frames)
        k = max(d for d in range(1, default_k + 1) if steps_per_control % d == 0)
    else:
        k = substeps
    slow = default_slow if slow_motion is None else slow_motion
    if isinstance(k, bool) or not isinstance(k, (int, np.integer)):
        raise config_type_error("render_substeps", f"must be an int >= 1, got {substeps!r}")
    if k < 1:
        raise config_error("render_substeps", f"must be an int >= 1, got {substeps!r}")
    if steps_per_control % k:
        raise config_error(
            "render_substeps",
            f"must divide the {steps_per_control} RK4 steps of a control step, got {k}",
        )
    if k != 1 and render_mode != "rgb_array_list":
        raise config_error("render_substeps", "> 1 needs render_mode='rgb_array_list'")
    if isinstance(slow, bool) or not isinstance(slow, (int, float)):
        raise config_type_error("render_slow_motion", f"must be a number > 0, got {slow_motion!r}")
    if not (np.isfinite(slow) and slow > 0):
        raise config_error("render_slow_motion", f"must be a number > 0, got {slow_motion!r}")
    return int(k), float(slow), k / control_period_s / slow


def _rot(axis: str, a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    if axis == "x":
        return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])
    if axis == "y":
        return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def quat_matrix(q: npt.ArrayLike) -> np.ndarray:
    """Body → inertial rotation of the quaternion ``[w, x, y, z]``."""
    w, x, y, z = np.asarray(q, dtype=float) / np.linalg.norm(q)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def wing_polygon(pose: dict[str, Any], side: int) -> np.ndarray:
    """Outline of the right (side 0) or left (1) wing in inertial NED coordinates, m."""
    s = 1.0 if side == 0 else -1.0
    phi, theta, alpha = pose["wing_angles_rad"][side]
    r_sp = _rot("z", -s * phi) @ _rot("x", -s * theta) @ _rot("y", alpha)
    body_from_wing = np.asarray(pose["body_from_stroke_plane"]) @ r_sp
    outline = np.asarray(pose["wing_outline_m"])  # (r, x_le, x_te)
    lead = np.stack([outline[:, 1], s * outline[:, 0], np.zeros(len(outline))], 1)
    trail = np.stack([outline[::-1, 2], s * outline[::-1, 0], np.zeros(len(outline))], 1)
    local = np.concatenate([lead, trail])
    hinge = np.asarray(pose["hinge_right_m" if side == 0 else "hinge_left_m"])
    body = local @ body_from_wing.T + hinge
    state = np.asarray(pose["state"])
    return body @ quat_matrix(state[3:7]).T + state[:3]


def body_surfaces(pose: dict[str, Any], n: int = 10) -> list[np.ndarray]:
    """Mesh grids (3, n, n) of the three body ellipsoids in inertial NED coordinates, m."""
    state = np.asarray(pose["state"])
    rot = quat_matrix(state[3:7])
    axis = np.asarray(pose["long_axis"])
    side = np.array([0.0, 1.0, 0.0])
    third = np.cross(axis, side)
    u, v = np.meshgrid(np.linspace(0, np.pi, n), np.linspace(0, 2 * np.pi, n))
    out = []
    for centre, rx, ry in pose["segments"]:
        pts = (
            np.asarray(centre)[:, None, None]
            + axis[:, None, None] * (rx * np.cos(u))
            + side[:, None, None] * (ry * np.sin(u) * np.cos(v))
            + third[:, None, None] * (ry * np.sin(u) * np.sin(v))
        )
        pts = np.einsum("ij,jkl->ikl", rot, pts) + state[:3, None, None]
        out.append(pts)
    return out


def _up(p: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    return p[0], -p[1], -p[2]


class Renderer:
    """Draws frames with matplotlib (Agg unless ``human``)."""

    def __init__(
        self,
        human: bool = False,
        size_px: int = 480,
        elevation_deg: float = CAMERA_ELEVATION_DEG,
        azimuth_deg: float = CAMERA_AZIMUTH_DEG,
    ) -> None:
        import matplotlib

        if not human:
            matplotlib.use("Agg", force=False)
        import matplotlib.pyplot as plt

        self._plt = plt
        self.fig = plt.figure(figsize=(size_px / 100, size_px / 100), dpi=100)
        self.ax = self.fig.add_subplot(projection="3d")
        self.view = (elevation_deg, azimuth_deg)
        self.human = human
        if human:
            plt.ion()
            plt.show(block=False)

    def draw(self, pose: dict[str, Any], trail: Sequence[np.ndarray]) -> np.ndarray:
        ax = self.ax
        ax.cla()
        state = np.asarray(pose["state"])
        c = state[:3]
        half = 0.055  # m: the span is ~0.1 m
        for grid in body_surfaces(pose):
            ax.plot_surface(*_up(grid), color="saddlebrown", linewidth=0, alpha=0.9)
        for side, colour in ((0, "tab:orange"), (1, "tab:blue")):
            poly = wing_polygon(pose, side)
            ax.plot_trisurf(*_up(poly.T), color=colour, alpha=0.6, linewidth=0)
            ax.plot(*_up(np.vstack([poly, poly[:1]]).T), color="k", linewidth=0.6)
        if len(trail) > 1:
            t = np.asarray(trail[-TRAIL:]).T
            ax.plot(*_up(t), color="grey", linewidth=1.0)
        ax.set_xlim(c[0] - half, c[0] + half)
        ax.set_ylim(-c[1] - half, -c[1] + half)
        ax.set_zlim(-c[2] - half, -c[2] + half)
        ax.set_box_aspect((1, 1, 1), zoom=1.3)
        ax.view_init(elev=self.view[0], azim=self.view[1])
        ax.set_axis_off()
        ax.set_title(f"t = {pose['time_s'] * 1e3:.1f} ms")
        self.fig.canvas.draw()
        frame = np.asarray(self.fig.canvas.buffer_rgba())[..., :3].copy()  # type: ignore[attr-defined]
        if self.human:
            self._plt.pause(0.001)
        return frame

    def draw_all(self, poses: Sequence[dict[str, Any]], trail: list[np.ndarray]) -> list:
        """Frames of ``poses`` in order, the trail growing with each (and starting anew at a
        pose marked ``episode_start``)."""
        frames = []
        for pose in poses:
            if pose.get("episode_start"):
                trail.clear()
            trail.append(np.asarray(pose["state"])[:3].copy())
            del trail[:-TRAIL]
            frames.append(self.draw(pose, trail))
        return frames

    def close(self) -> None:
        self._plt.close(self.fig)
