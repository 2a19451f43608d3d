"""Render the bundled sample walk (``samples/studio_walk/``) in the virtual studio.

The sample visitor is deliberately none of the standard models: a taller-than-average body,
a mixed walk with large arm swing, slight stoop and long stride, and a left/right asymmetry.
Its description is the data below; ``python -m tools.make_sample`` re-renders it (about a
minute here) and ``truth.json`` records the 3-D ground truth.
"""
from __future__ import annotations

import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "samples" / "studio_walk"

SAMPLE_VISITOR = {
    "name": "sample_visitor",
    "body": {"tall_large": 0.45, "tall_small": 0.25, "short_large": 0.2, "short_small": 0.1},
    "motion": {"average": 0.3, "arm_swing_large": 0.35, "stoop_large": 0.15, "stride_large": 0.2},
    # Left arm swings more than the right, left leg slower (2.5 % of the cycle).
    "asymmetry": {"leg_phase": 0.025, "arm_front_L": 1.25, "arm_back_L": 1.2,
                  "arm_front_R": 0.85, "arm_back_R": 0.85},
}


def main(argv=None) -> int:
    sys.path.insert(0, str(ROOT))
    import bpy

    from blend_assets import character, motion
    from blend_assets.factory import studio

    bpy.ops.wm.read_factory_settings(use_empty=True)
    rig, mesh = character.build_character()
    character.apply_body_rates(rig, mesh, SAMPLE_VISITOR["body"])
    action = motion.mix_walk_actions(rig, SAMPLE_VISITOR["motion"], name="gait.sample_visitor", cycles=8,
                                     asymmetry=SAMPLE_VISITOR["asymmetry"])
    motion.assign_action(rig, action)
    result = studio.render_walk(OUT, character=rig, force=True)
    truth = dict(result["truth"])
    truth["visitor"] = SAMPLE_VISITOR
    (OUT / "truth.json").write_text(json.dumps(truth, indent=1) + "\n", encoding="utf-8")
    print(f"wrote {OUT}: " + ", ".join(sorted(p.name for p in OUT.iterdir())))
    return 0


if __name__ == "__main__":
    sys.exit(main())
