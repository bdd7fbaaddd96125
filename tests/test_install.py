"""A non-editable install works from any folder: the MJCF models ship as package data.

The wheel is built from a copy of the files a build reads (nothing is written into the
checkout) and installed with ``--no-deps`` into a fresh venv that sees this interpreter's
packages, so that mujoco, numpy and the rest need no download. Every command runs from
an unrelated temporary folder without ``PYTHONPATH``, so the source tree cannot be found.

Measured on the shared 2-core development machine (load average 3 to 5): wheel 7 s, venv
and install 2 s, validate 14 s, the default part 26 s; diagnose adds 34 s, so it is
marked slow (``pytest -m slow tests/test_install.py``).
"""

from __future__ import annotations

import importlib.util
import json
import os
import shutil
import site
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import pytest
import setuptools

ROOT = Path(__file__).resolve().parents[1]
BUILD_INPUTS = ("pyproject.toml", "setup.py", "README.md", "src", "models")
"""What the build reads: the metadata, the readme it embeds, the packages, the models."""
MODEL_FILES = ("__init__.py", "platform.xml", "scene.xml", "README.md", "platform.png", "platform3d.xml",
               "scene3d.xml", "platform3d.png")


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
    # Without build isolation the build needs no package index, but it then uses this
    # interpreter's backend, which must meet pyproject.toml's setuptools>=68 and have
    # `wheel` (as .ci/run checks); otherwise pip fetches the backend.
    offline = importlib.util.find_spec("wheel") and int(setuptools.__version__.split(".")[0]) >= 68
    isolation = ["--no-build-isolation"] if offline else []
    t = time.perf_counter()
    _run([sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", *isolation, "-w", dist, tree], cwd=dist)
    print(f"wheel built in {time.perf_counter() - t:.1f} s")
    (whl,) = dist.glob("platform_sim-*.whl")
    return whl


@pytest.fixture(scope="module")
def venv(wheel, tmp_path_factory) -> Path:
    """The python of a fresh venv with the wheel installed (no editable link to the tree).

    The venv sees this interpreter's packages through a .pth file of plain folders (not
    ``--system-site-packages``, which would give the base interpreter's when the tests
    themselves run in a venv); their own .pth files, an editable platform-sim's among
    them, are not run.
    """
    root = tmp_path_factory.mktemp("venv")
    t = time.perf_counter()
    _run([sys.executable, "-m", "venv", "--without-pip", root], cwd=root)  # this pip installs
    python = root / ("Scripts/python.exe" if os.name == "nt" else "bin/python")
    site_dir = _run([python, "-c", "import sysconfig; print(sysconfig.get_path('purelib'))"], cwd=root).stdout
    outer = [p for p in site.getsitepackages() + [site.getusersitepackages()] if Path(p).is_dir()]
    (Path(site_dir.strip()) / "outer_packages.pth").write_text("\n".join(outer) + "\n", encoding="utf-8")
    _run([sys.executable, "-m", "pip", "--python", python, "install", "-q", "--no-deps", "--no-index", wheel],
         cwd=root)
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
        "from platform_sim.spatial import mjcf as mjcf3d\n"
        "m = mjcf.build_model(scene=True)\n"
        "raw = mujoco.MjModel.from_xml_path(str(mjcf.SCENE_XML))\n"
        "m3 = mjcf3d.build_model(scene=True)\n"
        "print(json.dumps({'package': platform_sim.__file__, 'models': str(mjcf.MODELS_DIR),\n"
        "                  'nkey': [m.nkey, raw.nkey], 'camera': m.camera('side').id,\n"
        "                  'spatial': [str(mjcf3d.MECHANISM_XML), m3.nkey, m3.camera('three_quarter').id]}))\n"
    )
    out = json.loads(_run([venv, "-c", probe], cwd=tmp_path).stdout)
    site = Path(out["package"]).parent
    assert ROOT not in Path(out["package"]).parents
    assert Path(out["models"]) == site / "models"
    assert out["nkey"][0] == out["nkey"][1] >= 2
    assert Path(out["spatial"][0]) == site / "models" / "platform3d.xml" and out["spatial"][1] == 5


@pytest.fixture
def elsewhere(tmp_path) -> Path:
    """An empty working folder outside the checkout."""
    work = tmp_path / "elsewhere"
    work.mkdir()
    return work


def _script(venv: Path) -> Path:
    return venv.parent / ("platform-sim.exe" if os.name == "nt" else "platform-sim")


def test_installed_cli_validates(venv, elsewhere):
    _run([_script(venv), "validate", "--out", "val"], cwd=elsewhere)
    assert json.loads((elsewhere / "val" / "metrics.json").read_text())["pass"] is True


@pytest.mark.slow  # the spatial validation again, installed: about 15 s on a busy 2-core machine
def test_installed_cli_validates_the_spatial_platform(venv, elsewhere):
    _run([_script(venv), "validate", "--model", "spatial", "--out", "val3d"], cwd=elsewhere)
    metrics = json.loads((elsewhere / "val3d" / "metrics.json").read_text())
    assert metrics["model"] == "spatial" and metrics["pass"] is True
    assert (elsewhere / "val3d" / "push_leg0.csv").is_file()


@pytest.mark.slow  # about 30 s of diagnose on a busy 2-core machine
def test_installed_cli_diagnoses(venv, elsewhere, tmp_path):
    """``diagnose`` names the demo set's hidden effect (validation/data/manifest.json)."""
    data = shutil.copytree(ROOT / "validation" / "data", tmp_path / "data")
    _run([_script(venv), "diagnose", data, "--out", "diag", "--no-render", "--quiet"], cwd=elsewhere)
    found = json.loads((elsewhere / "diag" / "diagnosis.json").read_text())["effects"]
    hidden = json.loads((data / "manifest.json").read_text())["hidden_effects"]
    assert [f"{e['name']}@{e['where']}" for e in found] == [h.split(":")[0] for h in hidden]
