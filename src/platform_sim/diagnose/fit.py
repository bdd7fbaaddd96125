"""Fits and their intervals: bounded Levenberg-Marquardt (``mujoco.minimize.least_squares``,
public API) on a :class:`~platform_sim.diagnose.problem.Problem`, with standard errors
from the Jacobian at the optimum.

Intervals. With J the Jacobian of the residuals (in units of σ̂) at the optimum, in the
optimizer's coordinates z, and s² = RSS / (n − k) (the residual variance, so the
intervals do not rest on σ̂ being right), the covariance of z is s² (JᵀJ)⁻¹. It is formed
from the eigen-decomposition JᵀJ = V Λ Vᵀ: eigenvalues below ``NULL_EIGENVALUE`` times the
largest span directions the data do not determine; a coordinate with a component of at
least ``NULL_COMPONENT`` in such a direction is undetermined (its standard error is
None), and the covariance is the pseudo-inverse s² V Λ⁺ Vᵀ. It is carried from z to the
registry's units by the delta method, D Σ_z Dᵀ with D = ∂(values, θ0)/∂z from the codecs
(by finite differences), and a parameter is undetermined when it depends on an
undetermined coordinate. The 95 % half-width is the Student-t quantile t(0.975, n − k)
times the standard error.
"""

from __future__ import annotations

import io
import math
from dataclasses import dataclass, field
from typing import Callable, NamedTuple

import numpy as np
import scipy.special
from mujoco import minimize

from .. import effects as fx
from .candidates import Candidate
from .problem import Problem, bic
from .rollouts import Simulator

FD_EPS = 1e-6
"""Finite-difference step in the optimizer's scaled coordinates (value / scale)."""
XTOL = 1e-6
"""The optimizer stops when a step is below this relative to the scaled solution."""
FTOL = 1e-3
"""The optimizer stops once an iteration lowers ½ Σ r² by less than this: BIC, n ln(RSS/n),
then moves by less than 2 FTOL · n/RSS ≤ about 0.002 (RSS ≳ n), and each fitted number by
a few hundredths of its standard error, while the iterations that would follow (each a
finite-difference Jacobian, the cost of a fit) change nothing that any test or verdict
reads. ``mujoco.minimize.least_squares`` has no such tolerance (only xtol and gtol):
:func:`fit` stops it from its public ``iter_callback``, the one workaround."""
MU_FACTOR = 10**0.5
"""Levenberg-Marquardt regularizer growth per rejected step (mujoco.minimize's default,
10^0.1, spends dozens of rollouts climbing out of a bad Gauss-Newton step)."""
NULL_EIGENVALUE = 1e-15
"""Eigenvalues of JᵀJ below this times the largest are null directions."""
NULL_COMPONENT = 1e-8
"""A coordinate with a component of at least this in a null direction is undetermined."""


@dataclass
class Fit:
    """A least-squares fit of a set of effects (and the runs' initial states) to all runs.

    Attributes:
        cands: the effects fitted, in order.
        effects: the fitted effects.
        theta0: fitted initial angle per run [rad].
        rss: Σ r² with r = (θ_model − θ_measured)/σ̂.
        n, k: samples and fitted numbers.
        bic: n ln(RSS/n) + k ln n.
        dt: the timestep it was fitted on [s].
        stderr: per effect, parameter → standard error in the parameter's unit (None
            where the data do not determine it).
        ci95: per effect, parameter → half-width of the 95 % interval (None likewise).
        theta0_stderr: per run [rad].
        theta_dot0: initial rate per run [rad/s]: fitted for a run that starts moving,
            0 exactly for a run from rest.
        theta_dot0_stderr: per run [rad/s] (None for a run from rest).
        converged: the optimizer stopped before its iteration cap (read from its trace).
        nfev: trajectories' parameter sets evaluated.
        iterations: optimizer iterations made.
        z: the solution in the optimizer's coordinates.
    """

    cands: list[Candidate]
    effects: list[fx.Effect]
    theta0: list[float]
    rss: float
    n: int
    k: int
    bic: float
    dt: float
    stderr: list[dict] = field(default_factory=list)
    ci95: list[dict] = field(default_factory=list)
    theta0_stderr: list = field(default_factory=list)
    converged: bool = False
    nfev: int = 0
    iterations: int = 0
    z: np.ndarray | None = None
    theta_dot0: list = field(default_factory=list)
    theta_dot0_stderr: list = field(default_factory=list)
    cut: bool = False
    """Stopped by its ``stop`` test (the time budget) before it converged."""
    scored_only: bool = False
    """Its values were fitted elsewhere (other runs) and only scored here (:func:`evaluate`)."""

    @property
    def rmse(self) -> float:
        """RMS residual in units of σ̂."""
        return math.sqrt(self.rss / self.n)

    def label(self) -> str:
        return " + ".join(str(c) for c in self.cands) or "baseline"

    def values(self) -> list[dict[str, float]]:
        return [dict(e.values) for e in self.effects]


def reached_cap(trace: list, x: np.ndarray, max_iters: int, xtol: float) -> bool:
    """Whether ``minimize.least_squares`` stopped on its iteration cap, from its trace.

    The trace holds one entry per iteration it completed, then one for the end point.
    Every other stop (step below xtol, gradient below gtol, no reduction, failed
    factorization) ends the loop early, with fewer than ``max_iters`` + 1 entries,
    except a step-size stop in the very last iteration, told apart by its step.
    """
    if len(trace) < max_iters + 1:
        return False
    x_last = np.ravel(trace[-2].candidate)
    step = np.linalg.norm(np.ravel(x) - x_last)
    return not step < xtol * (xtol + np.linalg.norm(x_last))


class Covariance(NamedTuple):
    """s² (JᵀJ)⁻¹ in the optimizer's coordinates (see the module docstring)."""

    cov: np.ndarray
    """Shape (k, k)."""
    determined: np.ndarray
    """Shape (k,), bool."""


def covariance(J: np.ndarray, r: np.ndarray) -> Covariance | None:
    """The covariance of the fitted coordinates from the Jacobian J, shape (n, k), and
    the residuals r, shape (n,), at the optimum; None where it cannot be formed (no
    degree of freedom left, or a Jacobian that is zero or not finite)."""
    n, k = J.shape
    if n <= k or not np.all(np.isfinite(J)):
        return None
    s2 = float(r @ r) / (n - k)
    lam, V = np.linalg.eigh(J.T @ J)
    if not lam[-1] > 0:
        return None
    null = lam < NULL_EIGENVALUE * lam[-1]
    determined = ~np.any((np.abs(V) >= NULL_COMPONENT) & null[None, :], axis=1)
    keep = ~null
    cov = s2 * (V[:, keep] / lam[keep]) @ V[:, keep].T
    return Covariance(cov, determined)


def _intervals(f: Fit, problem: Problem, r: np.ndarray, J: np.ndarray) -> None:
    """Sets f's standard errors and 95 % half-widths (see the module docstring)."""
    f.stderr = [dict.fromkeys(cd.names) for cd in problem.codecs]
    f.ci95 = [dict.fromkeys(cd.names) for cd in problem.codecs]
    f.theta0_stderr = [None] * len(problem.series)
    f.theta_dot0_stderr = [None] * len(problem.series)
    cz = covariance(J, r)
    if cz is None:
        return
    z = f.z
    base = problem.natural(z)
    D = np.zeros((len(base), len(z)))
    _, hi = problem.bounds_z()
    for j in range(len(z)):
        h = 1e-6 * max(1.0, abs(z[j]))
        zj = z.copy()
        zj[j] = z[j] + h if z[j] + h <= hi[j] else z[j] - h
        D[:, j] = (problem.natural(zj) - base) / (zj[j] - z[j])
    cov = D @ cz.cov @ D.T
    t_q = float(scipy.special.stdtrit(max(problem.n - problem.k, 1), 0.975))
    i = 0
    for e, cd in enumerate(problem.codecs):
        for name in cd.names:
            dep = np.abs(D[i]) > 1e-12
            var = cov[i, i]
            if np.isfinite(var) and var >= 0 and not np.any(dep & ~cz.determined):
                se = math.sqrt(var)
                f.stderr[e][name], f.ci95[e][name] = se, t_q * se
            i += 1
    for k in range(len(problem.series)):
        var = cov[i, i]
        if np.isfinite(var) and var >= 0 and cz.determined[i]:
            f.theta0_stderr[k] = math.sqrt(var)
        i += 1
    for k in problem.moving:
        var = cov[i, i]
        if np.isfinite(var) and var >= 0 and cz.determined[i]:
            f.theta_dot0_stderr[k] = math.sqrt(var)
        i += 1


class _Stop(Exception):
    """Raised from the optimizer's ``iter_callback`` to stop it: flat (see ``FTOL``), or
    told to stop (``cut``)."""

    def __init__(self, trace: list, cut: bool):
        super().__init__("cut" if cut else "flat")
        self.trace, self.cut = trace, cut


def fit(problem: Problem, z0: np.ndarray, *, max_iters: int = 40,
        stop: Callable[[], bool] | None = None) -> Fit:
    """Bounded Levenberg-Marquardt from z0 (``mujoco.minimize.least_squares``).

    Its finite-difference Jacobian asks for all perturbed points in one call, so that one
    :meth:`Problem.residuals` call rolls them all out together. The optimizer logs each
    iterate with its residual and Jacobian (full verbosity, printed nowhere); the fit
    ends at the iterate where an iteration gains less than ``FTOL``, or at the
    optimizer's own end point, and the intervals come from the Jacobian logged there.

    Args:
        problem: what to fit.
        z0: start, shape (k,).
        max_iters: optimizer iterations.
        stop: asked after each iteration; True ends the fit there, not converged and
            ``cut`` (the time budget's test; None: never asked).

    Returns:
        The :class:`Fit`, with standard errors from the Jacobian at the optimum.
    """
    lo, hi = problem.bounds_z()
    z0 = np.clip(np.asarray(z0, dtype=float), lo, hi)
    nfev = [0]

    def residual(x):
        nfev[0] += 1 if np.ndim(x) == 1 else np.shape(x)[1]
        return problem.residuals(x)

    def after_iteration(trace: list) -> None:
        last = trace[-1]
        # The end point's entry has no step (and is past the loop): only iterations stop.
        if last.step is not None and last.reduction < FTOL:
            raise _Stop(trace, cut=False)
        if stop is not None and stop():
            raise _Stop(trace, cut=True)

    cut = False
    try:
        x, trace = minimize.least_squares(
            z0, residual, bounds=(lo, hi), eps=FD_EPS, xtol=XTOL, x_scale="jac", mu_factor=MU_FACTOR,
            max_iter=max_iters, verbose=minimize.Verbosity.FULLITER, output=io.StringIO(),
            iter_callback=after_iteration,
        )
        converged = not reached_cap(trace, x, max_iters, XTOL)
    except _Stop as ended:
        trace, cut = ended.trace, ended.cut
        converged = not cut
    end = trace[-1]  # the iterate kept, with its residual and Jacobian
    z = np.ravel(end.candidate).copy()  # inside the bounds: the optimizer's box QP keeps it there
    r = np.ravel(end.residual)
    rss = float(r @ r)
    effs, th0, dot0 = problem.unpack(z)
    f = Fit(problem.cands, effs, th0, rss, problem.n, problem.k, bic(rss, problem.n, problem.k), problem.dt,
            nfev=nfev[0], z=z, theta_dot0=dot0, iterations=sum(e.step is not None for e in trace))
    f.converged, f.cut = converged, cut
    _intervals(f, problem, r, end.jacobian)
    return f


def evaluate(f: Fit, sim: Simulator, sigma: float) -> Fit:
    """f's parameters scored on another simulator's runs (no fitting)."""
    pb = Problem(sim, f.cands, sigma, f.dt)
    z = pb.to_z(f.values(), f.theta0, f.theta_dot0 or None)
    rss = pb.rss(z)
    return Fit(f.cands, f.effects, f.theta0, rss, pb.n, pb.k, bic(rss, pb.n, pb.k), f.dt, z=z,
               theta_dot0=list(f.theta_dot0), scored_only=True)
