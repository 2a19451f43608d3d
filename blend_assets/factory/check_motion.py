"""Print how the standard walk models compare with real motion capture and with themselves.

Usage::

    .venv/bin/python -m blend_assets.factory.check_motion [--data ../shared/data] [--blender]

Tables:

1. Per model: step and stride length, walking speed (32 frames per cycle at 30 fps), foot
   skate (largest slide of a planted sole point), pelvis bob and sway, swing clearance,
   trunk lean, arm swing.  With ``--blender`` the skate is also measured on the actions
   evaluated by Blender (a bare armature with skeleton.py's bones).
2. The average model's animated joint angles against the normative tables they were fitted
   to (RMS over the tabulated points).
3. The average model against the Bandai-Namco "normal" walk (and Xia's neutral walk):
   sagittal angles measured the same way on both (``blend_assets.bvh``), cut at right heel
   strikes, time-normalized and averaged; RMS difference per joint in degrees.
4. Trunk lean of stoop_large / average / stoop_small against the Bandai "elderly" walk and
   Xia's "old" walk.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from .. import bvh
from .. import gait_kinematics as gk

ROOT = Path(__file__).resolve().parents[2]
DEFAULT_DATA = ROOT.parent / "shared" / "data"
CURVE_KEYS = ("thigh", "knee", "ankle", "shoulder", "trunk_lean")
CYCLES_FOR_CURVES = 6


def model_curves(cycle: gk.WalkCycle, *, fps: float = gk.FPS):
    """Cycle-averaged sagittal curves of a model, measured like a BVH file (bvh.py)."""
    frames = np.arange(CYCLES_FOR_CURVES * gk.CYCLE_FRAMES + 1, dtype=float)
    heads, tails, _world, _contacts = cycle.world(frames, period_frames=gk.CYCLE_FRAMES)
    marks = gk.landmarks(heads, tails)
    return bvh.walk_cycle_curves(marks, fps=fps)


def _rms(a, b):
    return float(np.sqrt(np.mean((np.asarray(a) - np.asarray(b)) ** 2)))


def _bvh_curves(path, mapping, *, unit_m=0.01, steady_fraction=0.1):
    data = bvh.read_bvh(path)
    marks = bvh.gait_landmarks(data, mapping, unit_m=unit_m)
    curves, info = bvh.walk_cycle_curves(marks, fps=data.fps, steady_fraction=steady_fraction)
    return data, marks, curves, info


def _model_table(cycles, blender_skate=None):
    print("1. Standard models (32 frames per cycle at 30 fps; skate: largest slide of a planted "
          "sole point, 128 samples per cycle)")
    head = (f"{'model':16s} {'step m':>7s} {'stride m':>8s} {'speed m/s':>9s} {'skate cm':>8s}"
            f"{' bpy cm' if blender_skate else ''} {'bob cm':>6s} {'sway cm':>7s} {'clear cm':>8s}"
            f" {'lean deg':>8s} {'arm p2p':>7s}")
    print(head)
    for model, cycle in cycles.items():
        m = gk.cycle_metrics(cycle)
        extra = f" {blender_skate[model] * 100:6.2f}" if blender_skate else ""
        print(f"{model:16s} {m['step_m']:7.3f} {m['stride_m']:8.3f} {m['speed_mps']:9.2f} "
              f"{m['skate_m'] * 100:8.2f}{extra} {m['bob_m'] * 100:6.1f} {m['sway_m'] * 100:7.1f} "
              f"{m['swing_clearance_m'] * 100:8.1f} {m['trunk_lean_deg']:8.1f} {m['arm_swing_deg']:7.1f}")
    print()


def _normative_table(cycle):
    print("2. Average model's animated angles vs the normative tables (RMS at the tabulated %)")
    for key, table in (("hip_flexion", "hip_flexion"), ("knee_flexion", "knee_flexion"),
                       ("ankle_dorsiflexion", "ankle_dorsiflexion"),
                       ("shoulder_flexion", "shoulder_flexion"), ("elbow_flexion", "elbow_flexion")):
        pct, deg = np.array(gk.NORMATIVE_TABLES_DEG[table], float).T
        animated = cycle.angles_deg(pct / 100.0)[f"{key}.R"]
        fitted = gk.normative_curve_deg(table, pct / 100.0)
        print(f"   {key:20s} animated {_rms(animated, deg):5.2f} deg   Fourier fit alone "
              f"{_rms(fitted, deg):5.2f} deg   largest |animated - table| "
              f"{np.max(np.abs(animated - deg)):5.2f} deg")
    print()


def _mocap_table(average, data_dir: Path):
    normal = data_dir / "bandai_walk" / "dataset-2_walk_normal_001.bvh"
    neutral = data_dir / "xia_walk" / "neutral_01_000.bvh"
    model, model_info = model_curves(average)
    refs = []
    if normal.exists():
        refs.append(("Bandai normal", _bvh_curves(normal, bvh.BANDAI_LANDMARKS)))
    if neutral.exists():
        refs.append(("Xia neutral", _bvh_curves(neutral, bvh.XIA_LANDMARKS, steady_fraction=0.0)))
    if not refs:
        print(f"3. (no motion capture under {data_dir})\n")
        return
    print("3. Average model vs motion capture: RMS difference of the cycle-averaged sagittal "
          "curves (deg; right side, 0 % = right heel strike by Zeni's method on both)")
    print(f"   {'':14s}" + "".join(f"{k:>11s}" for k in CURVE_KEYS) + "   cycles  period s")
    for label, (_data, _marks, curves, info) in refs:
        row = "".join(f"{_rms(model[k], curves[k]):11.1f}" for k in CURVE_KEYS)
        print(f"   {label:14s}{row}   {info['n_cycles']:6d}  {info['period_s']:8.3f}")
    print("   ranges (min..max deg over the cycle):")
    for label, curves in [("model", model)] + [(lbl, r[2]) for lbl, r in refs]:
        print(f"   {label:14s}" + "".join(
            f"{curves[k].min():5.0f}..{curves[k].max():<4.0f}" for k in CURVE_KEYS))
    bandai = dict(refs).get("Bandai normal")
    if bandai is not None:
        info = bandai[3]
        print(f"   Bandai normal: speed {info['speed_mps']:.2f} m/s, stride {info['stride_m']:.2f} m, "
              f"period {info['period_s']:.3f} s; model: speed {model_info['speed_mps']:.2f} m/s, "
              f"stride {model_info['stride_m']:.2f} m, period {model_info['period_s']:.3f} s")
    print()


def _lean_table(cycles, data_dir: Path):
    print("4. Trunk lean (pelvis -> neck base from vertical, mean over the walk, deg)")
    for model in ("stoop_large", "average", "stoop_small"):
        print(f"   {model:22s} {gk.cycle_metrics(cycles[model])['trunk_lean_deg']:6.1f}")
    for label, path, mapping in (
            ("Bandai elderly", data_dir / "bandai_walk" / "dataset-2_walk_elderly_001.bvh", bvh.BANDAI_LANDMARKS),
            ("Bandai normal", data_dir / "bandai_walk" / "dataset-2_walk_normal_001.bvh", bvh.BANDAI_LANDMARKS),
            ("Xia old_13_000", data_dir / "xia_walk" / "old_13_000.bvh", bvh.XIA_LANDMARKS),
            ("Xia neutral_01_000", data_dir / "xia_walk" / "neutral_01_000.bvh", bvh.XIA_LANDMARKS)):
        if path.exists():
            data = bvh.read_bvh(path)
            lean = bvh.sagittal_angles_deg(bvh.gait_landmarks(data, mapping))["trunk_lean"]
            print(f"   {label:22s} {lean.mean():6.1f}")
    large = gk.cycle_metrics(cycles["stoop_large"])["trunk_lean_deg"]
    print(f"   stoop_large sits between the Bandai elderly (~10) and Xia's old walk (~38): {large:.1f}")
    print()


def _blender_skate():
    import bpy  # noqa: F401  (only with --blender)

    from .. import motion

    rig = motion.build_bare_armature("CheckMotionRig")
    actions = motion.create_walk_actions(rig)
    frames = np.arange(0, 2 * gk.CYCLE_FRAMES + 1, 0.25)
    out = {}
    for model, action in actions.items():
        sampled = motion.sample_action(rig, action, frames)
        points = np.stack([sampled[n] for n in gk.CONTACT_POINT_NAMES], axis=1)
        out[model] = gk.foot_skate_m(points)
    return out


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", type=Path, default=DEFAULT_DATA, help="the shared data folder")
    parser.add_argument("--blender", action="store_true", help="also measure skate on Blender actions")
    args = parser.parse_args(argv)
    cycles = {m: gk.walk_cycle(m) for m in gk.MODEL_NAMES}
    rng = np.random.default_rng(7)
    mix_rates = dict(zip(gk.MODEL_NAMES, rng.dirichlet(np.ones(len(gk.MODEL_NAMES)))))
    cycles_with_mix = dict(cycles)
    cycles_with_mix["random mix"] = gk.mix_cycle(mix_rates)
    blender_skate = None
    if args.blender:
        blender_skate = _blender_skate()
        blender_skate["random mix"] = float("nan")
    _model_table(cycles_with_mix, blender_skate)
    _normative_table(cycles["average"])
    _mocap_table(cycles["average"], args.data)
    _lean_table(cycles, args.data)
    return 0


if __name__ == "__main__":
    sys.exit(main())
