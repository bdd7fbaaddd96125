"""The least-squares problem: residuals of a set of effects over all runs, and its score.

Residuals are r = (θ_model − θ_measured) / σ̂ over all n samples but the wild ones set
aside (:mod:`.outliers`). With k fitted numbers (the effects' parameters, one θ0 per run
and one θ̇0 per run that starts moving, :mod:`.start`), ``BIC = n ln(RSS / n) + k ln n``,
RSS = Σ r² (Gaussian errors of unknown variance; the σ̂ scaling cancels in every ΔBIC).
A run from rest is simulated from θ̇0 = 0 exactly; it has no θ̇0 among the k.
"""

from __future__ import annotations

import math
from typing import Mapping, NamedTuple, Sequence

import numpy as np

from .. import effects as fx
from .candidates import Candidate
from .codecs import codec
from .rollouts import Job, Simulator, measured

THETA0_UNIT = 1e-3
"""Scale of the fitted initial angles in the optimizer [rad]."""
THETA0_RANGE = 0.1
"""θ0 is fitted within ± this of the first measured sample [rad] (±5.7°)."""
THETA_DOT0_UNIT = 1e-2
"""Scale of the fitted initial rates in the optimizer [rad/s]."""
THETA_DOT0_RANGE = 10.0
"""θ̇0 is fitted within ± this many standard errors of its estimate from the first
samples (:class:`~platform_sim.diagnose.start.StartSpeed`): room for any estimate
within reason, but none for a model that lacks the effect behind the data to trade the
run's start for it (unbounded, the baseline of a fall cut at 21 °/s, without its
friction, started it 3.7° away and moving the other way at 26 °/s)."""
DIVERGED_PENALTY = 1.0
"""θ error [rad] put on samples of a run that diverged, so the optimizer backs off."""


class Point(NamedTuple):
    """One point of the problem in natural terms."""

    effects: list[fx.Effect]
    theta0: list[float]
    """Per run [rad]."""
    theta_dot0: list[float]
    """Per run [rad/s] (0 for a run from rest)."""


def residual(pred: np.ndarray, theta: np.ndarray, sigma: float) -> np.ndarray:
    """(pred − θ)/σ, with ``DIVERGED_PENALTY``/σ where the prediction is not finite."""
    r = (pred - theta) / sigma
    bad = ~np.isfinite(r)
    return np.where(bad, DIVERGED_PENALTY / sigma, r) if np.any(bad) else r


def bic(rss: float, n: int, k: int) -> float:
    """BIC of a Gaussian least-squares fit with unknown variance: n ln(RSS/n) + k ln n."""
    return n * math.log(max(rss, 1e-300) / n) + k * math.log(n)


class Problem:
    """Least-squares residuals of a set of effects over all runs.

    The optimizer's vector z is the effects' coordinates (see
    :class:`~platform_sim.diagnose.codecs.Codec`), then each run's θ0 as an offset from
    its first sample, in units of ``THETA0_UNIT``, then the θ̇0 of each run that starts
    moving as an offset from its estimate, in units of ``THETA_DOT0_UNIT``.

    Args:
        sim: the batched simulator.
        cands: the effects in the model, in order.
        sigma: the noise estimate [rad] the residuals are divided by.
        dt: simulation timestep [s].
    """

    def __init__(self, sim: Simulator, cands: Sequence[Candidate], sigma: float, dt: float):
        self.sim = sim
        self.series = sim.series
        self.cands = list(cands)
        self.sigma = float(sigma)
        self.dt = float(dt)
        self.codecs = [codec(c, self.series, self.dt) for c in self.cands]
        self.n_effect = sum(cd.size for cd in self.codecs)
        self.moving = [k for k, s in enumerate(self.series) if s.theta_dot0_guess is not None]
        self.k = self.n_effect + len(self.series) + len(self.moving)
        self.n = sum(s.n_kept for s in self.series)
        self.keep = [s.keep for s in self.series]
        self.labels = ([lab for cd in self.codecs for lab in cd.labels] + [f"theta0[{s.name}]" for s in self.series]
                       + [f"theta_dot0[{self.series[k].name}]" for k in self.moving])

    def bounds_z(self) -> tuple[np.ndarray, np.ndarray]:
        """(lower, upper) bounds of z, each of shape (k,)."""
        los, his = [], []
        for cd in self.codecs:
            lo, hi = cd.z_bounds()
            los.append(lo)
            his.append(hi)
        r = THETA0_RANGE / THETA0_UNIT
        los.append(np.full(len(self.series), -r))
        his.append(np.full(len(self.series), r))
        r = np.array([THETA_DOT0_RANGE * self.series[k].start.stderr / THETA_DOT0_UNIT for k in self.moving])
        los.append(-r)
        his.append(r)
        return np.concatenate(los), np.concatenate(his)

    def to_z(self, values: Sequence[Mapping[str, float]], theta0: Sequence[float],
             theta_dot0: Sequence[float] | None = None) -> np.ndarray:
        """The effects' values, the runs' θ0 [rad] and θ̇0 [rad/s] (None: each moving
        run's estimate; runs from rest are ignored) as z, shape (k,), within bounds."""
        parts = [cd.encode(v) for cd, v in zip(self.codecs, values)]
        parts.append(np.array([(th - s.theta[0]) / THETA0_UNIT for th, s in zip(theta0, self.series)]))
        guess = [self.series[k].theta_dot0_guess for k in self.moving]
        start = guess if theta_dot0 is None else [theta_dot0[k] for k in self.moving]
        parts.append((np.array(start, dtype=float) - np.array(guess, dtype=float)) / THETA_DOT0_UNIT)
        lo, hi = self.bounds_z()
        return np.clip(np.concatenate(parts), lo, hi)

    def values(self, z: np.ndarray) -> list[dict[str, float]]:
        out, i = [], 0
        for cd in self.codecs:
            out.append(cd.decode(z[i:i + cd.size]))
            i += cd.size
        return out

    def theta0(self, z: np.ndarray) -> list[float]:
        tail = z[self.n_effect:self.n_effect + len(self.series)]
        return [float(s.theta[0] + x * THETA0_UNIT) for s, x in zip(self.series, tail)]

    def theta_dot0(self, z: np.ndarray) -> list[float]:
        """θ̇0 per run [rad/s]: fitted for the moving runs, 0 for the others."""
        out = [0.0] * len(self.series)
        for k, x in zip(self.moving, z[self.n_effect + len(self.series):]):
            out[k] = float(self.series[k].theta_dot0_guess + x * THETA_DOT0_UNIT)
        return out

    def unpack(self, z: np.ndarray) -> Point:
        effs = [fx.make_effect(c.name, c.where, **v) for c, v in zip(self.cands, self.values(z))]
        return Point(effs, self.theta0(z), self.theta_dot0(z))

    def natural(self, z: np.ndarray) -> np.ndarray:
        """The effects' parameter values, θ0 and the moving runs' θ̇0 as one vector
        (registry units, rad, rad/s)."""
        vals = [v[n] for cd, v in zip(self.codecs, self.values(z)) for n in cd.names]
        dot0 = self.theta_dot0(z)
        return np.array(vals + self.theta0(z) + [dot0[k] for k in self.moving])

    def jobs(self, z: np.ndarray) -> tuple[list[Job], list[fx.Effect]]:
        """The rollouts of one point z, shape (k,): one :class:`Job` per run, and its effects."""
        effs, th0, dot0 = self.unpack(z)
        return [Job(effs, k, th0[k], dot0[k]) for k in range(len(self.series))], effs

    def predict(self, Z: np.ndarray) -> list[list[np.ndarray]]:
        """Measured-θ predictions [rad] per column of Z (shape (k,) or (k, K)), per run."""
        return predict_many([(self, Z)])[0]

    def residual_blocks(self, Z: np.ndarray) -> list[np.ndarray]:
        """Per run, (θ_pred − θ_meas)/σ̂ on the samples kept, shape (n_k, K) (or (n_k,)
        for a vector Z), n_k the run's samples less its outliers."""
        Z = np.asarray(Z, dtype=float)
        return self.blocks_of(self.predict(Z), Z.ndim > 1)

    def blocks_of(self, preds: list[list[np.ndarray]], matrix: bool = True) -> list[np.ndarray]:
        """:meth:`residual_blocks` from the predictions of :meth:`predict`."""
        blocks = []
        for k, s in enumerate(self.series):
            keep = self.keep[k]
            cols = [residual(pc[k][keep], s.theta[keep], self.sigma) for pc in preds]
            blocks.append(np.stack(cols, axis=1) if matrix else cols[0])
        return blocks

    def residuals(self, Z: np.ndarray) -> np.ndarray:
        """All runs' residuals stacked, shape (n,) or (n, K): what the optimizer sees."""
        return np.concatenate(self.residual_blocks(Z))

    def rss(self, z: np.ndarray) -> float:
        r = self.residuals(np.asarray(z, dtype=float))
        return float(r @ r)


def predict_many(items: Sequence[tuple[Problem, np.ndarray]]) -> list[list[list[np.ndarray]]]:
    """:meth:`Problem.predict` of several problems on one simulator and timestep, their
    rollouts in one batched call: per item, per column of its Z, per run [rad]."""
    if not items:
        return []
    sim, dt = items[0][0].sim, items[0][0].dt
    jobs, packs, counts = [], [], []
    for pb, Z in items:
        assert pb.sim is sim and pb.dt == dt, "one simulator and timestep per batch"
        cols = np.asarray(Z, dtype=float).reshape(pb.k, -1)
        counts.append(cols.shape[1])
        for c in range(cols.shape[1]):
            js, effs = pb.jobs(cols[:, c])
            jobs += js
            packs.append(effs)
    thetas = sim.true_theta(jobs, dt)
    nrun = len(sim.series)
    out, i = [], 0
    for count in counts:
        per = []
        for _ in range(count):
            per.append([measured(thetas[i * nrun + k], sim.series[k], packs[i]) for k in range(nrun)])
            i += 1
        out.append(per)
    return out
