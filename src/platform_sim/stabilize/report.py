"""The bench's figures (matplotlib Figures, Agg) and its report.md."""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from . import metrics as metrics_mod  # noqa: E402


def angles_figure(run, theta_ref: float) -> plt.Figure:
    """Base against camera: angle [°] and inertial rate [°/s] over time."""
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    ax1.plot(run.t, np.degrees(run.psi[0]), label="base ψ")
    ax1.plot(run.t, np.degrees(run.phi[0]), label="camera φ = θ + ψ")
    ax1.axhline(math.degrees(theta_ref), color="0.6", lw=0.8, ls="--", label="φ_ref")
    ax1.set_ylabel("angle [°]")
    ax1.legend(loc="upper right")
    ax2.plot(run.t, np.degrees(run.psi_dot[0]), label="base ψ̇")
    ax2.plot(run.t, np.degrees(run.phi_dot[0]), label="camera φ̇")
    ax2.set_ylabel("inertial rate [°/s]")
    ax2.set_xlabel("t [s]")
    ax2.legend(loc="upper right")
    fig.tight_layout()
    return fig


def force_figure(run, force_limit: float) -> plt.Figure:
    fig, ax = plt.subplots(figsize=(8, 3))
    ax.step(run.t, run.force[0], where="post", label="motor command F")
    for sgn in (1, -1):
        ax.axhline(sgn * force_limit, color="r", lw=0.8, ls="--")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("force [N]")
    ax.set_title(f"force (limit ±{force_limit:g} N, saturated {100 * float(np.mean(run.saturated[0])):.1f} % of periods)")
    fig.tight_layout()
    return fig


def blur_figure(run) -> plt.Figure:
    blur = metrics_mod.frame_blur(run.t, run.phi[0])
    fig, ax = plt.subplots(figsize=(8, 3))
    ax.bar(blur.t, blur.px, width=0.8 / metrics_mod.CAMERA_FPS)
    if blur.px.size:
        ax.axhline(np.percentile(blur.px, 95), color="r", ls="--", label="95th percentile")
        ax.legend(loc="upper right")
    ax.set_xlabel("frame start [s]")
    ax.set_ylabel("blur [px]")
    ax.set_title(f"blur per frame ({metrics_mod.CAMERA_FPS:g} frame/s, {1e3 * metrics_mod.EXPOSURE_S:g} ms exposure, "
                 f"f = {metrics_mod.FOCAL_PX:g} px)")
    fig.tight_layout()
    return fig


def rejection_figure(sweep) -> plt.Figure:
    """Measured attenuation against frequency over the linear closed-loop prediction."""
    from . import rejection

    fine = np.geomspace(sweep.freqs_hz.min(), sweep.freqs_hz.max(), 200)
    fig, ax = plt.subplots(figsize=(6, 4))
    ax.loglog(fine, rejection.predicted_attenuation(sweep.controller, fine), label="linear closed loop (sampled, delay)")
    ax.loglog(sweep.freqs_hz, sweep.measured, "o", label=f"MuJoCo, {np.degrees(rejection.SWEEP_AMP):g}° pitch")
    ax.axhline(1.0, color="0.6", lw=0.8)
    ax.set_xlabel("pitch frequency [Hz]")
    ax.set_ylabel("rate attenuation (camera / base)")
    ax.legend(loc="lower right")
    fig.tight_layout()
    return fig


def write_figures(res, folder: Path) -> list[str]:
    figs = {"angles.png": angles_figure(res.run, res.controller.theta_ref),
            "force.png": force_figure(res.run, res.settings.force_limit),
            "blur.png": blur_figure(res.run)}
    if res.sweep is not None:
        figs["rejection.png"] = rejection_figure(res.sweep)
    for name, fig in figs.items():
        fig.savefig(folder / name, dpi=100)
        plt.close(fig)
    return list(figs)


def markdown(res, figures) -> str:
    m, c, s = res.metrics, res.controller, res.settings
    fmt = lambda v: "n/a" if v is None else f"{v:.4g}"  # noqa: E731
    lines = [
        "# Stabilization bench",
        "",
        f"Disturbance: {' + '.join(f'`{d}`' for d in s.disturbances)}; plant effects: "
        + (", ".join(f"`{e}`" for e in s.effects) or "none") + f"; {s.t_end:g} s.",
        f"Controller `{c.name}` at {c.rate:g} Hz (one period of computation delay), θ_ref = "
        f"{math.degrees(c.theta_ref):g}°, holding force F* = {c.F_star:.5f} N, force limit ±{s.force_limit:g} N; "
        f"sensor `{res.sensor.name}`; designed on the {('model `' + s.model + '`') if s.model else 'nominal model'}"
        + ("; with base-rate feedforward (base IMU)." if c.feedforward else "."),
        "",
        f"| metric | whole run | from {metrics_mod.SETTLE_S:g} s |",
        "|---|---|---|",
    ]
    st = m.get("steady", {})
    rows = [("base rate RMS", "base_rate_rms_dps", " °/s"), ("camera rate RMS", "platform_rate_rms_dps", " °/s"),
            ("rate attenuation (camera / base)", "attenuation_rate", ""),
            ("camera angle error RMS", "platform_angle_rms_deg", " °"),
            ("blur, 95th percentile of the frames", "blur_px_p95", " px"), ("blur, worst frame", "blur_px_max", " px"),
            ("force RMS", "force_rms_n", " N"), ("force peak", "force_peak_n", " N"),
            ("fraction of periods saturated", "saturated_fraction", "")]
    lines += [f"| {label} | {fmt(m[key])}{unit} | {fmt(st.get(key))}{unit if key in st else ''} |"
              for label, key, unit in rows]
    lines += [
        "",
        f"{m['frames']} camera frames. At t = 0 the platform is at rest relative to the base, so the camera "
        "starts with the base's rate.",
        "",
    ]
    if res.monte_carlo is not None:
        mc = res.monte_carlo
        lines += [f"Monte Carlo over the intervals of `{mc['diagnosis']}`: {mc['n']} plants, one controller.", "", "| metric | p5 | p50 | p95 | worst |", "|---|---|---|---|---|"]
        lines += [f"| {k} | {fmt(v['p5'])} | {fmt(v['p50'])} | {fmt(v['p95'])} | {fmt(v['max'])} |"
                  for k, v in mc["summary"].items()]
        lines.append("")
    lines += [f"![{name}]({name})" for name in figures]
    return "\n".join(lines) + "\n"
