"""An animation of the mechanism on its moving base (headless: matplotlib Agg, no GL).

Each frame draws the mechanism's points of :func:`platform_sim.kinematics.points` at the
run's θ, turned by ψ about O and lifted by z: r_I = (0, z) + R(ψ) r. A line shows the
camera's inertial angle φ. The frames are written by :func:`platform_sim.render.save_animation`.
"""

from __future__ import annotations

import math

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from .. import kinematics, render  # noqa: E402
from ..params import PAPER, Params  # noqa: E402

FPS = 25.0
SLOWDOWN = 5.0
"""Animation time over run time."""
MAX_RUN_S = 1.0
"""Length of the run that is animated [s] (from its start)."""


def _inertial(xy: np.ndarray, psi: float, z: float) -> np.ndarray:
    c, s = math.cos(psi), math.sin(psi)
    return np.stack([c * xy[..., 0] - s * xy[..., 1], s * xy[..., 0] + c * xy[..., 1] + z], -1)


def frames(t, theta, psi, z, p: Params = PAPER, size_px: int = 360) -> list[np.ndarray]:
    """RGB frames (size_px × size_px, uint8) of the run's first MAX_RUN_S, SLOWDOWN× slower."""
    t = np.asarray(t)
    keep = t <= t[0] + MAX_RUN_S
    tf, th = render.playback_samples(t[keep], np.asarray(theta)[keep], FPS, SLOWDOWN)
    ps, zz = np.interp(tf, t, psi), np.interp(tf, t, z)
    fig, ax = plt.subplots(figsize=(size_px / 100, size_px / 100), dpi=100)
    out = []
    for ti, a, b, c in zip(tf, th, ps, zz):
        ax.clear()
        pts = {k: _inertial(v, b, c) for k, v in kinematics.points(a, p).items()}
        O = _inertial(np.zeros(2), b, c)
        base = _inertial(np.array([[-0.02, 0.0], [0.1, 0.0]]), b, c)
        ax.plot(base[:, 0], base[:, 1], color="0.3", lw=4)
        for (u, v), colour in ((("A", "B"), "tab:blue"), (("D", "C"), "tab:orange"), (("C", "shaft_tip"), "0.6")):
            ax.plot([pts[u][0], pts[v][0]], [pts[u][1], pts[v][1]], color=colour, lw=3)
        ax.plot([O[0], pts["A"][0]], [O[1], pts["A"][1]], color="tab:purple", lw=3)
        phi = a + b
        cam = pts["A"] + 0.05 * np.array([math.cos(phi), math.sin(phi)])
        ax.plot([pts["A"][0], cam[0]], [pts["A"][1], cam[1]], "r--", lw=1)
        ax.set_xlim(-0.04, 0.12)
        ax.set_ylim(-0.04, 0.12)
        ax.set_aspect("equal")
        ax.set_axis_off()
        ax.set_title(f"t = {ti:.3f} s  ψ = {math.degrees(b):+.2f}°  φ = {math.degrees(phi):+.2f}°", fontsize=8)
        fig.canvas.draw()
        out.append(np.asarray(fig.canvas.buffer_rgba())[..., :3].copy())
    plt.close(fig)
    return out
