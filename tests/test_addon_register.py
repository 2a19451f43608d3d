"""The Blender add-on from the repository (``import addon``) in the bpy module.

What a user of the add-on would check: it registers and unregisters cleanly, the sidebar
panels exist and draw only existing settings and operators, the measure operator runs in a
background thread with a progress bar, can be cancelled (leaving nothing behind) and turns bad
input into one ERROR line that names the file, and the output operators write files without
ever replacing existing ones.
"""
from __future__ import annotations

import json
import subprocess
import sys
import threading
import time
from pathlib import Path
from types import SimpleNamespace

import pytest

bpy = pytest.importorskip("bpy")

import addon  # noqa: E402  (after the bpy skip)
from addon import panels  # noqa: E402
from addon.operators import measure as measure_operators  # noqa: E402
from addon.services import core, jobs  # noqa: E402
from addon.services import measure as measure_service  # noqa: E402
from addon.services import results as results_service  # noqa: E402
from gait_core import GaitFeatures  # noqa: E402
from gait_core.errors import NoPersonError  # noqa: E402

pytestmark = pytest.mark.blender

ROOT = Path(__file__).resolve().parents[1]
OPERATORS = ("measure", "measure_cancel", "load_features", "solve_blend_rates", "build_character",
             "preview_render", "export", "show_sheet")
PANELS = ("GAIT_CHARACTER_PT_main", "GAIT_CHARACTER_PT_inputs", "GAIT_CHARACTER_PT_measure",
          "GAIT_CHARACTER_PT_results", "GAIT_CHARACTER_PT_blend_rates", "GAIT_CHARACTER_PT_character",
          "GAIT_CHARACTER_PT_output")
WALKER_HEIGHT_PX = 200


def _registered_operators() -> set[str]:
    return set(dir(bpy.ops.gait_character))


@pytest.fixture
def registered():
    addon.register()
    scene = bpy.context.scene
    settings = scene.gait_character
    for prop in settings.bl_rna.properties:
        if prop.identifier != "rna_type" and not prop.is_readonly:
            settings.property_unset(prop.identifier)
    yield scene
    jobs.cancel_all(timeout_s=5.0)
    addon.unregister()


@pytest.fixture(scope="module")
def walk_video(tmp_path_factory) -> Path:
    """A real video file: a white 'walker' 200 px tall crossing a black 320×240 frame."""
    cv2 = pytest.importorskip("cv2")
    import numpy as np

    path = tmp_path_factory.mktemp("videos") / "walk é.avi"
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 30.0, (320, 240))
    assert writer.isOpened()
    for i in range(60):
        frame = np.zeros((240, 320, 3), np.uint8)
        left = 20 + 4 * i
        frame[20:20 + WALKER_HEIGHT_PX, left:left + 40] = 255
        writer.write(frame)
    writer.release()
    assert path.stat().st_size > 0
    return path


def decode_walk(*, side, camera, progress, cancel, frame_delay_s: float = 0.01, **_other_options):
    """Stand-in for gait_core's measurement (the real one is not in the repository yet).

    Real work on a real file: decodes every frame with OpenCV, measures the walker's height in
    pixels and converts it with the camera's distance and focal length (Eq. 8).  The delay
    only stretches the run so that the main thread sees several progress steps.
    """
    import cv2
    import numpy as np

    capture = cv2.VideoCapture(str(side))
    count = int(capture.get(cv2.CAP_PROP_FRAME_COUNT))
    heights_px = []
    decode_walk.threads.append(threading.current_thread())
    for index in range(count):
        ok, frame = capture.read()
        if not ok:
            break
        rows = np.flatnonzero((frame.max(axis=2) > 128).any(axis=1))
        if rows.size:
            heights_px.append(rows[-1] + 1 - rows[0])
        progress((index + 1) / count * 0.9, "reading frames")
        time.sleep(frame_delay_s)
    capture.release()
    if not heights_px:
        raise NoPersonError("no walker in any frame.", source=str(side))
    height_px = float(np.median(heights_px))
    return GaitFeatures(height_m=height_px * camera.side.distance_m / camera.side.focal_px,
                        fps_side=30.0, frames_used_side=len(heights_px))


decode_walk.threads = []


def _prepare_measure(scene, walk_video, out_dir, monkeypatch, backend=decode_walk):
    settings = scene.gait_character
    settings.side_video = str(walk_video)
    settings.output_dir = str(out_dir)
    monkeypatch.setattr(measure_service, "measure_backend", lambda: backend)
    return settings


def _one_line(error: RuntimeError) -> str:
    text = str(error).strip()
    assert "\n" not in text, text
    assert "Traceback" not in text
    return text


# --------------------------------------------------------------------------- registration
def test_register_unregister_ten_times_leaves_nothing_behind():
    for _ in range(10):
        addon.register()
        assert hasattr(bpy.types.Scene, "gait_character")
        assert set(OPERATORS) <= _registered_operators()
        for name in PANELS:
            panel = getattr(bpy.types, name)
            assert panel.bl_category == "Gait" and panel.bl_space_type == 'VIEW_3D'
            assert panel.bl_region_type == 'UI'
        assert all(getattr(bpy.types, name).bl_parent_id == "GAIT_CHARACTER_PT_main" for name in PANELS[1:])
        assert {p.bl_label for p in (getattr(bpy.types, n) for n in PANELS[1:])} == {
            "Inputs", "Measure", "Results", "Blend Rates", "Character", "Output"}
        addon.unregister()
        assert not hasattr(bpy.types.Scene, "gait_character")
        assert not set(OPERATORS) & _registered_operators()
        assert not any(hasattr(bpy.types, name) for name in PANELS)
        assert addon._cancel_jobs_on_load not in bpy.app.handlers.load_pre


def test_register_is_fast_and_loads_no_numerical_package():
    script = (
        "import sys, time; sys.path.insert(0, sys.argv[1]); import bpy; "
        "t = time.perf_counter(); import addon; addon.register(); total = time.perf_counter() - t; "
        "heavy = sorted(m for m in ('cv2', 'scipy', 'cvxpy', 'gait_core.pipeline', 'gait_core.blend') if m in sys.modules); "
        "print('RESULT', addon.LAST_REGISTER_SECONDS, total, heavy)")
    done = subprocess.run([sys.executable, "-c", script, str(ROOT)], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    line = next(l for l in done.stdout.splitlines() if l.startswith("RESULT"))
    _, register_s, import_and_register_s, heavy = line.split(" ", 3)
    print(f"register() {float(register_s) * 1e3:.2f} ms, import + register {float(import_and_register_s) * 1e3:.1f} ms")
    assert heavy == "[]", f"imported at register time: {heavy}"
    assert float(register_s) < 0.1
    assert float(import_and_register_s) < 1.0


def test_settings_default_to_the_virtual_studio(registered):
    settings = registered.gait_character
    assert settings.side_distance_m == pytest.approx(3.5)
    assert settings.focal_px == pytest.approx(560.0)
    assert settings.fps == 0.0
    assert settings.bl_rna.properties["side_video"].subtype == 'FILE_PATH'
    assert settings.bl_rna.properties["output_dir"].subtype == 'DIR_PATH'
    body = [settings.body_tall_large, settings.body_tall_small, settings.body_short_large, settings.body_short_small]
    motion = [getattr(settings, f"motion_{m}") for m in ("average", "arm_swing_large", "arm_swing_small",
                                                         "stoop_large", "stoop_small", "stride_large", "stride_small")]
    assert sum(body) == pytest.approx(1.0) and sum(motion) == pytest.approx(1.0)
    assert settings.cycles >= 1 and settings.asymmetry is True
    assert settings.overwrite is False


class _Layout:
    """Records what a panel draws, and checks every property and operator it names exists."""

    def __init__(self, log):
        self._log = log

    def prop(self, data, name, **_kwargs):
        assert name in data.bl_rna.properties, f"panel draws missing property {name!r}"
        self._log.append(("prop", name))
        return self

    def operator(self, idname, **_kwargs):
        category, _, name = idname.partition(".")
        assert name in dir(getattr(bpy.ops, category)), f"panel draws unregistered operator {idname!r}"
        self._log.append(("operator", idname))
        return SimpleNamespace()

    def progress(self, **kwargs):
        assert 0.0 <= kwargs["factor"] <= 1.0
        self._log.append(("progress", kwargs["factor"]))

    def label(self, **kwargs):
        self._log.append(("label", kwargs.get("text", "")))

    def template_icon(self, **_kwargs):
        self._log.append(("template_icon",))

    def __getattr__(self, name):  # row(), column(), box(), grid_flow() and layout flags
        return lambda *args, **kwargs: self


def _draw(panel_name):
    log = []
    getattr(panels, panel_name).draw(SimpleNamespace(layout=_Layout(log)), bpy.context)
    return log


def test_panels_draw_existing_settings_and_operators(registered):
    drawn = {name: _draw(name) for name in PANELS}
    assert ("prop", "side_video") in drawn["GAIT_CHARACTER_PT_inputs"]
    assert ("operator", "gait_character.measure") in drawn["GAIT_CHARACTER_PT_measure"]
    blend_props = {entry[1] for entry in drawn["GAIT_CHARACTER_PT_blend_rates"] if entry[0] == "prop"}
    assert len(blend_props) == 4 + 7
    assert ("operator", "gait_character.export") in drawn["GAIT_CHARACTER_PT_output"]
    assert ("prop", "calibration_file") in drawn["GAIT_CHARACTER_PT_inputs"]
    # A solve made with a camera calibration says so in the Blend Rates panel.
    registered.gait_character.blend_json = json.dumps({"calibration": {"gains": {"arm_swing_back_left": 0.8}}})
    labels = [entry[1] for entry in _draw("GAIT_CHARACTER_PT_blend_rates") if entry[0] == "label"]
    assert any("camera calibration: ×1.25" in text for text in labels), labels


# --------------------------------------------------------------------------- measure
def test_missing_video_is_one_error_line_naming_the_file(registered, out_dir):
    settings = registered.gait_character
    missing = out_dir / "no such walk é.mp4"
    settings.side_video = str(missing)
    settings.output_dir = str(out_dir)
    with pytest.raises(RuntimeError) as info:
        bpy.ops.gait_character.measure()
    message = _one_line(info.value)
    assert str(missing) in message and "not found" in message
    assert list(out_dir.iterdir()) == []
    assert jobs.active(registered.name) is None


def test_measure_runs_in_a_thread_reports_progress_and_stores_the_result(registered, walk_video, out_dir,
                                                                        monkeypatch):
    settings = _prepare_measure(registered, walk_video, out_dir, monkeypatch)
    settings.side_distance_m = 4.0
    settings.focal_px = 640.0
    seen = []
    step = measure_service.MeasureSession.step

    def recording_step(self, **kwargs):
        result = step(self, **kwargs)
        seen.append((result.state, registered.gait_character.progress, registered.gait_character.status))
        return result

    monkeypatch.setattr(measure_service.MeasureSession, "step", recording_step)
    decode_walk.threads.clear()
    assert bpy.ops.gait_character.measure() == {'FINISHED'}

    assert decode_walk.threads and decode_walk.threads[0] is not threading.main_thread()
    running = [fraction for state, fraction, _ in seen if state == jobs.RUNNING]
    assert len(running) >= 3, seen
    assert running == sorted(running) and 0.0 < running[len(running) // 2] < 1.0
    assert any(status == "Reading frames" for _, _, status in seen)
    assert seen[-1][0] == jobs.FINISHED and settings.progress == 1.0

    written = out_dir / f"{walk_video.stem}.features.json"
    assert written.is_file()
    features = GaitFeatures.from_dict(json.loads(settings.features_json))
    # 200 px at 4.0 m with f = 640 px: the panel's camera numbers reached the measurement.
    assert features.height_m == pytest.approx(WALKER_HEIGHT_PX * 4.0 / 640.0, abs=0.02)
    assert GaitFeatures.load(written).height_m == features.height_m
    assert settings.features_path == str(written)
    assert jobs.active(registered.name) is None
    rows = dict(results_service.summary_rows(settings.features_json))
    assert rows["Height"] == f"{features.height_m:.3f} m"


class _StubOperator:
    """Stands in for the operator instance when the modal handler is driven by the test
    (the bpy module has no window, so Blender never delivers timer events)."""

    bl_idname = "gait_character.measure"
    bl_label = "Measure Walk"

    def __init__(self, session):
        self._session = session
        self._timer = None
        self.reports = []

    def report(self, level, message):
        self.reports.append((set(level), message))


def _event(kind, value='NOTHING'):
    return SimpleNamespace(type=kind, value=value)


@pytest.mark.parametrize("how", ["cancel_button", "escape"])
def test_modal_measure_cancels_promptly_and_leaves_nothing(registered, walk_video, out_dir, monkeypatch, how):
    settings = _prepare_measure(registered, walk_video, out_dir, monkeypatch,
                                backend=lambda **kw: decode_walk(**kw, frame_delay_s=0.05))
    session = measure_service.MeasureSession.start(registered)
    operator = _StubOperator(session)
    modal = measure_operators.GAIT_CHARACTER_OT_measure.modal
    # Other events pass through while it runs: the UI stays responsive.
    assert modal(operator, bpy.context, _event('MOUSEMOVE')) == {'PASS_THROUGH'}
    deadline = time.perf_counter() + 10
    while settings.progress <= 0.0 and time.perf_counter() < deadline:
        time.sleep(0.05)
        assert modal(operator, bpy.context, _event('TIMER')) == {'PASS_THROUGH'}
    assert 0.0 < settings.progress < 1.0
    panel_log = _draw("GAIT_CHARACTER_PT_measure")
    assert ("operator", "gait_character.measure_cancel") in panel_log
    assert any(entry[0] == "progress" and entry[1] > 0 for entry in panel_log)

    cancelled_at = time.perf_counter()
    if how == "cancel_button":
        assert bpy.ops.gait_character.measure_cancel() == {'FINISHED'}
        result = modal(operator, bpy.context, _event('TIMER'))
    else:
        result = modal(operator, bpy.context, _event('ESC', 'PRESS'))
    while result in ({'PASS_THROUGH'}, {'RUNNING_MODAL'}) and time.perf_counter() - cancelled_at < 5:
        time.sleep(0.02)
        result = modal(operator, bpy.context, _event('TIMER'))
    assert result == {'CANCELLED'}
    assert time.perf_counter() - cancelled_at < 1.0
    assert session.job.done and jobs.active(registered.name) is None
    assert any("cancelled" in message.lower() for _, message in operator.reports)
    assert list(out_dir.iterdir()) == [], "a cancelled measurement wrote files"
    assert settings.features_json == "" and settings.status == "Cancelled"


def test_cancel_from_another_thread_stops_a_blocking_measure(registered, walk_video, out_dir, monkeypatch):
    _prepare_measure(registered, walk_video, out_dir, monkeypatch,
                     backend=lambda **kw: decode_walk(**kw, frame_delay_s=0.05))
    name = registered.name

    def press_cancel():
        deadline = time.perf_counter() + 10
        while time.perf_counter() < deadline:
            job = jobs.active(name)
            if job is not None and job.snapshot().fraction > 0.1:
                jobs.cancel(name)
                return
            time.sleep(0.02)

    canceller = threading.Thread(target=press_cancel)
    canceller.start()
    assert bpy.ops.gait_character.measure() == {'CANCELLED'}
    canceller.join()
    assert list(out_dir.iterdir()) == []


def test_user_error_in_the_thread_is_one_error_line(registered, walk_video, out_dir, monkeypatch):
    def nobody(*, side, progress, **_kwargs):
        progress(0.3, "segmenting")
        raise NoPersonError("no walker was found in any frame.", source=str(side),
                            hint="Check the chroma key colour.")

    settings = _prepare_measure(registered, walk_video, out_dir, monkeypatch, backend=nobody)
    with pytest.raises(RuntimeError) as info:
        bpy.ops.gait_character.measure()
    message = _one_line(info.value)
    assert str(walk_video) in message and "no walker" in message
    assert settings.status == "Failed" and settings.features_json == ""
    assert list(out_dir.iterdir()) == []


def test_a_bug_in_the_thread_is_reported_as_a_bug(registered, walk_video, out_dir, monkeypatch, capsys):
    def broken(**_kwargs):
        return 1 / 0

    _prepare_measure(registered, walk_video, out_dir, monkeypatch, backend=broken)
    with pytest.raises(RuntimeError) as info:
        bpy.ops.gait_character.measure()
    message = _one_line(info.value)
    assert "ZeroDivisionError" in message and "console" in message
    assert "Traceback" in capsys.readouterr().out


def test_measure_never_overwrites_an_existing_features_file(registered, walk_video, out_dir, monkeypatch):
    settings = _prepare_measure(registered, walk_video, out_dir, monkeypatch)
    existing = out_dir / f"{walk_video.stem}.features.json"
    existing.write_text("keep me", encoding="utf-8")
    with pytest.raises(RuntimeError) as info:
        bpy.ops.gait_character.measure()
    assert str(existing) in _one_line(info.value) and "not overwritten" in str(info.value)
    assert existing.read_text(encoding="utf-8") == "keep me"
    settings.overwrite = True
    assert bpy.ops.gait_character.measure() == {'FINISHED'}
    assert GaitFeatures.load(existing).height_m is not None


def test_a_second_measure_while_one_runs_is_refused(registered, walk_video, out_dir, monkeypatch):
    _prepare_measure(registered, walk_video, out_dir, monkeypatch,
                     backend=lambda **kw: decode_walk(**kw, frame_delay_s=0.05))
    session = measure_service.MeasureSession.start(registered)
    try:
        with pytest.raises(RuntimeError) as info:
            bpy.ops.gait_character.measure()
        assert "running already" in _one_line(info.value)
    finally:
        session.cancel()
        session.job.wait(5)
        session.step()


# --------------------------------------------------------------------------- real measurement
@pytest.fixture(scope="module")
def synthetic_side_video(tmp_path_factory) -> tuple[Path, dict]:
    """A side-view walk rendered by tools.synthetic (320×240, f = 280 px), and its truth."""
    from gait_core.camera import ViewCamera
    from tools.synthetic import SyntheticWalker

    camera = ViewCamera(distance_m=3.5, focal_px=280.0, width_px=320, height_px=240, camera_height_m=1.0)
    walker = SyntheticWalker(side_camera=camera)
    folder = tmp_path_factory.mktemp("synthetic walk")
    truth = walker.write_videos(folder, views=("side",))
    return folder / "side.mp4", truth


def test_real_measurement_through_the_panel_settings(registered, synthetic_side_video, out_dir):
    video, truth = synthetic_side_video
    settings = registered.gait_character
    settings.side_video = str(video)
    settings.output_dir = str(out_dir)
    settings.side_distance_m, settings.focal_px = 3.5, 280.0
    assert bpy.ops.gait_character.measure() == {'FINISHED'}
    features = GaitFeatures.from_dict(json.loads(settings.features_json))
    assert features.height_m == pytest.approx(truth["height_m"], abs=0.04)
    assert features.speed_m_per_s == pytest.approx(truth["speed_m_per_s"], rel=0.1)
    assert sorted(p.name for p in out_dir.iterdir()) == ["side.features.json", "side.sheet.png"]
    assert settings.sheet_path == str(out_dir / "side.sheet.png")
    assert bpy.ops.gait_character.show_sheet() == {'FINISHED'}
    assert settings.sheet_image is not None and settings.sheet_image.size[0] > 100


def test_real_measurement_cancels_and_leaves_nothing(registered, synthetic_side_video, out_dir):
    video, _truth = synthetic_side_video
    settings = registered.gait_character
    settings.side_video = str(video)
    settings.output_dir = str(out_dir)
    settings.focal_px = 280.0
    session = measure_service.MeasureSession.start(registered)
    deadline = time.perf_counter() + 20
    while session.step(wait_s=0.01).state == jobs.RUNNING and settings.progress < 0.05:
        assert time.perf_counter() < deadline, "no progress from the real measurement"
    assert 0.0 < settings.progress < 1.0, "finished before it could be cancelled"
    cancelled_at = time.perf_counter()
    assert bpy.ops.gait_character.measure_cancel() == {'FINISHED'}
    while (result := session.step(wait_s=0.02)).state == jobs.RUNNING:
        assert time.perf_counter() - cancelled_at < 5
    assert result.state == jobs.CANCELLED
    print(f"real measurement stopped {time.perf_counter() - cancelled_at:.3f} s after Cancel")
    assert list(out_dir.iterdir()) == [] and settings.features_json == ""


# --------------------------------------------------------------------------- results
def test_load_features_stores_them_and_rejects_a_bad_file(registered, out_dir):
    good = out_dir / "person.features.json"
    GaitFeatures(height_m=1.7, cadence_steps_per_min=112.5).save(good)
    assert bpy.ops.gait_character.load_features(filepath=str(good)) == {'FINISHED'}
    settings = registered.gait_character
    assert GaitFeatures.from_dict(json.loads(settings.features_json)).height_m == pytest.approx(1.7)
    assert settings.features_path == str(good)

    bad = out_dir / "broken.features.json"
    bad.write_text('{"schema": "gait-features/1", "height_m": "tall"}', encoding="utf-8")
    with pytest.raises(RuntimeError) as info:
        bpy.ops.gait_character.load_features(filepath=str(bad))
    message = _one_line(info.value)
    assert str(bad) in message and "height_m" in message
    assert GaitFeatures.from_dict(json.loads(settings.features_json)).height_m == pytest.approx(1.7)


def test_show_sheet_loads_the_png_as_an_image(registered, out_dir):
    cv2 = pytest.importorskip("cv2")
    import numpy as np

    sheet = out_dir / "person.sheet.png"
    assert cv2.imwrite(str(sheet), np.full((30, 40, 3), 200, np.uint8))
    features = out_dir / "person.features.json"
    GaitFeatures(height_m=1.6).save(features)
    bpy.ops.gait_character.load_features(filepath=str(features))
    settings = registered.gait_character
    assert settings.sheet_path == str(sheet)
    assert bpy.ops.gait_character.show_sheet() == {'FINISHED'}
    assert settings.sheet_image is not None and tuple(settings.sheet_image.size) == (40, 30)
    sheet.unlink()
    with pytest.raises(RuntimeError) as info:
        bpy.ops.gait_character.show_sheet()
    assert str(sheet) in _one_line(info.value)


def test_body_rate_sliders_drive_the_shape_keys(registered):
    mesh = bpy.data.meshes.new("rates test body")
    mesh.from_pydata([(0, 0, 0), (1, 0, 0), (0, 1, 0)], [], [(0, 1, 2)])
    obj = bpy.data.objects.new("rates test body", mesh)
    registered.collection.objects.link(obj)
    try:
        obj.shape_key_add(name="Basis")
        for name in ("tall_large", "tall_small", "short_large", "short_small"):
            obj.shape_key_add(name=name)
        settings = registered.gait_character
        settings.body_tall_large = 0.7
        settings.body_short_small = 0.3
        blocks = obj.data.shape_keys.key_blocks
        assert blocks["tall_large"].value == pytest.approx(0.7)
        assert blocks["short_small"].value == pytest.approx(0.3)
        assert blocks["tall_small"].value == pytest.approx(0.25)  # the default, applied with the rest
    finally:
        bpy.data.objects.remove(obj)
        bpy.data.meshes.remove(mesh)


# --------------------------------------------------------------------------- output
def _without_camera(scene):
    saved = scene.camera
    scene.camera = None
    return saved


def test_preview_render_writes_a_png_and_restores_the_scene(registered, out_dir):
    cv2 = pytest.importorskip("cv2")
    scene = registered
    settings = scene.gait_character
    settings.output_dir = str(out_dir)
    settings.output_name = "preview test"
    settings.preview_width_px, settings.preview_height_px = 64, 48
    engine, resolution = scene.render.engine, (scene.render.resolution_x, scene.render.resolution_y)
    saved_camera = _without_camera(scene)
    objects_before = set(bpy.data.objects.keys())
    try:
        assert bpy.ops.gait_character.preview_render() == {'FINISHED'}
    finally:
        scene.camera = saved_camera
    png = out_dir / "preview test.preview.png"
    image = cv2.imread(str(png), cv2.IMREAD_UNCHANGED)
    assert image is not None and image.shape[:2] == (48, 64)
    assert sorted(p.name for p in out_dir.iterdir()) == [png.name]  # no temporary left
    assert scene.render.engine == engine
    assert (scene.render.resolution_x, scene.render.resolution_y) == resolution
    assert set(bpy.data.objects.keys()) == objects_before  # the temporary camera is gone
    stamp = png.stat().st_mtime_ns
    with pytest.raises(RuntimeError) as info:
        bpy.ops.gait_character.preview_render()
    assert str(png) in _one_line(info.value)
    assert png.stat().st_mtime_ns == stamp


def test_export_writes_glb_and_fbx_and_never_overwrites(registered, out_dir):
    settings = registered.gait_character
    settings.output_dir = str(out_dir)
    settings.output_name = "walker"
    mesh = bpy.data.meshes.new("export test")
    mesh.from_pydata([(0, 0, 0), (1, 0, 0), (0, 1, 0)], [], [(0, 1, 2)])
    obj = bpy.data.objects.new("export test", mesh)
    registered.collection.objects.link(obj)
    view_layer = bpy.context.view_layer
    for other in view_layer.objects:
        other.select_set(False)
    obj.select_set(True)
    try:
        assert bpy.ops.gait_character.export(format='GLB') == {'FINISHED'}
        assert bpy.ops.gait_character.export(format='FBX') == {'FINISHED'}
        glb, fbx = out_dir / "walker.glb", out_dir / "walker.fbx"
        assert glb.read_bytes()[:4] == b"glTF"
        assert fbx.read_bytes()[:18] == b"Kaydara FBX Binary"
        assert sorted(p.name for p in out_dir.iterdir()) == ["walker.fbx", "walker.glb"]
        size = glb.stat().st_size
        with pytest.raises(RuntimeError) as info:
            bpy.ops.gait_character.export(format='GLB')
        assert str(glb) in _one_line(info.value) and glb.stat().st_size == size
        assert obj.select_get()  # the user's selection is as it was
    finally:
        bpy.data.objects.remove(obj)
        bpy.data.meshes.remove(mesh)


def test_user_data_folder_for_a_repository_run(registered, tmp_path, monkeypatch):
    from addon.services import paths

    monkeypatch.setenv(paths.USER_DIR_ENV, str(tmp_path / "user data"))
    assert paths.user_data_dir() == tmp_path / "user data" and (tmp_path / "user data").is_dir()
    registered.gait_character.output_dir = ""
    if not bpy.data.filepath:
        assert paths.output_dir(registered.gait_character) == tmp_path / "user data" / "output"


def test_headless_cli_runs_the_same_steps_and_refuses_to_overwrite(tmp_path):
    features = tmp_path / "person é.features.json"
    GaitFeatures(height_m=1.62).save(features)
    out = tmp_path / "cli out"
    command = [sys.executable, "-m", "addon.cli", "--features", str(features), "--output-dir", str(out),
               "--preview", "--preview-size", "32", "24", "--export", "GLB"]
    done = subprocess.run(command, capture_output=True, text=True, cwd=ROOT, timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    # Named after the person; what Blender printed while rendering and exporting is in blender.log.
    assert sorted(p.name for p in out.iterdir()) == ["blender.log", "person é.glb", "person é.preview.png"]
    assert "Saved" not in done.stderr + done.stdout
    again = subprocess.run(command, capture_output=True, text=True, cwd=ROOT, timeout=300)
    assert again.returncode == 2
    last = again.stderr.strip().splitlines()[-1]
    assert last.startswith("error: ") and "exists already" in last and "Traceback" not in again.stderr
