"""Shared fixtures. Figures are drawn headless."""

from __future__ import annotations

import os
import sys

os.environ.setdefault("MPLBACKEND", "Agg")

from pathlib import Path

import pytest

from platform_sim import PAPER, mjcf

# validation/quotes.py and quote_sources.py: the quoted figures and the commands they come from.
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "validation"))


@pytest.fixture(scope="session")
def params():
    """Table 1 in SI."""
    return PAPER


@pytest.fixture(scope="session")
def mj_model():
    """The compiled MuJoCo model with Table 1's parameters."""
    return mjcf.build_model(PAPER)


@pytest.fixture
def cli(capsys):
    """Runs ``platform-sim ARGS...`` in-process; returns (exit code, stdout, stderr)."""
    from platform_sim.cli import main

    def run(*argv: str):
        code = main([str(a) for a in argv])
        out = capsys.readouterr()
        return code, out.out, out.err

    return run


@pytest.fixture(scope="session")
def validate_run(tmp_path_factory):
    """One ``platform-sim validate`` shared by the session (``quote_sources.ValidateRun``:
    its folder, metrics.json, what it printed, and its ``validation.Report``)."""
    import quote_sources

    return quote_sources.validate_run(tmp_path_factory.mktemp("validate"))


@pytest.fixture(scope="session")
def validate_metrics(validate_run):
    """``platform-sim validate``'s metrics.json, from the session's run."""
    return validate_run.metrics


@pytest.fixture
def validation_as_run(monkeypatch, validate_run):
    """``validation.run`` answering the session's report at once (for tests of what the
    command does with a report: its writing, its exit code, a signal while it writes)."""
    from platform_sim import validation

    monkeypatch.setattr(validation, "run", lambda *args, **kwargs: validate_run.report)
    return validate_run.report


@pytest.fixture(scope="session")
def demo_out(tmp_path_factory):
    """The demo data set (validation/data) diagnosed through the command, unbudgeted in
    effect: its output folder (with printed.txt, what it printed, beside it)."""
    import quote_sources

    tmp = tmp_path_factory.mktemp("demo")
    # An earlier diagnosis of other runs, and a file of the user's, in the same folder.
    (tmp / "diagnose" / "out").mkdir(parents=True)
    for name in ("experiment_old_run.png", "mechanism_old_run.png", "notes.txt"):
        (tmp / "diagnose" / "out" / name).write_text("earlier")
    return quote_sources.run_diagnose_demo(tmp)


@pytest.fixture(scope="session")
def effects_check(tmp_path_factory):
    """``platform-sim effects --check``: (its --json output, its text), from one
    cross-validation shared by the session (``effect_crossval.agreement`` is cached, so
    tests/test_effects.py shares the runs too)."""
    import quote_sources

    return quote_sources.run_effects_check(tmp_path_factory.mktemp("effects_check"))


@pytest.fixture(scope="session")
def stabilize_goals(tmp_path_factory):
    """The goal runs of ``platform-sim stabilize`` (docs/stabilize.md §4): name → metrics.json."""
    import quote_sources

    return quote_sources.run_stabilize(tmp_path_factory.mktemp("stabilize"))


@pytest.fixture(scope="session")
def stabilize_chain(demo_out, tmp_path_factory):
    """The chain diagnose → ``stabilize --model`` on the demo (issue 19, item 1): the folder
    of its runs (``quote_sources.CHAIN_RUNS``), each with its outputs."""
    import quote_sources

    return quote_sources.run_stabilize_chain(tmp_path_factory.mktemp("stabilize_chain"), demo_out)


@pytest.fixture(scope="session")
def spatial_validate(tmp_path_factory):
    """``platform-sim validate --model spatial``: (output folder, metrics.json, what it
    printed), from one run shared by the session."""
    import quote_sources

    return quote_sources.run_validate_spatial(tmp_path_factory.mktemp("validate_spatial"))


@pytest.fixture(scope="session")
def crosscheck_results(tmp_path_factory):
    """Pinocchio against MuJoCo and the analytic models at 2000 closed states of each
    mechanism (``platform_sim.crosscheck.compare``); skipped without Pinocchio."""
    pytest.importorskip("pinocchio", reason="Pinocchio (the 'crosscheck' extra: pip install -e '.[crosscheck]')")
    import quote_sources

    return quote_sources.run_crosscheck(tmp_path_factory.mktemp("crosscheck"))


@pytest.fixture(scope="session")
def load_friction_runs(tmp_path_factory):
    """validation/load_friction.py's two cases (load against constant friction, with the
    50 g load stated) diagnosed on the two frictions at every joint: name → (true effect,
    diagnosis, work). Shared by tests/test_diagnose_load.py and tests/test_quotes.py."""
    import quote_sources

    return quote_sources.run_load_friction(tmp_path_factory.mktemp("load_friction"))
