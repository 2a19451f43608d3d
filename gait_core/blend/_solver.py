"""Eq. 16–18 for any table of models: the convex QP (cvxpy) and the LP tie-break (HiGHS).

:func:`solve_blend_rates` standardizes each feature by the models' spread, solves Eq. 17 for
the rates that best reproduce the measurement and, among the optimal ones, takes the rates that
use the models nearest the measurement (Eq. 18).  The compiled QP is cached per problem size.
The method and its numerical choices: ``docs/method_notes.md`` (*gait_core.blend*).

``QP_SOLVERS``, ``LP_BAND`` and ``LP_RESIDUAL_SLACK`` are read from :mod:`gait_core.blend` at
each solve, so setting them there takes effect.
"""
from __future__ import annotations

import sys
import threading
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..errors import FeaturesFileError
from ._checks import _finite_number


# Used only when the standard models do not vary in a feature (docs/method_notes.md).
# Rough person-to-person spreads, in each feature's own unit.
TYPICAL_SCALES = {
    "height_m": 0.10, "width_m": 0.05, "thickness_m": 0.05,
    "step_length_m": 0.10, "step_length_per_height": 0.05,
    "arm_swing": 100.0,                                       # GSV pixels (area)
    "stoop_back_slope_deg": 5.0, "stoop_back_curvature": 0.05,  # degrees, radians
    "cadence_steps_per_min": 10.0,
}


# Solvers tried in order for Eq. 17.
QP_SOLVERS = ("CLARABEL", "OSQP")
# Gap tolerance tight because the measurement is often reachable (optimum ‖r‖ = 0, see
# _CompiledQP); tol_feas 1e-10 is beyond what Clarabel's regularized 64-bit steps reach on the
# degenerate motion table (status AlmostSolved), and Σα = 1 is re-imposed in clean-up anyway.
_SOLVER_OPTIONS = {
    "CLARABEL": {"tol_gap_abs": 1e-10, "tol_gap_rel": 1e-10, "tol_feas": 1e-8, "max_iter": 200},
    "OSQP": {"eps_abs": 1e-10, "eps_rel": 1e-10, "max_iter": 200000, "polishing": True},
}
LP_BAND = 1e-6              # tolerance of V α = v* in Eq. 18, standardized units
LP_RESIDUAL_SLACK = 1e-6    # the LP rates may fit worse than the QP's by this (relative beyond 1)
_RATE_ZERO = 1e-10          # rates below this are solver noise and become exactly 0
_SPREAD_ZERO = 1e-9         # relative spread below which the models "agree" on a feature
_SCALE_FLOOR = 1e-100       # no feature is measured in units this small; avoids overflow
_LARGE_RESIDUAL = 0.05      # standardized residual worth a warning even inside the ranges


def _tunable(name: str):
    """``gait_core.blend.<name>`` now (the package re-exports these; tests and callers set them there)."""
    return getattr(sys.modules[__package__], name)


# --------------------------------------------------------------------------- results
@dataclass
class BlendResult:
    """Blend rates of a set of standard models for one person.

    Attributes
    ----------
    rates : dict of str to float
        Blend rate per model name (model order kept); each in [0, 1], summing to 1.
    residual : float
        Euclidean norm of the standardized error ``(Vα − v) / s`` over ``features_used``
        (1.0 = the models' full spread in one feature).
    residual_per_feature : dict of str to float
        ``reconstructed − measured`` per used feature, in the feature's own unit.
    reconstructed : dict of str to float
        The blended model's features ``Vα`` (Eq. 16), in the features' own units.
    measured : dict of str to float
        The measured values that entered the solve.
    scales : dict of str to float
        The standardization scale ``s_j`` used per feature, in its own unit.
    features_used, features_dropped : list of str
        Features that entered the solve, and those that were missing in the measurement.
    outside_range : list of str
        Used features whose measurement lies outside the models' [min, max].
    warnings : list of str
        Plain-language notes for the user.
    solver : dict
        ``{"qp": solver name, "qp_status", "lp": "highs" or None, "lp_status", "rates_from":
        "lp" or "qp", "solve_time_s"}``.
    body_effects : dict of str to float
        Motion solve with the person's body rates: ``"arm_swing"``, the effect of the
        person's body on the blend's arm swing (:func:`body_effects`, weighted over the
        blend), by which ``measured``, ``reconstructed`` and ``residual_per_feature`` are
        referred to the motion models' body (empty without body rates).
    """

    rates: dict[str, float]
    residual: float
    residual_per_feature: dict[str, float]
    reconstructed: dict[str, float]
    measured: dict[str, float]
    scales: dict[str, float]
    features_used: list[str]
    features_dropped: list[str]
    outside_range: list[str] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)
    solver: dict[str, Any] = field(default_factory=dict)
    body_effects: dict[str, float] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """Plain-JSON dictionary (all numbers finite).

        Returns
        -------
        dict
            The attributes by name; :meth:`from_dict` reads it back.
        """
        return {
            "rates": dict(self.rates),
            "residual": self.residual,
            "residual_per_feature": dict(self.residual_per_feature),
            "reconstructed": dict(self.reconstructed),
            "measured": dict(self.measured),
            "scales": dict(self.scales),
            "features_used": list(self.features_used),
            "features_dropped": list(self.features_dropped),
            "outside_range": list(self.outside_range),
            "warnings": list(self.warnings),
            "solver": dict(self.solver),
            "body_effects": dict(self.body_effects),
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], *, source: str = "blend rates") -> "BlendResult":
        """The inverse of :meth:`to_dict`; a clear error naming ``source`` for anything else.

        Parameters
        ----------
        data : mapping
            As :meth:`to_dict` writes it (``rates`` and ``residual`` required, the rest optional).
        source : str, optional
            The file or object named in errors.

        Returns
        -------
        BlendResult
        """
        if not isinstance(data, Mapping):
            raise FeaturesFileError(f"expected an object of blend rates, got {type(data).__name__}.", source=source)
        rates = data.get("rates")
        if not isinstance(rates, Mapping) or not rates:
            raise FeaturesFileError("has no 'rates' object of model names and rates.", source=source,
                                    hint="Solve the blend rates again.")

        def numbers(key):
            values = data.get(key) or {}
            if not isinstance(values, Mapping):
                raise FeaturesFileError(f"{key!r} must be an object of numbers.", source=source)
            return {str(k): _finite_number(v, what=f"{key} {k!r}", source=source, allow_missing=False)
                    for k, v in values.items()}

        def names(key):
            values = data.get(key) or []
            if not isinstance(values, (list, tuple)) or not all(isinstance(v, str) for v in values):
                raise FeaturesFileError(f"{key!r} must be a list of strings.", source=source)
            return list(values)

        solver = data.get("solver") or {}
        if not isinstance(solver, Mapping):
            raise FeaturesFileError("'solver' must be an object.", source=source)
        return cls(rates=numbers("rates"),
                   residual=_finite_number(data.get("residual"), what="residual", source=source,
                                           allow_missing=False),
                   residual_per_feature=numbers("residual_per_feature"), reconstructed=numbers("reconstructed"),
                   measured=numbers("measured"), scales=numbers("scales"), features_used=names("features_used"),
                   features_dropped=names("features_dropped"), outside_range=names("outside_range"),
                   warnings=names("warnings"), solver=dict(solver), body_effects=numbers("body_effects"))


def _model_matrix(model_features, feature_names, *, source: str):
    """``(names, V, feature_names)`` with ``V`` of shape ``(n_features, n_models)``, validated."""
    if isinstance(model_features, Mapping):
        names = [str(name) for name in model_features]
        if not names:
            raise FeaturesFileError("the standard-model table holds no models.", source=source)
        entries = list(model_features.values())
        for name, entry in zip(names, entries):
            if not isinstance(entry, Mapping):
                raise FeaturesFileError(f"model {name!r} must map feature names to numbers, "
                                        f"got {type(entry).__name__}.", source=source)
        if feature_names is None:
            feature_names = list(entries[0])
        feature_names = [str(f) for f in feature_names]
        matrix = np.empty((len(feature_names), len(names)))
        for i, (name, entry) in enumerate(zip(names, entries)):
            for j, feature in enumerate(feature_names):
                if feature not in entry:
                    raise FeaturesFileError(f"model {name!r} has no value for {feature!r}.", source=source,
                                            hint="Every standard model needs every feature; rebuild the table.")
                matrix[j, i] = _finite_number(entry[feature], what=f"model {name!r} feature {feature!r}",
                                              source=source, allow_missing=False)
        return names, matrix, feature_names
    try:
        names, matrix = model_features
    except (TypeError, ValueError):
        raise FeaturesFileError("expected a {model: {feature: value}} mapping or a (model_names, V) pair.",
                                source=source) from None
    names = [str(name) for name in names]
    if feature_names is None:
        raise FeaturesFileError("feature_names is required with a (model_names, V) pair.", source=source)
    feature_names = [str(f) for f in feature_names]
    try:
        matrix = np.array(matrix, dtype=float)
    except (TypeError, ValueError):
        raise FeaturesFileError("V must be a numeric array.", source=source) from None
    if len(set(names)) != len(names):
        duplicate = next(name for name in names if names.count(name) > 1)
        raise FeaturesFileError(f"model name {duplicate!r} appears twice.", source=source)
    if not names or matrix.shape != (len(feature_names), len(names)):
        raise FeaturesFileError(
            f"V has shape {matrix.shape}, expected (n_features, n_models) = "
            f"({len(feature_names)}, {len(names)}).", source=source,
            hint="V holds one column per model, as V = [v_1, ..., v_n] in Eq. 16.")
    if not np.all(np.isfinite(matrix)):
        raise FeaturesFileError("V holds non-finite values.", source=source)
    return names, matrix, feature_names


def _measured_values(measured, feature_names, *, source: str) -> dict[str, float | None]:
    out = {}
    for feature in feature_names:
        if isinstance(measured, Mapping):
            value = measured.get(feature)
        else:  # a GaitFeatures or any object with attributes
            value = getattr(measured, feature, None)
        out[feature] = _finite_number(value, what=f"measured feature {feature!r}", source=source,
                                      allow_missing=True)
    return out


def _feature_scales(matrix: np.ndarray, values: np.ndarray, features: Sequence[str],
                    overrides: Mapping[str, float] | None) -> np.ndarray:
    """Standardization scale per feature, ``(m,)``, in the features' own units."""
    scales = np.empty(len(features))
    for j, feature in enumerate(features):
        if overrides is not None and feature in overrides:
            scale = _finite_number(overrides[feature], what=f"scale of {feature!r}", source="scales",
                                   allow_missing=False)
            if scale <= 0:
                raise FeaturesFileError(f"scale of {feature!r} must be positive, got {scale!r}.",
                                        source="scales")
            scales[j] = scale
            continue
        row = matrix[j]
        spread = float(row.max() - row.min())
        magnitude = max(float(np.abs(row).max()), abs(float(values[j])))
        fallback = max(abs(float(row.mean())), abs(float(values[j])))
        if spread > _SPREAD_ZERO * magnitude and spread > _SCALE_FLOOR:
            scales[j] = spread
        elif feature in TYPICAL_SCALES:
            scales[j] = TYPICAL_SCALES[feature]
        elif fallback > _SCALE_FLOOR:
            scales[j] = fallback
        else:
            scales[j] = 1.0
    return scales


# --------------------------------------------------------------------------- QP (Eq. 17)
class _CompiledQP:
    """Eq. 17 for ``n`` models and ``m`` features, parametrized so cvxpy compiles it once.

    For the conic solver (Clarabel) the objective is the norm ``‖Vα − v‖`` instead of its
    square: same minimiser, but an interior-point solver stops at a tolerance on the
    objective, and a tolerance of 1e-10 on ``‖r‖²`` leaves ``‖r‖ ~ 1e-5`` when the
    measurement is reachable, too coarse for ``v*`` in Eq. 18.  OSQP (a QP solver) gets the
    squared form of the paper.  Each form is its own ``cp.Problem``, so each keeps its own
    compiled canonical form (cvxpy caches one per problem).
    """

    def __init__(self, n_models: int, n_features: int):
        import cvxpy as cp  # imported lazily: importing cvxpy costs ~1 s

        self.alpha = cp.Variable(n_models)
        self.V = cp.Parameter((n_features, n_models))
        self.v = cp.Parameter(n_features)
        self.constraints = [cp.sum(self.alpha) == 1, self.alpha >= 0, self.alpha <= 1]
        self.problems: dict[str, Any] = {}
        self.lock = threading.Lock()  # a cvxpy problem holds parameter values: one solve at a time

    def _problem(self, solver: str):
        import cvxpy as cp

        form = "squares" if solver == "OSQP" else "norm"
        if form not in self.problems:
            error = self.V @ self.alpha - self.v
            objective = cp.sum_squares(error) if form == "squares" else cp.norm(error, 2)
            self.problems[form] = cp.Problem(cp.Minimize(objective), self.constraints)
        return self.problems[form]

    def solve(self, matrix: np.ndarray, values: np.ndarray) -> tuple[np.ndarray | None, str, str]:
        """``(alpha or None, solver name, status)``, trying ``QP_SOLVERS`` in order."""
        import cvxpy as cp

        statuses = []
        with self.lock:
            self.V.value = matrix
            self.v.value = values
            for solver in _tunable("QP_SOLVERS"):
                problem = self._problem(solver)
                try:
                    problem.solve(solver=solver, **_SOLVER_OPTIONS.get(solver, {}))
                except (cp.SolverError, ArithmeticError, ValueError) as error:
                    statuses.append(f"{solver}: {type(error).__name__}")
                    continue
                status = problem.status
                alpha = self.alpha.value
                if status in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE) and alpha is not None \
                        and np.all(np.isfinite(alpha)):
                    return np.array(alpha, dtype=float), solver, status
                statuses.append(f"{solver}: {status}")
        return None, "none", "; ".join(statuses)


_QP_CACHE: dict[tuple[int, int], _CompiledQP] = {}
_QP_CACHE_LOCK = threading.Lock()


def _compiled_qp(n_models: int, n_features: int) -> _CompiledQP:
    key = (n_models, n_features)
    with _QP_CACHE_LOCK:
        if key not in _QP_CACHE:
            _QP_CACHE[key] = _CompiledQP(n_models, n_features)
        return _QP_CACHE[key]


# --------------------------------------------------------------------------- helpers
def _clean_rates(alpha: np.ndarray) -> np.ndarray:
    """Clip solver noise: rates in [0, 1], tiny ones exactly 0, summing to 1."""
    alpha = np.clip(np.nan_to_num(np.asarray(alpha, dtype=float), nan=0.0), 0.0, 1.0)
    alpha[alpha < _RATE_ZERO] = 0.0
    total = alpha.sum()
    if not total > 0:
        alpha = np.full(alpha.shape, 1.0 / alpha.size)
        total = 1.0
    alpha = alpha / total
    # Put the rounding remainder on the largest rate so that sum() is 1 in floating point.
    largest = int(np.argmax(alpha))
    for _ in range(4):
        remainder = 1.0 - sum(float(a) for a in alpha)
        if remainder == 0.0:
            break
        alpha[largest] = min(1.0, max(0.0, alpha[largest] + remainder))
    return alpha


def _residual(z_matrix: np.ndarray, z_values: np.ndarray, alpha: np.ndarray) -> float:
    return float(np.linalg.norm(z_matrix @ alpha - z_values))


def _lp_tie_break(z_matrix: np.ndarray, z_values: np.ndarray, alpha_qp: np.ndarray):
    """Eq. 18: ``(alpha or None, status)``."""
    from scipy.optimize import linprog

    weights = np.linalg.norm(z_matrix - z_values[:, None], axis=0)  # w_i = ‖v_i − v‖, (n,)
    target = z_matrix @ alpha_qp                                     # v*, reached by alpha_qp
    n_models = z_matrix.shape[1]
    band = _tunable("LP_BAND")
    try:
        result = linprog(
            weights,
            A_ub=np.vstack([z_matrix, -z_matrix]),
            b_ub=np.concatenate([target + band, -(target - band)]),
            A_eq=np.ones((1, n_models)), b_eq=[1.0],
            bounds=[(0.0, 1.0)] * n_models, method="highs")
    except (ValueError, ArithmeticError) as error:
        return None, f"error: {error}"
    if result.status != 0 or result.x is None or not np.all(np.isfinite(result.x)):
        return None, f"status {result.status}: {result.message}"
    return _polish(z_matrix, target, np.array(result.x, dtype=float)), "optimal"


def _polish(z_matrix: np.ndarray, target: np.ndarray, alpha: np.ndarray) -> np.ndarray:
    """Remove the ``LP_BAND`` slack: solve ``V_S α_S = v*, Σα_S = 1`` exactly on the LP's support S.

    HiGHS returns a vertex of the banded polytope, which may sit up to ``LP_BAND`` away from
    ``v*``.  On the support of that vertex the equality system usually has a unique solution;
    it is used when it exists and stays within the bounds, otherwise the LP rates are kept.
    """
    support = np.flatnonzero(alpha > _RATE_ZERO)
    if support.size == 0:
        return alpha
    system = np.vstack([z_matrix[:, support], np.ones((1, support.size))])
    rhs = np.concatenate([target, [1.0]])
    solution, _, rank, _ = np.linalg.lstsq(system, rhs, rcond=None)
    if rank < support.size or not np.all(np.isfinite(solution)):
        return alpha
    if np.any(solution < -1e-9) or np.any(solution > 1 + 1e-9):
        return alpha
    if np.max(np.abs(system @ solution - rhs)) > _tunable("LP_BAND"):
        return alpha
    polished = np.zeros_like(alpha)
    polished[support] = np.clip(solution, 0.0, 1.0)
    return polished


def _fmt(value: float) -> str:
    return f"{value:.4g}"


# --------------------------------------------------------------------------- main solver
def solve_blend_rates(model_features, measured, *, feature_names: Sequence[str] | None = None,
                      scales: Mapping[str, float] | None = None, tie_break: bool = True,
                      source: str = "standard models") -> BlendResult:
    """Blend rates of standard models that best reproduce a measurement (Eq. 16–18).

    Parameters
    ----------
    model_features : mapping of str to mapping of str to float, or (names, V)
        Standard models: ``{model: {feature: value}}``, or a pair of ``n`` model names and
        ``V`` of shape ``(n_features, n_models)`` (one column per model, as in Eq. 16;
        needs ``feature_names``).  All values finite.
    measured : mapping of str to float or None, or an object with those attributes
        The person's features; ``None`` or NaN = not measured (dropped from the solve).
        Keys that are not in ``feature_names`` are ignored.
    feature_names : sequence of str, optional
        Features to match, in this order.  Default: the keys of the first model.
    scales : mapping of str to float, optional
        Standardization scale per feature, in its own unit, replacing the models' spread.
    tie_break : bool, optional
        Apply the LP of Eq. 18 (default).  False returns the QP rates of Eq. 17.
    source : str, optional
        Name of the model table in error messages.

    Returns
    -------
    BlendResult

    Raises
    ------
    FeaturesFileError
        A model table with missing or non-finite entries, a measurement that is infinite or
        not a number, or no feature measured at all.

    Examples
    --------
    >>> models = {"a": {"x": 0.0}, "b": {"x": 1.0}, "c": {"x": 2.0}, "d": {"x": 3.0}}
    >>> result = solve_blend_rates(models, {"x": 1.5})
    >>> {k: round(v, 6) for k, v in result.rates.items()}
    {'a': 0.0, 'b': 0.5, 'c': 0.5, 'd': 0.0}
    """
    started = time.perf_counter()
    names, matrix, feature_names = _model_matrix(model_features, feature_names, source=source)
    if not feature_names:
        raise FeaturesFileError("no features to match.", source=source)
    values = _measured_values(measured, feature_names, source="measured features")
    used = [f for f in feature_names if values[f] is not None]
    dropped = [f for f in feature_names if values[f] is None]
    if not used:
        raise FeaturesFileError(
            f"none of the features {', '.join(feature_names)} was measured.", source="measured features",
            hint="Check the features file's warnings; the walk may be too short or partly out of view.")
    rows = [feature_names.index(f) for f in used]
    matrix = matrix[rows]                                  # (m, n), original units
    v = np.array([values[f] for f in used])                # (m,)
    s = _feature_scales(matrix, v, used, scales)
    centre = matrix.mean(axis=1)
    z_matrix = (matrix - centre[:, None]) / s[:, None]
    z_values = (v - centre) / s

    warnings = [f"{f} was not measured; the blend ignores it." for f in dropped]
    n_models, n_features = len(names), len(used)

    alpha_qp, qp_solver, qp_status = _compiled_qp(n_models, n_features).solve(z_matrix, z_values)
    if alpha_qp is None:
        # Every QP solver failed (should not happen for this convex problem): use the
        # nearest single model rather than fail the person.
        nearest = int(np.argmin(np.linalg.norm(z_matrix - z_values[:, None], axis=0)))
        alpha_qp = np.zeros(n_models)
        alpha_qp[nearest] = 1.0
        warnings.append(f"the blend-rate solver failed ({qp_status}); using the single nearest "
                        f"model {names[nearest]!r}.")
    alpha_qp = _clean_rates(alpha_qp)
    residual_qp = _residual(z_matrix, z_values, alpha_qp)

    alpha, rates_from, lp_status = alpha_qp, "qp", None
    if tie_break and n_models > 1 and qp_solver != "none":
        alpha_lp, lp_status = _lp_tie_break(z_matrix, z_values, alpha_qp)
        if alpha_lp is not None:
            alpha_lp = _clean_rates(alpha_lp)
            slack = _tunable("LP_RESIDUAL_SLACK") * max(1.0, residual_qp)
            if _residual(z_matrix, z_values, alpha_lp) <= residual_qp + slack:
                alpha, rates_from = alpha_lp, "lp"
            else:
                lp_status = "rejected: fits worse than the least-squares rates"
        if rates_from == "qp":
            warnings.append(f"the nearest-models tie-break (Eq. 18) failed ({lp_status}); "
                            "using the least-squares rates (Eq. 17).")

    reconstructed = matrix @ alpha
    residual = _residual(z_matrix, z_values, alpha)
    lows, highs = matrix.min(axis=1), matrix.max(axis=1)
    outside = []
    for j, feature in enumerate(used):
        tolerance = 1e-9 * s[j]
        if v[j] < lows[j] - tolerance or v[j] > highs[j] + tolerance:
            outside.append(feature)
            side, bound = ("below", lows[j]) if v[j] < lows[j] else ("above", highs[j])
            warnings.append(
                f"{feature}: the measured {_fmt(v[j])} lies {side} the standard models' range "
                f"{_fmt(lows[j])} to {_fmt(highs[j])}; blending cannot go beyond the models, so the "
                f"character gets {_fmt(reconstructed[j])} (about {_fmt(bound)}).")
    if not outside and residual > _LARGE_RESIDUAL:
        warnings.append(
            f"this combination of {', '.join(used)} lies outside what the standard models can blend "
            f"to (residual {residual:.3g} of the models' spread); the nearest blend is used.")

    return BlendResult(
        rates={name: float(a) for name, a in zip(names, alpha)},
        residual=residual,
        residual_per_feature={f: float(reconstructed[j] - v[j]) for j, f in enumerate(used)},
        reconstructed={f: float(reconstructed[j]) for j, f in enumerate(used)},
        measured={f: float(v[j]) for j, f in enumerate(used)},
        scales={f: float(s[j]) for j, f in enumerate(used)},
        features_used=used, features_dropped=dropped, outside_range=outside, warnings=warnings,
        solver={"qp": qp_solver, "qp_status": qp_status, "lp": "highs" if lp_status is not None else None,
                "lp_status": lp_status, "rates_from": rates_from,
                "solve_time_s": time.perf_counter() - started})
