"""Figures of the spatial validation. Every function returns a ``matplotlib.figure.Figure``
built without pyplot's global state, so it renders headless."""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np
from matplotlib.figure import Figure

from . import kinematics as kin
from .params import SPATIAL, SpatialParams

AXES = ("roll", "pitch", "yaw")
_COLORS = ("tab:blue", "tab:orange", "tab:green")


def run_figure(name: str, t: np.ndarray, mujoco_deg: np.ndarray, analytic_deg: np.ndarray,
               S: np.ndarray) -> Figure:
    """Roll, pitch and yaw of one run on both models, their deviation, and the strokes.

    Args:
        name: the experiment.  t: times [s], shape (n,).
        mujoco_deg, analytic_deg: (roll, pitch, yaw) [°], shape (n, 3).
        S: the MuJoCo strokes [m], shape (n, 3).
    """
    fig = Figure(figsize=(11, 3.2))
    fig.subplots_adjust(left=0.06, right=0.99, bottom=0.15, top=0.9, wspace=0.32)
    ax_a, ax_d, ax_s = fig.subplots(1, 3)
    for k, axis in enumerate(AXES):
        ax_a.plot(t, analytic_deg[:, k], color=_COLORS[k], lw=2.2, alpha=0.45, label=f"{axis}: analytic")
        ax_a.plot(t, mujoco_deg[:, k], color=_COLORS[k], lw=1.0, ls="--", label=f"{axis}: MuJoCo")
        ax_d.plot(t, mujoco_deg[:, k] - analytic_deg[:, k], color=_COLORS[k], lw=0.9, label=axis)
        ax_s.plot(t, S[:, k] * 1e3, color=_COLORS[k], lw=1.2, label=f"S{k}")
    ax_a.set(xlabel="t [s]", ylabel="angle [°]", title=f"{name}: orientation")
    ax_d.set(xlabel="t [s]", ylabel="MuJoCo − analytic [°]", title="deviation")
    ax_d.ticklabel_format(axis="y", style="sci", scilimits=(-2, 2))
    ax_s.set(xlabel="t [s]", ylabel="S [mm]", title="strokes (MuJoCo)")
    for ax in (ax_a, ax_d, ax_s):
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    return fig


def conditioning_figure(sp: SpatialParams = SPATIAL, betas_deg: Sequence[float] = (10, 20, 30, 40, 45, 50, 60, 70, 75, 80, 90),
                        quoted: dict | None = None) -> Figure:
    """(a) the worst 1/cond(J_S) over the tilt direction, on tilt × yaw, at ``sp.beta``;
    (b) the worst over tilt ≤ 13° and |yaw| ≤ 10° against β, with the quoted values."""
    fig = Figure(figsize=(10, 4), layout="constrained")
    ax_m, ax_b = fig.subplots(1, 2)
    tilt, yaw, worst = kin.conditioning_map(sp)
    mesh = ax_m.pcolormesh(np.degrees(yaw), np.degrees(tilt), worst, shading="auto", cmap="viridis")
    fig.colorbar(mesh, ax=ax_m, label="worst 1/cond(J_S) over the tilt direction")
    ax_m.set(xlabel="yaw [°]", ylabel="tilt [°]", title=f"(a) conditioning, β = {math.degrees(sp.beta):g}°")
    values = [kin.worst_inverse_condition(sp.replace(beta=math.radians(b)))[0] for b in betas_deg]
    ax_b.plot(betas_deg, values, "o-", ms=3, label="computed")
    if quoted:
        ax_b.plot(list(quoted), [v.value for v in quoted.values()], "s", mfc="none", ms=8,
                  label="docs/conventions.md §10")
    ax_b.axhline(0.02, color="tab:red", lw=0.8, ls=":", label="stop level 0.02")
    ax_b.set(xlabel="skew β [°]", ylabel="worst 1/cond(J_S)", title="(b) tilt ≤ 13°, |yaw| ≤ 10°", ylim=(0, 1))
    ax_b.grid(alpha=0.3)
    ax_b.legend(fontsize=8)
    return fig


def energy_figure(t: np.ndarray, e_analytic: np.ndarray, e_mujoco: np.ndarray) -> Figure:
    """E(t) − E(0) of both models with damping and force off."""
    fig = Figure(figsize=(6, 3.4), layout="constrained")
    ax = fig.subplots()
    ax.plot(t, e_mujoco, lw=1.0, label="MuJoCo")
    ax.plot(t, e_analytic, lw=1.0, ls="--", label="analytic")
    ax.set(xlabel="t [s]", ylabel="E − E(0) [J]", title="Energy, damping and force off")
    ax.ticklabel_format(axis="y", style="sci", scilimits=(-2, 2))
    ax.grid(alpha=0.3)
    ax.legend()
    return fig
