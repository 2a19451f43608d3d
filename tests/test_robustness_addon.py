"""Bad input and faults for the Blender add-on (bpy module): operators, ``addon.pipeline``, ``addon.cli``.

What a user of the add-on runs into and what they must see: a features file that is damaged
or from another version (one ERROR line naming the file and the key; the scene keeps its
measurement), a bad camera.json for ``make`` (exit 2, one line), a ``make`` that fails half-way
(nothing of it left in the output folder, earlier results untouched), a full disk or a
read-only folder for every output (features.json, sheet.png, blend_rates.json,
character.blend, preview.mp4: a clear error and no half-written file), the standard assets
missing or from another version, an unsupported Blender, a build that fails in the middle
(the file exactly as it was), registration that fails half-way, and unregistering during a
measurement (it stops, nothing is written).

The full disk and the read-only folder are real tmpfs mounts (root only; skipped with the
reason elsewhere).  The outcomes are listed in ``docs/robustness.md``.
"""
from __future__ import annotations

import contextlib
import functools
import json
import os
import shutil
import subprocess
import threading
import time
from pathlib import Path

import pytest

bpy = pytest.importorskip("bpy")

import addon  # noqa: E402  (after the bpy skip)
from addon import _compat, pipeline  # noqa: E402
from addon import cli as addon_cli  # noqa: E402
from addon.services import assets, character, jobs, panel, render  # noqa: E402
from addon.services import measure as measure_service  # noqa: E402
from gait_core import CameraSetup, GaitFeatures, MeasurementCancelled, OutputFileError, ViewCamera  # noqa: E402
from tools.synthetic import SyntheticWalker  # noqa: E402

pytestmark = pytest.mark.blender

ROOT = Path(__file__).resolve().parents[1]
BUNDLED_BLEND = ROOT / "blend_assets" / assets.ASSET_BLEND
BUNDLED_TABLE = ROOT / "blend_assets" / assets.STANDARD_MODELS_FILE
BODY = {"tall_large": 0.4, "tall_small": 0.1, "short_large": 0.2, "short_small": 0.3}
MOTION = {"average": 0.5, "arm_swing_large": 0.2, "arm_swing_small": 0.0, "stoop_large": 0.0,
          "stoop_small": 0.1, "stride_large": 0.2, "stride_small": 0.0}
SIDE = ViewCamera(distance_m=3.5, focal_px=280.0, width_px=320, height_px=240, camera_height_m=1.0, fps=30.0)
FRONT = ViewCamera(distance_m=5.0, focal_px=280.0, width_px=320, height_px=240, camera_height_m=1.0, fps=30.0)


# --------------------------------------------------------------------------- helpers
@contextlib.contextmanager
def tmpfs(folder: Path, *, size_kb: int, read_only: bool = False, fill_bytes: int = 0):
    """A real tiny file system at ``folder``, optionally filled (a full disk), or read-only."""
    if shutil.which("mount") is None or os.geteuid() != 0:
        pytest.skip("mounting a tmpfs needs root and mount(8); the full-disk case is not simulated here")
    folder.mkdir(parents=True, exist_ok=True)
    options = f"size={size_kb}k,mode=0777"
    done = subprocess.run(["mount", "-t", "tmpfs", "-o", options, "tmpfs", str(folder)], capture_output=True,
                          text=True)
    if done.returncode != 0:
        pytest.skip(f"mount -t tmpfs is not permitted here ({done.stderr.strip()})")
    try:
        if fill_bytes:
            with open(folder / ".filler", "wb") as handle, contextlib.suppress(OSError):
                handle.write(b"\0" * fill_bytes)
        if read_only:
            subprocess.run(["mount", "-o", "remount,ro", str(folder)], check=True, capture_output=True)
        yield folder
    finally:
        subprocess.run(["umount", "-l", str(folder)], capture_output=True)


def visible(folder: Path) -> list[str]:
    """Every file and folder under ``folder`` except the filler of a full disk."""
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*") if p.name != ".filler")


def one_line(error: BaseException) -> str:
    text = str(error).strip()
    assert "\n" not in text and "Traceback" not in text, text
    return text.removeprefix("Error: ")


def scene_state() -> dict:
    """Every data-block by kind and name, object transforms/parents/actions, frame range, selection, mode."""
    state = {}
    for attr in dir(bpy.data):
        collection = getattr(bpy.data, attr, None)
        if isinstance(collection, bpy.types.bpy_prop_collection) and attr not in (
                "window_managers", "screens", "workspaces"):
            state[attr] = sorted(item.name for item in collection if isinstance(item, bpy.types.ID))
    for obj in bpy.data.objects:
        action = obj.animation_data.action.name if obj.animation_data and obj.animation_data.action else None
        state[f"object {obj.name}"] = (tuple(round(v, 9) for v in obj.location), obj.data.name if obj.data else None,
                                       obj.parent.name if obj.parent else None, action, obj.select_get())
    scene = bpy.context.scene
    active = bpy.context.view_layer.objects.active
    state["scene"] = (scene.frame_start, scene.frame_end, scene.frame_current, active.name if active else None,
                      sorted(c.name for c in scene.collection.children), bpy.context.mode)
    return state


def user_content(scene) -> None:
    mesh = bpy.data.meshes.new("keep me")
    mesh.from_pydata([(0, 0, 0), (1, 0, 0), (0, 1, 0)], [], [(0, 1, 2)])
    obj = bpy.data.objects.new("keep me", mesh)
    scene.collection.objects.link(obj)
    obj.select_set(True)
    bpy.context.view_layer.objects.active = obj
    scene.frame_start, scene.frame_end, scene.frame_current = 5, 20, 7


def registered_names() -> set[str]:
    return set(dir(bpy.ops.gait_character))


# --------------------------------------------------------------------------- fixtures
@pytest.fixture(autouse=True)
def _fresh_session():
    yield
    jobs.cancel_all(timeout_s=5.0)
    if hasattr(bpy.types.Scene, "gait_character"):
        addon.unregister()
    bpy.ops.wm.read_homefile(use_factory_startup=True)


@pytest.fixture
def scene():
    """An empty file with the add-on registered."""
    bpy.ops.wm.read_homefile(use_empty=True, use_factory_startup=True)
    addon.register()
    bpy.context.scene.render.fps = 30
    return bpy.context.scene


@pytest.fixture
def character_assets():
    if not BUNDLED_BLEND.is_file():
        pytest.skip(f"{BUNDLED_BLEND} is not built yet (python3 build.py assets)")
    return BUNDLED_BLEND


@pytest.fixture
def table(character_assets):
    if not BUNDLED_TABLE.is_file():
        pytest.skip(f"{BUNDLED_TABLE} is not built yet (python3 build.py assets)")
    return assets.load_standard_models(BUNDLED_TABLE)


@pytest.fixture(scope="module")
def walk(tmp_path_factory):
    """A small studio walk as real MP4 files (320×240) with its camera.json, and its features."""
    folder = tmp_path_factory.mktemp("walk") / "Ada é"
    w = SyntheticWalker(side_camera=SIDE, front_camera=FRONT)
    w.write_videos(folder)
    features = GaitFeatures(height_m=1.70, width_m=0.46, thickness_m=0.24, gait_period_s=1.1,
                            gait_period_frames=33.0, cadence_steps_per_min=109.1, speed_m_per_s=1.2,
                            step_length_m=0.66, stride_length_m=1.32, fps_side=30.0, frames_used_side=80)
    features.save(folder / "ada.features.json")
    return folder


# =========================================================================== load features
@pytest.mark.parametrize("case, content, expected", [
    ("other schema", '{"schema": "gait-features/2", "height_m": 1.7}', "schema is 'gait-features/2'"),
    ("malformed", '{"schema": "gait-features/1", "height_m": 1.7', "is not valid JSON (line 1"),
    ("hand edited", '{"schema": "gait-features/1", "height_m": -1.7}', "key 'height_m' must be positive"),
    ("unknown key", '{"schema": "gait-features/1", "hight_m": 1.7}', "unknown key 'hight_m'"),
    ("NaN", '{"schema": "gait-features/1", "speed_m_per_s": NaN}', "key 'speed_m_per_s' must be a number"),
    ("a list", '[1.7, 0.45]', "expected a JSON object, got list"),
    ("missing", None, "features file not found"),
    ("a folder", "FOLDER", "is not a file"),
    ("a video", "VIDEO", "is not UTF-8 text"),
])
def test_load_features_reports_a_bad_file_and_keeps_the_measurement(scene, tmp_path, walk, case, content,
                                                                     expected):
    good = walk / "ada.features.json"
    assert bpy.ops.gait_character.load_features(filepath=str(good)) == {'FINISHED'}
    settings = scene.gait_character
    kept = settings.features_json
    path = tmp_path / f"{case} é.features.json"
    if content == "FOLDER":
        path.mkdir()
    elif content == "VIDEO":
        shutil.copy(walk / "side.mp4", path)
    elif content is not None:
        path.write_text(content, encoding="utf-8")
    with pytest.raises(RuntimeError) as info:
        bpy.ops.gait_character.load_features(filepath=str(path))
    message = one_line(info.value)
    assert message.startswith(f"{path}: ") and expected in message, message
    assert settings.features_json == kept and settings.features_path == str(good)


# =========================================================================== make: camera and transactions
@pytest.mark.parametrize("text, expected", [
    ('{"schema": "gait-camera/1", "side": {"distance_m": 0, "focal_px": 280}}',
     "[side]: distance_m must be a positive number of metres, got 0"),
    ('{"schema": "gait-camera/1", "side": {"distance_m": 3.5, "focal_px": -280}}', "focal_px must be a positive"),
    ('{"schema": "gait-camera/1", "side": {"distance_m": 350, "focal_px": 280}}', "outside the plausible range"),
    ('{"schema": "gait-camera/1", "side": {"distance_m": 3.5, "focal": 280}}', "unknown camera key 'focal'"),
    ('{"schema": "gait-camera/1", "side": {"distance_m": 3.5, ', "not valid JSON"),
    ('{"side": {"distance_m": 3.5, "focal_px": 280}}', "schema is None, expected 'gait-camera/1'"),
    (None, "camera file not found"),
])
def test_make_with_a_bad_camera_json_is_one_line_and_writes_nothing(tmp_path, walk, capsys, text, expected):
    line = _make_with_a_bad_file(tmp_path, walk, capsys, "--camera", text, ["--front", str(walk / "front.mp4")])
    assert expected in line, line


@pytest.mark.parametrize("text, expected", [
    (None, "does not exist"),
    ('{"schema": "gait-camera/1"}', "is not a camera calibration"),
    ('{"schema": "gait-camera-calibration/1", "gains": {"arm_swing_back_left": 0.1}}', "between 0.5 and 2"),
])
def test_make_with_a_bad_calibration_is_one_line_and_writes_nothing(tmp_path, walk, capsys, text, expected):
    line = _make_with_a_bad_file(tmp_path, walk, capsys, "--calibration", text, ["--camera", str(walk / "camera.json")])
    assert expected in line and "build.py calibrate" in line, line


def _make_with_a_bad_file(tmp_path, walk, capsys, option: str, text: str | None, other: list) -> str:
    """``make`` given a bad file (``text``; None: missing) as ``option``: exit 2, one error line
    starting with the file's name (returned), no output folder."""
    bad = tmp_path / f"{option.strip('-')} é.json"
    if text is not None:
        bad.write_text(text, encoding="utf-8")
    out = tmp_path / "out"
    code = addon_cli.main(["make", "--side", str(walk / "side.mp4"), *other, option, str(bad), "--out", str(out)])
    lines = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(lines) == 1, lines
    assert lines[0].startswith(f"error: {bad}") and not out.exists(), lines
    return lines[0]


def test_make_into_a_read_only_folder_fails_before_measuring(tmp_path, walk, capsys):
    with tmpfs(tmp_path / "read only", size_kb=64, read_only=True) as folder:
        started = time.perf_counter()
        code = addon_cli.main(["make", "--side", str(walk / "side.mp4"), "--camera", str(walk / "camera.json"),
                               "--out", str(folder / "Ada")])
        lines = capsys.readouterr().err.strip().splitlines()
        assert code == 2 and len(lines) == 1, lines
        assert f"{folder / 'Ada'}: cannot write into the folder (Read-only file system)" in lines[0]
        assert time.perf_counter() - started < 5.0, "refused only after measuring"
        assert visible(folder) == []


def test_make_on_a_full_disk_leaves_nothing_behind(table, tmp_path, walk):
    """512 kB: the features, sheet, rates and preview fit, the character .blend does not."""
    with tmpfs(tmp_path / "small disk", size_kb=512) as disk:
        out = disk / "Ada"
        with pytest.raises(OutputFileError) as info:
            pipeline.make(walk / "side.mp4", walk / "front.mp4", camera=walk / "camera.json", out_dir=out,
                          cycles=1, preview_size=(64, 48))
        message = info.value.message
        print(f"make on a full disk: {message}")
        assert "No space left on device" in message and "nothing was left behind" in message
        assert message.startswith(f"{out}")
        assert visible(disk) == [], "make left part of its results (or its staging folder)"


def test_make_failing_half_way_keeps_the_earlier_results(table, tmp_path, walk, monkeypatch):
    """With --force over an earlier run: a render that fails after features, sheet and rates were
    written leaves the earlier five files byte for byte; a later good run replaces all five."""
    out = tmp_path / "Ada out"
    out.mkdir()
    earlier = {name: f"earlier {name}".encode() for name in pipeline.MAKE_OUTPUTS.values()}
    for name, data in earlier.items():
        (out / name).write_bytes(data)

    def broken_render(path, **_options):
        assert Path(path).parent != out, "make renders straight into the output folder"
        raise RuntimeError("Error: injected render failure")

    monkeypatch.setattr(pipeline, "render_preview", broken_render)
    with pytest.raises(RuntimeError, match="injected render failure"):
        pipeline.make(walk / "side.mp4", walk / "front.mp4", camera=walk / "camera.json", out_dir=out,
                      force=True, cycles=1, preview_size=(32, 24))
    assert {p.name: p.read_bytes() for p in out.iterdir()} == earlier, "earlier results changed or extra files"
    monkeypatch.undo()
    result = pipeline.make(walk / "side.mp4", walk / "front.mp4", camera=walk / "camera.json", out_dir=out,
                           force=True, cycles=1, preview_size=(32, 24))
    assert sorted(p.name for p in out.iterdir()) == sorted([*earlier, pipeline.MAKE_LOG])
    assert all((out / name).read_bytes() != data for name, data in earlier.items())
    assert GaitFeatures.load(result.paths["features"]).height_m == pytest.approx(1.70, abs=0.03)


# =========================================================================== every output on a full disk
def test_character_blend_on_a_full_disk(scene, character_assets, tmp_path):
    character.set_rates(scene.gait_character, body=BODY, motion=MOTION)
    scene.gait_character.cycles = 1
    panel.build_from_settings(bpy.context, scene.gait_character, name="Ada")
    with tmpfs(tmp_path / "disk", size_kb=64) as disk:
        with pytest.raises(OutputFileError) as info:
            pipeline.save_blend(disk / "Ada.blend")
        message = info.value.message
        assert message.startswith(f"{disk / 'Ada.blend'}: Blender could not save the file (No space left on device")
        assert "Free some disk space" in message
        assert visible(disk) == []
    assert bpy.data.filepath == ""         # the session did not become the failed file


def test_preview_video_and_still_on_a_full_disk(scene, character_assets, tmp_path):
    """Blender's FFmpeg and PNG writers report nothing when the disk fills up during a render
    (the video lacks its index, the PNG is empty): the add-on checks the files, removes the
    incomplete ones and says so; a disk full from the start is a render error, also named."""
    character.set_rates(scene.gait_character, body=BODY, motion=MOTION)
    scene.gait_character.cycles = 1
    panel.build_from_settings(bpy.context, scene.gait_character, name="Ada")
    with tmpfs(tmp_path / "disk", size_kb=8, fill_bytes=4096) as disk:     # one 4 kB page free
        with pytest.raises(OutputFileError) as info:
            render.preview_video(scene, width_px=320, height_px=240, path=disk / "preview.mp4", frames=(0, 40))
        assert info.value.message.startswith(f"{disk / 'preview.mp4'}: the render wrote an incomplete video "
                                             "(the disk is full); nothing was left behind.")
        assert visible(disk) == []
    with tmpfs(tmp_path / "disk2", size_kb=8, fill_bytes=8192) as disk:    # nothing free
        with pytest.raises(OutputFileError) as info:
            render.preview_video(scene, width_px=160, height_px=120, path=disk / "preview.mp4", frames=(0, 5))
        assert info.value.message.startswith(f"{disk / 'preview.mp4'}: the render failed (the disk is full): ")
        with pytest.raises(OutputFileError) as info:
            render.preview_render(scene, width_px=64, height_px=48, path=disk / "still.png")
        assert info.value.message.startswith(f"{disk / 'still.png'}: the render wrote an incomplete PNG "
                                             "(the disk is full)")
        assert visible(disk) == []
    assert scene.camera is None and render.PREVIEW_CAMERA not in bpy.data.objects


def test_blend_rates_json_on_a_full_disk(table, tmp_path, walk):
    with tmpfs(tmp_path / "disk", size_kb=4, fill_bytes=4096) as disk:
        with pytest.raises(OutputFileError) as info:
            pipeline.solve(walk / "ada.features.json", path=disk / "blend_rates.json")
        assert info.value.message.startswith(f"{disk / 'blend_rates.json'}: writing failed (No space left on device)")
        assert visible(disk) == []


@pytest.mark.parametrize("fault", ["full disk", "read-only folder"])
def test_measure_operator_writes_both_files_or_neither(scene, tmp_path, walk, fault):
    settings = scene.gait_character
    settings.side_video = str(walk / "side.mp4")
    settings.front_video = str(walk / "front.mp4")
    settings.camera_file = str(walk / "camera.json")
    # 64 kB: the features file fits, the sheet does not.
    with tmpfs(tmp_path / "disk", size_kb=64, read_only=fault == "read-only folder") as disk:
        settings.output_dir = str(disk)
        with pytest.raises(RuntimeError) as info:
            bpy.ops.gait_character.measure()
        message = one_line(info.value)
        print(f"measure, {fault}: {message}")
        assert str(disk / "side.") in message
        assert ("No space left on device" if fault == "full disk" else "Read-only file system") in message
        assert visible(disk) == [] and settings.features_json == "" and settings.status == "Failed"


def test_cancelled_pipeline_measure_writes_nothing(tmp_path, walk):
    calls = {"n": 0}

    def cancel():
        calls["n"] += 1
        return calls["n"] > 20

    with pytest.raises(MeasurementCancelled):
        pipeline.measure(walk / "side.mp4", walk / "front.mp4", camera=walk / "camera.json",
                         features_path=tmp_path / "f.json", sheet_path=tmp_path / "s.png", cancel=cancel)
    assert list(tmp_path.iterdir()) == []


# =========================================================================== assets and Blender version
def test_assets_folder_that_does_not_exist_is_an_error_not_a_silent_fallback(scene, character_assets, tmp_path,
                                                                             monkeypatch):
    wrong = tmp_path / "asets"            # a typo
    monkeypatch.setenv(assets.ASSETS_DIR_ENV, str(wrong))
    character.set_rates(scene.gait_character, body=BODY, motion=MOTION)
    user_content(scene)
    before = scene_state()
    with pytest.raises(RuntimeError) as info:
        bpy.ops.gait_character.build_character()
    message = one_line(info.value)
    assert message.startswith(f"{assets.ASSETS_DIR_ENV}={wrong}: does not exist.") and "unset it" in message
    assert scene_state() == before
    with pytest.raises(assets.AssetError, match="does not exist"):
        assets.standard_models_path()


@pytest.mark.parametrize("edit, expected", [
    (lambda t: t.update(character_version=999), "was measured on character version 999"),
    (lambda t: t.update(character_version="2"), "character_version '2', which is not a version number"),
    (lambda t: t.pop("motion"), "has no 'motion' table of standard models"),
    (lambda t: t.update(schema="gait-standard-models/0"), "has schema 'gait-standard-models/0'"),
])
def test_standard_models_from_another_version_are_refused_by_solve(scene, table, tmp_path, monkeypatch, walk,
                                                                   edit, expected):
    stale = dict(table)
    stale.setdefault("character_version", assets.character_version())
    edit(stale)
    folder = tmp_path / "assets"
    folder.mkdir()
    (folder / assets.STANDARD_MODELS_FILE).write_text(json.dumps(stale), encoding="utf-8")
    monkeypatch.setenv(assets.ASSETS_DIR_ENV, str(folder))
    assert bpy.ops.gait_character.load_features(filepath=str(walk / "ada.features.json")) == {'FINISHED'}
    with pytest.raises(RuntimeError) as info:
        bpy.ops.gait_character.solve_blend_rates()
    message = one_line(info.value)
    assert message.startswith(str(folder / assets.STANDARD_MODELS_FILE)) and expected in message, message
    assert "build.py assets" in message
    assert scene.gait_character.blend_json == ""


def test_an_unsupported_blender_is_refused_before_anything_registers(monkeypatch):
    import tomllib

    manifest = tomllib.loads(_compat.MANIFEST.read_text(encoding="utf-8"))
    minimum = tuple(int(v) for v in manifest["blender_version_min"].split("."))
    assert _compat.minimum_blender_version() == minimum
    assert tuple(bpy.app.version) >= minimum      # this Blender passes
    check = _compat.check_blender_version
    monkeypatch.setattr(_compat, "check_blender_version", functools.partial(check, (4, 2, 3)))
    with pytest.raises(_compat.UnsupportedBlenderError) as info:
        addon.register()
    assert str(info.value) == (f"Gait Character needs Blender {'.'.join(map(str, minimum))} or newer (layered "
                               "walk actions); this is Blender 4.2.3. Hint: install Blender 4.5 LTS or later.")
    assert not hasattr(bpy.types.Scene, "gait_character") and not registered_names() & {"measure", "build_character"}
    with pytest.raises(_compat.UnsupportedBlenderError, match="needs Python 3.11"):
        check((5, 0, 0), python_version=(3, 10))


# =========================================================================== failed builds, registration
def _fail_in_edit_mode(rig, _mesh, _rates):
    bpy.context.view_layer.objects.active = rig
    bpy.ops.object.mode_set(mode='EDIT')
    raise ZeroDivisionError("injected while the rig is in edit mode")


@pytest.mark.parametrize("when", ["in edit mode", "with a character already built", "through pipeline.build"])
def test_a_build_failing_in_the_middle_leaves_the_file_as_it_was(scene, character_assets, monkeypatch, capsys, when):
    import blend_assets.character as character_builder

    settings = scene.gait_character
    character.set_rates(settings, body=BODY, motion=MOTION)
    settings.cycles = 1
    user_content(scene)
    if when == "with a character already built":
        # The standard actions are in the file now: the second append takes the merge path.
        assert bpy.ops.gait_character.build_character() == {'FINISHED'}
    before = scene_state()
    rig_before = settings.character_rig
    monkeypatch.setattr(character_builder, "apply_body_rates", _fail_in_edit_mode)
    if when == "through pipeline.build":
        with pytest.raises(ZeroDivisionError):
            pipeline.build(rates={"body": BODY, "motion": MOTION}, name="Ada", cycles=1)
    else:
        with pytest.raises(RuntimeError) as info:
            bpy.ops.gait_character.build_character()
        message = one_line(info.value)
        assert "ZeroDivisionError" in message and "console" in message
        assert "Traceback" in capsys.readouterr().out
    assert bpy.context.mode == 'OBJECT'
    assert scene_state() == before
    assert settings.character_rig == rig_before


@pytest.mark.parametrize("step", ["a class", "the settings"])
def test_a_registration_failing_half_way_leaves_nothing_registered(monkeypatch, step):
    from addon import properties

    if step == "a class":
        real = bpy.utils.register_class

        def register_class(cls):
            if cls.__name__ == "GAIT_CHARACTER_PT_output":
                raise RuntimeError("injected registration failure")
            real(cls)

        monkeypatch.setattr(bpy.utils, "register_class", register_class)
    else:
        real = properties.register

        def register():
            real()
            raise RuntimeError("injected registration failure")

        monkeypatch.setattr(properties, "register", register)
    with pytest.raises(RuntimeError, match="injected"):
        addon.register()
    assert not hasattr(bpy.types.Scene, "gait_character")
    assert not registered_names() & {"measure", "build_character", "load_features"}
    assert not hasattr(bpy.types, "GAIT_CHARACTER_PT_main")
    assert addon._cancel_jobs_on_load not in bpy.app.handlers.load_pre
    monkeypatch.undo()
    addon.register()                       # and a clean registration still works
    assert hasattr(bpy.types.Scene, "gait_character") and "measure" in registered_names()


def test_unregistering_during_a_measurement_stops_it_and_writes_nothing(scene, walk, tmp_path):
    settings = scene.gait_character
    settings.side_video = str(walk / "side.mp4")
    settings.front_video = str(walk / "front.mp4")
    settings.camera_file = str(walk / "camera.json")
    settings.output_dir = str(tmp_path)
    session = measure_service.MeasureSession.start(scene)
    deadline = time.perf_counter() + 20
    while session.job.snapshot().fraction < 0.05:
        assert time.perf_counter() < deadline and not session.job.done, "no progress"
        time.sleep(0.01)
    started = time.perf_counter()
    addon.unregister()
    print(f"unregister during a measurement: {time.perf_counter() - started:.2f} s")
    assert session.job.done and session.job.snapshot().state == jobs.CANCELLED
    assert not any(t.name.startswith("gait-measure") for t in threading.enumerate())
    assert list(tmp_path.iterdir()) == []


def test_the_panels_calibration_file_refers_the_arm_swing_before_the_solve_and_a_bad_one_is_named(scene, table,
                                                                                                   walk, tmp_path):
    from gait_core.calibration import CALIBRATED_FEATURES, CameraCalibration

    settings = scene.gait_character
    # Ada walks like the average model, filmed by a camera that reads every arm 15 % low.
    ada = GaitFeatures.load(walk / "ada.features.json").to_dict()
    ada.update({k: 0.85 * table["motion"]["average"][k] for k in CALIBRATED_FEATURES})
    features_path = GaitFeatures.from_dict(ada).save(tmp_path / "ada.features.json")
    assert bpy.ops.gait_character.load_features(filepath=str(features_path)) == {'FINISHED'}
    assert bpy.ops.gait_character.solve_blend_rates() == {'FINISHED'}
    plain = json.loads(settings.blend_json)
    assert "calibration" not in plain
    # Calibrated, the arms are referred to the studio: the character swings them more.
    path = CameraCalibration(gains={k: 0.85 for k in CALIBRATED_FEATURES}).save(tmp_path / "camera.calibration.json")
    settings.calibration_file = str(path)
    assert bpy.ops.gait_character.solve_blend_rates() == {'FINISHED'}
    calibrated = json.loads(settings.blend_json)
    assert calibrated["calibration"]["gains"] == {k: 0.85 for k in CALIBRATED_FEATURES}
    from addon.services.results import blend_summary

    assert blend_summary(settings.blend_json)["calibration"] == calibrated["calibration"]["gains"]   # the panel says so
    swing = lambda rates: rates["arm_swing_large"] - rates["arm_swing_small"]   # noqa: E731
    assert swing(calibrated["motion"]["rates"]) > swing(plain["motion"]["rates"]) + 0.1
    # A damaged calibration: one line naming the file, a hint, and the last solve kept.
    path.write_text('{"schema": "gait-camera-calibration/1", "gains": {"arm_swing_front_left": 9}}')
    with pytest.raises(RuntimeError) as info:
        bpy.ops.gait_character.solve_blend_rates()
    message = one_line(info.value)
    assert message.startswith(str(path)) and "build.py calibrate" in message, message
    assert json.loads(settings.blend_json) == calibrated
    # Scripts: the same through pipeline.solve, which names a missing file.
    with pytest.raises(Exception, match="does not exist"):
        pipeline.solve(features_path, calibration=tmp_path / "missing.json")
