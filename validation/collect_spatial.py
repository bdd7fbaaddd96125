"""The figures README.md and docs/*.md quote from ``platform-sim validate --model spatial``.

:func:`collect` turns validate's ``metrics.json`` into the quotes document
``validation/quotes/validate_spatial.json`` (the team's quotes convention: each figure
with its ``value``, the ``text`` the Markdown shows, and the ``check`` a regenerated value
must pass). ``tests/test_spatial_quotes.py`` regenerates the figures from the session's
validate run and checks them.

Usage: python validation/collect_spatial.py   (runs validate into a temporary folder and
writes the JSON)
"""

from __future__ import annotations

import json
import sys
import tempfile
from pathlib import Path

QUOTES = Path(__file__).resolve().parent / "quotes" / "validate_spatial.json"
SOURCE = "python validation/collect_spatial.py"


def _sig(x: float, digits: int = 2) -> str:
    return f"{x:.{digits}g}".replace("e-0", "e-").replace("e+0", "e+")


def collect(m: dict) -> dict:
    """{key: {value, text, check}} from validate --model spatial's metrics.json."""
    f: dict = {}
    exps = m["experiments"]
    dev = max(e["max_abs_dev_deg"] for e in exps)
    gap = max(e["max_loop_gap_m"] for e in exps)
    f["max_abs_dev_deg"] = {"value": dev, "text": f"{_sig(dev)}°", "check": "rel:0.05"}
    f["max_loop_gap_m"] = {"value": gap, "text": f"{_sig(gap)} m", "check": "rel:0.05"}
    for e in exps:
        f[f"{e['name']}.max_abs_dev_deg"] = {"value": e["max_abs_dev_deg"], "text": f"{_sig(e['max_abs_dev_deg'])}°",
                                             "check": "rel:0.05"}
        f[f"{e['name']}.max_loop_gap_m"] = {"value": e["max_loop_gap_m"], "text": f"{_sig(e['max_loop_gap_m'])} m",
                                            "check": "rel:0.05"}
        f[f"{e['name']}.t_end_s"] = {"value": e["t_end_s"], "text": f"{e['t_end_s']:.4g} s", "check": "abs:5e-4"}
    f["timestep_ms"] = {"value": m["timestep_s"] * 1e3, "text": f"{m['timestep_s'] * 1e3:g} ms", "check": "eq"}
    f["symmetry_deg"] = {"value": m["symmetry"]["max_deg"], "text": "≤ 1e-11°", "check": "le:1e-11"}
    f["energy_drift_analytic"] = {"value": m["energy"]["analytic"]["relative_drift"], "text": "≤ 1e-11",
                                  "check": "le:1e-11"}
    d = m["energy"]["mujoco"]["relative_drift"]
    f["energy_drift_mujoco"] = {"value": d, "text": _sig(d), "check": "rel:0.05"}
    k = m["kinematics"]
    f["ik_vs_mujoco"] = {"value": k["ik_vs_mujoco_closure_max"], "text": "≤ 1e-14", "check": "le:1e-14"}
    f["fk_newton_steps"] = {"value": k["fk_max_newton_steps"], "text": str(k["fk_max_newton_steps"]), "check": "eq"}
    f["kinematics_orientations"] = {"value": k["orientations"], "text": str(k["orientations"]), "check": "eq"}
    refs = {r["quantity"]: r["got"] for r in m["reference_values"]}
    f["cond_home"] = {"value": refs["cond(J_S) at home"], "text": f"{refs['cond(J_S) at home']:.3f}", "check": "abs:5e-4"}
    for q, got in refs.items():
        if q.startswith("worst 1/cond"):
            beta = q.rsplit("beta = ", 1)[1].split()[0]
            f[f"worst_inv_cond.beta{beta}"] = {"value": got, "text": f"{got:.3f}", "check": "abs:5e-4"}
    g = refs["gravity's yaw moment at home [N m]"]
    f["gravity_yaw_moment_Nm"] = {"value": g, "text": f"{g:.4e} N m".replace("e-03", "e-3"), "check": "rel:1e-4"}
    fs = refs["F*, equal forces holding home [N]"]
    f["F_star_N"] = {"value": fs, "text": f"{fs:.6f} N", "check": "abs:5e-7"}
    st = m["stability"]
    f["yaw_singularity_deg"] = {"value": st["exact_yaw_singularity_deg"], "text": f"{st['exact_yaw_singularity_deg']:.2f}°",
                                "check": "abs:0.005"}
    f["yaw_eigenvalue_per_s"] = {"value": st["yaw_eigenvalue_per_s"], "text": f"+{st['yaw_eigenvalue_per_s']:.2f} 1/s",
                                 "check": "abs:0.005"}
    tilt = max((z for z in st["eigenvalues"] if z[1] > 0), key=lambda z: z[0])
    f["tilt_eigenvalue_per_s"] = {"value": tilt[0], "text": f"{tilt[0]:.3f} ± {tilt[1]:.2f}j 1/s", "check": "abs:5e-4"}
    return f


def document(metrics: dict) -> dict:
    return {"source": SOURCE, "figures": collect(metrics)}


def main() -> int:
    from platform_sim.cli import main as cli

    with tempfile.TemporaryDirectory() as out:
        code = cli(["validate", "--model", "spatial", "--out", out])
        if code != 0:
            return code
        metrics = json.loads((Path(out) / "metrics.json").read_text())
    QUOTES.parent.mkdir(parents=True, exist_ok=True)
    QUOTES.write_text(json.dumps(document(metrics), indent=2, ensure_ascii=False) + "\n")
    print(f"wrote {QUOTES}")
    return 0


if __name__ == "__main__":
    sys.exit(main())


__all__ = ["collect", "document", "QUOTES"]
