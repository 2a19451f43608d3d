"""The benchmark's render workers: a worker that dies of a signal (as Blender's video writer
once did) is run once more; one that fails by itself is not, and its error names the folder."""
from __future__ import annotations

import pytest

from benchmarks import bench_accuracy

# Counts its runs in the folder; aborts (SIGABRT, like a heap error) while told to.
_WORKER = """
import json, os, sys
params = json.load(open(sys.argv[2]))
folder = os.path.dirname(sys.argv[2])
runs = os.path.join(folder, "runs")
count = (int(open(runs).read()) if os.path.exists(runs) else 0) + 1
open(runs, "w").write(str(count))
print("run", count, flush=True)
if count <= params["abort_runs"]:
    os.abort()
sys.exit(params["exit_code"])
"""


def _runs(folder) -> int:
    return int((folder / "runs").read_text())


def test_a_worker_killed_by_a_signal_is_run_once_more(tmp_path):
    bench_accuracy._run_worker(_WORKER, {"abort_runs": 1, "exit_code": 0}, tmp_path)
    assert _runs(tmp_path) == 2
    assert "run 1" in (tmp_path / "crashed-1.log").read_text()
    assert "run 2" in (tmp_path / "render.log").read_text()


def test_a_worker_that_keeps_crashing_fails_with_its_folder_named(tmp_path):
    with pytest.raises(RuntimeError, match=f"exit -6.*{tmp_path.name}"):
        bench_accuracy._run_worker(_WORKER, {"abort_runs": 5, "exit_code": 0}, tmp_path)
    assert _runs(tmp_path) == 2


def test_a_worker_that_fails_by_itself_is_not_retried(tmp_path):
    with pytest.raises(RuntimeError, match=r"exit 3\)"):
        bench_accuracy._run_worker(_WORKER, {"abort_runs": 0, "exit_code": 3}, tmp_path)
    assert _runs(tmp_path) == 1


def test_a_side_only_case_keeps_the_other_cases_render_keys_and_needs_no_front_video(tmp_path):
    import json

    case = bench_accuracy.StudioCase(name="walk")
    side_only = bench_accuracy.StudioCase(name="walk", side_only=True)
    # A case without the option hashes as before the option existed; with it, it is another render.
    assert "side_only" not in case.to_dict() and side_only.to_dict()["side_only"] is True
    assert bench_accuracy.case_key(case) != bench_accuracy.case_key(side_only)
    assert "side view only" in side_only.describe()
    for name in ("side.mp4", "camera.json", "truth.json", "extra.json"):
        (tmp_path / name).write_text("x")
    (tmp_path / "case.json").write_text(json.dumps(case.to_dict()))
    assert not bench_accuracy.is_rendered(tmp_path)        # both views were asked for
    (tmp_path / "case.json").write_text(json.dumps(side_only.to_dict()))
    assert bench_accuracy.is_rendered(tmp_path)


def _fake_rendered_case(folder, *, n_frames: int = 24):
    """A case folder with the studio's truth.json as a render writes it (what the scene-truth
    worker and load_truth read); no video."""
    import json

    folder.mkdir()
    (folder / "truth.json").write_text(json.dumps({
        "first_scene_frame": 1, "n_frames": n_frames, "section_entry_frame": 0, "section_exit_frame": n_frames - 1,
        "left_heel_strike_frames": [], "right_heel_strike_frames": [], "period_frames": None, "period_s": None,
        "speed_m_per_s": 1.2, "step_length_m": 0.6, "cadence_steps_per_min": 110.0, "direction": "left",
        "fps": 30.0, "max_top_z_m": 1.7}))
    return folder


def test_the_scene_truth_measures_the_posed_mesh_at_the_frames_asked_and_adds_frames_later(tmp_path):
    import json
    from types import SimpleNamespace

    case = bench_accuracy.StudioCase(name="walk")
    first = _fake_rendered_case(tmp_path / "first")
    both = _fake_rendered_case(tmp_path / "both")
    bench_accuracy.ensure_truth([case], {"walk": first}, frames={"walk": [5]})
    bench_accuracy.ensure_truth([case], {"walk": both}, frames={"walk": [3, 5, 40]})   # 40: past the video
    path = first / bench_accuracy.truth_file()
    alone, together = (json.loads((f / bench_accuracy.truth_file()).read_text()) for f in (first, both))
    assert len(alone["per_frame"]["arm_deg"]["left"]) == 24          # bones: every frame
    assert "5" in alone["mesh_at_frame"] and "40" not in together["mesh_at_frame"]
    assert set(together["mesh_at_frame"]) - set(alone["mesh_at_frame"]) <= {"3"}
    # A frame's posed mesh does not depend on the frames measured with it.
    assert together["mesh_at_frame"]["5"] == alone["mesh_at_frame"]["5"]
    assert 1.5 < alone["mesh_at_frame"]["5"]["height_m"] < 1.9 and 0.1 < alone["mesh_at_frame"]["5"]["width_m"] < 1
    # Frames it has already: no worker runs; new ones are added, the others kept as they were.
    written = path.stat().st_mtime_ns
    logged = []
    bench_accuracy.ensure_truth([case], {"walk": first}, frames={"walk": [5]}, log=logged.append)
    assert path.stat().st_mtime_ns == written and logged == []
    bench_accuracy.ensure_truth([case], {"walk": first}, frames={"walk": [3]})
    grown = json.loads(path.read_text())
    assert grown["mesh_at_frame"]["3"] == together["mesh_at_frame"]["3"]
    assert {k: grown["mesh_at_frame"][k] for k in alone["mesh_at_frame"]} == alone["mesh_at_frame"]
    # The comparison reads the mesh at the measurement's frames, and says so when one is missing.
    used = SimpleNamespace(side=SimpleNamespace(arm_ssp_source=[3], leg_ssp_source=[5]),
                           front=SimpleNamespace(ssp_source=[5]))
    truth = bench_accuracy.load_truth(first, used)
    assert truth["thickness_at_frames_m"] == grown["mesh_at_frame"]["3"]["thickness_m"]
    assert truth["width_at_frames_m"] == grown["mesh_at_frame"]["5"]["width_m"]
    assert bench_accuracy.frames_used(used) == [3, 5]
    with pytest.raises(RuntimeError, match=r"no posed mesh at frame\(s\) \[7\]"):
        bench_accuracy.load_truth(first, SimpleNamespace(side=SimpleNamespace(arm_ssp_source=[7], leg_ssp_source=[]),
                                                         front=None))
