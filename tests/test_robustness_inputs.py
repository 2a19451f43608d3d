"""Bad input and faults for the measurement core (``gait_core``): the CLI and the Python API.

Every case is something a user can do: a missing, unreadable, truncated or empty video, a
still image or a folder of odd images, paths with spaces and non-ASCII letters, 4K frames and
very long videos, walks with nobody in them, two people, a walker cut by the border, walking
toward the side camera, stopping, too short, dark or flickering; side and front views that do
not match or are swapped; impossible camera numbers and hand-edited files; outputs in a
read-only folder, over existing files, on a full disk.  Each must end either in a measurement
(with a warning where it is less trustworthy) or in one typed error whose one line names the
file or option, says what is wrong and what to do -- and never in a half-written file.

The outcomes are listed in ``docs/robustness.md``.  Real files throughout: videos written by
OpenCV from the synthetic walker's renders, the bundled sample, a real tmpfs for the full
disk and the read-only folder (skipped with a reason where mounting is not permitted), and a
real unprivileged user for unreadable files when the suite runs as root.
"""
from __future__ import annotations

import contextlib
import errno
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
import tracemalloc
from pathlib import Path

import cv2
import numpy as np
import pytest

import gait_core
from gait_core import (CameraSetup, FeaturesFileError, GaitFeatures, InputFileError, MeasurementCancelled,
                       NoPersonError, OutputFileError, VideoDecodeError, ViewCamera, ViewMismatchError,
                       WalkTooShortError)
from gait_core.cli import main as cli_main
from gait_core.features import write_files_atomic
from gait_core.analysis import analyse_side
from gait_core.gsv import build_silhouette_volume
from tools.synthetic import CHROMA_GREEN_BGR, SyntheticWalker
from gait_core.volume import GSV_HEIGHT_PX, GSV_WIDTH_PX

ROOT = Path(__file__).resolve().parents[1]
SAMPLE = ROOT / "samples" / "synthetic_walk"
FPS = 30.0
SIDE = ViewCamera(distance_m=3.5, focal_px=280.0, width_px=320, height_px=240, camera_height_m=1.0, fps=FPS)
FRONT = ViewCamera(distance_m=5.0, focal_px=280.0, width_px=320, height_px=240, camera_height_m=1.0, fps=FPS)
STUDIO = CameraSetup(side=SIDE, front=FRONT)


# --------------------------------------------------------------------------- helpers
def walker(**options) -> SyntheticWalker:
    """The synthetic walker in a 320×240 studio (f = 280 px: 136 px tall at the walking line)."""
    return SyntheticWalker(side_camera=SIDE, front_camera=FRONT, **options)


def write_video(path: Path, frames, *, fps: float = FPS, fourcc: str = "mp4v") -> Path:
    height, width = frames[0].shape[:2]
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*fourcc), fps, (width, height))
    assert writer.isOpened(), f"cannot write {path}"
    for frame in frames:
        writer.write(frame)
    writer.release()
    return path


def write_png(path: Path, image: np.ndarray) -> None:
    ok, data = cv2.imencode(path.suffix, image)
    assert ok
    data.tofile(str(path))


def run_cli(*args, timeout=120, **kwargs) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "gait_core", *map(str, args)], cwd=ROOT, capture_output=True,
                          text=True, timeout=timeout, **kwargs)


def error_line(stderr: str) -> str:
    """The one line a failed command printed: ``error: <file or option>: <problem> Hint: <fix>``.

    Only the progress lines of the stages that ran (``  side silhouettes ...``, not with
    ``--quiet``) may come before it; nothing else (no traceback, no decoder chatter).
    """
    lines = stderr.strip("\n").splitlines()
    assert "Traceback" not in stderr, stderr
    assert lines and lines[-1].startswith("error: "), stderr
    others = [line for line in lines[:-1] if not (line.startswith("  ") and line.endswith(" ..."))]
    assert not others, f"more than the error line on stderr:\n{stderr}"
    return lines[-1]


def cli(args, capsys) -> tuple[int, str]:
    """``python -m gait_core measure ...`` in this process (fast); returns (exit code, stderr)."""
    try:
        code = cli_main(["measure", *map(str, args)])
    except SystemExit as exit_:             # argparse's usage errors
        code = exit_.code
    return code, capsys.readouterr().err


def leftovers(folder: Path) -> list[str]:
    """Every file under ``folder`` (temporary files of an atomic write included)."""
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*") if p.is_file())


@contextlib.contextmanager
def tmpfs(folder: Path, *, size_kb: int, read_only: bool = False):
    """A real, tiny file system at ``folder`` (root only; skips with the reason otherwise)."""
    if shutil.which("mount") is None or os.geteuid() != 0:
        pytest.skip("mounting a tmpfs needs root and mount(8); the full-disk case is not simulated here")
    folder.mkdir(parents=True, exist_ok=True)
    options = f"size={size_kb}k,mode=0777" + (",ro" if read_only else "")
    done = subprocess.run(["mount", "-t", "tmpfs", "-o", options, "tmpfs", str(folder)], capture_output=True,
                          text=True)
    if done.returncode != 0:
        pytest.skip(f"mount -t tmpfs is not permitted here ({done.stderr.strip()})")
    try:
        yield folder
    finally:
        subprocess.run(["umount", "-l", str(folder)], capture_output=True)


@contextlib.contextmanager
def full_disk(folder: Path, *, free_bytes: int = 0, size_kb: int = 64):
    """A tmpfs at ``folder`` filled up to ``free_bytes`` of free space (by a file outside the test's view)."""
    with tmpfs(folder, size_kb=size_kb):
        filler = folder / ".filler"
        with open(filler, "wb") as handle:
            with contextlib.suppress(OSError):
                handle.write(b"\0" * (size_kb * 1024 - free_bytes))
        yield folder


@pytest.fixture
def read_only_dir(tmp_path):
    """A folder nobody can write into: a read-only tmpfs as root, chmod 555 otherwise."""
    folder = tmp_path / "read only é"
    if os.geteuid() == 0:
        with tmpfs(folder, size_kb=64, read_only=True):
            yield folder
    else:
        folder.mkdir()
        folder.chmod(0o555)
        yield folder
        folder.chmod(0o755)


@pytest.fixture
def world_dir():
    """A folder outside pytest's private tmp (which only root may enter), for an unprivileged user."""
    folder = Path(tempfile.mkdtemp(prefix="gait robust é "))
    folder.chmod(0o755)
    yield folder
    shutil.rmtree(folder, ignore_errors=True)


def _unprivileged_ids() -> tuple[int, int] | None:
    """(uid, gid) of 'nobody' when running as root (who reads every file), else None."""
    if os.geteuid() != 0:
        return None
    try:
        import pwd

        nobody = pwd.getpwnam("nobody")
    except (ImportError, KeyError):
        pytest.skip("running as root without a 'nobody' user: an unreadable file cannot be made")
    return nobody.pw_uid, nobody.pw_gid


# Run as root up to the privilege drop: the interpreter, the repository and the packages are
# read first (a clone in a private folder, mode 700, is out of 'nobody''s reach), then the
# process becomes 'nobody' and does the one thing under test.  The modules the step needs
# are imported before the drop.
_AS_NOBODY = """
import os, sys
ids, mode = sys.argv[1], sys.argv[2]
sys.path.insert(0, os.getcwd())
import cv2, numpy, gait_core, gait_core.cli, gait_core.pipeline, gait_core.sources, gait_core.features
os.chdir("/")
if ids != "-":
    uid, gid = map(int, ids.split(":"))
    os.setgroups([])
    os.setgid(gid)
    os.setuid(uid)
if mode == "cli":
    sys.exit(gait_core.cli.main(sys.argv[3:]))
try:
    gait_core.GaitFeatures.load(sys.argv[3])
except gait_core.FeaturesFileError as error:
    print(error.message)
"""


def run_unprivileged(mode: str, *args) -> subprocess.CompletedProcess:
    """``python -m gait_core ARGS`` (mode "cli") or ``GaitFeatures.load(ARG)`` (mode "load") as a
    user who cannot read a chmod-000 file; as root, the child drops to 'nobody' itself."""
    ids = _unprivileged_ids()
    env = {**os.environ, "HOME": "/tmp", "PYTHONDONTWRITEBYTECODE": "1"}
    who = "-" if ids is None else f"{ids[0]}:{ids[1]}"
    command = [sys.executable, "-c", _AS_NOBODY, who, mode, *map(str, args)]
    return subprocess.run(command, cwd=ROOT, capture_output=True, text=True, timeout=120, env=env)


# --------------------------------------------------------------------------- shared walks
@pytest.fixture(scope="module")
def rendered():
    """The studio walk's frames, side and front (100 frames each, 320×240 BGR on chroma green)."""
    base = walker()
    return {"walker": base, "side": base.render("side")[1], "front": base.render("front")[1]}


@pytest.fixture(scope="module")
def videos(tmp_path_factory, rendered):
    """The walk as real MP4 files (and camera.json) in a folder whose path has spaces and non-ASCII."""
    folder = tmp_path_factory.mktemp("videos") / "walk é ü 歩行"
    folder.mkdir()
    write_video(folder / "side vidéo.mp4", rendered["side"])
    write_video(folder / "front vidéo.mp4", rendered["front"])
    (folder / "camera.json").write_text(json.dumps(STUDIO.to_dict()), encoding="utf-8")
    return folder


def measure_frames(side=None, front=None, **options):
    return gait_core.measure_walk(side=side, front=front, camera=STUDIO, fps=FPS, **options)


# =========================================================================== files
def test_non_ascii_paths_with_spaces_measure_end_to_end(videos, tmp_path):
    out = tmp_path / "résultats 結果" / "features é.json"
    sheet = out.parent / "sheet ü.png"
    done = run_cli("measure", "--side", videos / "side vidéo.mp4", "--front", videos / "front vidéo.mp4",
                   "--camera", videos / "camera.json", "--out", out, "--sheet", sheet)
    assert done.returncode == 0, done.stderr
    features = GaitFeatures.load(out)
    assert features.height_m == pytest.approx(1.70, abs=0.02) and features.width_m is not None
    assert cv2.imdecode(np.fromfile(str(sheet), np.uint8), cv2.IMREAD_COLOR) is not None
    assert leftovers(out.parent) == sorted([out.name, sheet.name])


def test_missing_video_in_a_missing_folder_says_so(tmp_path, capsys):
    code, err = cli(["--side", tmp_path / "no folder" / "walk.mp4", "--camera", SAMPLE / "camera.json",
                     "--out", tmp_path / "f.json"], capsys)
    line = error_line(err)
    assert code == 2 and str(tmp_path / "no folder" / "walk.mp4") in line
    assert "no such file or folder" in line and f"The folder {tmp_path / 'no folder'} does not exist either" in line
    assert leftovers(tmp_path) == []


def test_truncated_mp4_is_one_clean_line_without_decoder_chatter(tmp_path):
    """A real MP4 written by the project, cut in half (its index, at the end, is lost)."""
    cut = tmp_path / "cut walk.mp4"
    data = (SAMPLE / "side.mp4").read_bytes()
    cut.write_bytes(data[: len(data) // 2])
    done = run_cli("measure", "--side", cut, "--camera", SAMPLE / "camera.json", "--out", tmp_path / "f.json")
    line = error_line(done.stderr)         # FFmpeg's "moov atom not found" would make it three lines
    assert done.returncode == 2
    assert f"{cut}: cannot be opened as a video (corrupt, truncated" in line and "Hint: " in line
    assert not (tmp_path / "f.json").exists()


@pytest.mark.parametrize("case", ["empty file", "no frames", "still image", "still image named .mp4",
                                  "camera.json given as video", "folder without images"])
def test_files_that_are_not_videos_name_the_file(tmp_path, capsys, case):
    path = tmp_path / {"empty file": "empty.mp4", "no frames": "noframes.avi", "still image": "photo.png",
                       "still image named .mp4": "photo.mp4", "camera.json given as video": "camera.json",
                       "folder without images": "a folder"}[case]
    if case == "empty file":
        path.write_bytes(b"")
    elif case == "no frames":
        writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), FPS, (64, 48))
        writer.release()
    elif case.startswith("still image"):
        ok, data = cv2.imencode(".png", np.full((48, 64, 3), CHROMA_GREEN_BGR, np.uint8))
        path.write_bytes(data.tobytes())
    elif case == "camera.json given as video":
        shutil.copy(SAMPLE / "camera.json", path)
    else:
        path.mkdir()
        (path / "notes.txt").write_text("not a frame")
    code, err = cli(["--side", path, "--camera", SAMPLE / "camera.json", "--out", tmp_path / "f.json"], capsys)
    line = error_line(err)
    assert code == 2 and str(path) in line and "Hint: " in line
    expected = {"empty file": "is an empty file (0 bytes)",
                "no frames": ("no decodable frames", "cannot be opened", "empty file"),
                "still image": "is a still image; give a video or a folder of frames",
                "still image named .mp4": "is a still image",
                "camera.json given as video": "cannot be opened as a video",
                "folder without images": "is a folder with no images"}[case]
    assert any(e in line for e in ((expected,) if isinstance(expected, str) else expected)), line
    assert not (tmp_path / "f.json").exists()


def test_folder_of_mixed_images_names_the_odd_one(tmp_path, rendered, capsys):
    """Frames as PNG, a README and a JPEG of another size: the text is ignored, the odd frame named."""
    folder = tmp_path / "frames é"
    folder.mkdir()
    for i, frame in enumerate(rendered["side"][:60]):
        write_png(folder / f"frame{i}.png", frame)
    (folder / "README.txt").write_text("walk of 2024-05-01")
    write_png(folder / "frame30.jpg", cv2.resize(rendered["side"][30], (160, 120)))
    code, err = cli(["--side", folder, "--camera", SAMPLE / "camera.json", "--out", tmp_path / "f.json"], capsys)
    line = error_line(err)
    assert code == 2 and str(folder / "frame30.jpg") in line
    assert "is 160×120 px but the first frame frame0.png is 320×240 px" in line and "Remove the odd file" in line


def test_frame_folder_without_fps_asks_for_it(tmp_path, rendered, capsys):
    folder = tmp_path / "frames"
    folder.mkdir()
    write_png(folder / "0001.png", rendered["side"][0])
    code, err = cli(["--side", folder, "--side-distance-m", "3.5", "--focal-px", "280", "--out",
                     tmp_path / "f.json"], capsys)
    line = error_line(err)
    assert code == 2 and str(folder) in line and "no frame rate of its own" in line and "--fps 30" in line


def test_unreadable_video_and_features_file(world_dir):
    """chmod 000, read by a user who is not the owner (root reads everything: the check drops to
    'nobody' after starting, so it also runs from a clone in a private folder, mode 700)."""
    video = world_dir / "walk é.mp4"
    shutil.copy(SAMPLE / "side.mp4", video)
    video.chmod(0o000)
    camera = world_dir / "camera.json"
    shutil.copy(SAMPLE / "camera.json", camera)
    done = run_unprivileged("cli", "measure", "--side", video, "--camera", camera, "--out", world_dir / "f.json")
    line = error_line(done.stderr)
    assert done.returncode == 2 and f"{video}: cannot be read (permission denied)" in line
    features = world_dir / "person.features.json"
    GaitFeatures(height_m=1.7).save(features)
    features.chmod(0o000)
    done = run_unprivileged("load", features)
    assert done.returncode == 0, done.stderr
    assert f"{features}: cannot be read (Permission denied)" in done.stdout


@pytest.mark.parametrize("option", ["--out", "--sheet"])
def test_an_output_path_that_is_a_folder_is_refused_before_measuring(tmp_path, capsys, option):
    folder = tmp_path / "results"
    folder.mkdir()
    args = ["--side", SAMPLE / "side.mp4", "--camera", SAMPLE / "camera.json"]
    args += ["--out", folder] if option == "--out" else ["--out", tmp_path / "f.json", "--sheet", folder]
    started = time.perf_counter()
    code, err = cli(args, capsys)
    line = error_line(err)
    assert code == 2 and f"{folder}: is a folder; {option} needs a file name" in line
    assert time.perf_counter() - started < 2.0, "refused only after measuring"
    assert leftovers(tmp_path) == []


# =========================================================================== size
def test_4k_frames_stream_with_bounded_memory(tmp_path):
    """Twelve 3840×2160 frames (rendered at 480×270 and scaled up 8×): the walker's box is right,
    fewer than 8 frames are ever held (decoder read-ahead and the segmenter's working copies),
    and a walk of twelve frames is refused as too short."""
    small = ViewCamera(distance_m=3.5, focal_px=420.0, width_px=480, height_px=270, camera_height_m=1.0, fps=FPS)
    w = SyntheticWalker(side_camera=small, start_x_m=0.6, n_frames=12)
    alpha, frames = w.render("side")
    drawn_px = 8 * np.median([np.ptp(np.flatnonzero((a > 0.5).any(axis=1))) + 1 for a in alpha])
    path = write_video(tmp_path / "walk 4k.mp4", [cv2.resize(f, (3840, 2160), interpolation=cv2.INTER_NEAREST)
                                                  for f in frames])
    frame_bytes = 3840 * 2160 * 3
    tracemalloc.start()
    try:
        volume = build_silhouette_volume(path)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    print(f"4K: peak {peak / 1e6:.0f} MB for 12 frames of {frame_bytes / 1e6:.0f} MB")
    assert (volume.image_width_px, volume.image_height_px) == (3840, 2160) and volume.usable.all()
    assert np.median(volume.height_px) == pytest.approx(drawn_px, rel=0.01)
    assert peak < 8 * frame_bytes
    with pytest.raises(WalkTooShortError) as error:
        analyse_side(volume, ViewCamera(3.5, 3360.0))
    assert str(path) in error.value.message and "only 12 usable full-body frames" in error.value.message


@pytest.fixture(scope="module")
def long_videos(tmp_path_factory):
    """300 to 3000 frames (128×96, MJPG) of a walker crossing the picture again and again."""
    camera = ViewCamera(distance_m=3.5, focal_px=112.0, width_px=128, height_px=96, camera_height_m=1.0, fps=FPS)
    _, frames = SyntheticWalker(side_camera=camera).render("side")
    folder = tmp_path_factory.mktemp("long")
    paths = {n: write_video(folder / f"long {n}.avi", [frames[i % len(frames)] for i in range(n)], fourcc="MJPG")
             for n in (300, 900, 1000, 3000)}
    return paths, CameraSetup(side=camera)


def test_long_video_time_is_linear_and_progress_is_reported(long_videos):
    paths, camera = long_videos
    gait_core.measure(side=paths[300], camera=camera)       # imports and caches warm
    cpu_s, calls = {}, []
    for n in (1000, 3000):
        started = time.process_time()       # CPU time: the machine is shared, wall time is noisy
        result = gait_core.measure_walk(side=paths[n], camera=camera,
                                        progress=(lambda f, stage: calls.append((f, stage))) if n == 3000 else None)
        cpu_s[n] = time.process_time() - started
        # A 55 px tall walker: one pixel is 3 cm, so a sensible measurement is within 3 %.
        assert result.features.height_m == pytest.approx(1.70, rel=0.03)
    ratio = cpu_s[3000] / cpu_s[1000]
    print(f"long video: {cpu_s[1000]:.2f} s CPU for 1000 frames, {cpu_s[3000]:.2f} s for 3000 (×{ratio:.2f})")
    assert ratio < 4.5, "time grows faster than the number of frames"
    # Progress: about every 1 %, never backwards, ending at 1.0 with "done".
    fractions = [f for f, _ in calls]
    assert len(fractions) > 50 and fractions == sorted(fractions) and fractions[-1] == 1.0
    assert calls[-1][1] == "done" and any(stage == "side silhouettes" for _, stage in calls)


def test_long_video_memory_grows_by_the_gsv_only(long_videos):
    """Peak memory (tracemalloc) of 300 and 900 frames: each extra frame costs its 88×128
    GSV frame and its coverage (11 kB each), never the decoded image (37 kB) -- the frames
    are streamed."""
    paths, camera = long_videos
    gait_core.measure(side=paths[300], camera=camera)
    peaks = {}
    for n in (300, 900):
        tracemalloc.start()
        try:
            gait_core.measure(side=paths[n], camera=camera)
            peaks[n] = tracemalloc.get_traced_memory()[1]
        finally:
            tracemalloc.stop()
    per_frame = (peaks[900] - peaks[300]) / 600
    gsv_bytes, raw_bytes = 2 * GSV_HEIGHT_PX * GSV_WIDTH_PX, 128 * 96 * 3   # frame + coverage
    print(f"long video: peak {peaks[300] / 1e6:.1f} MB at 300 frames, {peaks[900] / 1e6:.1f} MB at 900: "
          f"{per_frame / 1e3:.1f} kB a frame (GSV {gsv_bytes / 1e3:.1f} kB, image {raw_bytes / 1e3:.1f} kB)")
    assert per_frame < 1.3 * gsv_bytes < raw_bytes


def test_cancel_stops_promptly_and_leaves_no_reader_behind(long_videos):
    paths, camera = long_videos
    state = {"fraction": 0.0, "asked_at": None}

    def progress(fraction, _stage):
        state["fraction"] = fraction

    def cancel():
        if state["fraction"] >= 0.2 and state["asked_at"] is None:
            state["asked_at"] = time.perf_counter()
        return state["asked_at"] is not None

    threads_before = set(threading.enumerate())
    with pytest.raises(MeasurementCancelled):
        gait_core.measure_walk(side=paths[3000], camera=camera, progress=progress, cancel=cancel)
    stopped_after_s = time.perf_counter() - state["asked_at"]
    print(f"cancel: stopped {stopped_after_s * 1e3:.0f} ms after the request, at {100 * state['fraction']:.0f} %")
    assert stopped_after_s < 0.5 and state["fraction"] < 0.5
    deadline = time.perf_counter() + 2.0
    while set(threading.enumerate()) - threads_before and time.perf_counter() < deadline:
        time.sleep(0.02)
    assert not set(threading.enumerate()) - threads_before, "a read-ahead thread outlived the cancel"


def test_ctrl_c_in_the_cli_exits_130_and_writes_nothing(long_videos, tmp_path):
    paths, camera = long_videos
    (tmp_path / "camera.json").write_text(json.dumps(camera.to_dict()))
    out, sheet = tmp_path / "features.json", tmp_path / "sheet.png"
    process = subprocess.Popen([sys.executable, "-m", "gait_core", "measure", "--side", str(paths[3000]),
                                "--camera", str(tmp_path / "camera.json"), "--out", str(out), "--sheet", str(sheet)],
                               cwd=ROOT, stderr=subprocess.PIPE, stdout=subprocess.PIPE, text=True,
                               # As in a terminal: a suite started as a background job (`cmd &`)
                               # hands its children SIGINT ignored, and Python then keeps it so.
                               preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    try:
        first = process.stderr.readline()          # "  side silhouettes ..." once decoding runs
        assert "side silhouettes" in first, first
        time.sleep(0.3)
        process.send_signal(signal.SIGINT)
        _, rest = process.communicate(timeout=30)
    finally:
        if process.poll() is None:
            process.kill()
    assert process.returncode == 130, rest
    assert rest.strip().splitlines()[-1] == "cancelled" and "Traceback" not in rest
    assert leftovers(tmp_path) == ["camera.json"]


@pytest.mark.slow
def test_ten_minute_video_measures_with_bounded_memory(tmp_path):
    """18 000 frames at 640×480 (10 min at 30 fps; the studio walk repeated) through the CLI:
    the child process's peak resident memory stays far below the 16.6 GB of decoded frames."""
    if not Path("/proc/self/status").exists():
        pytest.skip("needs /proc (the child's own peak RSS, VmHWM)")
    walk = SyntheticWalker()
    _, frames = walk.render("side")
    path = write_video(tmp_path / "ten minutes.avi", [frames[i % len(frames)] for i in range(18000)],
                       fourcc="MJPG")
    (tmp_path / "camera.json").write_text(json.dumps(walk.camera_setup().to_dict()))
    # The CLI's own entry point, with the process's own peak RSS written at exit: ru_maxrss
    # (RUSAGE_CHILDREN) would carry this pytest process's over fork and exec.
    peak_file = tmp_path / "peak_mb.txt"
    entry = ("import atexit, runpy, sys\n"
             "from benchmarks.bench_measure import peak_rss_mb\n"
             f"atexit.register(lambda: open({str(peak_file)!r}, 'w').write(repr(peak_rss_mb())))\n"
             "sys.argv = ['gait_core', *sys.argv[1:]]\n"
             "runpy.run_module('gait_core', run_name='__main__', alter_sys=True)\n")
    started = time.perf_counter()
    done = subprocess.run([sys.executable, "-c", entry, "measure", "--side", str(path), "--camera",
                           str(tmp_path / "camera.json"), "--out", str(tmp_path / "f.json"), "--quiet"],
                          cwd=ROOT, capture_output=True, text=True, timeout=1800)
    elapsed = time.perf_counter() - started
    peak_bytes = float(peak_file.read_text()) * 2**20
    print(f"10 min 640×480: {elapsed:.0f} s, peak RSS {peak_bytes / 1e6:.0f} MB")
    assert done.returncode == 0, done.stderr
    assert GaitFeatures.load(tmp_path / "f.json").height_m == pytest.approx(1.70, abs=0.02)
    # The GSV (11 kB a frame: 200 MB) plus the interpreter and libraries; never the frames.
    assert peak_bytes < 18000 * GSV_HEIGHT_PX * GSV_WIDTH_PX * 1.5 + 800e6


# =========================================================================== content
def test_wrong_chroma_colour_is_a_typed_error_with_the_key_named(rendered):
    with pytest.raises(NoPersonError) as error:
        measure_frames(rendered["side"], key="blue")
    assert "no pixel of the first frame has the key colour 'blue'" in error.value.message
    assert "segmentation='background'" in error.value.message


def test_a_blue_screen_is_found_by_auto(rendered):
    frames = rendered["side"].copy()
    frames[np.all(frames == CHROMA_GREEN_BGR, axis=3)] = (200, 60, 20)
    features = measure_frames(frames).features
    assert features.height_m == pytest.approx(1.70, abs=0.02)


def test_nobody_in_the_video(rendered, tmp_path, capsys):
    empty = write_video(tmp_path / "empty studio.mp4", [np.full((240, 320, 3), CHROMA_GREEN_BGR, np.uint8)] * 60)
    code, err = cli(["--side", empty, "--camera", SAMPLE / "camera.json", "--out", tmp_path / "f.json"], capsys)
    line = error_line(err)
    assert code == 2 and str(empty) in line and "no walker found in any of its 60 frames" in line
    assert "Is the key colour right" in line


def test_two_people_are_measured_with_a_warning(rendered):
    other = walker(start_x_m=0.5, direction="right")
    alpha, image = other.render("side")
    frames = rendered["side"].copy()
    frames[alpha > 0.5] = image[alpha > 0.5]
    features = measure_frames(frames).features
    assert any("a second person in the picture?" in w for w in features.warnings), features.warnings
    # The larger silhouette is tracked: still the walker's height.
    assert features.height_m == pytest.approx(1.70, abs=0.03)


def test_walker_cut_by_the_border(rendered):
    tall = walker(height_px=250)           # taller than the 240-px picture
    with pytest.raises(NoPersonError) as error:
        measure_frames(tall.render("side")[1])
    assert "touches the image border in every frame" in error.value.message and "wider lens" in error.value.message
    # Entering the picture half-way: measured on the frames where the whole body is in view.
    entering = walker(start_x_m=3.0)
    features = measure_frames(entering.render("side")[1]).features
    assert features.height_m == pytest.approx(1.70, abs=0.02)
    assert 45 < features.frames_used_side < entering.frame_count - 20


def test_walking_toward_the_side_camera_warns_it_looks_like_a_front_view(rendered):
    features = measure_frames(rendered["front"]).features
    assert any("this looks like a front view" in w and "grows" in w for w in features.warnings), features.warnings
    assert features.speed_m_per_s is None


def test_a_walk_shorter_than_one_and_a_half_cycles(tmp_path, capsys):
    short = walker(n_frames=40)
    path = write_video(tmp_path / "short.mp4", short.render("side")[1])
    code, err = cli(["--side", path, "--camera", SAMPLE / "camera.json", "--out", tmp_path / "f.json",
                     "--quiet"], capsys)
    line = error_line(err)
    assert code == 2 and str(path) in line and "usable full-body frames" in line and "1.5 gait cycles" in line
    assert "Record a longer walk" in line


def test_stopping_mid_walk_is_measured_on_the_walking_part(rendered):
    long_walk = walker(n_frames=130, speed_m_per_s=0.9)
    frames = long_walk.render("side")[1]
    frames[85:] = frames[85]                # stands still from frame 85 on
    features = measure_frames(frames).features
    assert any("stands or nearly stops" in w and "measured on the steady walk" in w for w in features.warnings)
    assert features.speed_m_per_s == pytest.approx(0.9, rel=0.05)
    assert features.gait_period_s == pytest.approx(1.1, rel=0.05)
    assert max(features.key_frames["ssp"]) < 90


def test_turning_back_is_measured_on_the_longest_one_way_stretch():
    frames = walker(n_frames=130, speed_m_per_s=0.9).render("side")[1]
    there_and_back = np.concatenate([frames[:90], frames[89:40:-1]])
    features = measure_frames(there_and_back).features
    assert any("turns back" in w and "measured on the steady walk in frames" in w for w in features.warnings)
    assert features.speed_m_per_s == pytest.approx(0.9, rel=0.05) and features.walking_direction_side == "left"
    assert max(features.key_frames["ssp"] + features.key_frames["dsp"]) < 90


def test_dark_flickering_and_noisy_videos_are_measured(rendered):
    frames = rendered["side"].astype(np.float32)
    rng = np.random.default_rng(7)
    cases = {"dark": frames * 0.15,
             "flickering": frames * rng.uniform(0.5, 1.4, (len(frames), 1, 1, 1)),
             "noisy": frames + rng.normal(0, 20, frames.shape)}
    for name, video in cases.items():
        features = measure_frames(np.clip(video, 0, 255).astype(np.uint8)).features
        assert features.height_m == pytest.approx(1.70, rel=0.03), name
        assert features.speed_m_per_s == pytest.approx(1.2, rel=0.03), name


# =========================================================================== pairs
def test_front_and_side_of_different_lengths_are_both_measured(rendered):
    result = measure_frames(rendered["side"], rendered["front"][:70])
    assert result.features.width_m == pytest.approx(0.46, rel=0.1)
    assert result.features.frames_used_front <= 70 < result.features.frames_used_side


def test_front_and_side_of_different_frame_rates_are_refused(tmp_path, rendered):
    side = write_video(tmp_path / "side.mp4", rendered["side"], fps=30.0)
    front = write_video(tmp_path / "front.mp4", rendered["front"], fps=25.0)
    with pytest.raises(ViewMismatchError) as error:
        gait_core.measure(side=side, front=front, camera=STUDIO)
    message = error.value.message
    assert str(side) in message and str(front) in message and "30 fps" in message and "25 fps" in message


def test_swapped_views_are_refused_and_a_lone_odd_view_warned(rendered):
    with pytest.raises(ViewMismatchError) as error:
        measure_frames(rendered["front"], rendered["side"])
    assert "looks like a front view" in error.value.message and "Swap them" in error.value.message
    features = measure_frames(rendered["side"], rendered["side"]).features
    assert any("front view: this looks like a side view" in w for w in features.warnings), features.warnings


# =========================================================================== parameters
@pytest.mark.parametrize("args, expected", [
    (["--side-distance-m", "0", "--focal-px", "560"], "distance_m must be a positive number of metres, got 0"),
    (["--side-distance-m", "nan", "--focal-px", "560"], "got nan"),
    (["--side-distance-m", "inf", "--focal-px", "560"], "got inf"),
    (["--side-distance-m", "1000", "--focal-px", "560"], "outside the plausible range 0.3–100"),
    (["--side-distance-m", "3.5", "--focal-px", "-560"], "focal_px must be a positive number"),
    (["--side-distance-m", "3.5", "--focal-px", "1e9"], "outside the plausible range 20–50000"),
    (["--side-distance-m", "3.5", "--focal-mm", "-35", "--sensor-width-mm", "36"], "focal length (mm) must be"),
    (["--side-distance-m", "3.5", "--focal-mm", "35", "--sensor-width-mm", "0"], "sensor width (mm) must be"),
    (["--side-distance-m", "3.5", "--focal-px", "560", "--fps", "0"], "--fps 0 must be a positive number"),
    (["--side-distance-m", "3.5", "--focal-px", "560", "--fps", "-30"], "--fps -30 must be a positive number"),
    (["--side-distance-m", "3.5", "--focal-px", "560", "--fps", "100000"], "not a plausible frame rate"),
    (["--side-distance-m", "3.5", "--focal-px", "560", "--fps", "fast"], "--fps: invalid float value: 'fast'"),
    (["--side-distance-m", "3.5", "--focal-px", "560", "--key-tolerance", "0"], "--key-tolerance 0"),
])
def test_impossible_camera_numbers_name_the_option(tmp_path, capsys, args, expected):
    code, err = cli(["--side", SAMPLE / "side.mp4", *args, "--out", tmp_path / "f.json"], capsys)
    line = error_line(err)
    assert code == 2 and expected in line, line
    assert leftovers(tmp_path) == []


@pytest.mark.parametrize("text, expected", [
    ('{"schema": "gait-camera/1", "side": {"distance_m": 0, "focal_px": 560}}', "[side]: distance_m must be"),
    ('{"schema": "gait-camera/1", "side": {"distance_m": -3.5, "focal_px": 560}}', "got -3.5"),
    ('{"schema": "gait-camera/1", "side": {"distance_m": 3.5, "focal_px": 1e9}}', "focal_px = 1000000000.0"),
    ('{"schema": "gait-camera/1", "side": {"distance_m": "far", "focal_px": 560}}', "got 'far'"),
    ('{"schema": "gait-camera/1", "side": {"distance_m": 3.5}}', "camera key 'focal_px' is missing"),
    ('{"schema": "gait-camera/1", "side": {"distance_m": 3.5, "focal_px": 560, "zoom": 2}}',
     "unknown camera key 'zoom'"),
    ('{"schema": "gait-camera/0", "side": {"distance_m": 3.5, "focal_px": 560}}', "schema is 'gait-camera/0'"),
    ('{"schema": "gait-camera/1", "side": {"distance_m": 3.5', "not valid JSON"),
    ('[3.5, 560]', "schema is 'list'"),
])
def test_a_bad_camera_json_names_the_file_and_the_key(tmp_path, capsys, text, expected):
    camera = tmp_path / "camera é.json"
    camera.write_text(text, encoding="utf-8")
    code, err = cli(["--side", SAMPLE / "side.mp4", "--camera", camera, "--out", tmp_path / "f.json"], capsys)
    line = error_line(err)
    assert code == 2 and str(camera) in line and expected in line, line


@pytest.mark.parametrize("content, expected", [
    (b'{"schema": "gait-features/1", "height_m": NaN}', "key 'height_m' must be a number or null, got nan"),
    (b'{"schema": "gait-features/1", "width_m": Infinity}', "key 'width_m' must be a number or null, got inf"),
    (b'{"schema": "gait-features/1", "fps_side": 0}', "key 'fps_side' must be positive"),
    (b'{"schema": "gait-features/1", "arm_swing_back_left": -5}', "key 'arm_swing_back_left' is a swept area"),
    (b'{"schema": "gait-features/1", "key_frames": {"ssp": [-1], "dsp": []}}', "frame numbers (0 or more)"),
    (b'{"schema": "gait-features/1", "frames_used_side": 2.5}', "key 'frames_used_side' must be a non-negative"),
    (b'{"schema": "gait-features/1", "warnings": "none"}', "key 'warnings' must be a list of strings"),
    (b'{"schema": "gait-features/2", "height_m": 1.7}', "schema is 'gait-features/2'"),
    (b'{"height_m": 1.7}', "schema is None"),
    (b'[{"schema": "gait-features/1"}]', "expected a JSON object, got list"),
    (b'', "is not valid JSON (line 1, column 1"),
    (b'\xff\xfe{"schema"', "is not UTF-8 text"),
])
def test_a_hand_edited_features_file_names_the_offending_key(tmp_path, content, expected):
    path = tmp_path / "edited é.features.json"
    path.write_bytes(content)
    with pytest.raises(FeaturesFileError) as error:
        GaitFeatures.load(path)
    assert error.value.message.startswith(f"{path}: ") and expected in error.value.message, error.value.message


def test_features_files_that_are_folders_or_huge_are_refused(tmp_path):
    with pytest.raises(FeaturesFileError, match="is not a file"):
        GaitFeatures.load(tmp_path)
    huge = tmp_path / "walk.features.json"
    with open(huge, "wb") as handle:       # a video picked by mistake: sparse, 20 MB
        handle.truncate(20_000_000)
    with pytest.raises(FeaturesFileError) as error:
        GaitFeatures.load(huge)
    assert "is 20 MB; a features file is a few kB" in error.value.message and "right file" in error.value.message


def test_features_from_python_with_odd_keys():
    # Keys that are not strings (nor sortable together) are named, not a TypeError.
    with pytest.raises(FeaturesFileError, match="unknown key 1"):
        GaitFeatures.from_dict({"schema": "gait-features/1", 1: 2})
    with pytest.raises(FeaturesFileError, match="unknown key"):
        GaitFeatures.from_dict({"schema": "gait-features/1", 1: 2, "b": 3})


# =========================================================================== output
def test_read_only_output_folder_writes_nothing(read_only_dir, videos, capsys):
    code, err = cli(["--side", videos / "side vidéo.mp4", "--camera", videos / "camera.json",
                     "--out", read_only_dir / "f.json", "--sheet", read_only_dir / "s.png", "--quiet"], capsys)
    line = error_line(err)
    assert code == 2 and str(read_only_dir / "f.json") in line
    assert "cannot write here (Read-only file system)" in line or "Permission denied" in line
    assert "Choose a folder you can write to" in line
    assert list(read_only_dir.iterdir()) == []


def test_an_existing_sheet_is_refused_before_measuring_and_force_replaces_both(tmp_path, videos, capsys):
    out, sheet = tmp_path / "f.json", tmp_path / "sheet.png"
    sheet.write_bytes(b"old sheet")
    args = ["--side", videos / "side vidéo.mp4", "--camera", videos / "camera.json", "--out", out,
            "--sheet", sheet, "--quiet"]
    code, err = cli(args, capsys)
    line = error_line(err)
    assert code == 2 and f"{sheet}: exists already; not overwritten" in line and "--force" in line
    assert leftovers(tmp_path) == ["sheet.png"] and sheet.read_bytes() == b"old sheet"
    code, err = cli([*args, "--force"], capsys)
    assert code == 0, err
    assert GaitFeatures.load(out).height_m is not None and sheet.read_bytes()[:4] == b"\x89PNG"
    assert leftovers(tmp_path) == ["f.json", "sheet.png"]


def test_disk_full_while_writing_leaves_neither_file(tmp_path, videos):
    """A real 64 kB file system: the features fit, the sheet (about 300 kB) does not."""
    with tmpfs(tmp_path / "small disk", size_kb=64) as disk:
        done = run_cli("measure", "--side", videos / "side vidéo.mp4", "--camera", videos / "camera.json",
                       "--out", disk / "features.json", "--sheet", disk / "sheet.png", "--quiet")
        line = error_line(done.stderr)
        assert done.returncode == 2 and str(disk / "sheet.png") in line
        assert "writing failed (No space left on device); nothing was left behind" in line
        assert "Free some disk space" in line
        assert list(disk.iterdir()) == [], "a lone features.json or a temporary file was left"


@pytest.mark.parametrize("fault", [OSError(errno.ENOSPC, "No space left on device"), KeyboardInterrupt()])
def test_a_failed_write_keeps_the_old_files_and_no_temporary(tmp_path, monkeypatch, fault):
    """The second file's flush fails (a full disk found at fsync, or Ctrl-C): with force, both
    old files stay as they were and no temporary file is left."""
    first, second = tmp_path / "features.json", tmp_path / "sheet.png"
    first.write_text("old features")
    second.write_bytes(b"old sheet")
    real_fsync, calls = os.fsync, []

    def fsync(descriptor):
        calls.append(descriptor)
        if len(calls) == 2:
            raise fault
        real_fsync(descriptor)

    monkeypatch.setattr(os, "fsync", fsync)
    with pytest.raises(OutputFileError if isinstance(fault, OSError) else KeyboardInterrupt) as error:
        write_files_atomic({first: b"new features", second: b"new sheet"}, force=True)
    if isinstance(fault, OSError):
        assert error.value.message.startswith(f"{second}: writing failed (No space left on device)")
    assert first.read_text() == "old features" and second.read_bytes() == b"old sheet"
    assert leftovers(tmp_path) == ["features.json", "sheet.png"]
