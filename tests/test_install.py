"""A non-editable install works from any folder: the MJCF models ship as package data.

The wheel is built from a copy of the files a build reads (nothing is written into the
checkout) and installed with ``--no-deps`` into a fresh venv that sees this interpreter's
packages, so that mujoco, numpy and the rest need no download. Every command runs from
an unrelated temporary folder without ``PYTHONPATH``, so the source tree cannot be found.

Measured on the 2-core development machine: wheel 4.3 s, venv and install 6.6 s, the
whole module 42 s (validate and diagnose most of it), so it stays in the default suite.
"""

from __future__ import annotations

import importlib.util
import json
import os
import shutil
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
BUILD_INPUTS = ("pyproject.toml", "setup.py", "README.md", "src", "models")
"""What the build reads: the metadata, the readme it embeds, the packages, the models."""
MODEL_FILES = ("__init__.py", "platform.xml", "scene.xml", "README.md", "platform.png")


def _run(cmd: list, cwd: Path, timeout: float = 600) -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME")}
    env["MPLBACKEND"] = "Agg"
    proc = subprocess.run([str(c) for c in cmd], cwd=cwd, env=env, capture_output=True, text=True,
                          timeout=timeout)
    assert proc.returncode == 0, f"{cmd} exited {proc.returncode}:\n{proc.stdout}\n{proc.stderr}"
    return proc


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> Path:
    """The wheel of this checkout, built with pip as a user's ``pip install .`` builds it."""
    tree = tmp_path_factory.mktemp("tree")
    for name in BUILD_INPUTS:
        src = ROOT / name
        if src.is_dir():
            shutil.copytree(src, tree / name, ignore=shutil.ignore_patterns("__pycache__", "*.egg-info"))
        else:
            shutil.copy2(src, tree / name)
    dist = tmp_path_factory.mktemp("dist")
    # Without build isolation the build needs no index, but this interpreter's setuptools
    # can then only make wheels if the `wheel` package (or setuptools >= 70.1) is there.
    isolation = [] if importlib.util.find_spec("wheel") is None else ["--no-build-isolation"]
    t = time.perf_counter()
    _run([sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", *isolation, "-w", dist, tree], cwd=dist)
    print(f"wheel built in {time.perf_counter() - t:.1f} s")
    (whl,) = dist.glob("platform_sim-*.whl")
    return whl


@pytest.fixture(scope="module")
def venv(wheel, tmp_path_factory) -> Path:
    """The python of a fresh venv with the wheel installed (no editable link to the tree)."""
    root = tmp_path_factory.mktemp("venv")
    t = time.perf_counter()
    _run([sys.executable, "-m", "venv", "--system-site-packages", root], cwd=root)
    python = root / ("Scripts/python.exe" if os.name == "nt" else "bin/python")
    _run([python, "-m", "pip", "install", "-q", "--no-deps", "--no-index", wheel], cwd=root)
    print(f"venv made and wheel installed in {time.perf_counter() - t:.1f} s")
    return python


@pytest.mark.parametrize("name", MODEL_FILES)
def test_wheel_ships_the_models(wheel, name):
    with zipfile.ZipFile(wheel) as z:
        shipped = z.read(f"platform_sim/models/{name}")
    assert shipped == (ROOT / "models" / name).read_bytes()


def test_installed_package_loads_its_own_models(venv, tmp_path):
    """mjcf finds the models in site-packages, and they compile with their keyframes."""
    probe = (
        "import json, mujoco, platform_sim\n"
        "from platform_sim import mjcf\n"
        "m = mjcf.build_model(scene=True)\n"
        "raw = mujoco.MjModel.from_xml_path(str(mjcf.SCENE_XML))\n"
        "print(json.dumps({'package': platform_sim.__file__, 'models': str(mjcf.MODELS_DIR),\n"
        "                  'nkey': [m.nkey, raw.nkey], 'camera': m.camera('side').id}))\n"
    )
    out = json.loads(_run([venv, "-c", probe], cwd=tmp_path).stdout)
    site = Path(out["package"]).parent
    assert ROOT not in Path(out["package"]).parents
    assert Path(out["models"]) == site / "models"
    assert out["nkey"][0] == out["nkey"][1] >= 2


def test_installed_cli_validates_and_diagnoses(venv, tmp_path):
    """``platform-sim validate`` passes, and ``diagnose`` names the demo set's hidden effect."""
    script = venv.parent / ("platform-sim.exe" if os.name == "nt" else "platform-sim")
    data = shutil.copytree(ROOT / "validation" / "data", tmp_path / "data")
    work = tmp_path / "elsewhere"
    work.mkdir()

    _run([script, "validate", "--out", "val"], cwd=work)
    assert json.loads((work / "val" / "metrics.json").read_text())["pass"] is True

    _run([script, "diagnose", data, "--out", "diag", "--no-render", "--quiet"], cwd=work)
    found = json.loads((work / "diag" / "diagnosis.json").read_text())["effects"]
    hidden = json.loads((data / "manifest.json").read_text())["hidden_effects"]
    assert [f"{e['name']}@{e['where']}" for e in found] == [h.split(":")[0] for h in hidden]
