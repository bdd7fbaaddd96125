"""Unit tests of diagnose's internals: the codecs, the intervals, BIC, the timestep
ladder, the noise estimate, the residual shares and the screening grid (the end-to-end
tests are in test_diagnose.py)."""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from diagnose_fixtures import series_of, still_series, swing_series  # noqa: F401  (fixtures)

from platform_sim import PAPER, data
from platform_sim import diagnose as dg
from platform_sim import effects as fx
from platform_sim.diagnose import codecs, noise, residuals, timestep
from platform_sim.diagnose.screening import screen
from platform_sim.diagnose.selection import Workflow
from platform_sim.errors import InputError

DEMO = Path(__file__).resolve().parents[1] / "validation" / "data"


# ---------------------------------------------------------------------------------------
# codecs (every kind's round trip: tests/test_registry.py)


def test_payload_codec_is_mass_and_moments():
    cand = dg.Candidate("payload")
    cd = codecs.codec(cand, series_of(np.full(20, -0.2)), 1e-3)
    sm, sx, sy = cd.scales
    z = cd.encode({"mass": 0.03, "x": 0.008, "y": -0.012})
    np.testing.assert_allclose(z, [0.03 / sm, 0.03 * 0.008 / (sm * sx), -0.03 * 0.012 / (sm * sy)], rtol=1e-14)


# ---------------------------------------------------------------------------------------
# intervals: s² (JᵀJ)⁻¹


def test_covariance_of_a_linear_fit_is_the_known_one():
    # y = A x + e, e ~ N(0, σ²): the least-squares estimate has covariance σ² (AᵀA)⁻¹.
    # Its estimate from one fit (s² from the residual) must match it within the
    # scatter of s² (~ sqrt(2 / (n - k)) = 3 %), and the estimates' spread over many
    # draws must match it too.
    rng = np.random.default_rng(7)
    n, sigma = 2000, 0.3
    t = np.linspace(0, 1, n)
    A = np.stack([np.ones(n), t, np.sin(5 * t)], axis=1)
    x_true = np.array([1.0, -2.0, 0.5])
    known = sigma**2 * np.linalg.inv(A.T @ A)
    draws = []
    for i in range(400):
        y = A @ x_true + sigma * rng.normal(size=n)
        x, *_ = np.linalg.lstsq(A, y, rcond=None)
        draws.append(x)
        if i == 0:
            cz = dg.covariance(A, A @ x - y)
            assert cz.determined.all()
            np.testing.assert_allclose(cz.cov, known, rtol=0.1, atol=0.1 * np.abs(known).max())
            np.testing.assert_allclose(np.diag(cz.cov), np.diag(known), rtol=0.1)
    np.testing.assert_allclose(np.cov(np.array(draws).T), known, rtol=0.25, atol=0.15 * np.abs(known).max())


def test_covariance_marks_what_the_data_do_not_determine():
    # Columns 0 and 1 are the same: only their sum is determined; column 2 is free of them.
    rng = np.random.default_rng(3)
    n = 500
    t = np.linspace(0, 1, n)
    A = np.stack([t, t, np.cos(3 * t)], axis=1)
    cz = dg.covariance(A, 0.1 * rng.normal(size=n))
    assert list(cz.determined) == [False, False, True]
    # Column 2's variance is that of the determined problem with the pair merged: σ² [(BᵀB)⁻¹]₂₂.
    B = A[:, 1:]
    assert float(cz.cov[2, 2]) == pytest.approx(0.01 * np.linalg.inv(B.T @ B)[1, 1], rel=0.2)


@pytest.mark.parametrize("J", [np.zeros((50, 2)), np.ones((2, 3)), np.full((50, 2), np.nan)], ids=["zero", "n<=k", "nan"])
def test_covariance_refuses_what_has_none(J):
    assert dg.covariance(J, np.ones(J.shape[0])) is None


# ---------------------------------------------------------------------------------------
# BIC


@pytest.mark.parametrize("rss, n, k, expected", [(100.0, 100, 0, 0.0), (50.0, 100, 2, 100 * math.log(0.5) + 2 * math.log(100))])
def test_bic_formula(rss, n, k, expected):
    assert dg.bic(rss, n, k) == pytest.approx(expected, rel=1e-14, abs=1e-12)


def test_bic_picks_the_true_polynomial_degree():
    rng = np.random.default_rng(11)
    n = 400
    t = np.linspace(-1, 1, n)
    y = 0.5 - t + 2 * t**2 + 0.05 * rng.normal(size=n)
    scores = []
    for deg in range(6):
        A = np.vander(t, deg + 1)
        x, *_ = np.linalg.lstsq(A, y, rcond=None)
        r = y - A @ x
        scores.append(dg.bic(float(r @ r), n, deg + 1))
    assert int(np.argmin(scores)) == 2
    assert scores[1] - scores[2] > dg.MARGIN  # the quadratic term is needed by far


# ---------------------------------------------------------------------------------------
# the timestep ladder


@pytest.mark.parametrize("fit_dt, ladder", [
    (1e-3, [1e-3, 5e-4, 2e-4, 1e-4]),
    (5e-4, [5e-4, 2.5e-4, 1e-4]),
    (2e-4, [2e-4, 1e-4]),
    (1e-4, [1e-4]),
])
def test_ladder(fit_dt, ladder):
    np.testing.assert_allclose(timestep.ladder(fit_dt, 1e-4), ladder, rtol=1e-12)


@pytest.mark.parametrize("rate, fit_dt", [(1000.0, 1e-3), (333.0, 1 / 333.0 / 4), (500.0, 1e-3), (1e4, 1e-4), (2e4, 1e-4)])
def test_fit_timestep_divides_the_sample_interval(rate, fit_dt):
    s = series_of(np.full(20, -0.2), rate=rate)
    assert timestep.fit_timestep(s, 1e-3, 1e-4) == pytest.approx(fit_dt, rel=1e-9)


@pytest.mark.parametrize("n", [100, 600, 10_000])
def test_timestep_tolerance_moves_bic_by_the_budget(n):
    # n samples each off by ε (in σ̂) move RSS by n ε² = DT_BIC_BUDGET.
    assert n * timestep.tolerance(n) ** 2 == pytest.approx(timestep.DT_BIC_BUDGET, rel=1e-12)


# ---------------------------------------------------------------------------------------
# the noise estimate on even and uneven sampling


NOISE_SIGMA = math.radians(0.02)
STEP = 1e-3


def sampled(kind: str, n: int, rng: np.random.Generator) -> np.ndarray:
    """n sample times [s] at 1 kHz: even, 10 % of the samples dropped at random, or each
    time jittered uniformly by ±30 % of the step."""
    if kind == "even":
        return np.arange(n) / 1000.0
    if kind == "dropped":
        t = np.arange(int(n / 0.8)) * STEP
        t = t[rng.random(t.size) >= 0.1][:n]
    else:
        t = (np.arange(n) + rng.uniform(-0.3, 0.3, n)) * STEP
    return t - t[0]


def smooth_run(t: np.ndarray) -> np.ndarray:
    """θ [rad]: a 10° sine at 2 Hz on a cubic drift around −13° (up to ~130 °/s, below the
    demo runs' 250-560 °/s)."""
    return np.radians(-13.0 + 10.0 * np.sin(4 * np.pi * t) + 5.0 * (t / t[-1]) ** 3)


def noisy_series(kind: str, seed: int, n: int = 20_000) -> list[dg.Series]:
    rng = np.random.default_rng(seed)
    t = sampled(kind, n, rng)
    theta = smooth_run(t) + rng.normal(0.0, NOISE_SIGMA, t.size)
    return dg.prepare([data.Measurement(t, theta, np.zeros(t.size), metadata={"name": kind})], PAPER)


def old_delta4(theta: np.ndarray) -> np.ndarray:
    return theta[4:] - 4 * theta[3:-1] + 6 * theta[2:-2] - 4 * theta[1:-3] + theta[:-4]


def old_sigma(d: np.ndarray) -> float:
    """The even-spacing estimate as it was, 1.4826 · MAD(d) / √70 of d = Δ⁴θ, whatever the times."""
    return 1.4826 * float(np.median(np.abs(d - np.median(d)))) / math.sqrt(70.0)


@pytest.mark.parametrize("kind", ["even", "dropped", "jitter"])
@pytest.mark.parametrize("t0", [0.0, 1e4], ids=["t0=0", "t0=1e4"])
def test_window_weights_annihilate_cubics(kind, t0):
    t = t0 + sampled(kind, 50, np.random.default_rng(1))
    times = np.lib.stride_tricks.sliding_window_view(t, 5)
    w = noise.window_weights(times)
    np.testing.assert_allclose((w**2).sum(axis=1), 70.0, rtol=1e-12)
    assert np.all(w[:, 0] > 0)
    u = (times - times[:, 2:3]) / STEP
    for k in range(4):
        # each term is O(|w| |u|^k) ~ 6 · 2^k; what is left is rounding
        assert np.abs((w * u**k).sum(axis=1)).max() < 1e-9 * 2**k, k
    # a quartic is not annihilated: the weights are not zero on noise
    assert np.abs((w * u**4).sum(axis=1)).min() > 1.0
    if kind == "even":
        # up to the rounding of the times themselves (relative ~1e-9 of the step at t0 = 1e4 s)
        atol = 1e-12 + 100 * np.spacing(t[-1]) / STEP
        np.testing.assert_allclose(w, np.tile([1.0, -4.0, 6.0, -4.0, 1.0], (len(w), 1)), rtol=0, atol=atol)


@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize("kind", ["dropped", "jitter"])
def test_noise_estimate_is_right_for_uneven_sampling(kind, seed):
    # 20,000 samples: over 200 seeds the estimate scattered by 1.1-1.2 % (sd; worst 3.2 %)
    # with a mean within 0.2 % of σ, so 7 % is ~6 sd. The old Δ⁴θ estimate on the same
    # data was 17 % (dropped) and 24 % (jitter) high on average, never below 13 %: Δ⁴ of
    # unevenly spaced samples keeps part of the run's slope.
    series = noisy_series(kind, seed)
    est = dg.estimate_noise(series)
    assert est.sigma == pytest.approx(NOISE_SIGMA, rel=0.07)
    assert old_sigma(old_delta4(series[0].theta)) > 1.10 * NOISE_SIGMA
    assert est.method == noise.UNEVEN_METHOD


@pytest.mark.parametrize("seed", [0, 1])
def test_noise_estimate_of_even_sampling_is_the_fourth_difference_one(seed):
    series = noisy_series("even", seed, n=3000) + noisy_series("even", seed + 10, n=500)
    # times k / 1000 are even only to rounding (~1e-13 of the step): the integer weights
    # still apply, so every diagnosis of evenly sampled data is unchanged
    assert len(set(np.diff(series[0].t))) > 1
    est = dg.estimate_noise(series)
    d = [old_delta4(s.theta) for s in series]
    assert est.per_series == tuple(old_sigma(x) for x in d)
    assert est.sigma == old_sigma(np.concatenate(d))
    assert est.method == dg.NoiseEstimate.method


def quantized_series(noise_deg: float, quantum_deg: float, seed: int, n: int = 20_000) -> list[dg.Series]:
    """smooth_run read with noise and rounded to multiples of the quantum (an encoder)."""
    rng = np.random.default_rng(seed)
    t = sampled("even", n, rng)
    q = math.radians(quantum_deg)
    theta = q * np.round((smooth_run(t) + rng.normal(0.0, math.radians(noise_deg), t.size)) / q)
    return dg.prepare([data.Measurement(t, theta, np.zeros(t.size), metadata={"name": "encoder"})], PAPER)


@pytest.mark.parametrize("noise_deg, quantum_deg", [(0.0, 0.02), (0.002, 0.05), (0.01, 0.088), (0.005, 0.02),
                                                    (0.0, 0.088)])
def test_noise_estimate_counts_the_quantization_where_it_dominates(noise_deg, quantum_deg):
    """The white-noise level of quantized readings is σ² + q²/12 (uniform rounding error):
    within 10 %, where the MAD estimate is 39-84 % off (its d takes few values). (Where
    the run is slow the rounding error is not white; seen up to +9.6 %, at q = 0.05°.)"""
    series = quantized_series(noise_deg, quantum_deg, seed=3)
    expected = math.radians(math.hypot(noise_deg, quantum_deg / math.sqrt(12)))
    est = dg.estimate_noise(series)
    assert est.sigma == pytest.approx(expected, rel=0.1)
    assert abs(old_sigma(old_delta4(series[0].theta)) / expected - 1) > 0.35
    assert noise.quantum(series[0].theta) == pytest.approx(math.radians(quantum_deg), rel=1e-9)
    assert est.method.startswith("RMS of the 4th") and est.method.endswith(f"quantized at {quantum_deg:.4g} deg")


def test_noise_estimate_of_a_fine_quantum_is_the_mad_one():
    """The demo's sensor (0.02° noise, 0.005° quantum: q/√12 is 7 % of σ) keeps the MAD estimate."""
    series = quantized_series(0.02, 0.005, seed=4)
    assert noise.quantum(series[0].theta) is not None
    est = dg.estimate_noise(series)
    assert est.sigma == old_sigma(old_delta4(series[0].theta)) and est.method == dg.NoiseEstimate.method


@pytest.mark.parametrize("case, expected", [
    ("every level", 1e-3), ("every other level", 1e-3), ("three decimals of degrees", math.radians(0.088)),
    ("not quantized", None), ("too few values", None)])
def test_quantum_of_readings(case, expected):
    rng = np.random.default_rng(5)
    if case == "every level":
        theta = 1e-3 * np.arange(-50, 50) + 0.2
    elif case == "every other level":
        theta = 1e-3 * (np.arange(0, 300, 2) + (np.arange(150) % 7 == 0))  # a few odd levels
    elif case == "three decimals of degrees":
        theta = np.radians(np.round(0.088 * np.round(rng.uniform(-25, 25, 500) / 0.088), 3))
    elif case == "not quantized":
        theta = rng.normal(0.0, 1e-3, 500)
    else:
        theta = 1e-3 * np.arange(9)
    got = noise.quantum(theta)
    assert (got is None) if expected is None else got == pytest.approx(expected, rel=0.02)


# ---------------------------------------------------------------------------------------
# the disagreement shares


T = np.linspace(0.0, 0.3, 301)
SPEED = np.cos(40 * T)
NOISE = np.random.default_rng(5).normal(size=T.size)


@pytest.mark.parametrize("r, key", [
    (np.full(T.size, 2e-3), "offset"),
    (1e-3 * (T - T.mean()), "trend"),
    (1e-3 * SPEED, "speed"),
])
def test_shares_name_the_shape_of_the_residual(r, key):
    shares = residuals.residual_shares(r, T, SPEED)
    assert shares[key] == pytest.approx(1.0, abs=0.02)
    assert sum(shares.values()) == pytest.approx(1.0, abs=0.02)


def test_white_residual_has_no_shape():
    shares = residuals.residual_shares(1e-3 * NOISE, T, SPEED)
    assert max(shares.values()) < 0.05


@pytest.mark.parametrize("r", [np.zeros(T.size), np.ones(3)], ids=["zero", "too short"])
def test_shares_of_nothing_are_zero(r):
    assert residuals.residual_shares(r, T[: r.size], SPEED[: r.size]) == {"offset": 0.0, "trend": 0.0, "speed": 0.0}


def test_disagreement_of_a_diverged_run_is_reported_not_raised(swing_series):
    (s,) = swing_series
    d = dg.disagreement(s, np.full(s.n, np.nan), 1e-4)
    assert d["rmse_deg"] == math.inf and "diverged" in d["description"]


# ---------------------------------------------------------------------------------------
# the screening grid


def test_end_stop_has_no_grid_on_a_run_that_does_not_move(still_series):
    assert dg.screen_grid(dg.Candidate("end_stop", "column_pivot"), still_series, 1e-3) == []


def test_a_candidate_without_grid_is_left_out_of_the_screening(still_series):
    # Exactly 10 samples of a platform that barely moves: end_stop has no grid point.
    # The screening ranks the others instead of failing (it raised KeyError once).
    cands = [dg.Candidate("end_stop", "column_pivot"), dg.Candidate("sensor_bias")]
    with Workflow(still_series, cands=cands) as wf:
        base = wf.fit_baseline()
        got = screen(cands, base, wf.series, wf.sim_short, wf.sigma, wf.steps)
    assert [sc.cand.name for sc in got] == ["sensor_bias"]


@pytest.mark.parametrize("spec", ["", "coulomb_friction@column_pivot:level=3e-4", "end_stop@column_pivot:lower=-0.45,upper=0.25",
                                  "actuator_lag:tau=0.004"])
@pytest.mark.parametrize("dt", [1e-3, 1e-4])
def test_a_rollout_split_into_chunks_is_the_one_call_to_the_bit(spec, dt, monkeypatch):
    """diagnose's rollouts in calls of a few steps (Python regains control between them,
    where a signal handler runs) against one call per batch: the same θ to the bit."""
    from platform_sim.diagnose import rollouts

    series = dg.prepare(data.read_dataset(DEMO))
    effects = [fx.parse_effect(spec)] if spec else []
    jobs = [dg.Job(effects, k, float(s.theta[0]) + d) for k, s in enumerate(series) for d in (0.0, 1e-3)]

    def thetas(work):
        monkeypatch.setattr(rollouts, "CHUNK_WORK", work)
        sim = dg.Simulator(series, nthread=2)
        try:
            return sim.true_theta(jobs, dt)
        finally:
            sim.close()

    # One batch per run length, of the 2 starts: CHUNK_WORK 5 makes calls of 2 steps.
    whole, chunked = thetas(10**9), thetas(5)
    assert all(np.array_equal(a, b) for a, b in zip(whole, chunked))
    assert all(np.all(np.isfinite(a)) for a in whole)


@pytest.mark.parametrize("nthread", [2, 3])
def test_rollouts_spread_over_threads_are_one_threads_to_the_bit(nthread):
    """One call with C-stepped and Python-stepped groups of several run lengths (the
    pieces spread over the threads, rollouts.schedule) against one thread: the same θ
    to the bit, and the same work counted."""
    series = dg.prepare(data.read_dataset(DEMO))
    sets = [[], [fx.parse_effect("coulomb_friction@column_pivot:level=3e-4")],
            [fx.parse_effect("stribeck_friction@shaft_pin:static=6e-4,kinetic=3e-4,speed=0.1")],
            [fx.parse_effect("load_friction@column_pivot:arm=0.001")]]
    jobs = [dg.Job(e, k, float(s.theta[0]) + d) for e in sets for k, s in enumerate(series) for d in (0.0, 1e-3, 2e-3)]

    def thetas(n):
        sim = dg.Simulator(series, nthread=n)
        try:
            return sim.true_theta(jobs, 1e-3), (sim.n_rollouts, sim.n_steps)
        finally:
            sim.close()

    (one, work1), (many, work) = thetas(1), thetas(nthread)
    assert all(np.array_equal(a, b) for a, b in zip(one, many))
    assert work == work1 and work1[0] == len(jobs)
    assert all(np.all(np.isfinite(a)) for a in one)


def test_an_error_in_one_thread_stops_the_others_before_the_call_returns(monkeypatch):
    """Thread 0 fails (as on an interrupt): the call raises only once the helper thread
    has stopped, so nothing steps on the simulator's data afterwards, and the simulator
    then gives what a fresh one gives."""
    import time

    from platform_sim.diagnose import rollouts

    series = dg.prepare(data.read_dataset(DEMO))
    jobs = [dg.Job([], k, float(s.theta[0]) + d) for k, s in enumerate(series) for d in np.linspace(0, 1e-2, 20)]
    piece, done = rollouts.Simulator._piece, []

    def failing(self, p, w, stop):
        if w == 0:
            time.sleep(0.02)  # the helper is under way
            raise RuntimeError("thread 0 failed")
        out = piece(self, p, w, stop)
        done.append(w)
        return out

    sim = dg.Simulator(series, nthread=2)
    try:
        monkeypatch.setattr(rollouts.Simulator, "_piece", failing)
        with pytest.raises(RuntimeError, match="thread 0 failed"):
            sim.true_theta(jobs, 1e-3)
        settled = len(done)
        time.sleep(0.3)
        assert len(done) == settled  # no helper piece finished after the call returned
        monkeypatch.setattr(rollouts.Simulator, "_piece", piece)
        again = sim.true_theta(jobs, 1e-3)
    finally:
        sim.close()
    fresh = dg.Simulator(series, nthread=1)
    try:
        assert all(np.array_equal(a, b) for a, b in zip(again, fresh.true_theta(jobs, 1e-3)))
    finally:
        fresh.close()


def test_sensor_chain_is_one():
    e = fx.make_effect("sensor_bias", offset=0.01)
    th = np.array([0.1, -0.2])
    np.testing.assert_array_equal(fx.measure(th, [e, fx.make_effect("payload", mass=0.01, x=0, y=0)]), th + 0.01)


def test_importing_diagnose_compiles_no_model():
    # Every `platform-sim --help` imports the diagnose command; it must not compile MuJoCo.
    code = (
        "import mujoco\n"
        "n = [0]\n"
        "def counted(f):\n"
        "    def g(*a, **k):\n"
        "        n[0] += 1\n"
        "        return f(*a, **k)\n"
        "    return g\n"
        "mujoco.MjSpec.compile = counted(mujoco.MjSpec.compile)\n"
        "for name in ('from_xml_string', 'from_xml_path', 'from_binary_path'):\n"
        "    setattr(mujoco.MjModel, name, staticmethod(counted(getattr(mujoco.MjModel, name))))\n"
        "import platform_sim.diagnose, platform_sim.commands.diagnose\n"
        "print(n[0])\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "0"


def _awkward(e_name: str, where: str | None) -> fx.Effect:
    """The effect at values no 6-digit rounding keeps: fractions 0.1234567891, 0.37...,
    0.62... of the parameters' plausible ranges, or the same downwards from 0.8765432109."""
    infos = fx.param_infos(e_name, where)
    for first, step in ((0.1234567891, 0.25), (0.8765432109, -0.25)):  # one suits a pair that must be ordered
        values = {p.name: p.plausible[0] + (first + step * i) * (p.plausible[1] - p.plausible[0])
                  for i, p in enumerate(infos)}
        try:
            return fx.make_effect(e_name, where, **values)
        except InputError:
            continue
    raise AssertionError(f"no awkward values for {e_name}@{where}")


@pytest.mark.parametrize("e_name, where", [c for c in fx.candidates() if not fx.REGISTRY[c[0]].is_sensor],
                         ids=lambda c: str(c))
def test_updated_xml_keeps_every_number_of_the_model(e_name, where):
    """platform_updated.xml, reloaded, compiles to the very model its spec does, for each
    mechanism effect of the registry. Written at 6 digits, a Stribeck law's custom numeric
    made the replay miss REPLAY_TOL by 1e-8 rad, and the keyframes closed the loop to
    1e-6 m; a custom text with a quote in it (a spring's) made the file unreadable."""
    import mujoco

    from platform_sim.diagnose.rollouts import build_spec
    from platform_sim.diagnose.updated_model import full_precision_xml

    spec = build_spec(PAPER, [_awkward(e_name, where)])
    xml = full_precision_xml(spec)
    direct, reloaded = spec.compile(), mujoco.MjModel.from_xml_string(xml)
    fields = [f for f in dir(direct) if not f.startswith("_") and isinstance(getattr(direct, f), np.ndarray)
              and getattr(direct, f).dtype == np.float64]
    assert "numeric_data" in fields and "dof_frictionloss" in fields
    # 1e-12: a unit quaternion renormalized on compile moves by 1e-16; six digits move 1e-7.
    differ = [f for f in fields if not np.allclose(getattr(direct, f), getattr(reloaded, f), rtol=1e-12, atol=1e-15)]
    assert differ == []
    assert direct.ntext == reloaded.ntext and direct.text_data == reloaded.text_data
