"""Many walks at once: ``measure_many`` and ``python -m gait_core measure-many`` on the bundled
sample, with a broken walk among good ones."""
from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from gait_core import CameraSetup, GaitFeatures, MeasurementCancelled
from gait_core.batch import Walk, measure_many, walk_from_folder
from gait_core.pipeline import measure_walk

ROOT = Path(__file__).resolve().parents[1]
SAMPLE = ROOT / "samples" / "studio_walk"


def _workers() -> list[int]:
    """Process ids of this process's batch workers still alive."""
    found = []
    for entry in Path("/proc").iterdir():
        try:
            stat = (entry / "stat").read_text()
            command = (entry / "cmdline").read_bytes()
        except (OSError, ValueError):
            continue
        fields = stat.rsplit(")", 1)[-1].split()
        if int(fields[1]) == os.getpid() and fields[0] != "Z" and b"gait_core._batch_worker" in command:
            found.append(int(entry.name))
    return found


@pytest.fixture(scope="module")
def alone():
    """The sample measured on its own, the reference for every batch."""
    return measure_walk(side=SAMPLE / "side.mp4", front=SAMPLE / "front.mp4",
                        camera=CameraSetup.load(SAMPLE / "camera.json")).features


@pytest.fixture
def folders(tmp_path):
    """Three visitors' folders: two copies of the sample, and one whose side video is broken."""
    made = []
    for name in ("visitor_1", "visitor_2", "visitor_3"):
        shutil.copytree(SAMPLE, tmp_path / name)
        made.append(tmp_path / name)
    (made[1] / "side.mp4").write_bytes(b"not a video")
    return made


def test_a_batch_gives_each_walk_its_own_result_in_order_and_goes_on_past_a_broken_one(folders, alone):
    walks = [walk_from_folder(f) for f in folders]
    results = list(measure_many(walks, workers=2))
    assert [r.walk.name for r in results] == ["visitor_1", "visitor_2", "visitor_3"]
    assert [r.ok for r in results] == [True, False, True]
    assert str(folders[1] / "side.mp4") in results[1].error and "cannot be opened as a video" in results[1].error
    for result in (results[0], results[2]):   # the same figures as measured alone
        assert result.features.height_m == pytest.approx(alone.height_m, abs=1e-9)
        assert result.features.gait_period_frames == pytest.approx(alone.gait_period_frames, abs=1e-9)
        assert result.features.arm_swing_front_left == pytest.approx(alone.arm_swing_front_left, abs=1e-9)
        assert result.seconds > 0


def test_the_batch_camera_serves_walks_without_one_of_their_own(tmp_path, alone):
    shutil.copytree(SAMPLE, tmp_path / "visitor")
    (tmp_path / "visitor" / "camera.json").unlink()
    walk = walk_from_folder(tmp_path / "visitor")
    assert walk.camera is None
    without, = measure_many([walk], workers=1)
    assert not without.ok and "camera" in without.error.lower()
    with_camera, = measure_many([walk], camera=CameraSetup.load(SAMPLE / "camera.json"), workers=1)
    assert with_camera.features.height_m == pytest.approx(alone.height_m, abs=1e-9)


def test_stopping_early_or_cancelling_stops_the_workers():
    walk = Walk(side=SAMPLE / "side.mp4", front=SAMPLE / "front.mp4", camera=CameraSetup.load(SAMPLE / "camera.json"))
    batch = measure_many([walk] * 6, workers=2)
    assert next(batch).ok
    batch.close()   # the caller stops iterating
    assert _workers() == []
    calls = []
    with pytest.raises(MeasurementCancelled):
        for _ in measure_many([walk] * 6, workers=2, cancel=lambda: calls.append(1) or len(calls) > 1):
            pass
    assert _workers() == []


def test_a_worker_killed_mid_batch_costs_no_walk():
    """As when the system's out-of-memory killer picks a worker: its walk is measured again."""
    import signal

    walk = Walk(side=SAMPLE / "side.mp4", front=SAMPLE / "front.mp4", camera=CameraSetup.load(SAMPLE / "camera.json"))
    results = []
    for result in measure_many([walk] * 8, workers=2):
        results.append(result)
        if len(results) == 2:
            os.kill(_workers()[0], signal.SIGKILL)
    assert [r.index for r in results] == list(range(8))   # none lost, none twice
    assert all(r.ok for r in results), [r.error for r in results if not r.ok]
    assert _workers() == []


def test_workers_that_cannot_start_stop_the_batch_with_a_clear_error(monkeypatch):
    import gait_core.batch as batch

    monkeypatch.setattr(batch.sys, "executable", "/bin/false")   # an interpreter that exits at once
    walk = Walk(side=SAMPLE / "side.mp4", camera=CameraSetup.load(SAMPLE / "camera.json"))
    with pytest.raises(RuntimeError, match="batch worker could not start .* exit code 1"):
        list(measure_many([walk] * 3, workers=2))
    assert _workers() == []


def _cli(*args):
    return subprocess.run([sys.executable, "-m", "gait_core", "measure-many", *map(str, args)],
                          capture_output=True, text=True, cwd=ROOT, timeout=600)


def test_the_command_writes_a_features_file_per_walk_keeps_existing_ones_and_names_the_broken_file(
        folders, tmp_path, alone):
    out = tmp_path / "features"
    done = _cli(*folders, "--out-dir", out, "--jobs", "2")
    assert done.returncode == 2, done.stderr
    assert sorted(p.name for p in out.iterdir()) == ["visitor_1.features.json", "visitor_3.features.json"]
    assert f"visitor_2: error: {folders[1] / 'side.mp4'}: cannot be opened as a video" in done.stderr
    assert "Traceback" not in done.stderr
    assert "measured 2 of 3 walks" in done.stdout and "1 failed: visitor_2" in done.stdout
    measured = GaitFeatures.load(out / "visitor_1.features.json")
    assert measured.height_m == pytest.approx(alone.height_m, abs=1e-9)

    # Mend the broken walk and run again: the existing files are kept, the mended walk measured.
    shutil.copy(SAMPLE / "side.mp4", folders[1] / "side.mp4")
    (out / "visitor_1.features.json").write_text(json.dumps({"edited": "by hand"}))
    again = _cli(*folders, "--out-dir", out)
    assert again.returncode == 0, again.stderr
    assert "visitor_1: kept" in again.stdout and "measured 1 of 3 walks" in again.stdout
    assert json.loads((out / "visitor_1.features.json").read_text()) == {"edited": "by hand"}
    assert GaitFeatures.load(out / "visitor_2.features.json").height_m == pytest.approx(alone.height_m, abs=1e-9)

    forced = _cli(folders[0], "--out-dir", out, "--force", "--jobs", "1")
    assert forced.returncode == 0, forced.stderr
    assert GaitFeatures.load(out / "visitor_1.features.json").height_m == pytest.approx(alone.height_m, abs=1e-9)


@pytest.mark.parametrize("args, message", [
    (["--jobs", "0"], "--jobs 0 must be 1 or more"),
    (["--out-dir", "{file}"], "is a file; --out-dir needs a folder"),
    (["{same_name}"], "have the same name"),
])
def test_the_command_refuses_bad_options_before_measuring(tmp_path, args, message):
    (tmp_path / "file").write_text("x")
    (tmp_path / "other" / "studio_walk").mkdir(parents=True)
    fill = {"file": tmp_path / "file", "same_name": tmp_path / "other" / "studio_walk"}
    args = [a.format(**fill) for a in args]
    if "--out-dir" not in args:
        args += ["--out-dir", str(tmp_path / "out")]
    done = _cli(SAMPLE, *args)
    assert done.returncode == 2 and message in done.stderr, done.stderr
    assert "Traceback" not in done.stderr


def test_a_bug_while_measuring_a_walk_is_one_line_on_screen_and_its_traceback_goes_to_a_file(
        folders, tmp_path, monkeypatch, capsys):
    import gait_core.pipeline as pipeline
    from gait_core import cli

    shutil.copy(SAMPLE / "side.mp4", folders[1] / "side.mp4")   # all three walks are good input
    real = pipeline.measure_walk

    def measure_walk_with_a_bug(**options):   # a bug in gait_core, hit by one walk only
        if "visitor_2" in str(options["side"]):
            return 1 / 0
        return real(**options)

    monkeypatch.setattr(pipeline, "measure_walk", measure_walk_with_a_bug)
    monkeypatch.setenv("OPENCV_LOG_LEVEL", "ERROR")   # as main() sets them, undone after the test
    monkeypatch.setenv("OPENCV_FFMPEG_LOGLEVEL", "-8")

    results = list(measure_many([walk_from_folder(f) for f in folders], workers=1))
    assert [r.ok for r in results] == [True, False, True]
    assert results[1].error.startswith("internal error (ZeroDivisionError: division by zero)")
    assert "Traceback" in results[1].details and "measure_walk_with_a_bug" in results[1].details
    assert results[0].details is None and results[2].details is None

    out = tmp_path / "features"
    assert cli.main(["measure-many", *map(str, folders), "--out-dir", str(out), "--jobs", "1"]) == 2
    shown = capsys.readouterr().err
    report = out / "visitor_2.internal-error.txt"
    assert [line for line in shown.splitlines() if line.startswith("visitor_2")] == [
        f"visitor_2: error: {results[1].error} The details are in {report}."]
    assert "Traceback" not in shown
    assert "ZeroDivisionError" in report.read_text() and "measure_walk_with_a_bug" in report.read_text()
    assert sorted(p.name for p in out.iterdir()) == ["visitor_1.features.json", "visitor_2.internal-error.txt",
                                                     "visitor_3.features.json"]
