"""The motion models' features as a quadratic in the blend rates, and the motion solve on it.

A blend's arm swing is not the blend of its models' (Eq. 16 is linear): the measured equal
mixes of two models bend the surface, which is fitted by Gauss–Newton steps of Eq. 17 over each
choice of one end per opposite pair of models, then Eq. 17–18 are solved on its tangent.
"""
from __future__ import annotations

import functools
import itertools
import time

import numpy as np

from ..defaults import MOTION_MODELS
from ._solver import BlendResult, _clean_rates, _feature_scales, _measured_values, _tunable, solve_blend_rates
from ._tables import MOTION_FEATURES, OPPOSITE_MOTION_MODELS


# Candidate blends whose residuals differ by less than this (standardized) fit alike.
_CANDIDATE_TIE = 1e-4


class _MotionSurface:
    """The motion models' features as a quadratic function of the blend rates.

    Eq. 16 takes a blend's features as linear in the rates, ``V α``.  The quadratic on the
    simplex through the models and their measured equal mixes is::

        F(α) = V α − ½ αᵀ E α,       E_ij = 2 (v_i + v_j) − 4 v_ij

    per feature, ``v_ij`` the measured equal mix of models ``i`` and ``j`` (a mix of rates
    ``w, 1 − w``: ``E_ij = (w v_i + (1 − w) v_j − v_ij) / (w (1 − w))``; two mixes of one pair
    are averaged): ``E_ij`` is how far the mix falls short of linear mixing, times 4, and
    ``E = 0`` (a pair not measured) is Eq. 16.  Linearized at ``α₀`` (with ``Σα = 1``) it is
    Eq. 16 again, with the tangent columns ``m_i = v_i − (E α₀)_i + ½ α₀ᵀ E α₀``, on which
    Eq. 17–18 are solved.

    Parameters
    ----------
    rows : list of (dict, dict)
        ``(features of MOTION_FEATURES, {model: rate})``: first each of the models ``names``
        with ``{model: 1.0}``, then the mixes of two.
    names : sequence of str, optional
        The models, in the order of the rows (default the 7 ``MOTION_MODELS``).
    """

    def __init__(self, rows, names=MOTION_MODELS):
        self.names = tuple(names)
        index = {name: i for i, name in enumerate(self.names)}
        self.values = np.array([[rows[index[name]][0][f] for name in self.names] for f in MOTION_FEATURES])
        n = len(self.names)
        sums = np.zeros((len(MOTION_FEATURES), n, n))
        counts = np.zeros((n, n))
        for values, rates in rows[n:]:
            (a, w), (b, _) = ((index[m], r) for m, r in rates.items())
            mix = np.array([values[f] for f in MOTION_FEATURES])
            excess = (w * self.values[:, a] + (1 - w) * self.values[:, b] - mix) / (w * (1 - w))
            sums[:, a, b] += excess
            sums[:, b, a] += excess
            counts[a, b] += 1
            counts[b, a] += 1
        self.excess = np.divide(sums, counts, out=np.zeros_like(sums), where=counts > 0)  # (m, n, n)

    def features(self, alpha: np.ndarray) -> np.ndarray:
        """``F(α)``, shape ``(m,)``, for rates ``alpha`` of shape ``(n,)`` summing to 1."""
        return self.values @ alpha - 0.5 * np.einsum("fij,i,j->f", self.excess, alpha, alpha)

    def tangent(self, alpha: np.ndarray) -> np.ndarray:
        """The tangent columns at ``alpha``, shape ``(m, n)``: ``tangent(α₀) @ α₀ == features(α₀)``."""
        bent = np.einsum("fij,j->fi", self.excess, alpha)                        # (m, n)
        return self.values - bent + 0.5 * (bent @ alpha)[:, None]

    def misfit(self, alpha: np.ndarray, target: np.ndarray, weights: np.ndarray) -> float:
        """``‖(F(α) − v) w‖`` over the features with a weight (1 / scale; 0: not measured)."""
        error = (self.features(alpha) - target) * weights
        return float(np.linalg.norm(error[weights > 0]))

    @property
    def curved(self) -> bool:
        return bool(np.any(self.excess))


SURFACE_MAX_STEPS = 30       # Gauss-Newton steps per candidate (2–6 usually reach the tolerance)
SURFACE_RATE_TOL = 1e-7      # largest change of a rate that counts as converged


def _simplex_least_squares(matrix: np.ndarray, target: np.ndarray) -> np.ndarray:
    """``argmin ‖A α − b‖`` subject to ``Σα = 1, α ≥ 0`` (Eq. 17) for a handful of models, exactly.

    The optimum is the equality-constrained least-squares solution on its own support, so
    every support is tried (2ⁿ − 1 of them; n = 4 in the motion solve's candidates) and the
    best one with all rates ≥ 0 is kept; a single model is always such a one.  A few hundred
    microseconds, where one cvxpy solve costs milliseconds of set-up.
    """
    n = matrix.shape[1]
    gram, projection = matrix.T @ matrix, matrix.T @ target
    best, best_error = None, np.inf
    for support in _supports(n):
        size = len(support)
        # KKT of min xᵀGx − 2cᵀx subject to Σx = 1 on the support.
        system = np.ones((size + 1, size + 1))
        system[:size, :size] = 2.0 * gram[np.ix_(support, support)]
        system[size, size] = 0.0
        rhs = np.append(2.0 * projection[support], 1.0)
        try:
            solution = np.linalg.solve(system, rhs)[:size]
        except np.linalg.LinAlgError:   # a degenerate support: a smaller one reaches its optimum
            continue
        if np.any(solution < -1e-12):
            continue
        solution = np.clip(solution, 0.0, None)
        error = float(solution @ gram[np.ix_(support, support)] @ solution - 2.0 * projection[support] @ solution)
        if error < best_error - 1e-15:
            best_error = error
            best = np.zeros(n)
            best[support] = solution
    return best


@functools.lru_cache(maxsize=None)
def _supports(n: int) -> tuple[list[int], ...]:
    """Every non-empty subset of ``range(n)``, smallest first."""
    return tuple(list(c) for size in range(1, n + 1) for c in itertools.combinations(range(n), size))


def _surface_fit(surface: _MotionSurface, allowed: list[int], target: np.ndarray, weights: np.ndarray):
    """Least squares on the quadratic surface by Gauss–Newton: ``(rates (7,), error, steps)``.

    ``target`` and ``weights`` (1 / scale, 0 for a feature not measured) per feature of
    ``MOTION_FEATURES``.  From Eq. 17's solution on the plain model rows, each step solves
    Eq. 17 on the tangent columns at the current rates (whose fixed points are the
    stationary points of the surface's squared error) and keeps the new rates when they fit
    the surface better (else half the step, up to 4 times), until no rate moves by more
    than ``SURFACE_RATE_TOL``.
    """
    rows = weights > 0
    b = (target * weights)[rows]

    def full(part):
        alpha = np.zeros(len(surface.names))
        alpha[allowed] = part
        return alpha

    def error_of(part):
        return surface.misfit(full(part), target, weights)

    def step_to(matrix):
        return _simplex_least_squares((matrix[:, allowed] * weights[:, None])[rows], b)

    alpha = step_to(surface.values)
    error = error_of(alpha)
    steps = 0
    while surface.curved and steps < SURFACE_MAX_STEPS:
        steps += 1
        step = step_to(surface.tangent(full(alpha))) - alpha
        for _ in range(4):
            if error_of(alpha + step) <= error + 1e-12:
                break
            step = 0.5 * step
        else:
            break
        alpha, error = alpha + step, error_of(alpha + step)
        if np.max(np.abs(step)) <= SURFACE_RATE_TOL:
            break
    return full(alpha), error, steps


def _one_end_each(surface: _MotionSurface, measured: dict, *, scales, source: str) -> BlendResult:
    """The motion solve over the models that use one end of each opposite pair of models.

    In the linear model of Eq. 16 a large and a small arm swing mixed read like the average
    one, but in the built character their arm-swing angles blend, and the swept area does not
    follow the angle linearly.  So the solve is run for each choice of one end per
    pair of :data:`OPPOSITE_MOTION_MODELS` (8 candidates of 4 models), all standardized alike
    (the whole table's spread, mixes included), on the quadratic surface
    (:func:`_surface_fit`), and the candidate that fits best is taken; among those that fit
    alike, the one whose models lie nearest the measurement (the weights of Eq. 18).  The
    result is Eq. 17–18 (:func:`solve_blend_rates`) on the candidate's models, linearized at
    its rates; its warnings speak of those models' range.
    """
    started = time.perf_counter()
    # The whole table's standardization, for every candidate (a candidate's own spread would
    # make their residuals incomparable).  Nothing measured: the first solve says so.
    values = _measured_values(measured, MOTION_FEATURES, source="measured features")
    used = [f for f in MOTION_FEATURES if values[f] is not None]
    used_rows = [MOTION_FEATURES.index(f) for f in used]
    # Every pair's equal mix on the surface, (m, n, n): the measured mixes, the others linear.
    mixes = 0.5 * (surface.values[:, :, None] + surface.values[:, None, :]) - 0.25 * surface.excess
    everything = np.concatenate([surface.values, mixes.reshape(len(MOTION_FEATURES), -1)], axis=1)
    common = dict(zip(used, _feature_scales(everything[used_rows], np.array([values[f] for f in used]), used,
                                            scales)))
    target = np.array([values[f] if values[f] is not None else 0.0 for f in MOTION_FEATURES])
    weights = np.array([1.0 / common[f] if f in common else 0.0 for f in MOTION_FEATURES])
    # Eq. 18's weights: each model's standardized distance from the measurement.
    distances = np.linalg.norm(((surface.values - target[:, None]) * weights[:, None]), axis=0)
    best = None
    # Only pairs whose both ends are blended (a motion library solved alone has none: one candidate).
    pairs = [pair for pair in OPPOSITE_MOTION_MODELS if all(model in surface.names for model in pair)]
    for ends in itertools.product(*pairs) if used else ():
        banned = {model for pair in pairs for model in pair} - set(ends)
        allowed = [i for i, name in enumerate(surface.names) if name not in banned]
        alpha, error, steps = _surface_fit(surface, allowed, target, weights)
        key = (error, float(distances @ alpha))
        if best is None or key[0] < best[0][0] - _CANDIDATE_TIE or (
                key[0] <= best[0][0] + _CANDIDATE_TIE and key[1] < best[0][1]):
            best = (key, allowed, alpha, steps)
    allowed, alpha, steps = best[1:] if best is not None else (list(range(len(surface.names))), None, 0)
    names = [surface.names[i] for i in allowed]
    columns = surface.values if alpha is None else surface.tangent(alpha)
    result = solve_blend_rates((names, columns[:, allowed]), values, feature_names=MOTION_FEATURES,
                               scales=common, source=source)
    if alpha is not None and surface.curved:
        # Eq. 17-18 on the tangent: the same rates unless the fit is degenerate, where Eq. 18
        # picks the nearest models; keep them if they fit the surface as well.
        tied = np.zeros(len(surface.names))
        tied[allowed] = [result.rates[name] for name in names]
        reached = surface.misfit(alpha, target, weights)
        if surface.misfit(tied, target, weights) > reached + _tunable("LP_RESIDUAL_SLACK") * max(1.0, reached):
            tied = alpha
        reconstructed = surface.features(tied)
        result.rates = {name: float(a) for name, a in zip(names, _clean_rates(tied[allowed]))}
        for j, f in enumerate(MOTION_FEATURES):
            if f in result.reconstructed:
                result.reconstructed[f] = float(reconstructed[j])
                result.residual_per_feature[f] = float(reconstructed[j] - result.measured[f])
        result.residual = surface.misfit(tied, target, weights)
    result.rates = {name: result.rates.get(name, 0.0) for name in surface.names}
    result.solver.update(gauss_newton_steps=steps, solve_time_s=time.perf_counter() - started)
    return result
