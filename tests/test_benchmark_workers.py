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
