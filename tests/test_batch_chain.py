"""The whole chain in batch (``python -m addon.batch``): real bpy processes, real videos.

One batch of three people (two sample walks and a corrupt video) is made once for the module;
the other tests work on copies of its inputs and outputs.  Previews are 64 x 48 and one gait
cycle long, to keep the module near a minute of Blender work on two cores.
"""
from __future__ import annotations

import csv
import html.parser
import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SAMPLES = ROOT / "samples"
FAST = ["--cycles", "1", "--preview-size", "64", "48"]
KINDS = ("features", "sheet", "blend_rates", "blend", "preview", "gltf")


def _batch(*args, timeout=600):
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    return subprocess.run([sys.executable, "-m", "addon.batch", *map(str, args)], cwd=ROOT, env=env,
                          capture_output=True, text=True, timeout=timeout)


def _person_folder(target: Path, sample: str) -> Path:
    target.mkdir(parents=True)
    for name in ("side.mp4", "front.mp4", "camera.json"):
        shutil.copy2(SAMPLES / sample / name, target / name)
    return target


def _report(out: Path) -> dict:
    return json.loads((out / "report.json").read_text(encoding="utf-8"))


def _people(out: Path) -> dict:
    return {p["person"]: p for p in _report(out)["people"]}


@pytest.fixture(scope="module")
def first_batch(tmp_path_factory):
    """alice (the studio sample), bob (the synthetic sample) and carol (a corrupt side video),
    made by the local pool of two into a folder whose name has a space and an accent."""
    root = tmp_path_factory.mktemp("batch")
    source = root / "visitors"
    _person_folder(source / "alice", "studio_walk")
    _person_folder(source / "bob", "synthetic_walk")
    (source / "carol").mkdir()
    (source / "carol" / "side.mp4").write_bytes(b"\x00\x00\x00\x18ftypisom" + os.urandom(40_000))
    out = root / "out dir é"
    started = time.perf_counter()
    run = _batch(source, "--out", out, "--jobs", "2", *FAST)
    return {"root": root, "source": source, "out": out, "run": run, "seconds": time.perf_counter() - started}


def _copy_batch(first_batch, tmp_path) -> tuple[Path, Path]:
    source, out = tmp_path / "visitors", tmp_path / "out"
    shutil.copytree(first_batch["source"], source)
    shutil.copytree(first_batch["out"], out)
    return source, out


def test_a_batch_makes_every_output_for_the_good_people_and_one_line_for_the_bad_one(first_batch):
    run, out = first_batch["run"], first_batch["out"]
    assert run.returncode == 2, run.stderr[-2000:]
    error_lines = [line for line in run.stderr.replace("\r", "\n").splitlines() if ": error: " in line]
    assert len(error_lines) == 1 and error_lines[0].startswith("carol: error: "), run.stderr[-2000:]
    assert "side.mp4" in error_lines[0] and "Traceback" not in run.stderr
    people = _people(out)
    assert [people[name]["status"] for name in ("alice", "bob", "carol")] == ["done", "done", "failed"]
    for name in ("alice", "bob"):
        person = people[name]
        assert set(person["outputs"]) == set(KINDS)
        for kind in KINDS:
            path = out / name / person["outputs"][kind]["file"]
            assert path.is_file() and path.stat().st_size == person["outputs"][kind]["bytes"], path
        folder = out / name
        assert (folder / person["outputs"]["gltf"]["file"]).read_bytes()[:4] == b"glTF"
        assert (folder / person["outputs"]["sheet"]["file"]).read_bytes()[:4] == b"\x89PNG"
        features = json.loads((folder / person["outputs"]["features"]["file"]).read_text())
        assert person["features"]["height_m"] == pytest.approx(features["height_m"])
        assert 1.5 < features["height_m"] < 2.0
        assert sum(person["rates"]["body"].values()) == pytest.approx(1.0, abs=0.02)
        assert person["seconds"]["total"] > 0 and person["peak_memory_mib"] > 50
        assert (out / person["log"]).is_file()
    carol = people["carol"]
    assert "cannot be opened" in carol["error"] and not (out / "carol").exists()
    # Nothing half-made is left: the work folders are gone, no partial files.
    assert not any((out / ".batch-work").iterdir()) if (out / ".batch-work").exists() else True
    assert not [p for p in out.rglob("*") if "partial" in p.name]


class _StrictHTML(html.parser.HTMLParser):
    """Every element closed, in order (HTML5's void elements excepted)."""

    VOID = {"meta", "img", "br", "link", "input", "hr", "col", "source"}

    def __init__(self):
        super().__init__(convert_charrefs=True)
        self.stack, self.problems, self.links, self.text = [], [], [], []

    def handle_starttag(self, tag, attrs):
        attrs = dict(attrs)
        self.links += [attrs[a] for a in ("href", "src") if a in attrs]
        if tag not in self.VOID:
            self.stack.append(tag)

    def handle_endtag(self, tag):
        if not self.stack or self.stack[-1] != tag:
            self.problems.append(f"</{tag}> closes {self.stack[-1:] or 'nothing'} at {self.getpos()}")
        else:
            self.stack.pop()

    def handle_data(self, data):
        self.text.append(data)


def test_the_html_report_is_well_formed_and_shows_each_person(first_batch):
    out = first_batch["out"]
    page = (out / "report.html").read_text(encoding="utf-8")
    assert page.startswith("<!DOCTYPE html>")
    parser = _StrictHTML()
    parser.feed(page)
    parser.close()
    assert not parser.problems and not parser.stack, (parser.problems, parser.stack)
    for link in parser.links:   # thumbnails, previews, logs: all relative, all there
        assert (out / link).exists(), link
    text = " ".join(parser.text)
    people = _people(out)
    for name in ("alice", "bob"):
        assert f"{name}/{people[name]['outputs']['sheet']['file']}" in parser.links
        assert f"{name}/{people[name]['outputs']['preview']['file']}" in parser.links
        assert f"{people[name]['features']['height_m']:.2f}" in text
    assert people["carol"]["error"] in text


def test_a_rerun_starts_no_blender_for_people_already_made(first_batch, tmp_path):
    source, out = _copy_batch(first_batch, tmp_path)
    made = {name: {p.name: p.stat().st_mtime_ns for p in (out / name).iterdir()} for name in ("alice", "bob")}
    logs = {name: (out / "logs" / f"{name}.log").stat().st_mtime_ns for name in ("alice", "bob")}
    run = _batch(source, "--out", out, "--jobs", "2", *FAST)
    assert run.returncode == 2, run.stderr[-2000:]
    people = _people(out)
    assert people["alice"]["status"] == people["bob"]["status"] == "skipped"
    assert people["carol"]["status"] == "failed"       # what failed is tried again
    for name in ("alice", "bob"):
        assert set(people[name]["seconds"]) == {"check"}
        assert people[name]["made"]["seconds"]["total"] > 0     # the first run's timings are kept
        assert {p.name: p.stat().st_mtime_ns for p in (out / name).iterdir()} == made[name]
        assert (out / "logs" / f"{name}.log").stat().st_mtime_ns == logs[name], "a Blender process ran"


def test_changed_or_mended_inputs_are_made_again_and_only_they(first_batch, tmp_path):
    source, out = _copy_batch(first_batch, tmp_path)
    os.utime(source / "alice" / "side.mp4")                 # touched, same contents: still current
    (source / "bob" / "front.mp4").unlink()                 # bob's recordings changed
    (source / "carol" / "side.mp4").unlink()                # carol's video mended
    for name in ("side.mp4", "camera.json"):
        shutil.copy2(SAMPLES / "studio_walk" / name, source / "carol" / name)
    old_bob = json.loads((out / "bob" / "batch.json").read_text())
    run = _batch(source, "--out", out, "--jobs", "2", *FAST)
    assert run.returncode == 0, run.stderr[-2000:]
    people = _people(out)
    assert [people[n]["status"] for n in ("alice", "bob", "carol")] == ["skipped", "done", "done"]
    bob = json.loads((out / "bob" / "batch.json").read_text())
    assert bob["key"] != old_bob["key"] and "front" not in bob["inputs"]
    assert people["bob"]["features"]["width_m"] is None     # measured without the front view this time
    assert set(people["carol"]["outputs"]) == set(KINDS)


def test_a_dask_cluster_runs_the_same_jobs_and_gives_the_same_report(first_batch, tmp_path):
    distributed = pytest.importorskip("distributed")
    from addon.batch import ChainOptions, run_batch

    source = first_batch["source"]
    manifest = tmp_path / "people.csv"      # the same people through a manifest this time
    with open(manifest, "w", newline="") as stream:
        writer = csv.writer(stream)
        writer.writerow(["person", "side", "front", "camera"])
        for name in ("alice", "bob"):
            writer.writerow([name, source / name / "side.mp4", source / name / "front.mp4", source / name / "camera.json"])
        writer.writerow(["carol", os.path.relpath(source / "carol" / "side.mp4", tmp_path), "", ""])
    out = tmp_path / "dask out"
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                                  dashboard_address=":0") as cluster:
        report = run_batch(manifest, out, scheduler=cluster.scheduler_address, quiet=True,
                           options=ChainOptions(cycles=1, preview_size=(64, 48)))
        with distributed.Client(cluster) as client:   # only now: the batch needs no default client of ours
            worker_modules = client.run(lambda: sorted(m for m in ("bpy", "addon") if m in sys.modules))
    assert report["scheduler"].startswith("dask tcp://127.0.0.1")
    assert all(modules == [] for modules in worker_modules.values()), worker_modules   # Blender ran as a subprocess
    local = _people(first_batch["out"])
    dask = {p["person"]: p for p in report["people"]}
    assert _people(out) == dask
    assert list(dask) == list(local)
    for name, person in dask.items():
        assert person["status"] == local[name]["status"]
        assert (person["error"] is None) == (local[name]["error"] is None)
        assert person["features"] == pytest.approx(local[name]["features"], rel=1e-6)
        assert person["rates"] == local[name]["rates"]
        assert set(person["outputs"]) == set(local[name]["outputs"])
        if "features" in person["outputs"]:   # the same measurement, to the byte
            assert person["outputs"]["features"]["sha256"] == local[name]["outputs"]["features"]["sha256"]


def test_watch_mode_makes_a_person_folder_that_arrives_later(first_batch, tmp_path):
    source, out = tmp_path / "visitors", tmp_path / "out"
    shutil.copytree(first_batch["source"] / "alice", source / "alice")
    shutil.copytree(first_batch["out"], out)
    (out / "report.json").unlink()
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    watcher = subprocess.Popen([sys.executable, "-m", "addon.batch", str(source), "--out", str(out), "--watch",
                                "--watch-timeout-s", "8", "--settle-s", "0.5", "--quiet", *FAST],
                               cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:   # alice (already made) is in the report first
            if (out / "report.json").is_file() and _people(out).get("alice", {}).get("status") == "skipped":
                break
            time.sleep(0.2)
        else:
            pytest.fail("the watching batch never reported alice")
        _person_folder(source / "dave", "studio_walk")      # a new visitor, copied in while it watches
        stdout, stderr = watcher.communicate(timeout=300)
    finally:
        if watcher.poll() is None:
            watcher.kill()
    assert watcher.returncode == 0, stderr[-2000:]
    people = _people(out)
    assert list(people) == ["alice", "dave"]
    assert people["dave"]["status"] == "done" and set(people["dave"]["outputs"]) == set(KINDS)


def test_a_blender_process_that_hangs_is_stopped_and_costs_its_person_one_line(tmp_path):
    source = tmp_path / "visitors"
    _person_folder(source / "alice", "studio_walk")
    run = _batch(source, "--out", tmp_path / "out", "--timeout-s", "1.5", *FAST)
    assert run.returncode == 2
    lines = [line for line in run.stderr.replace("\r", "\n").splitlines() if ": error: " in line]
    assert len(lines) == 1 and "longer than 1.5 s and was stopped" in lines[0], run.stderr[-2000:]
    assert not (tmp_path / "out" / "alice").exists()
    assert not any((tmp_path / "out").glob(".batch-work/*"))
    survivors = subprocess.run(["pgrep", "-f", str(tmp_path / "out")], capture_output=True, text=True).stdout
    assert not survivors.strip(), "the stopped Blender process is still running"


# ------------------------------------------------------------------------------ no Blender needed
def test_a_manifest_with_a_bad_row_costs_that_person_and_a_broken_manifest_stops_with_one_line(tmp_path):
    from addon.batch import BatchInputError, people_from_manifest

    _person_folder(tmp_path / "alice", "studio_walk")
    manifest = tmp_path / "people.json"
    manifest.write_text(json.dumps({"people": [
        {"person": "alice", "side": "alice/side.mp4", "front": "alice/front.mp4", "camera": "alice/camera.json"},
        {"person": "eve", "side": "eve/side.mp4"},
        {"person": "../x", "side": "alice/side.mp4"}]}))
    alice, eve, bad = people_from_manifest(manifest)
    assert alice.error is None and alice.inputs["camera"] == str(tmp_path / "alice" / "camera.json")
    assert "eve" in eve.error and "not found" in eve.error
    assert "cannot name an output folder" in bad.error
    manifest.write_text(json.dumps([{"person": "alice", "side": "a.mp4"}, {"person": "alice", "side": "b.mp4"}]))
    with pytest.raises(BatchInputError, match="a second time"):
        people_from_manifest(manifest)
    (tmp_path / "people.csv").write_text("name;video\nalice;alice/side.mp4\n")
    with pytest.raises(BatchInputError, match="person and side"):
        people_from_manifest(tmp_path / "people.csv")


def test_outputs_changed_after_the_batch_are_not_taken_as_current(tmp_path):
    from addon.batch import _job

    (tmp_path / "features.json").write_text('{"schema": "gait-features/1"}')
    path = tmp_path / "features.json"
    record = {"features": {"file": path.name, "bytes": path.stat().st_size, "sha256": _job.file_sha256(path)}}
    assert _job.check_outputs(tmp_path, record, required=("features",)) is None
    (tmp_path / "features.json").write_text('{"schema": "gait-features/2"}')
    assert "changed" in _job.check_outputs(tmp_path, record, required=("features",))
    assert "no blend output" in _job.check_outputs(tmp_path, record, required=("features", "blend"))


def test_without_dask_the_scheduler_option_is_one_clear_error(tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "distributed", None)   # import distributed -> ImportError
    run_dir = tmp_path / "visitors"
    _person_folder(run_dir / "alice", "studio_walk")
    from addon.batch import BatchInputError, run_batch

    with pytest.raises(BatchInputError, match=r"Dask is not installed.*pip install"):
        run_batch(run_dir, tmp_path / "out", scheduler="tcp://127.0.0.1:1", quiet=True)


def test_blender_runs_with_the_batchs_environment_not_a_dask_workers(tmp_path, monkeypatch):
    from addon.batch import _job

    fake_python = tmp_path / "python"   # stands in for Blender: records its environment, fails
    fake_python.write_text('#!/bin/sh\nenv > "$BATCH_TEST_ENV"\necho "error: side.mp4: no walker."\nexit 2\n')
    fake_python.chmod(0o755)
    monkeypatch.setenv("BATCH_TEST_ENV", str(tmp_path / "env.txt"))
    monkeypatch.setenv("MALLOC_TRIM_THRESHOLD_", "65536")   # as a Dask nanny sets it for its worker
    monkeypatch.setenv("OMP_NUM_THREADS", "1")
    job = {"person": "alice", "inputs": {"side": str(tmp_path / "side.mp4")}, "out_dir": str(tmp_path / "out"),
           "options": {"cycles": 1, "preview_size": [64, 48], "gltf": True}, "python": str(fake_python),
           "code_root": str(ROOT), "key": "k", "inputs_record": {}, "timeout_s": 60,
           "environ": {"MALLOC_TRIM_THRESHOLD_": None, "OMP_NUM_THREADS": "2"}}
    outcome = _job.run_person(job)
    assert (outcome["status"], outcome["error"]) == ("failed", "side.mp4: no walker.")
    env = dict(line.split("=", 1) for line in (tmp_path / "env.txt").read_text().splitlines() if "=" in line)
    assert "MALLOC_TRIM_THRESHOLD_" not in env and env["OMP_NUM_THREADS"] == "2"
    assert not (tmp_path / "out" / "alice").exists() and (tmp_path / "out" / "logs" / "alice.log").is_file()


def test_the_batch_benchmark_judges_its_targets_and_writes_its_table():
    from benchmarks import bench_batch

    chain = {"people": 4, "done": 4, "wall_s": 24.4, "per_min": 9.8, "mean_s": {"measure": 2.5, "total": 11.6},
             "peak_memory_mib": 608.8, "rerun_s": 0.2, "rerun_skipped": 4}
    results = {"measure": {"people": 100, "ok": 100, "wall_s": 13.0, "per_min": 461.5},
               "local_1": dict(chain, wall_s=38.7), "local_2": chain, "dask_2": dict(chain, wall_s=25.9),
               "local_2_preview": dict(chain, wall_s=90.0)}
    verdicts = bench_batch.verdicts(results)
    assert [v["ok"] for v in verdicts] == [True, True]          # 462 a minute; Dask +6.1 %
    assert bench_batch.verdicts(dict(results, dask_2=dict(chain, wall_s=30.0)))[1]["ok"] is False
    text = bench_batch.markdown(results)
    assert "Scaling 1 → 2 workers: 1.59 ×" in text and "+6.1 %" in text and "609 MiB" in text
    busy = dict(results, load_per_core={"start": 6.2, "end": 9.0})   # other jobs on a 2-core machine
    assert [v["ok"] for v in bench_batch.verdicts(busy)] == [None, None]
    assert "The machine was busy with other work" in bench_batch.markdown(busy)


def test_a_folder_the_batch_did_not_make_is_never_replaced_and_a_bad_booth_camera_stops_at_once(tmp_path):
    from addon.batch import BatchInputError, run_batch

    source = tmp_path / "visitors"
    _person_folder(source / "alice", "studio_walk")
    mine = tmp_path / "out" / "alice" / "notes.txt"
    mine.parent.mkdir(parents=True)
    mine.write_text("the user's own file")
    report = run_batch(source, tmp_path / "out", quiet=True, options=_fast_options())
    (alice,) = report["people"]
    assert alice["status"] == "failed" and "was not made by the batch; not replaced" in alice["error"]
    assert mine.read_text() == "the user's own file" and sorted(mine.parent.iterdir()) == [mine]
    assert not (tmp_path / "out" / "logs" / "alice.log").exists()     # refused before any Blender ran
    bad_camera = tmp_path / "camera.json"
    bad_camera.write_text("{not json")
    with pytest.raises(BatchInputError, match="camera.json"):
        run_batch(source, tmp_path / "out2", camera=bad_camera, quiet=True)
    assert not (tmp_path / "out2").exists()


def _fast_options():
    from addon.batch import ChainOptions

    return ChainOptions(cycles=1, preview_size=(64, 48))


def test_a_second_batch_into_the_same_folder_is_refused_while_the_first_runs(tmp_path):
    import fcntl

    from addon.batch import BatchInputError, run_batch

    source = tmp_path / "visitors"
    _person_folder(source / "alice", "studio_walk")
    (tmp_path / "out").mkdir()
    with open(tmp_path / "out" / ".batch.lock", "a+") as held:   # as a running batch holds it
        fcntl.flock(held, fcntl.LOCK_EX | fcntl.LOCK_NB)
        with pytest.raises(BatchInputError, match="another batch is making characters into this folder"):
            run_batch(source, tmp_path / "out", quiet=True)
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == [".batch.lock"]
