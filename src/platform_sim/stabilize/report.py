"""The bench's figures (matplotlib Figures, Agg) and its report.md.

Every legend sits beside its axes, outside the plotted area, so that it covers no curve.
"""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from .. import kinematics  # noqa: E402
from ..linearize import THETA_RANGE  # noqa: E402
from ..params import PAPER  # noqa: E402
from . import design_model  # noqa: E402
from . import margins as margins_mod  # noqa: E402
from . import metrics as metrics_mod  # noqa: E402

LEGEND = dict(loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0, fontsize=8)
"""Legends outside the axes, to their right."""


def stroke_limits_mm(p=PAPER) -> tuple[float, float]:
    """The stroke S [mm] at the ends of the mechanism's range θ = ∓25° (S grows with θ)."""
    return tuple(1e3 * float(kinematics.evaluate(sgn * THETA_RANGE, p).S) for sgn in (-1, 1))


def angles_figure(run, theta_ref: float) -> plt.Figure:
    """Base and camera angles [°], the camera's error on its own axis [°], the stroke
    [mm] with its limits, and the inertial rates [°/s], over time."""
    n = run.valid()
    t = run.t[:n]
    fig, axes = plt.subplots(4, 1, figsize=(9, 9), sharex=True, gridspec_kw={"height_ratios": [1.2, 1, 0.8, 1.2]})
    ax1, ax2, ax3, ax4 = axes
    ax1.plot(t, np.degrees(run.psi[0, :n]), label="base ψ")
    ax1.plot(t, np.degrees(run.phi[0, :n]), label="camera φ = θ + ψ")
    ax1.set_ylabel("angle [°]")
    ax1.legend(**LEGEND)
    err = np.degrees(run.phi[0, :n] - theta_ref)
    ax2.plot(t, err, color="tab:orange", lw=0.8, label="camera error φ − φ_ref")
    ax2.axvline(metrics_mod.SETTLE_S, color="0.6", lw=0.8, ls=":", label=f"steady window from {metrics_mod.SETTLE_S:g} s")
    late = t >= metrics_mod.SETTLE_S
    if np.count_nonzero(late) > 10:  # the start transient would set the scale: zoom on the steady part
        lo, hi = err[late].min(), err[late].max()
        pad = 0.15 * (hi - lo) + 1e-6
        ax2.set_ylim(lo - pad, hi + pad)
    ax2.set_ylabel("camera error [°]")
    ax2.legend(**LEGEND)
    S = 1e3 * kinematics.evaluate(run.theta[0, :n], PAPER).S
    ax3.plot(t, S, color="tab:green", label="stroke S")
    for lim in stroke_limits_mm():
        ax3.axhline(lim, color="r", lw=0.8, ls="--")
    ax3.plot([], [], color="r", lw=0.8, ls="--", label="stroke at θ = ±25°")
    ax3.set_ylabel("stroke [mm]")
    ax3.legend(**LEGEND)
    ax4.plot(t, np.degrees(run.psi_dot[0, :n]), label="base ψ̇")
    ax4.plot(t, np.degrees(run.phi_dot[0, :n]), label="camera φ̇")
    ax4.set_ylabel("inertial rate [°/s]")
    ax4.set_xlabel("t [s]")
    ax4.legend(**LEGEND)
    fig.tight_layout()
    return fig


def force_figure(run, force_limit: float) -> plt.Figure:
    n = run.valid()
    fig, ax = plt.subplots(figsize=(9, 3))
    ax.step(run.t[:n], run.force[0, :n], where="post", label="motor command F")
    for sgn in (1, -1):
        ax.axhline(sgn * force_limit, color="r", lw=0.8, ls="--")
    ax.plot([], [], color="r", lw=0.8, ls="--", label=f"limit ±{force_limit:g} N")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("force [N]")
    ax.set_title(f"force (saturated {100 * float(np.mean(run.saturated[0, :n])) if n else 0.0:.1f} % of periods)")
    ax.legend(**LEGEND)
    fig.tight_layout()
    return fig


def blur_figure(run) -> plt.Figure:
    n = run.valid()
    blur = metrics_mod.frame_blur(run.t[:n], run.phi[0, :n])
    fig, ax = plt.subplots(figsize=(9, 3))
    ax.bar(blur.t, blur.px, width=0.8 / metrics_mod.CAMERA_FPS, label="frame")
    if blur.px.size:
        ax.axhline(np.percentile(blur.px, 95), color="r", ls="--", label="95th percentile")
    ax.legend(**LEGEND)
    ax.set_xlabel("frame start [s]")
    ax.set_ylabel("blur [px]")
    ax.set_title(f"blur per frame ({metrics_mod.CAMERA_FPS:g} frame/s, {1e3 * metrics_mod.EXPOSURE_S:g} ms exposure, "
                 f"f = {metrics_mod.FOCAL_PX:g} px)")
    fig.tight_layout()
    return fig


def bode_figure(lp: margins_mod.Loop, m: margins_mod.Margins) -> plt.Figure:
    """The loop gain L (magnitude and phase) and |S|, |T| up to Nyquist, the margins marked."""
    f = margins_mod.grid(lp.rate)
    L = lp.gain(f)
    fig, (ax1, ax2, ax3) = plt.subplots(3, 1, figsize=(9, 8), sharex=True)
    ax1.semilogx(f, 20 * np.log10(np.abs(L)), label="|L|")
    ax1.axhline(0, color="0.6", lw=0.8)
    if m.crossover_hz:
        ax1.axvline(m.crossover_hz, color="tab:green", lw=0.8, ls="--", label=f"crossover {m.crossover_hz:.3g} Hz")
    if m.phase_crossover_hz:
        ax1.axvline(m.phase_crossover_hz, color="tab:red", lw=0.8, ls="--",
                    label=f"gain margin {m.gain_margin_db:.3g} dB")
    ax1.set_ylabel("loop gain [dB]")
    ax1.legend(**LEGEND)
    phase = np.degrees(np.unwrap(np.angle(L)))
    ax2.semilogx(f, phase, label="∠L")
    for k in range(int(np.floor((phase.min() + 180) / 360)), int(np.ceil((phase.max() + 180) / 360)) + 1):
        ax2.axhline(-180 + 360 * k, color="0.6", lw=0.8)  # the phase crossover lines within the curve's range
    if m.phase_margin_deg is not None:
        ax2.plot([], [], " ", label=f"phase margin {m.phase_margin_deg:.3g}°")
        ax2.plot([], [], " ", label=f"delay margin {1e3 * m.delay_margin_s:.3g} ms")
    ax2.set_ylabel("phase [°]")
    ax2.legend(**LEGEND)
    ax3.semilogx(f, 20 * np.log10(np.abs(1 / (1 + L))), label=f"|S|, max {m.s_max:.3g}")
    ax3.semilogx(f, 20 * np.log10(np.abs(L / (1 + L))), label=f"|T|, max {m.t_max:.3g}")
    ax3.axhline(0, color="0.6", lw=0.8)
    ax3.set_ylabel("[dB]")
    ax3.set_xlabel(f"frequency [Hz] (Nyquist {lp.rate / 2:g} Hz)")
    ax3.legend(**LEGEND)
    ax1.set_title("loop broken at the motor command (discrete, one period of delay)")
    fig.tight_layout()
    return fig


def rejection_figure(sweep) -> plt.Figure:
    """Measured attenuation against frequency over the linear closed-loop prediction."""
    from . import rejection

    fine = np.geomspace(sweep.freqs_hz.min(), sweep.freqs_hz.max(), 200)
    fig, ax = plt.subplots(figsize=(8, 4))
    ax.loglog(fine, rejection.predicted_attenuation(sweep.controller, fine), label="linear closed loop (sampled, delay)")
    ax.loglog(sweep.freqs_hz, sweep.measured, "o", label=f"MuJoCo, {np.degrees(rejection.SWEEP_AMP):g}° pitch")
    ax.axhline(1.0, color="0.6", lw=0.8)
    ax.set_xlabel("pitch frequency [Hz]")
    ax.set_ylabel("rate attenuation (camera / base)")
    ax.legend(**LEGEND)
    fig.tight_layout()
    return fig


MC_PANELS = (("blur_px_p95_any_phase", "blur p95, any phase [px]"), ("attenuation_rate", "rate attenuation"),
             ("platform_angle_jitter_rms_deg", "camera jitter RMS [°]"), ("phase_margin_deg", "phase margin [°]"),
             ("gain_margin_db", "gain margin [dB]"), ("s_max", "|S|max"))


def montecarlo_figure(mc: dict) -> plt.Figure:
    """Histograms of the plants' figures, their median and 95th percentile marked."""
    good = [p for p in mc["plants"] if not p["unstable"]]
    fig, axes = plt.subplots(2, 3, figsize=(11, 6))
    for ax, (key, label) in zip(axes.flat, MC_PANELS):
        x = np.array([p[key] for p in good if p.get(key) is not None], dtype=float)
        if x.size:
            ax.hist(x, bins=min(40, max(5, x.size // 5)), color="tab:blue", alpha=0.8)
            for q, ls in ((50, "-"), (95, "--")):
                ax.axvline(np.percentile(x, q), color="k", lw=0.9, ls=ls)
        ax.set_xlabel(label)
    axes[0, 0].set_ylabel("plants")
    axes[1, 0].set_ylabel("plants")
    fig.suptitle(f"Monte Carlo: {mc['n']} plants, {mc['unstable']} unstable "
                 f"({100 * mc['share_unstable']:.3g} %); solid median, dashed 95th percentile")
    fig.tight_layout()
    return fig


def write_figures(res, folder: Path) -> list[str]:
    figs = {"angles.png": angles_figure(res.run, res.controller.theta_ref),
            "force.png": force_figure(res.run, res.settings.force_limit),
            "blur.png": blur_figure(res.run)}
    if res.design.margins is not None:
        figs["bode.png"] = bode_figure(res.design.loop, res.design.margins)
    if res.sweep is not None:
        figs["rejection.png"] = rejection_figure(res.sweep)
    if res.monte_carlo is not None:
        figs["montecarlo.png"] = montecarlo_figure(res.monte_carlo)
    for name, fig in figs.items():
        fig.savefig(folder / name, dpi=100)
        plt.close(fig)
    return list(figs)


def _fmt(v, digits: int = 4) -> str:
    return "n/a" if v is None else f"{v:.{digits}g}"


def _design_lines(res) -> list[str]:
    d, s = res.design, res.settings
    out = ["## Design", ""]
    if d.model is None:
        out.append("Designed on the nominal analytic model, linearized about θ_ref.")
    else:
        out.append(f"Designed on `{s.model}`, linearized about θ_ref with MuJoCo"
                   + (f" (it carries: {', '.join(f'`{e}`' for e in d.model.effects)})." if d.model.effects else "."))
        if d.ss is not None and d.ss.A.shape[0] == 3:
            out.append("- The file's actuator lag is a state of the design model (the law propagates its estimate of "
                       "it from its own commands).")
        for lo in d.model.left_out:
            out.append(f"- Left out of the linear design: `{lo.what}`" + (f" at `{lo.where}`" if lo.where else "")
                       + f" ({lo.why})" + (f", sliding level {lo.level:.4g}, balanced by {lo.force:.4g} N of motor force."
                                           if lo.force else "."))
        if d.friction:
            src = {"base_imu": "the gyros' φ̇ − ψ̇ (base IMU)", "encoder": "the encoder's last count change"}
            out.append(f"- Compensated by a feedforward of ±{d.friction['force']:.4g} N, switched by the sign of the "
                       f"relative rate θ̇ from {src[d.friction['source']]}.")
        elif any(lo.why == design_model.DRY for lo in d.model.left_out):
            out.append("- Not compensated" + (" (`--no-friction-compensation`)." if not s.friction_compensation else
                                              " (no constant sliding level)." if s.controller != "hold" else " (hold)."))
        carried = {e.partition(":")[0] for e in s.effects}
        physical = [lo for lo in d.model.left_out if lo.why in (design_model.DRY, design_model.STOP)]
        missing = [lo for lo in physical if lo.what.partition(":")[0] not in carried]
        if physical:
            out.append("- The plant (`--effect`) " + ("carries what was left out: the figures below are how the plant "
                                                       "with it performs." if not missing else
                                                       "does not carry " + ", ".join(f"`{lo.what}`" for lo in missing)
                                                       + ": add it with `--effect` to see how the plant with it performs."))
    m = d.margins
    if m is not None:
        out += ["", f"Stability margins of the design (loop broken at the motor command, discrete at {res.controller.rate:g} Hz "
                "with the one-period delay" + (", the gyro's filter on φ̇" if "gyro" in str(res.sensor.params()) else "")
                + f"; linear closed loop {'stable' if m.stable else '**unstable**'}):", "",
                "| gain margin | phase margin | delay margin (PM/ωc) | extra periods of delay it takes | crossover | "
                "\\|S\\|max | \\|T\\|max | \\|L\\| at Nyquist |", "|---|---|---|---|---|---|---|---|",
                f"| {_fmt(m.gain_margin_db, 3)} dB at {_fmt(m.phase_crossover_hz, 4)} Hz | {_fmt(m.phase_margin_deg, 3)}° | "
                f"{_fmt(None if m.delay_margin_s is None else 1e3 * m.delay_margin_s, 3)} ms "
                f"({_fmt(m.delay_margin_periods, 3)} periods) | {m.extra_periods_tolerated} | {_fmt(m.crossover_hz, 4)} Hz | "
                f"{_fmt(m.s_max, 3)} at {_fmt(m.s_max_hz, 4)} Hz | {_fmt(m.t_max, 3)} at {_fmt(m.t_max_hz, 4)} Hz | "
                f"{_fmt(m.nyquist_gain, 3)} |"]
    return out + [""]


ROWS = (("base rate RMS", "base_rate_rms_dps", " °/s"), ("camera rate RMS", "platform_rate_rms_dps", " °/s"),
        ("rate attenuation (camera / base)", "attenuation_rate", ""),
        ("camera angle error RMS", "platform_angle_rms_deg", " °"),
        ("camera jitter RMS (error less its line)", "platform_angle_jitter_rms_deg", " °"),
        ("blur, 95th percentile of the frames", "blur_px_p95", " px"),
        ("blur, 95th percentile, exposures at any phase", "blur_px_p95_any_phase", " px"),
        ("blur, worst frame", "blur_px_max", " px"),
        ("force RMS", "force_rms_n", " N"), ("force peak", "force_peak_n", " N"),
        ("fraction of periods saturated", "saturated_fraction", ""))


def markdown(res, figures) -> str:
    m, c, s = res.metrics, res.controller, res.settings
    lines = [
        "# Stabilization bench",
        "",
        f"Disturbance: {' + '.join(f'`{d}`' for d in s.disturbances)}; plant effects: "
        + (", ".join(f"`{e}`" for e in s.effects) or "none") + f"; {res.run.t.size} control periods "
        f"({res.run.t.size / c.rate:g} s).",
        f"Controller `{c.name}` at {c.rate:g} Hz (one period of computation delay), θ_ref = "
        f"{math.degrees(c.theta_ref):g}°, holding force F* = {c.F_star:.5f} N, force limit ±{s.force_limit:g} N; "
        f"sensor `{res.sensor.name}`" + ("; with base-rate feedforward (base IMU)." if c.feedforward else "."),
        "",
    ]
    if res.failure:
        lines += [f"**Check failed: {res.failure}.** The figures below cover the run up to there.", ""]
    lines += _design_lines(res)
    st = m.get("steady", {})
    lines += [f"| metric | whole run | steady, from {metrics_mod.SETTLE_S:g} s |", "|---|---|---|"]
    lines += [f"| {label} | {_fmt(m.get(key))}{unit} | {_fmt(st.get(key))}{unit if st.get(key) is not None else ''} |"
              for label, key, unit in ROWS if key in m]
    lines += [
        "",
        f"{m.get('frames', 0)} camera frames. At t = 0 the platform is at rest relative to the base, so the camera "
        "starts with the base's rate. The steady column is the one to compare between runs.",
        "",
    ]
    if res.monte_carlo is not None:
        mc = res.monte_carlo
        lines += [f"## Monte Carlo over the intervals of `{mc['diagnosis']}`", "",
                  f"{mc['n']} plants under one controller; {mc['unstable']} unstable ({100 * mc['share_unstable']:.3g} %: "
                  "they failed, or their linear loop is). Over the others (steady window):", "",
                  "| figure | median | 95th percentile | worst |", "|---|---|---|---|"]
        for k, v in {**mc["summary"], **mc["margins"]}.items():
            lines.append(f"| {k} | {_fmt(v['p50'])} | {_fmt(v['p95'])} | {_fmt(v['worst'])} |")
        lines.append("")
    lines += [f"![{name}]({name})" for name in figures]
    return "\n".join(lines) + "\n"
