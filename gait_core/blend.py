"""Blend rates of the standard models (section 3.1.1 of the method, Eq. 16–18).

The character is a blend of standard models: 4 body shapes (shape keys) matched on the
static features and 7 walk motions (actions) matched on the dynamic features, solved
separately.  With ``V = [v_1, ..., v_n]`` the models' feature vectors (one column per model)
and ``v`` the measured one, the blended model has the features ``V α`` (Eq. 16), and

1. the rates minimise the squared error (Eq. 17, a convex QP)::

       α_QP = argmin (Vα − v)ᵀ(Vα − v)   subject to  Σα = 1,  0 ≤ α ≤ 1

   solved with cvxpy (Clarabel, OSQP as fallback).  The problem is written with
   ``cp.Parameter`` s, so cvxpy compiles it once per (model count, feature count) and the
   compiled problem is cached and reused for every person;
2. when there are more models than features the QP optimum is a whole face of rate
   vectors that all reach the same blended features ``v* = V α_QP`` (``V α`` is unique, ``α``
   is not).  Among them the method takes the one that uses models close to the measurement
   (Eq. 18, an LP)::

       α* = argmin wᵀα   subject to  Vα = v*,  Σα = 1,  0 ≤ α ≤ 1,   w_i = ‖v_i − v‖

   solved with ``scipy.optimize.linprog(method="highs")``.  ``v*`` is only numerically exact,
   so ``Vα = v*`` is relaxed to a band of ±``LP_BAND`` (in standardized units, i.e. a
   millionth of the models' spread) per feature; ``v*`` is recomputed from the cleaned-up
   QP rates, so the QP rates always satisfy the LP and it is always feasible.  The LP vertex
   is then polished: on its support the system ``V_S α_S = v*, Σα_S = 1`` is solved
   exactly, which removes the band's slack (it would otherwise leave errors ~1e-6 in the
   rates).  If the LP fails, or its rates fit worse than the QP's by more than
   ``LP_RESIDUAL_SLACK``, the QP rates are used (with a warning).

Standardization.  The features have different units (metres, degrees, GSV pixels), and a
plain Euclidean error would be dominated by whichever has the largest numbers.  Each feature
``j`` is therefore standardized as ``z_j = (x_j − mean_j) / s_j`` where ``mean_j`` is the
models' mean and ``s_j = max_i V_ji − min_i V_ji`` is the standard models' spread in that
feature.  Multiplying a feature by any factor (metres → centimetres) multiplies ``s_j`` by the
same factor, so the rates do not depend on units.  If the models (nearly) agree on a feature
(spread ≤ 1e-9 · the largest magnitude among the models and the measurement), the feature
cannot change the rates of Eq. 17 anyway (every blend reproduces it) but still enters the
distances ``w``; then ``s_j`` is the fixed typical scale ``TYPICAL_SCALES[j]`` (in the unit
its name states), else ``max(|mean_j|, |v_j|)`` (which scales with the unit too), else 1.  ``scales=`` overrides all of this per feature.  Centring does not change the
rates (they sum to 1) and keeps the numbers small.  The reported ``residual`` is the
Euclidean norm of the standardized error (so 0.1 = a tenth of the models' spread).

Missing features (``None`` or NaN in the measurement) drop out of ``V``, ``v`` and ``w``.
Features whose measurement lies outside the models' ``[min, max]`` are listed in
``outside_range``: the constraints ``α ≥ 0, Σα = 1`` keep the blend inside the models'
convex hull, so such a feature is clipped to the nearest reachable value (a warning says so).

Standard-models table (``blend_assets/standard_models.json``; extra top-level keys such
as ``"schema"`` are ignored)::

    {"body":   {"tall_large": {"height_m": 1.85, "width_m": 0.42, "thickness_m": 0.30},
                "tall_small": {...}, "short_large": {...}, "short_small": {...}},
     "motion": {"average": {<motion features>}, "arm_swing_large": {...}, ...}}

A motion entry holds either the blended features of ``MOTION_FEATURES`` directly, or raw
measured keys as in :class:`~gait_core.features.GaitFeatures` (``step_length_m``,
``height_m``, ``arm_swing_front_left`` ...), from which they are derived exactly as for the
person (:func:`motion_feature_values`).  Optional, as the asset build writes them:
``"motion_mix"`` (measured mixes, a motion entry plus its ``"rates"``, e.g.
``{"arm_swing_large+stoop_large": {"rates": {"arm_swing_large": 0.5, "stoop_large": 0.5},
...}}``), ``"measured"`` ``"body"`` / ``"body_lean"`` (the body models walking the average
motion / :data:`LEAN_MODEL`, for :func:`body_effects`) and ``"measured_walks"`` (each
model's walks, for :func:`arm_asymmetry_noise`).

Motion features.  The step length is blended relative to body height
(``step_length_per_height = step_length_m / height_m``): all motion models are measured on
one body (rest height 1.70 m) and the blended action is played on the person's body, whose
legs scale with its height, so a height-relative step length transfers across bodies while a
step length in metres would not.  Arm swing is already height-normalized (GSV pixels of a
128 px tall silhouette) and the stoop features are angles, so they are used as measured.  The
arm swing is one feature, the area one arm sweeps forward plus backward, averaged over the
two arms: the models are symmetric (the person's asymmetry is applied on top, see
:func:`asymmetry_controls`), and their arm swing differs only in amplitude, forward and
backward together, so a person's forward/backward split cannot be blended and, as two
features, made the solve trade the stoop for it (in the closed-loop benchmark a stooped
subject with a strong forward swing got a blend predicted 0.86° more stooped than measured;
0.21° with the one feature).  Cadence is not
blended: every standard motion has the same cycle (32 frames at 30 fps), so it carries no
information for the rates; it is applied by time-scaling the blended action.  The motions are
measured on one body, and the trunk hides part of each arm's swept area, more on a larger
body and less when it leans: given the person's body rates, :func:`motion_blend_rates` scales
each model's arm swing to what the person's body would show of it (:func:`body_effects`), and
refers the measurement to the motion models' body by the blend's overall effect for the
asymmetry transfer (:func:`refer_to_motion_body`).  A blend's arm swing is not the blend of
its models' (stoop_large mixed half and half with the average, the large or the small arm
swing reads 6–10 % less than the mean of the two): with the table's measured equal mixes of
two models (``"motion_mix"``), the motion solve extends Eq. 16 to the quadratic through the
models and the mixes, fits it by Gauss–Newton steps of Eq. 17 and solves Eq. 17–18 on its
linearization at the rates reached (:func:`motion_blend_rates`).
"""
from __future__ import annotations

import functools
import itertools
import math
import threading
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .errors import FeaturesFileError

__all__ = [
    "BlendResult", "AsymmetryControls",
    "solve_blend_rates", "body_blend_rates", "motion_blend_rates",
    "motion_feature_values", "body_feature_values", "asymmetry_controls",
    "arm_swing_response", "arm_swing_responses", "arm_scale_for_area", "arm_asymmetry_noise",
    "blend_arm_asymmetry", "left_walk_share",
    "body_effects", "refer_to_motion_body",
    "BODY_MODELS", "MOTION_MODELS", "BODY_FEATURES", "MOTION_FEATURES", "TYPICAL_SCALES", "LEAN_MODEL",
    "OPPOSITE_MOTION_MODELS",
    "QP_SOLVERS", "LP_BAND", "LP_RESIDUAL_SLACK",
]

BODY_MODELS = ("tall_large", "tall_small", "short_large", "short_small")
MOTION_MODELS = ("average", "arm_swing_large", "arm_swing_small", "stoop_large", "stoop_small",
                 "stride_large", "stride_small")
BODY_FEATURES = ("height_m", "width_m", "thickness_m")
MOTION_FEATURES = ("step_length_per_height", "arm_swing", "stoop_back_slope_deg", "stoop_back_curvature")

# Used only when the standard models do not vary in a feature (see module docstring).
# Rough person-to-person spreads, in each feature's own unit.
TYPICAL_SCALES = {
    "height_m": 0.10, "width_m": 0.05, "thickness_m": 0.05,
    "step_length_m": 0.10, "step_length_per_height": 0.05,
    "arm_swing": 100.0,                                       # GSV pixels (area)
    "stoop_back_slope_deg": 5.0, "stoop_back_curvature": 0.05,  # degrees, radians
    "cadence_steps_per_min": 10.0,
}

# Rest height of the character, on which the motion models are measured (team conventions).
MODEL_REST_HEIGHT_M = 1.70
# The leaning motion model, which the asset build also measures on the body models
# (body_effects).
LEAN_MODEL = "stoop_large"
# Motion models at the two ends of one generator parameter (arm swing, trunk lean, stride):
# a motion blend uses one end of each (motion_blend_rates).
OPPOSITE_MOTION_MODELS = (("arm_swing_large", "arm_swing_small"), ("stoop_large", "stoop_small"),
                          ("stride_large", "stride_small"))
# Candidate blends whose residuals differ by less than this (standardized) fit alike.
_CANDIDATE_TIE = 1e-4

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

ARM_SCALE_RANGE = (0.5, 2.0)
LEG_PHASE_OFFSET_RANGE_CYCLES = (-0.1, 0.1)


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
        """Plain-JSON dictionary (all numbers finite)."""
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


@dataclass(frozen=True)
class AsymmetryControls:
    """Left/right asymmetry to apply on top of the (symmetric) blended motion.

    Attributes
    ----------
    arm_swing_scale_left, arm_swing_scale_right : float
        Factor on each arm's swing angle about the shoulder (relative to its mean over the
        cycle).  With an ``arm_swing_response`` (the standard arm models' swept area at
        known angle scales) the factor is the angle scale that sweeps the person's area of
        that arm divided by the one that sweeps the reference area; without it, the area
        ratio itself (which over-shoots: the area grows faster than the angle).
    leg_phase_offset_cycles : float
        How much later than the symmetric half cycle the left heel strikes, as a fraction of
        the gait cycle (right heel strike at 0, left at ``0.5 + offset``).  Positive when the
        left leg takes longer to swing forward.
    enabled : bool
        False for the identity controls (1, 1, 0).
    notes : tuple of str
        Why a control was left at its identity value or clamped.
    """

    arm_swing_scale_left: float = 1.0
    arm_swing_scale_right: float = 1.0
    leg_phase_offset_cycles: float = 0.0
    enabled: bool = True
    notes: tuple[str, ...] = ()

    def to_dict(self) -> dict[str, Any]:
        return {"arm_swing_scale_left": self.arm_swing_scale_left,
                "arm_swing_scale_right": self.arm_swing_scale_right,
                "leg_phase_offset_cycles": self.leg_phase_offset_cycles,
                "enabled": self.enabled, "notes": list(self.notes)}


# --------------------------------------------------------------------------- validation
def _finite_number(value: Any, *, what: str, source: str, allow_missing: bool) -> float | None:
    """``value`` as a float; None for None/NaN when ``allow_missing``; raise otherwise."""
    if value is None:
        if allow_missing:
            return None
        raise FeaturesFileError(f"{what} is missing (null).", source=source,
                                hint="Every standard model needs every feature; rebuild the table.")
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise FeaturesFileError(f"{what} must be a number, got {value!r}.", source=source)
    value = float(value)
    if math.isnan(value) and allow_missing:
        return None
    if not math.isfinite(value):
        raise FeaturesFileError(f"{what} must be finite, got {value!r}.", source=source,
                                hint="Measure again; a missing value is null, not infinite.")
    return value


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
            for solver in QP_SOLVERS:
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
    try:
        result = linprog(
            weights,
            A_ub=np.vstack([z_matrix, -z_matrix]),
            b_ub=np.concatenate([target + LP_BAND, -(target - LP_BAND)]),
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
    if np.max(np.abs(system @ solution - rhs)) > LP_BAND:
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
            if _residual(z_matrix, z_values, alpha_lp) <= residual_qp + LP_RESIDUAL_SLACK * max(1.0, residual_qp):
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


# --------------------------------------------------------------------------- standard tables
def _get(source_obj, key):
    if isinstance(source_obj, Mapping):
        return source_obj.get(key)
    return getattr(source_obj, key, None)


def _number_or_none(value, *, what: str, source: str):
    return _finite_number(value, what=what, source=source, allow_missing=True)


def _sum_or_none(front, back):
    return None if front is None or back is None else front + back


def _side_mean(left, right):
    present = [x for x in (left, right) if x is not None]
    return sum(present) / len(present) if present else None


def body_feature_values(source_obj, *, source: str = "features") -> dict[str, float | None]:
    """The static features of ``BODY_FEATURES`` from a GaitFeatures or a mapping (None = missing)."""
    return {f: _number_or_none(_get(source_obj, f), what=f"feature {f!r}", source=source)
            for f in BODY_FEATURES}


def motion_feature_values(source_obj, *, default_height_m: float | None = None,
                          source: str = "features") -> dict[str, float | None]:
    """The blended motion features of ``MOTION_FEATURES`` from measured keys.

    Parameters
    ----------
    source_obj : GaitFeatures or mapping
        Keys of :class:`~gait_core.features.GaitFeatures`; a key of ``MOTION_FEATURES`` that is
        present (as in a standard-models table) is taken as is.
    default_height_m : float, optional
        Body height when ``height_m`` is absent (the motion models' rest height, 1.70 m).
    source : str, optional
        Name in error messages.

    Returns
    -------
    dict of str to float or None
        ``step_length_per_height`` (``step_length_m / height_m``, dimensionless),
        ``arm_swing`` (each arm's forward plus backward area, mean of the left and right arm or
        the one arm measured; GSV pixels), ``stoop_back_slope_deg``, ``stoop_back_curvature``
        (rad).
    """
    def num(key):
        return _number_or_none(_get(source_obj, key), what=f"feature {key!r}", source=source)

    out: dict[str, float | None] = {}
    direct = num("step_length_per_height")
    if direct is None:
        step, height = num("step_length_m"), num("height_m")
        if height is None:
            height = default_height_m
        direct = step / height if step is not None and height is not None and height > 0 else None
    out["step_length_per_height"] = direct
    swing = num("arm_swing")
    if swing is None:
        swing = _side_mean(*(_sum_or_none(num(f"arm_swing_front_{side}"), num(f"arm_swing_back_{side}"))
                             for side in ("left", "right")))
    if swing is None:   # a table written with the two-arm means of each direction
        swing = _sum_or_none(num("arm_swing_front"), num("arm_swing_back"))
    out["arm_swing"] = swing
    out["stoop_back_slope_deg"] = num("stoop_back_slope_deg")
    out["stoop_back_curvature"] = num("stoop_back_curvature")
    return out


def _standard_table(models_json, kind: str, expected: Sequence[str], source: str) -> Mapping:
    if not isinstance(models_json, Mapping):
        raise FeaturesFileError(f"expected a JSON object, got {type(models_json).__name__}.", source=source)
    table = models_json.get(kind)
    if not isinstance(table, Mapping):
        raise FeaturesFileError(f"has no {kind!r} object of standard models.", source=source,
                                hint="Rebuild it with: python3 build.py assets")
    missing = [name for name in expected if name not in table]
    unknown = [name for name in table if name not in expected]
    if missing:
        raise FeaturesFileError(f"{kind} model {missing[0]!r} is missing.", source=source,
                                hint=f"The {kind} models are {', '.join(expected)}; rebuild with: python3 build.py assets")
    if unknown:
        raise FeaturesFileError(f"unknown {kind} model {unknown[0]!r}.", source=source,
                                hint=f"The {kind} models are {', '.join(expected)}.")
    for name in expected:
        if not isinstance(table[name], Mapping):
            raise FeaturesFileError(f"{kind} model {name!r} must be an object of features.", source=source)
    return table


def _complete(values: dict, *, kind: str, name: str, source: str) -> dict[str, float]:
    for feature, value in values.items():
        if value is None:
            raise FeaturesFileError(f"{kind} model {name!r} has no value for {feature!r}.", source=source,
                                    hint="Every standard model needs every feature; rebuild with: python3 build.py assets")
    return values


def body_blend_rates(models_json: Mapping, features, *, scales: Mapping[str, float] | None = None,
                     source: str = "standard_models.json") -> BlendResult:
    """Shape-key values of the 4 body models matching a person's static features.

    Parameters
    ----------
    models_json : dict
        The standard-models table (module docstring); its ``"body"`` object is used.
    features : GaitFeatures or mapping
        The person's measurement; ``height_m``, ``width_m``, ``thickness_m`` are matched.
    scales : mapping of str to float, optional
        See :func:`solve_blend_rates`.
    source : str, optional
        Name of the table in error messages.

    Returns
    -------
    BlendResult
        Rates keyed by ``BODY_MODELS``.
    """
    table = _standard_table(models_json, "body", BODY_MODELS, source)
    models = {name: _complete(body_feature_values(table[name], source=source), kind="body", name=name,
                              source=source) for name in BODY_MODELS}
    measured = body_feature_values(features, source="measured features")
    return solve_blend_rates(models, measured, feature_names=BODY_FEATURES, scales=scales, source=source)


def motion_blend_rates(models_json: Mapping, features, *, body_rates: Mapping[str, float] | None = None,
                       scales: Mapping[str, float] | None = None,
                       source: str = "standard_models.json") -> BlendResult:
    """Action weights of the 7 motion models matching a person's dynamic features.

    A blend's features are not the blend of its models' features (Eq. 16): the arm swing is
    an area beyond the trunk lines, which grows faster than the swing angle and which the
    models' lean moves, so an equal mix of arm_swing_large and stoop_large reads 10 % less
    arm swing than the mean of the two.  The asset build measures the equal mix of every
    pair of models a blend can use (the table's ``"motion_mix"`` rows), and the solve uses
    the quadratic that passes through them (``_MotionSurface``, fitted by Gauss–Newton
    steps of Eq. 17, then Eq. 17–18 at the rates reached, ``_one_end_each``); without mix
    rows it is Eq. 16–18 as they stand.

    Parameters
    ----------
    models_json : dict
        The standard-models table (module docstring); its ``"motion"`` object is used, and
        its ``"motion_mix"`` rows when present.  A motion entry without ``height_m`` is taken
        as measured at the rest height (1.70 m).
    features : GaitFeatures or mapping
        The person's measurement; see :func:`motion_feature_values` for what is matched.
    body_rates : mapping of str to float, optional
        The person's body blend rates (``body_blend_rates(...).rates``).  Given, each
        model's and mix's arm swing is scaled to what the person's body would read of it
        (:func:`body_effects`, between the average and the leaning walk by its share of
        :data:`LEAN_MODEL`), so that the motion built on the person's body reads what the
        person read.  ``BlendResult.measured`` and ``reconstructed`` then hold the values
        referred to the motion models' body by the blend's overall effect
        (``body_effects["arm_swing"]``, see :func:`refer_to_motion_body`).
    scales : mapping of str to float, optional
        See :func:`solve_blend_rates`.
    source : str, optional
        Name of the table in error messages.

    Returns
    -------
    BlendResult
        Rates keyed by ``MOTION_MODELS``, features ``MOTION_FEATURES``;
        ``solver["gauss_newton_steps"]``: the steps the chosen candidate took on the surface.
    """
    table = _standard_table(models_json, "motion", MOTION_MODELS, source)
    rows = _motion_rows(models_json, table, source=source)
    effects = {} if body_rates is None else body_effects(models_json, body_rates, source=source)
    # Each row's arm swing as the person's body would read it: the body's effect interpolated
    # between the average walk's and the leaning walk's by the row's share of the leaning
    # model (a leaning trunk hides less of the arms on a large body).
    ratio_average = effects.get("arm_swing", 1.0)
    ratio_lean = effects.get("arm_swing_lean", ratio_average)

    def seen(values, rates):
        lean_share = rates.get(LEAN_MODEL, 0.0)
        ratio = (1.0 - lean_share) * ratio_average + lean_share * ratio_lean
        return dict(values, arm_swing=values["arm_swing"] * ratio)

    surface = _MotionSurface([(seen(values, rates), rates) for values, rates in rows])
    measured = motion_feature_values(features, source="measured features")
    result = _one_end_each(surface, measured, scales=scales, source=source)
    if effects:
        # The effect of the blend as a whole, by which the measurement is referred to the
        # motion models' body for the asymmetry transfer.
        alpha = np.array([result.rates[name] for name in MOTION_MODELS])
        arm = MOTION_FEATURES.index("arm_swing")
        plain = _MotionSurface(rows).features(alpha)[arm]
        overall = float(surface.features(alpha)[arm] / plain) if plain > 0 else ratio_average
        result.body_effects = {"arm_swing": overall}
        if "arm_swing_lean" in effects:
            result.body_effects.update(arm_swing_average=ratio_average, arm_swing_lean=ratio_lean)
        for attribute in ("measured", "reconstructed", "residual_per_feature"):
            values = getattr(result, attribute)
            if "arm_swing" in values:
                values["arm_swing"] /= overall
    return result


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
        ``(features of MOTION_FEATURES, {model: rate})``: first each of the 7 models with
        ``{model: 1.0}``, then the mixes of two.
    """

    def __init__(self, rows):
        index = {name: i for i, name in enumerate(MOTION_MODELS)}
        self.values = np.array([[rows[index[name]][0][f] for name in MOTION_MODELS] for f in MOTION_FEATURES])
        n = len(MOTION_MODELS)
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
        alpha = np.zeros(len(MOTION_MODELS))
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
    follow the angle linearly: the blends the linear table reached that way (the closed-loop
    subject mix_a: arm_swing_large 0.24 + arm_swing_small 0.13 + stoop_large 0.62) read 10 %
    less arm swing than it predicted.  So the solve is run for each choice of one end per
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
    for ends in itertools.product(*OPPOSITE_MOTION_MODELS) if used else ():
        banned = {model for pair in OPPOSITE_MOTION_MODELS for model in pair} - set(ends)
        allowed = [i for i, name in enumerate(MOTION_MODELS) if name not in banned]
        alpha, error, steps = _surface_fit(surface, allowed, target, weights)
        key = (error, float(distances @ alpha))
        if best is None or key[0] < best[0][0] - _CANDIDATE_TIE or (
                key[0] <= best[0][0] + _CANDIDATE_TIE and key[1] < best[0][1]):
            best = (key, allowed, alpha, steps)
    allowed, alpha, steps = best[1:] if best is not None else (list(range(len(MOTION_MODELS))), None, 0)
    names = [MOTION_MODELS[i] for i in allowed]
    columns = surface.values if alpha is None else surface.tangent(alpha)
    result = solve_blend_rates((names, columns[:, allowed]), values, feature_names=MOTION_FEATURES,
                               scales=common, source=source)
    if alpha is not None and surface.curved:
        # Eq. 17-18 on the tangent: the same rates unless the fit is degenerate, where Eq. 18
        # picks the nearest models; keep them if they fit the surface as well.
        tied = np.zeros(len(MOTION_MODELS))
        tied[allowed] = [result.rates[name] for name in names]
        reached = surface.misfit(alpha, target, weights)
        if surface.misfit(tied, target, weights) > reached + LP_RESIDUAL_SLACK * max(1.0, reached):
            tied = alpha
        reconstructed = surface.features(tied)
        result.rates = {name: float(a) for name, a in zip(names, _clean_rates(tied[allowed]))}
        for j, f in enumerate(MOTION_FEATURES):
            if f in result.reconstructed:
                result.reconstructed[f] = float(reconstructed[j])
                result.residual_per_feature[f] = float(reconstructed[j] - result.measured[f])
        result.residual = surface.misfit(tied, target, weights)
    result.rates = {name: result.rates.get(name, 0.0) for name in MOTION_MODELS}
    result.solver.update(gauss_newton_steps=steps, solve_time_s=time.perf_counter() - started)
    return result


def _motion_rows(models_json: Mapping, table: Mapping, *, source: str) -> list[tuple[dict, dict]]:
    """``[(features, rates of the motion models)]``: the 7 models, then the measured mixes.

    The table's ``"motion_mix"`` rows, if any; each must be a mix of two motion models.
    """
    def values_of(row, name, kind):
        return _complete(motion_feature_values(row, default_height_m=MODEL_REST_HEIGHT_M, source=source),
                         kind=kind, name=name, source=source)

    rows = [(values_of(table[name], name, "motion"), {name: 1.0}) for name in MOTION_MODELS]
    mixes = models_json.get("motion_mix")
    if mixes is None:
        return rows
    if not isinstance(mixes, Mapping):
        raise FeaturesFileError("its 'motion_mix' must be an object of measured mixes.", source=source,
                                hint="Rebuild it with: python3 build.py assets")
    for name, row in mixes.items():
        rates = row.get("rates") if isinstance(row, Mapping) else None
        if not isinstance(rates, Mapping) or len(rates) != 2 or any(model not in MOTION_MODELS for model in rates):
            raise FeaturesFileError(f"motion mix {name!r} needs 'rates' of two motion models "
                                    f"({', '.join(MOTION_MODELS)}).", source=source,
                                    hint="Rebuild it with: python3 build.py assets")
        rates = {model: _finite_number(rate, what=f"rate of {model!r} in mix {name!r}", source=source,
                                       allow_missing=False) for model, rate in rates.items()}
        if not all(rate > 0 for rate in rates.values()):
            raise FeaturesFileError(f"motion mix {name!r} has rates {rates!r}; both must be > 0.",
                                    source=source, hint="Rebuild it with: python3 build.py assets")
        total = sum(rates.values())
        rows.append((values_of(row, name, "motion mix"), {model: rate / total for model, rate in rates.items()}))
    return rows


# --------------------------------------------------------------------------- body effects
def body_effects(models_json: Mapping, body_rates: Mapping[str, float], *,
                 source: str = "standard_models.json") -> dict[str, float]:
    """How much more of a walk's arm swing a body shows than the motion models' body does.

    The motion models are all measured on one body (the Basis: the four shape keys at 0.25
    each), but the same walk reads differently on another, because the trunk hides part of
    each arm's swept area: the four body models walking the ``average`` motion read 266–337
    GSV px of arm swing, the large ones least.  Solving a large-bodied person's rates against
    the Basis-body motions and building them on the person's body made a character whose
    arms read 11 % less than the person's (closed-loop benchmark, mix_a, mean of the two
    arms); referred, 3.6 % less, where the person's own rates read 3.0 % less.

    The four body models are the corners of a square, height (tall / short) by build
    (large / small).  The body rates place a body on it by their tall share
    ``u = β_tall_large + β_tall_small`` and large share ``v = β_tall_large + β_short_large``;
    the arm swing ``f`` is interpolated bilinearly between the corners, whose value ``f_k``
    is body model ``k`` walking the average motion (the table's ``"measured"`` ``"body"``
    rows, written by the asset build), and divided by the value at the centre (the Basis,
    ``u = v = 0.5``, the corners' mean)::

        r = f(u, v) / mean_k f_k

    Only the shares count: rates that differ with equal shares build (nearly) the same body
    (the solve of a Basis-bodied person picks such rates, e.g. tall_small 0.46 + short_large
    0.50), so they must not read a different effect.

    The corners' back slopes differ too (2.1–4.3°, the large bodies more), but an offset
    interpolated the same way predicted the 10 standard-motion accuracy renders worse than no
    offset (RMS 0.61° against 0.45°; the arm ratio: 5.7 % against 8.5 %), so the stoop
    features are not referred.

    Parameters
    ----------
    models_json : dict
        The standard-models table.
    body_rates : mapping of str to float
        Body blend rates (``body_blend_rates(...).rates``), keyed by ``BODY_MODELS``; missing
        models count 0.
    source : str, optional
        Name of the table in error messages.

    The same holds for the body models walking the leaning motion (:data:`LEAN_MODEL`, the
    table's ``"measured"`` ``"body_lean"`` rows), whose effect is weaker: a leaning trunk
    hides less of the arms (tall_large read 0.97 of the Basis walking stoop_large, 0.89
    walking the average motion, mean of 3 walks each).  :func:`motion_blend_rates`
    interpolates between the two by each model's share of the leaning model.

    Returns
    -------
    dict of str to float
        ``{"arm_swing": r}`` (dimensionless), and ``"arm_swing_lean"`` when the table has
        the leaning rows.  Empty when the table has no measured body rows (a hand-written or
        older table): then nothing is referred.

    Examples
    --------
    >>> table = {"measured": {"body": {name: {"arm_swing": area} for name, area in (
    ...     ("tall_large", 260.0), ("tall_small", 320.0), ("short_large", 280.0), ("short_small", 340.0))}}}
    >>> round(body_effects(table, {"tall_large": 0.6, "short_large": 0.4})["arm_swing"], 3)
    0.893
    >>> body_effects(table, {name: 0.25 for name in BODY_MODELS})["arm_swing"]
    1.0
    """
    measured = models_json.get("measured") if isinstance(models_json, Mapping) else None
    rows = measured.get("body") if isinstance(measured, Mapping) else None
    if not isinstance(rows, Mapping) or not all(isinstance(rows.get(name), Mapping) for name in BODY_MODELS):
        return {}
    if not isinstance(body_rates, Mapping):
        raise FeaturesFileError(f"body rates must be a mapping of model to rate, got {body_rates!r}.",
                                source="body rates")
    rates = {name: _finite_number(body_rates.get(name, 0.0), what=f"body rate {name!r}", source="body rates",
                                  allow_missing=False) for name in BODY_MODELS}
    total = sum(rates.values())
    if not (total > 0 and all(rate >= -1e-9 for rate in rates.values())):
        raise FeaturesFileError(f"body rates must be >= 0 with a positive sum, got {dict(body_rates)!r}.",
                                source="body rates")
    tall = (rates["tall_large"] + rates["tall_small"]) / total
    large = (rates["tall_large"] + rates["short_large"]) / total
    corner_weights = {"tall_large": tall * large, "tall_small": tall * (1 - large),
                      "short_large": (1 - tall) * large, "short_small": (1 - tall) * (1 - large)}
    # Only the arm swing is referred: the step length is already relative to body height, and
    # the stoop features are left as measured (see above).

    def interpolated(corner_rows):
        """The corners' arm swing at the body, over their centre; None if one is missing."""
        corners = {name: motion_feature_values(corner_rows[name], default_height_m=MODEL_REST_HEIGHT_M,
                                               source=source)["arm_swing"] for name in BODY_MODELS}
        if any(value is None or not value > 0 for value in corners.values()):
            return None
        centre = sum(corners.values()) / len(corners)
        return sum(corner_weights[name] * corners[name] for name in BODY_MODELS) / centre

    average = interpolated(rows)
    if average is None:
        return {}
    effects = {"arm_swing": average}
    lean_rows = measured.get("body_lean")
    if isinstance(lean_rows, Mapping) and all(isinstance(lean_rows.get(name), Mapping) for name in BODY_MODELS):
        lean = interpolated(lean_rows)
        if lean is not None:
            effects["arm_swing_lean"] = lean
    return effects


def refer_to_motion_body(features, effects: Mapping[str, float]) -> dict[str, Any]:
    """A person's features as the motion models' body would read the same walk.

    Divides every arm-swing area by the ``arm_swing`` ratio of :func:`body_effects`; every
    other feature is copied.  Solve the motion rates (and the asymmetry controls, whose
    reference is the blend's arm swing) on the result: the character built on the person's
    body then reads what the person read.

    Parameters
    ----------
    features : GaitFeatures or mapping
        The person's measurement.
    effects : mapping of str to float
        :func:`body_effects` of the person's body rates.

    Returns
    -------
    dict
        The features as a plain mapping (keys of :class:`~gait_core.features.GaitFeatures`).

    Examples
    --------
    >>> referred = refer_to_motion_body({"arm_swing_front_left": 180.0, "stoop_back_slope_deg": 5.0},
    ...                                 {"arm_swing": 0.9})
    >>> referred["arm_swing_front_left"], referred["stoop_back_slope_deg"]
    (200.0, 5.0)
    """
    out = dict(features) if isinstance(features, Mapping) else dict(features.to_dict())
    ratio = effects.get("arm_swing")
    if ratio is not None:
        ratio = _finite_number(ratio, what="arm_swing ratio", source="body effects", allow_missing=False)
        if not ratio > 0:
            raise FeaturesFileError(f"the arm_swing ratio must be > 0, got {ratio!r}.", source="body effects")
        for key in ("arm_swing", "arm_swing_front", "arm_swing_back") + tuple(
                f"arm_swing_{way}_{side}" for way in ("front", "back") for side in ("left", "right")):
            value = out.get(key)
            if isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value):
                out[key] = value / ratio
    return out


# --------------------------------------------------------------------------- asymmetry
def arm_scale_for_area(area: float, response) -> float:
    """Angle scale whose swept area is ``area``, on a measured area-vs-scale response.

    Parameters
    ----------
    area : float
        Swept area of one arm (front + back), GSV pixels.
    response : sequence of (scale, area) pairs
        At least two points, e.g. the arm_swing_small / average / arm_swing_large models'
        angle scales and their measured areas of one arm.

    Returns
    -------
    float
        On three points, the quadratic through them when it rises over the whole range of
        useful scales (0 to twice the largest): the area grows ever faster with the angle
        (the arm first has to clear the trunk), so a straight line between two points lies
        above the response and gives too small a scale (closed loop, arms_left_big's small
        far arm: 0.535 on straight lines, 0.566 on the quadratic, which its character read
        2.4 % below the person's).  Otherwise, and beyond the quadratic's reach,
        piecewise-linear interpolation extended linearly beyond the end points.  The caller
        clamps the result.

    Examples
    --------
    >>> arm_scale_for_area(300.0, [(0.4, 150.0), (1.0, 200.0), (1.6, 450.0)])   # no rising quadratic
    1.24
    >>> round(arm_scale_for_area(450.0, [(0.4, 110.0), (1.0, 290.0), (1.6, 600.0)]), 3)
    1.341
    """
    scales, areas = _response_points(response)
    quadratic = _rising_quadratic(scales, areas)
    if quadratic is not None:
        a, b, c = quadratic
        disc = b * b - 4.0 * a * (c - area)
        if disc >= 0.0:
            # The root on the rising branch, in the form that stays exact as a -> 0.
            return float(round(2.0 * (area - c) / (b + np.sqrt(disc)), 12))
    if area <= areas[0]:
        i = 0
    elif area >= areas[-1]:
        i = len(areas) - 2
    else:
        i = int(np.searchsorted(areas, area)) - 1
    slope = (scales[i + 1] - scales[i]) / (areas[i + 1] - areas[i])
    return float(round(scales[i] + slope * (area - areas[i]), 12))


def _response_points(response) -> tuple[np.ndarray, np.ndarray]:
    """(scales, areas) of a response, sorted; both must grow together."""
    points = sorted((float(s), float(a)) for s, a in response)
    scales = np.array([p[0] for p in points])
    areas = np.array([p[1] for p in points])
    if len(points) < 2 or np.any(np.diff(areas) <= 0) or np.any(np.diff(scales) <= 0):
        raise FeaturesFileError("arm_swing_response must hold at least two (scale, area) points with "
                                f"both increasing together, got {list(response)!r}.",
                                source="arm_swing_response",
                                hint="rebuild the standard models (python3 build.py assets)")
    return scales, areas


def _rising_quadratic(scales: np.ndarray, areas: np.ndarray) -> tuple[float, float, float] | None:
    """(a, b, c) of ``a s² + b s + c`` through exactly three points, if it rises on [0, 2 max s]."""
    if len(scales) != 3:
        return None
    a, b, c = (float(v) for v in np.polyfit(scales, areas, 2))
    if b > 0 and 2.0 * a * (2.0 * scales[-1]) + b > 0:
        return a, b, c
    return None


def _arm_areas(row) -> tuple[float, float] | None:
    """(left, right) swept area of each arm, front + back, of a table row; None if incomplete."""
    values = [row.get(f"arm_swing_{way}_{side}") for side in ("left", "right") for way in ("front", "back")]
    if any(v is None for v in values):
        return None
    return float(values[0] + values[1]), float(values[2] + values[3])


def arm_swing_response(table, *, arm: str | None = None) -> list[tuple[float, float]] | None:
    """(angle scale, swept area of one arm) of the standard motions that differ only in arm swing.

    Parameters
    ----------
    table : dict
        The standard-models table; needs ``motion_arm_scale`` (written by the asset build).
    arm : {"left", "right"}, optional
        The table's left or right arm.  The models walk to the left of the side image, so
        their left arm is the one near the camera, whose area grows faster with the angle
        (the bundled models: 108, 292 and 604 px at 0.4, 1.0 and 1.6; the far arm 144, 298
        and 547).  Default: the mean of the two.

    Returns
    -------
    list of (float, float) or None
        None when the table has no arm scales (an older table) or fewer than two usable
        models, or the areas do not grow with the scale.
    """
    if arm not in (None, "left", "right"):
        raise ValueError(f"arm must be None, 'left' or 'right', got {arm!r}")
    scales = table.get("motion_arm_scale") if isinstance(table, dict) else None
    if not scales:
        return None
    points = []
    for model in ("arm_swing_small", "average", "arm_swing_large"):
        row = (table.get("motion") or {}).get(model)
        if row is None or model not in scales:
            continue
        areas = _arm_areas(row)
        if areas is not None:
            area = 0.5 * sum(areas) if arm is None else areas[0 if arm == "left" else 1]
            points.append((float(scales[model]), area))
    points.sort()
    if len(points) < 2 or any(b[1] <= a[1] for a, b in zip(points, points[1:])):
        return None
    return points


def arm_swing_responses(table, *, direction) -> dict[str, list[tuple[float, float]]] | None:
    """The arm-swing response of each of a person's arms, by which one was near the camera.

    Parameters
    ----------
    table : dict
        The standard-models table.
    direction : {"left", "right"}, float or None
        As for :func:`blend_arm_asymmetry`: the person's walking direction in the side image
        or the share of their walks that went to the left.  A walk to the left has the left
        arm near the camera, as the table's models; a walk to the right swaps the arms, and
        a share mixes the two responses point by point.  None: both arms get the two-arm
        mean response.

    Returns
    -------
    dict or None
        ``{"left": response, "right": response}`` for :func:`asymmetry_controls`; None when
        the table has no usable response.

    Examples
    --------
    >>> table = {"motion_arm_scale": {"arm_swing_small": 0.4, "average": 1.0},
    ...          "motion": {"arm_swing_small": {"arm_swing_front_left": 80.0, "arm_swing_back_left": 20.0,
    ...                                         "arm_swing_front_right": 100.0, "arm_swing_back_right": 40.0},
    ...                     "average": {"arm_swing_front_left": 220.0, "arm_swing_back_left": 80.0,
    ...                                 "arm_swing_front_right": 200.0, "arm_swing_back_right": 80.0}}}
    >>> arm_swing_responses(table, direction="right")["left"]
    [(0.4, 140.0), (1.0, 280.0)]
    >>> arm_swing_responses(table, direction=0.5)["left"]
    [(0.4, 120.0), (1.0, 290.0)]
    """
    left_share = _left_share(direction, source="arm_swing_responses")
    left, right = arm_swing_response(table, arm="left"), arm_swing_response(table, arm="right")
    if left_share is None or left is None or right is None or [s for s, _ in left] != [s for s, _ in right]:
        mean = arm_swing_response(table)
        return None if mean is None else {"left": mean, "right": mean}

    def mixed(near, far):
        return [(s, left_share * a + (1.0 - left_share) * b) for (s, a), (_, b) in zip(near, far)]

    return {"left": mixed(left, right), "right": mixed(right, left)}


def arm_asymmetry_noise(table) -> float | None:
    """RMS arm asymmetry ``(left − right) / mean`` the measurement reads on symmetric walks.

    One walk's: the table's ``"measured_walks"`` of the motion models when it has them (its
    rows are means over several walks, which spread less than the one walk a person is
    usually measured on), else its motion rows.

    Parameters
    ----------
    table : dict
        The standard-models table: its motion models are symmetric by construction.

    Returns
    -------
    float or None
        None without at least two models with both arms measured.
    """
    rows = list(((table.get("motion") or {}).values() if isinstance(table, dict) else ()))
    walks = ((table.get("measured_walks") or {}).get("motion") if isinstance(table, dict) else None)
    if isinstance(walks, Mapping) and walks:
        rows = [walk for model_walks in walks.values() if isinstance(model_walks, (list, tuple))
                for walk in model_walks if isinstance(walk, Mapping)]
    values = []
    for row in rows:
        areas = _arm_areas(row)
        if areas is not None and sum(areas) > 0:
            values.append((areas[0] - areas[1]) / (0.5 * sum(areas)))
    if len(values) < 2:
        return None
    return float(np.sqrt(np.mean(np.square(values))))


def left_walk_share(features) -> float | None:
    """Share of a person's side-view walks that went to the left of the picture.

    1 for one walk to the left, 0 for one to the right.  Features combined from several walks
    (:func:`~gait_core.combine_walks`) whose directions differ have no
    ``walking_direction_side``; their ``details["walks"]`` then give the share (2 walks left
    and 1 right: 2/3).

    Parameters
    ----------
    features : GaitFeatures or mapping

    Returns
    -------
    float or None
        In [0, 1]; None when no walk's direction is known.

    Examples
    --------
    >>> left_walk_share({"walking_direction_side": "right"})
    0.0
    >>> walks = [{"walking_direction_side": d} for d in ("left", "right", "left", None)]
    >>> round(left_walk_share({"walking_direction_side": None, "details": {"walks": walks}}), 3)
    0.667
    """
    direction = _get(features, "walking_direction_side")
    if direction in ("left", "right"):
        return 1.0 if direction == "left" else 0.0
    details = _get(features, "details")
    walks = details.get("walks") if isinstance(details, Mapping) else None
    known = [w.get("walking_direction_side") for w in walks if isinstance(w, Mapping)] \
        if isinstance(walks, (list, tuple)) else []
    known = [d for d in known if d in ("left", "right")]
    if not known:
        return None
    return known.count("left") / len(known)


def _left_share(direction, *, source: str) -> float | None:
    """Share of walks to the left of the side image: 1 for "left", 0 for "right", a share as
    given (checked to lie in [0, 1]); None when the direction is not known."""
    if direction is None:
        return None
    if direction in ("left", "right"):
        return 1.0 if direction == "left" else 0.0
    share = _finite_number(direction, what="direction", source=source, allow_missing=False)
    if not 0.0 <= share <= 1.0:
        raise FeaturesFileError(f"direction must be 'left', 'right' or a share of walks in [0, 1], "
                                f"got {direction!r}.", source=source)
    return share


def blend_arm_asymmetry(table, motion_rates, *, direction) -> float:
    """Arm asymmetry ``(left − right) / mean`` that the blended motion itself reads.

    The standard motions are symmetric, yet each reads its near and far arm a little
    differently, and consistently so (the stoop_large model +8 %).  Mixed by the blend rates,
    as the blend solve mixes every feature, this is what a character built with equal arm
    scales would read; on the closed-loop subject mix_a it predicted +7.0 % where that walk,
    rendered twice, read +7.9 % and +7 %.  The table's models walk to the left of the side
    image (the left arm near the camera); for a walk to the right the sides swap, and over
    walks both ways the difference averages out.

    Parameters
    ----------
    table : dict
        The standard-models table (its ``motion`` rows' per-arm areas).
    motion_rates : mapping of str to float
        Blend rates of the motion models (:attr:`BlendResult.rates`).
    direction : {"left", "right"}, float or None
        The person's walking direction in the side image, or the share of their walks that
        went to the left (:func:`left_walk_share`; 0.5: as many each way).  None (not
        known): 0 is returned, as no arm is known to be the near one.

    Returns
    -------
    float
        0 when no rated model has both arms measured.

    Examples
    --------
    >>> table = {"motion": {"a": {"arm_swing_front_left": 150.0, "arm_swing_back_left": 50.0,
    ...                           "arm_swing_front_right": 130.0, "arm_swing_back_right": 50.0}}}
    >>> round(blend_arm_asymmetry(table, {"a": 1.0}, direction="left"), 4)
    0.1053
    >>> round(blend_arm_asymmetry(table, {"a": 1.0}, direction="right"), 4)
    -0.1053
    >>> blend_arm_asymmetry(table, {"a": 1.0}, direction=0.5)
    0.0
    """
    left_share = _left_share(direction, source="blend_arm_asymmetry")
    if left_share is None:
        return 0.0
    rows = (table.get("motion") or {}) if isinstance(table, dict) else {}
    left = right = 0.0
    for model, rate in dict(motion_rates).items():
        areas = _arm_areas(rows.get(model) or {})
        if areas is None or not rate > 0:
            continue
        left += float(rate) * areas[0]
        right += float(rate) * areas[1]
    if not left + right > 0:
        return 0.0
    asymmetry = (left - right) / (0.5 * (left + right))
    # +0.0: a walk each way gives 0.0, not -0.0.
    return asymmetry * (2.0 * left_share - 1.0) + 0.0


def _per_arm(response) -> dict | None:
    """``{"left": response, "right": response}`` from one response for both arms or a mapping."""
    if response is None:
        return None
    if isinstance(response, Mapping):
        missing = {"left", "right"} - set(response)
        if missing:
            raise FeaturesFileError(f"arm_swing_response has no {' or '.join(sorted(missing))} arm.",
                                    source="arm_swing_response")
        return {"left": response["left"], "right": response["right"]}
    return {"left": response, "right": response}


def asymmetry_controls(features, *, reference_arm_swing: float | None = None, enabled: bool = True,
                       arm_swing_response=None, arm_asymmetry_noise: float = 0.0,
                       blend_arm_asymmetry: float = 0.0,
                       arm_scale_range: tuple[float, float] = ARM_SCALE_RANGE,
                       leg_phase_offset_range_cycles: tuple[float, float] = LEG_PHASE_OFFSET_RANGE_CYCLES,
                       ) -> AsymmetryControls:
    """Per-side arm-swing scales and left-leg phase offset that restore the person's asymmetry.

    The standard motions are symmetric, so the blend only matches the mean of the two arms;
    these controls are applied on top of the blended action.

    Parameters
    ----------
    features : GaitFeatures or mapping
        Uses ``arm_swing_{front,back}_{left,right}`` (GSV pixels), ``leg_phase_asymmetry_frames``
        and ``gait_period_frames`` (side-video frames).
    reference_arm_swing : float, optional
        Swept area of one arm (front + back, GSV pixels) in the blended model, e.g.
        ``result.reconstructed["arm_swing"]``
        of :func:`motion_blend_rates`.  Then the scales also make up for arm swing the blend
        could not reach.  Default: the person's own two-arm mean (pure asymmetry, scales
        averaging 1).
    enabled : bool, optional
        False returns the identity controls (1, 1, 0).
    arm_swing_response : sequence of (scale, area), or mapping of "left"/"right" to one, optional
        Swept area of one arm at known angle scales: one response for both arms
        (:func:`arm_swing_response` of the standard-models table) or one per arm
        (:func:`arm_swing_responses`, by which arm was near the camera).  The area grows much
        faster than the angle (the arm first has to clear the trunk), so dividing areas
        over-shoots: the character's arm then swept up to 1.5 times the person's in the
        closed-loop benchmark.  Each arm's scale is the one that sweeps its target area over
        the one that sweeps its area in the blend, on its own response.  The near arm's
        response is the steeper: with one response for both, the closed-loop subject
        arms_left_big read its arms +4.7 % (big, near) and +3.4 % (small, far) against the
        person's, with one per arm −1.1 % and −2.4 % (6 walks a side; −1.1 % and −2.2 %
        over 12).  Default: the area ratio.
    arm_asymmetry_noise : float, optional
        Spread of the measured arm asymmetry ``(left − right) / mean`` of a symmetric walker
        (:func:`arm_asymmetry_noise` of the standard-models table, whose motions are symmetric).
        The measured asymmetry ``a`` is shrunk by ``a² / (a² + noise²)`` (a Wiener gain), so
        a difference the measurement makes up on its own is not built into the character,
        while a clear one (``a`` of several times the noise) is kept.  Default 0: no shrinkage.
    blend_arm_asymmetry : float, optional
        The asymmetry the blended motion reads by itself (:func:`blend_arm_asymmetry`): only
        the person's asymmetry beyond it is shrunk and built in by the arm scales.  Without
        it, a stooped person's near/far difference, which the stoop_large model reproduces
        anyway, was built in a second time (closed loop, mix_a: left arm +4.3 %).
    arm_scale_range : (float, float), optional
        Clamp of the arm scales.
    leg_phase_offset_range_cycles : (float, float), optional
        Clamp of the leg phase offset, in cycles.

    Returns
    -------
    AsymmetryControls

    Notes
    -----
    ``leg_phase_asymmetry_frames`` Δ is the left leg's DSP-to-DSP swing time minus the right
    leg's.  The two half cycles add up to the period T, so they are ``T/2 + Δ/2`` and
    ``T/2 − Δ/2``: the left heel strike comes ``Δ/2`` frames after the symmetric half cycle,
    i.e. ``offset = Δ / (2 T)`` cycles.
    """
    if not enabled:
        return AsymmetryControls(enabled=False, notes=("asymmetry transfer is switched off.",))
    low, high = arm_scale_range
    if not (0 < low <= 1 <= high):
        raise FeaturesFileError(f"arm_scale_range must satisfy 0 < low <= 1 <= high, got {arm_scale_range!r}.",
                                source="arm_scale_range")
    phase_low, phase_high = leg_phase_offset_range_cycles
    if not (-0.5 < phase_low <= 0 <= phase_high < 0.5):
        raise FeaturesFileError("leg_phase_offset_range_cycles must lie in (-0.5, 0.5) and contain 0, "
                                f"got {leg_phase_offset_range_cycles!r}.", source="leg_phase_offset_range_cycles")
    notes = []

    def num(key):
        return _number_or_none(_get(features, key), what=f"feature {key!r}", source="measured features")

    sides = {}
    for side in ("left", "right"):
        front, back = num(f"arm_swing_front_{side}"), num(f"arm_swing_back_{side}")
        sides[side] = None if front is None or back is None else front + back
    scale_left = scale_right = 1.0
    noise = _finite_number(arm_asymmetry_noise, what="arm_asymmetry_noise", source="arm_asymmetry_noise",
                           allow_missing=False)
    if noise < 0:
        raise FeaturesFileError(f"arm_asymmetry_noise must be >= 0, got {arm_asymmetry_noise!r}.",
                                source="arm_asymmetry_noise")
    blend_asym = _finite_number(blend_arm_asymmetry, what="blend_arm_asymmetry", source="blend_arm_asymmetry",
                                allow_missing=False)
    if not -2.0 < blend_asym < 2.0:
        raise FeaturesFileError(f"blend_arm_asymmetry must lie in (-2, 2), got {blend_arm_asymmetry!r}.",
                                source="blend_arm_asymmetry")
    if sides["left"] is None or sides["right"] is None:
        notes.append("arm swing of one arm was not measured; both arms keep the blended swing.")
    else:
        mean = 0.5 * (sides["left"] + sides["right"])
        targets = dict(sides)   # the areas the scaled arms of the blend should sweep
        if mean > 0 and noise > 0:
            # The person's asymmetry beyond the blend's own near/far difference is what the
            # arm scales build; that part is shrunk, the blend's own is kept as it is.
            asym = (sides["left"] - sides["right"]) / mean - blend_asym
            gain = asym ** 2 / (asym ** 2 + noise ** 2)
            if gain < 0.5:
                beyond = " beyond the blend's own" if blend_asym != 0 else ""
                notes.append(f"arm asymmetry {asym:+.2f}{beyond} is within the measurement's own spread "
                             f"({noise:.2f}); kept at {gain:.0%}.")
            total = blend_asym + gain * asym
            targets = {"left": mean * (1 + 0.5 * total), "right": mean * (1 - 0.5 * total)}
        reference = reference_arm_swing
        if reference is not None:
            reference = _finite_number(reference, what="reference_arm_swing", source="reference_arm_swing",
                                       allow_missing=False)
        if reference is None:
            reference = mean
        if not reference > 0:
            notes.append("the reference arm swing is zero; both arms keep the blended swing.")
        else:
            # Each arm of the blend: the reference swing with the blend's own near/far difference.
            blended = {"left": reference * (1 + 0.5 * blend_asym), "right": reference * (1 - 0.5 * blend_asym)}
            responses = _per_arm(arm_swing_response)
            raw = {}
            for side in sides:
                base = None if responses is None else arm_scale_for_area(blended[side], responses[side])
                if base is not None and base > 0:
                    raw[side] = arm_scale_for_area(targets[side], responses[side]) / base
                else:
                    if base is not None:
                        notes.append(f"the blend's {side} arm swing lies below the arm models' response; "
                                     "using the area ratio.")
                    raw[side] = targets[side] / blended[side]
            clamped = {side: min(high, max(low, value)) for side, value in raw.items()}
            for side in sides:
                if clamped[side] != raw[side]:
                    notes.append(f"{side} arm swing scale {raw[side]:.3g} clamped to {clamped[side]:.3g}.")
            scale_left, scale_right = clamped["left"], clamped["right"]

    offset = 0.0
    delta, period = num("leg_phase_asymmetry_frames"), num("gait_period_frames")
    if delta is None or period is None or not period > 0:
        notes.append("leg phase asymmetry or gait period was not measured; the legs stay symmetric.")
    else:
        raw_offset = delta / (2.0 * period)
        offset = min(phase_high, max(phase_low, raw_offset))
        if offset != raw_offset:
            notes.append(f"leg phase offset {raw_offset:.3g} cycles clamped to {offset:.3g}.")
    return AsymmetryControls(arm_swing_scale_left=float(scale_left), arm_swing_scale_right=float(scale_right),
                             leg_phase_offset_cycles=float(offset), enabled=True, notes=tuple(notes))
