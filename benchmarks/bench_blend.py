"""Blend-rate solve time per person (QP + LP), the compiled problem reused as in a kiosk."""
from __future__ import annotations

import time

import numpy as np


def _random_tables(rng):
    from gait_core.blend import BODY_FEATURES, BODY_MODELS, MOTION_FEATURES, MOTION_MODELS

    body = {m: {f: float(v) for f, v in zip(BODY_FEATURES, rng.normal([1.7, 0.45, 0.25], [0.2, 0.05, 0.03]))}
            for m in BODY_MODELS}
    motion = {m: {f: float(rng.normal(1.0, 0.3)) for f in MOTION_FEATURES} for m in MOTION_MODELS}
    return body, motion


def run(*, quick: bool = False) -> dict:
    from gait_core.blend import solve_blend_rates

    rng = np.random.default_rng(7)
    body, motion = _random_tables(rng)
    people = 50 if quick else 300
    out = {}
    for kind, table in (("body (4 models)", body), ("motion (7 models)", motion)):
        features = list(next(iter(table.values())))
        started = time.perf_counter()
        solve_blend_rates(table, {f: table[next(iter(table))][f] for f in features})  # compile once
        first_s = time.perf_counter() - started
        times = []
        for _ in range(people):
            measured = {f: float(np.mean([t[f] for t in table.values()]) * rng.uniform(0.8, 1.2)) for f in features}
            started = time.perf_counter()
            solve_blend_rates(table, measured)
            times.append(time.perf_counter() - started)
        out[kind] = {"first_solve_s": first_s, "median_s": float(np.median(times)),
                     "p95_s": float(np.percentile(times, 95)), "people": people}
    # What a person's motion solve costs with the bundled table: the quadratic surface through
    # its measured mixes, fitted for each of the 8 choices of one end per opposite pair of
    # models (Gauss-Newton steps), then Eq. 17-18 once at the rates reached.
    import json
    from pathlib import Path

    from gait_core.blend import MODEL_REST_HEIGHT_M, MOTION_FEATURES, motion_blend_rates, motion_feature_values

    table = json.loads((Path(__file__).resolve().parents[1] / "blend_assets" / "standard_models.json").read_text())
    rows = [motion_feature_values(row, default_height_m=MODEL_REST_HEIGHT_M) for row in table["motion"].values()]
    low = {f: min(r[f] for r in rows) for f in MOTION_FEATURES}
    high = {f: max(r[f] for r in rows) for f in MOTION_FEATURES}
    body = {"tall_large": 0.3, "short_small": 0.7}
    started = time.perf_counter()
    motion_blend_rates(table, {f: (low[f] + high[f]) / 2 for f in MOTION_FEATURES}, body_rates=body)
    first_s = time.perf_counter() - started
    times, steps = [], []
    for _ in range(people // 3):
        measured = {f: float(rng.uniform(low[f], high[f])) for f in MOTION_FEATURES}
        started = time.perf_counter()
        result = motion_blend_rates(table, measured, body_rates=body)
        times.append(time.perf_counter() - started)
        steps.append(result.solver.get("gauss_newton_steps", 0))
    mixes = len(table.get("motion_mix") or {})
    out[f"motion, bundled table ({mixes} measured mixes, 8 candidates, median {np.median(steps):.0f} steps)"] = {
        "first_solve_s": first_s, "median_s": float(np.median(times)), "p95_s": float(np.percentile(times, 95)),
        "people": people // 3}
    return out


def markdown(results: dict) -> str:
    lines = ["## Blend-rate solve (QP, Eq. 17, then LP, Eq. 18)", "",
             "| problem | first solve (compiles) | median per person | p95 |", "|---|---:|---:|---:|"]
    for kind, r in results.items():
        if isinstance(r, dict):
            lines.append(f"| {kind} | {1000 * r['first_solve_s']:.0f} ms | {1000 * r['median_s']:.1f} ms | "
                         f"{1000 * r['p95_s']:.1f} ms |")
    lines.append("")
    return "\n".join(lines)
