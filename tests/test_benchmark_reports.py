"""The closed-loop report's paired comparison: walk k against walk k, the mean's standard
error, and whether that decides the ±3 % target."""
from __future__ import annotations

import pytest

from benchmarks import bench_closed_loop


def _walks(left, right):
    return [{"arm_swing_left": a, "arm_swing_right": b} for a, b in zip(left, right)]


def test_paired_differences_are_taken_walk_by_walk_with_the_standard_error_of_their_mean():
    subject = _walks([100.0, 200.0, 300.0], [100.0, 100.0, 100.0])
    character = _walks([110.0, 220.0, 330.0], [90.0, 100.0, 110.0])
    pair = bench_closed_loop.paired_arm_differences(subject, character)
    # The same +10 % in every walk, however much the walks differ from each other: no doubt.
    assert pair["arm_swing_left"]["diffs"] == pytest.approx([10.0, 10.0, 10.0])
    assert pair["arm_swing_left"]["se"] == pytest.approx(0.0, abs=1e-12)
    assert pair["arm_swing_right"]["mean"] == pytest.approx(0.0, abs=1e-12)
    assert pair["arm_swing_right"]["se"] == pytest.approx(10.0 / 3 ** 0.5)   # std 10 %, 3 walks
    assert bench_closed_loop.paired_arm_differences(subject[:1], character[:1])["arm_swing_left"]["se"] is None


@pytest.mark.parametrize("mean, se, verdict", [(-5.5, 0.6, "outside"), (0.2, 1.0, "inside"), (4.1, 3.0, "undecided"),
                                               (-2.0, 0.6, "undecided"), (1.0, 0.9, "inside")])
def test_a_difference_decides_the_target_only_by_more_than_two_standard_errors(mean, se, verdict):
    assert bench_closed_loop._against_target(mean, se) == verdict


_FAKE_SECTION = '''
import json, pathlib
COUNTER = pathlib.Path(__file__).with_suffix(".runs")

def run(*, quick=False):
    count = (int(COUNTER.read_text()) if COUNTER.exists() else 0) + 1
    COUNTER.write_text(str(count))
    return {"count": count, "quick": quick}

def markdown(results):
    return f"## {__name__} run {results['count']}{' (quick)' if results['quick'] else ''}\\n"
'''


def test_bench_only_reruns_its_sections_and_keeps_the_others_tables(tmp_path, monkeypatch):
    import json
    import sys

    from benchmarks import run as bench_run

    for name in ("fake_alpha", "fake_beta"):
        (tmp_path / f"{name}.py").write_text(_FAKE_SECTION)
    (tmp_path / "benchmarks").mkdir()
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setattr(bench_run, "ROOT", tmp_path)
    monkeypatch.setattr(bench_run, "SECTIONS", ("fake_alpha", "fake_beta"))
    monkeypatch.setattr(sys, "path", list(sys.path))   # main() prepends ROOT

    def report():
        return (tmp_path / "BENCHMARKS.md").read_text(), json.loads((tmp_path / "benchmarks" / "latest.json").read_text())

    assert bench_run.main([]) == 0
    text, results = report()
    assert "fake_alpha run 1" in text and "fake_beta run 1" in text and "kept_sections" not in results
    assert bench_run.main(["--only", "beta"]) == 0
    text, results = report()
    assert "fake_alpha run 1" in text and "fake_beta run 2" in text          # alpha kept, not run again
    assert results["fake_alpha"]["count"] == 1 and results["fake_beta"]["count"] == 2
    assert "re-ran fake_beta; kept from the previous run: fake_alpha" in text
    assert results["kept_sections"]["fake_alpha"] == results["fake_alpha"]["run_at"]
    # A quick run is not mixed with a full one's numbers.
    assert bench_run.main(["--quick", "--only", "beta"]) == 0
    text, results = report()
    assert "fake_alpha" not in text and "fake_beta run 3 (quick)" in text and "fake_alpha" not in results


def test_studio_render_table_compares_the_best_of_each_way():
    from benchmarks import bench_blender

    results = {"runs": [{}], "build_target_s": 2.0,
               "median": {"import_bpy_s": 1.0, "import_addon_s": 0.1, "register_s": 0.01, "solve_s": 0.2,
                          "build_cold_s": 0.5, "build_warm_s": 0.3, "still_s": 0.4, "unregister_s": 0.01},
               "studio_render": {"frames": 24, "views": 2,
                                 "seconds": {"whole": 12.0, "windowed": 4.8}}}
    table = bench_blender.markdown(results)
    assert "| whole | 12.00 | 0.250 s |" in table          # per frame of the 48
    assert "| 4.80 | 0.100 s |" in table
    assert "| speed-up | 2.50 × | |" in table


def test_peak_memory_is_the_measurements_own_not_the_parents(tmp_path):
    """The child's peak RSS must not inherit the bench process's (Linux keeps ru_maxrss
    across fork and exec: a clean-clone bench read 949 MB for a 290 MB measurement)."""
    import numpy as np

    from benchmarks import bench_measure

    ballast = np.ones(150_000_000)   # 1.2 GB resident in this process while the child runs
    folder = bench_measure.make_videos(tmp_path / "pair", frames=150)
    memory = bench_measure.peak_memory(folder)
    assert ballast.sum() == 150_000_000
    assert memory["frames"] == 300
    assert 50 < memory["max_rss_mb"] < 900
    assert 0 < memory["python_peak_mb"] < memory["max_rss_mb"]


def test_streamed_floor_decodes_every_frame_of_both_views(tmp_path):
    from benchmarks import bench_measure

    folder = bench_measure.make_videos(tmp_path / "pair", frames=90)
    result = bench_measure.streamed_floor(folder, repeats=2)
    assert result["frames"] == 180
    # Both are timed (how they compare is the benchmark's figure, not a test: on a busy
    # machine one run's decoding can take longer than the other's decoding plus the floor).
    assert result["decode_only_s"] > 0 and result["floor_s"] > 0
    assert result["ratio_to_decode"] == pytest.approx(result["floor_s"] / result["decode_only_s"])


def _stage_results(*, floor_s: float, analysis_ms: float) -> dict:
    """Stage timings as bench_measure.run returns them: 10 ms each, the given analyses, a
    0.25 s measurement, and a streamed floor against 100 ms of decoding."""
    from benchmarks import bench_measure

    stages = {f"{view}: {key}": 10.0 for view in ("side", "front") for _, key in bench_measure._STAGE_ROWS}
    stages["side: whole analysis (period, key frames, features)"] = analysis_ms
    stages["front: analysis (key frames, width)"] = 0.0
    return {"stages_studio": {"stages_ms": stages}, "one_person_studio": {"decode_only_s": 0.1, "measure_s": 0.25},
            "streamed_floor_studio": {"decode_only_s": 0.1, "floor_s": floor_s, "ratio_to_decode": floor_s / 0.1}}


def test_the_streamed_floor_says_whether_any_measurement_of_this_design_can_meet_the_ratio():
    from benchmarks import bench_measure

    missed = "\n".join(bench_measure._stages_markdown(_stage_results(floor_s=0.14, analysis_ms=20.0)))
    assert "1.40 × decode-only (100 ms); with the analyses (20 ms), **1.60 ×**" in missed
    assert "the volume's assembly: 90 ms today), a measurement of this design would miss 1.5 × decode-only" in missed
    room = "\n".join(bench_measure._stages_markdown(_stage_results(floor_s=0.12, analysis_ms=10.0)))
    assert "**1.30 ×**" in room and "the volume's assembly) would have 20 ms; it takes 120 ms." in room
    assert "would miss" not in room


_JUDGED_SECTION = '''
def run(*, quick=False):
    if __name__ == "fake_broken":
        raise RuntimeError("renderer missing")
    return {"speed_s": 0.25 if __name__ == "fake_fast" else 0.5}

def verdicts(results):
    return [{"target": "≤ 0.3 s", "figure": f"{results['speed_s']} s", "ok": results["speed_s"] <= 0.3}]

def markdown(results):
    return f"## {__name__}\\n"
'''


def test_the_report_opens_with_every_sections_targets_judged_as_its_tables_judge_them(tmp_path, monkeypatch):
    import json
    import sys

    from benchmarks import run as bench_run

    names = ("fake_fast", "fake_slow", "fake_broken", "fake_unjudged")
    for name in names[:3]:
        (tmp_path / f"{name}.py").write_text(_JUDGED_SECTION)
    (tmp_path / "fake_unjudged.py").write_text(_FAKE_SECTION)   # no verdicts(): no row
    (tmp_path / "benchmarks").mkdir()
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setattr(bench_run, "ROOT", tmp_path)
    monkeypatch.setattr(bench_run, "SECTIONS", names)
    monkeypatch.setattr(sys, "path", list(sys.path))

    assert bench_run.main([]) == 0
    text = (tmp_path / "BENCHMARKS.md").read_text()
    glance = text[text.index("## Targets at a glance"):text.index("## fake_fast")]
    assert "| fake_fast | ≤ 0.3 s | 0.25 s | **PASS** |" in glance
    assert "| fake_slow | ≤ 0.3 s | 0.5 s | **FAIL** |" in glance
    assert "| fake_broken | the whole section | failed | **FAIL** |" in glance
    assert "fake_unjudged" not in glance
    assert "1 of 3 targets met; not met: fake_slow, ≤ 0.3 s; fake_broken, the whole section." in glance
    saved = json.loads((tmp_path / "benchmarks" / "latest.json").read_text())["verdicts"]
    assert [(v["section"], v["ok"]) for v in saved] == [("fake_fast", True), ("fake_slow", False),
                                                        ("fake_broken", False)]


def test_the_speed_verdicts_judge_the_studio_pair_and_give_the_least_any_measurement_could_take():
    from benchmarks import bench_measure

    results = _stage_results(floor_s=0.14, analysis_ms=20.0)
    results["one_person_studio"].update(ratio_to_decode=2.36, measure_s=0.236)
    ratio, per_person = bench_measure.verdicts(results)
    assert ratio["ok"] is False and ratio["figure"].startswith("2.36 × (decoding, the floor's calls and the "
                                                               "analyses alone: 1.60 ×")
    assert per_person == {"target": "≤ 0.3 s per person (studio pair, one core)", "figure": "0.236 s", "ok": True}


def test_accuracy_targets_not_measured_at_all_are_failed_at_a_glance_too():
    from benchmarks import bench_accuracy

    nothing = bench_accuracy.verdicts({"summary": bench_accuracy.summarize([])})
    # The nine targets over all cases, every one failed; the asymmetry signs have no case to judge.
    assert len(nothing) == 9 and not any(v["ok"] for v in nothing)
    assert {"target": "height (body, rest pose): MAE ≤ 1 cm", "figure": "—", "ok": False} in nothing
    assert not any("asymmetry" in v["target"] for v in nothing)
