"""3-D drawing of the moth: body ellipsoids, the two wing planforms at their current angles,
and a short trail of the centre of mass. Used by ``render_mode="rgb_array"`` (so
``gymnasium.wrappers.RecordVideo`` works) and ``"human"``.

Drawn in a right-handed frame with z up: (X, −Y, −Z) of the inertial NED frame, metres.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import numpy.typing as npt

TRAIL = 60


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

    def __init__(self, human: bool = False, size_px: int = 480) -> None:
        import matplotlib

        if not human:
            matplotlib.use("Agg", force=False)
        import matplotlib.pyplot as plt

        self._plt = plt
        self.fig = plt.figure(figsize=(size_px / 100, size_px / 100), dpi=100)
        self.ax = self.fig.add_subplot(projection="3d")
        self.human = human
        if human:
            plt.ion()
            plt.show(block=False)

    def draw(self, pose: dict[str, Any], trail: Sequence[np.ndarray]) -> np.ndarray:
        ax = self.ax
        ax.cla()
        state = np.asarray(pose["state"])
        c = state[:3]
        half = 0.07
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
        ax.set_box_aspect((1, 1, 1))
        ax.set_xlabel("X (m)")
        ax.set_ylabel("−Y (m)")
        ax.set_zlabel("height (m)")
        ax.set_title(f"t = {pose['time_s']:.3f} s")
        self.fig.canvas.draw()
        frame = np.asarray(self.fig.canvas.buffer_rgba())[..., :3].copy()  # type: ignore[attr-defined]
        if self.human:
            self._plt.pause(0.001)
        return frame

    def close(self) -> None:
        self._plt.close(self.fig)
