"""The measurement sheet: one PNG a person looks at to trust the numbers.

Panels (side view unless noted):

1. GSV strip: one gait cycle of height-normalized silhouettes from the first SSP, SSP frames
   framed in blue, DSP frames in red, the near leg's side under each frame.
2. The SSP silhouette, enlarged: abdomen band (thickness, Eq. 6), front line l_f and back
   line l_b (Eq. 13–15, green / magenta), the arm area swept beyond them in one half cycle
   (forward red, backward blue), the fitted back line (stoop), the trunk axis hip to head
   (trunk lean, orange).
3. The front SSP silhouette with its abdomen band (width, Eq. 5).
4. Autocorrelation of the GSV against lag with the chosen period; the 2nd moments of the
   leg and arm bands (Eq. 2) with the SSP / DSP found (Eq. 3–4); the near/far leg per interval
   (Eq. 9–12).
5. The table of values with units, and the warnings (what looks implausible first).

Drawn with OpenCV only (no plotting library), deterministic: the same measurement gives the
same pixels.
"""
from __future__ import annotations

import math

import cv2
import numpy as np

from .features import write_bytes_atomic
from .keyframes import ARM_BAND, LEG_BAND
from .plausibility import PREFIX
from .static_features import ABDOMEN_BAND
from .volume import GSV_HEIGHT_PX, GSV_WIDTH_PX

__all__ = ["render_sheet", "sheet_png", "save_sheet"]

SHEET_WIDTH_PX = 1600
SHEET_HEIGHT_PX = 760

# BGR colours
_INK = (40, 40, 40)
_GREY = (150, 150, 150)
_LIGHT = (235, 235, 235)
_SSP = (200, 110, 20)      # blue
_DSP = (40, 40, 210)       # red
_FRONT_LINE = (60, 170, 60)
_BACK_LINE = (170, 60, 170)
_TRUNK = (0, 140, 255)      # orange: the trunk axis, hip to head
_SWEEP_FRONT = (60, 60, 230)
_SWEEP_BACK = (230, 120, 40)
_BAND = (120, 220, 250)
_LEFT = (60, 140, 240)     # orange: the walker's left side
_RIGHT = (200, 160, 40)    # teal-blue: the walker's right side
_FONT = cv2.FONT_HERSHEY_SIMPLEX


def _text(canvas, text, origin, *, scale=0.5, colour=_INK, thickness=1):
    cv2.putText(canvas, str(text), (int(origin[0]), int(origin[1])), _FONT, scale, colour, thickness,
                cv2.LINE_AA)


def _title(canvas, text, x, y):
    _text(canvas, text, (x, y), scale=0.6, thickness=2)


def _silhouette_rgb(frame: np.ndarray) -> np.ndarray:
    """(128, 88) bool → (128, 88, 3) uint8: dark grey person on white."""
    image = np.full(frame.shape + (3,), 255, np.uint8)
    image[frame] = (90, 90, 90)
    return image


def _paste(canvas, image, x, y, *, scale=1):
    if scale != 1:
        image = cv2.resize(image, (image.shape[1] * scale, image.shape[0] * scale),
                           interpolation=cv2.INTER_NEAREST)
    h, w = image.shape[:2]
    h = min(h, canvas.shape[0] - y)
    w = min(w, canvas.shape[1] - x)
    canvas[y:y + h, x:x + w] = image[:h, :w]
    return w, h


def _gsv_strip(canvas, measurement, x0, y0, width):
    side = measurement.side
    _title(canvas, "GSV, one gait cycle from the first SSP  (blue = SSP, red = DSP)", x0, y0 - 10)
    if side is None or side.canonical_frames is None:
        _text(canvas, "no side view", (x0, y0 + 40), colour=_GREY)
        return
    frames = side.canonical_frames
    ssp = set(int(i) for i in side.leg_keys.ssp) if side.leg_keys else set()
    dsp = set(int(i) for i in side.leg_keys.dsp) if side.leg_keys else set()
    start = min(ssp) if ssp else 0
    cell_w, cell_h = GSV_WIDTH_PX // 2, GSV_HEIGHT_PX // 2
    count = min(len(frames) - start, width // (cell_w + 2))
    period = side.gait_period_frames or count
    count = min(count, int(math.ceil(period)) + 1)
    for k in range(count):
        n = start + k
        tile = cv2.resize(_silhouette_rgb(frames[n]), (cell_w, cell_h), interpolation=cv2.INTER_AREA)
        x = x0 + k * (cell_w + 2)
        _paste(canvas, tile, x, y0)
        colour = _SSP if n in ssp else _DSP if n in dsp else None
        if colour is not None:
            cv2.rectangle(canvas, (x - 1, y0 - 1), (x + cell_w, y0 + cell_h), colour, 2)
        source_index = int(side.frame_index[n]) if n < len(side.frame_index) else n
        _text(canvas, source_index, (x + 2, y0 + cell_h + 13), scale=0.35, colour=_GREY)
        if side.near_leg is not None:
            leg = side.near_leg.front_leg_at(n)
            if leg:
                cv2.rectangle(canvas, (x, y0 + cell_h + 17), (x + cell_w - 1, y0 + cell_h + 22),
                              _LEFT if leg == "left" else _RIGHT, -1)
    _text(canvas, "frame numbers of the video; bar = leg in front (orange left, blue right)",
          (x0, y0 + cell_h + 38), scale=0.4, colour=_GREY)


def _ssp_panel(canvas, measurement, x0, y0, scale=3):
    side = measurement.side
    _title(canvas, "side: SSP", x0, y0 - 10)
    if side is None or side.canonical_frames is None or side.stoop is None:
        _text(canvas, "not measured", (x0, y0 + 40), colour=_GREY)
        return
    frames = side.canonical_frames
    swing = side.arm_swing.representative() if side.arm_swing else None
    if swing is not None:
        n = swing.ssp
    elif len(side.stoop.frames):
        n = int(side.stoop.frames[0])
    else:
        n = int(side.arm_keys.ssp[0]) if side.arm_keys is not None and len(side.arm_keys.ssp) else 0
    image = _silhouette_rgb(frames[n])
    if swing is not None:
        image[swing.front_mask] = _SWEEP_FRONT
        image[swing.back_mask] = _SWEEP_BACK
    image = cv2.resize(image, (GSV_WIDTH_PX * scale, GSV_HEIGHT_PX * scale), interpolation=cv2.INTER_NEAREST)
    top, bottom = (int(round(f * GSV_HEIGHT_PX * scale)) for f in ABDOMEN_BAND)
    overlay = image.copy()
    overlay[top:bottom] = (0.6 * overlay[top:bottom] + 0.4 * np.array(_BAND)).astype(np.uint8)
    image = overlay
    stoop = side.stoop
    for line, colour in ((stoop.front_line, _FRONT_LINE), (stoop.back_line, _BACK_LINE)):
        points = [(int(round(x * scale)), int(round((r + 0.5) * scale)))
                  for r, x in zip(stoop.rows, line) if np.isfinite(x)]
        if len(points) > 1:
            cv2.polylines(image, [np.array(points, np.int32)], False, colour, 2, cv2.LINE_AA)
    finite = np.isfinite(stoop.back_line)
    if finite.sum() > 2:
        fit = np.polyfit(stoop.rows[finite], stoop.back_line[finite], 1)
        r0, r1 = stoop.rows[finite][[0, -1]]
        p0 = (int(round(np.polyval(fit, r0) * scale)), int(round(r0 * scale)))
        p1 = (int(round(np.polyval(fit, r1) * scale)), int(round(r1 * scale)))
        cv2.line(image, p0, p1, _INK, 1, cv2.LINE_AA)
    trunk = side.trunk
    if trunk is not None and n in set(trunk.frames.tolist()):
        k = trunk.frames.tolist().index(n)
        head = (int(round(trunk.head_x[k] * scale)), int(round(trunk.head_row * scale)))
        hip = (int(round(trunk.hip_x[k] * scale)), int(round(trunk.hip_row * scale)))
        cv2.line(image, head, hip, _TRUNK, 2, cv2.LINE_AA)
        cv2.circle(image, hip, 4, _TRUNK, -1, cv2.LINE_AA)
    _paste(canvas, image, x0, y0)
    cv2.rectangle(canvas, (x0, y0), (x0 + image.shape[1], y0 + image.shape[0]), _GREY, 1)
    y = y0 + image.shape[0] + 18
    legend = (("abdomen band", _BAND), ("front line", _FRONT_LINE), ("back line", _BACK_LINE),
              ("trunk axis (lean)", _TRUNK),
              ("swept forward", _SWEEP_FRONT), ("swept backward", _SWEEP_BACK))
    for k, (label, colour) in enumerate(legend):
        yy = y + 16 * k
        cv2.rectangle(canvas, (x0, yy - 9), (x0 + 12, yy + 1), colour, -1)
        _text(canvas, label, (x0 + 18, yy), scale=0.4)
    _text(canvas, "walker mirrored to walk left", (x0, y + 16 * len(legend)), scale=0.4, colour=_GREY)


def _front_panel(canvas, measurement, x0, y0, scale=3):
    front = measurement.front
    _title(canvas, "front: SSP", x0, y0 - 10)
    volume = measurement.front_volume
    if front is None or volume is None or front.keys is None or not len(front.keys.ssp):
        _text(canvas, "no front view" if front is None else "not measured", (x0, y0 + 40), colour=_GREY)
        return
    run = volume.frames[front.run_start:front.run_start + front.frames_used]
    n = int(front.keys.ssp[len(front.keys.ssp) // 2])
    image = cv2.resize(_silhouette_rgb(run[n]), (GSV_WIDTH_PX * scale, GSV_HEIGHT_PX * scale),
                       interpolation=cv2.INTER_NEAREST)
    top, bottom = (int(round(f * GSV_HEIGHT_PX * scale)) for f in ABDOMEN_BAND)
    image[top:bottom] = (0.6 * image[top:bottom] + 0.4 * np.array(_BAND)).astype(np.uint8)
    _paste(canvas, image, x0, y0)
    cv2.rectangle(canvas, (x0, y0), (x0 + image.shape[1], y0 + image.shape[0]), _GREY, 1)
    _text(canvas, f"frame {int(front.frame_index[n])} of the front video", (x0, y0 + image.shape[0] + 18),
          scale=0.4, colour=_GREY)


def _plot_frame(canvas, x0, y0, w, h, title):
    _title(canvas, title, x0, y0 - 10)
    cv2.rectangle(canvas, (x0, y0), (x0 + w, y0 + h), _GREY, 1)


def _polyline(canvas, xs, ys, x0, y0, w, h, *, x_range, y_range, colour, thickness=1):
    (xa, xb), (ya, yb) = x_range, y_range
    if xb <= xa or yb <= ya:
        return
    px = x0 + (np.asarray(xs, float) - xa) / (xb - xa) * w
    py = y0 + h - (np.asarray(ys, float) - ya) / (yb - ya) * h
    ok = np.isfinite(px) & np.isfinite(py)
    points = np.stack([px[ok], py[ok]], axis=1).round().astype(np.int32)
    if len(points) > 1:
        cv2.polylines(canvas, [points], False, colour, thickness, cv2.LINE_AA)


def _autocorrelation_plot(canvas, measurement, x0, y0, w, h):
    _plot_frame(canvas, x0, y0, w, h, "autocorrelation vs lag (frames)")
    side = measurement.side
    if side is None or side.period is None:
        return
    period = side.period
    lags, values = np.asarray(period.lags, float), np.asarray(period.autocorrelation, float)
    x_range = (0.0, float(lags[-1]) if len(lags) else 1.0)
    _polyline(canvas, lags, values, x0, y0, w, h, x_range=x_range, y_range=(-1.0, 1.0), colour=_INK, thickness=2)
    zero_y = y0 + h // 2
    cv2.line(canvas, (x0, zero_y), (x0 + w, zero_y), _LIGHT, 1)
    px = int(round(x0 + period.frames / x_range[1] * w))
    cv2.line(canvas, (px, y0), (px, y0 + h), _DSP, 1)
    _text(canvas, f"period {period.frames:.2f} frames = {period.seconds:.3f} s (r = {period.peak_value:.2f})",
          (min(px + 6, x0 + w - 300), y0 + 18), scale=0.45, colour=_DSP)
    for tick in range(0, int(x_range[1]) + 1, 10):
        tx = int(round(x0 + tick / x_range[1] * w))
        _text(canvas, tick, (tx - 6, y0 + h + 14), scale=0.35, colour=_GREY)


def _moment_plot(canvas, measurement, x0, y0, w, h):
    _plot_frame(canvas, x0, y0, w, h, "2nd moments, legs (dark) / arms (grey)")
    side = measurement.side
    if side is None or side.leg_moment is None:
        return
    count = len(side.leg_moment)
    x_range = (0.0, float(max(count - 1, 1)))
    for moment, colour, keys in ((side.arm_moment, _GREY, side.arm_keys), (side.leg_moment, _INK, side.leg_keys)):
        if moment is None:
            continue
        low, high = float(np.min(moment)), float(np.max(moment))
        y_range = (low - 0.05 * (high - low + 1), high + 0.05 * (high - low + 1))
        _polyline(canvas, np.arange(count), moment, x0, y0, w, h, x_range=x_range, y_range=y_range,
                  colour=colour, thickness=2 if colour == _INK else 1)
        if keys is None:
            continue
        for indices, mark in ((keys.ssp, _SSP), (keys.dsp, _DSP)):
            for n in indices:
                px = int(round(x0 + n / x_range[1] * w))
                py = int(round(y0 + h - (moment[int(n)] - y_range[0]) / (y_range[1] - y_range[0]) * h))
                cv2.circle(canvas, (px, py), 4, mark, -1, cv2.LINE_AA)
    legs = side.near_leg
    if legs is not None:
        for j, leg in enumerate(legs.front_side):
            a, b = legs.boundaries[j], legs.boundaries[j + 1]
            if leg is None:
                continue
            xa = int(round(x0 + a / x_range[1] * w))
            xb = int(round(x0 + min(b, count - 1) / x_range[1] * w))
            cv2.rectangle(canvas, (xa, y0 + h + 4), (xb, y0 + h + 12), _LEFT if leg == "left" else _RIGHT, -1)
        near = "left" if legs.near_side == "left" else "right"
        decided = (f"soles {legs.sole_gap_px:+.1f} px apart" if legs.cue == "soles" and legs.sole_gap_px is not None
                   else f"L1/L2 confidence {legs.confidence:.2f}")
        _text(canvas, f"leg in front per interval (orange left, blue right); near leg: {near}, {decided}",
              (x0, y0 + h + 28), scale=0.4, colour=_GREY)


def _value_rows(features):
    f = features

    def val(value, unit="", digits=2, scale=1.0):
        return "—" if value is None else f"{value * scale:.{digits}f} {unit}".strip()

    return [
        ("height", val(f.height_m, "m", 3)),
        ("body width (front)", val(f.width_m, "m", 3)),
        ("body thickness (side)", val(f.thickness_m, "m", 3)),
        ("gait period", f"{val(f.gait_period_s, 's', 3)}  ({val(f.gait_period_frames, 'frames', 2)})"),
        ("cadence", val(f.cadence_steps_per_min, "steps/min", 1)),
        ("walking speed", val(f.speed_m_per_s, "m/s", 3)),
        ("step / stride length", f"{val(f.step_length_m, 'm', 3)} / {val(f.stride_length_m, 'm', 3)}"),
        ("arm swing forward L / R", f"{val(f.arm_swing_front_left, 'px', 0)} / {val(f.arm_swing_front_right, 'px', 0)}"),
        ("arm swing backward L / R", f"{val(f.arm_swing_back_left, 'px', 0)} / {val(f.arm_swing_back_right, 'px', 0)}"),
        ("leg phase asymmetry (L - R)", val(f.leg_phase_asymmetry_frames, "frames", 2)),
        ("trunk lean (hip to head)", val(f.trunk_lean_deg, "deg", 1)),
        ("stoop: back slope", val(f.stoop_back_slope_deg, "deg", 1)),
        ("stoop: back curvature", val(f.stoop_back_curvature, "rad", 3)),
        ("walking direction", f"side: {f.walking_direction_side or '—'}, front: {f.walking_direction_front or '—'}"),
        ("frames used side / front", f"{f.frames_used_side} / {f.frames_used_front}"),
        ("fps side / front", f"{val(f.fps_side, '', 2)} / {val(f.fps_front, '', 2)}"),
    ]


def _table(canvas, measurement, x0, y0, w):
    _title(canvas, "measured gait personality", x0, y0 - 10)
    rows = _value_rows(measurement.features)
    for k, (label, value) in enumerate(rows):
        y = y0 + 14 + 22 * k
        if k % 2 == 0:
            cv2.rectangle(canvas, (x0, y - 15), (x0 + w, y + 6), (246, 246, 246), -1)
        _text(canvas, label, (x0 + 6, y), scale=0.45)
        _text(canvas, value, (x0 + 250, y), scale=0.45, thickness=1)
    camera = measurement.features.camera.get("side") or {}
    y = y0 + 14 + 22 * len(rows) + 10
    if camera:
        _text(canvas, f"side camera: {camera.get('distance_m')} m to the walking line, "
                      f"f = {camera.get('focal_px'):.1f} px", (x0 + 6, y), scale=0.4, colour=_GREY)
        y += 20
    # What looks implausible first (gait_core.plausibility), then the other warnings, as many
    # as fit; the rest are counted (all are in the features file).
    warnings = measurement.features.warnings
    ordered = [w for w in warnings if w.startswith(PREFIX)] + [w for w in warnings if not w.startswith(PREFIX)]
    bottom = canvas.shape[0] - 12
    for k, warning in enumerate(ordered):
        chunks = _wrap(f"! {warning}", 80)
        if y + 16 * len(chunks) > bottom - (16 if k + 1 < len(ordered) else 0):
            _text(canvas, f"(+{len(ordered) - k} more warning(s) in the features file)", (x0 + 6, y),
                  scale=0.38, colour=_GREY)
            break
        for chunk in chunks:
            _text(canvas, chunk, (x0 + 6, y), scale=0.38, colour=_DSP)
            y += 16


def _wrap(text, width):
    words, line, lines = text.split(), "", []
    for word in words:
        if len(line) + len(word) + 1 > width and line:
            lines.append(line)
            line = "  " + word
        else:
            line = f"{line} {word}".strip() if line.strip() else (line + word)
    if line:
        lines.append(line)
    return lines


def render_sheet(measurement) -> np.ndarray:
    """Draw the measurement sheet.

    Parameters
    ----------
    measurement : gait_core.pipeline.Measurement

    Returns
    -------
    sheet : (760, 1600, 3) uint8
        BGR image.
    """
    canvas = np.full((SHEET_HEIGHT_PX, SHEET_WIDTH_PX, 3), 255, np.uint8)
    names = [v.source_name for v in (measurement.side_volume, measurement.front_volume) if v is not None]
    _text(canvas, "Gait Character - measurement sheet", (20, 32), scale=0.9, thickness=2)
    _text(canvas, "  |  ".join(names), (20, 54), scale=0.4, colour=_GREY)
    _gsv_strip(canvas, measurement, 20, 95, SHEET_WIDTH_PX - 40)
    _ssp_panel(canvas, measurement, 20, 250)
    _front_panel(canvas, measurement, 310, 250)
    _autocorrelation_plot(canvas, measurement, 610, 250, 420, 190)
    _moment_plot(canvas, measurement, 610, 480, 420, 190)
    _table(canvas, measurement, 1060, 250, 520)
    return canvas


def sheet_png(measurement) -> bytes:
    """The measurement sheet encoded as PNG, in memory (to write it together with the features).

    Parameters
    ----------
    measurement : Measurement
        :func:`gait_core.measure_walk`'s result.

    Returns
    -------
    bytes
        The PNG file's contents.
    """
    ok, encoded = cv2.imencode(".png", render_sheet(measurement))
    if not ok:  # pragma: no cover - OpenCV always encodes a uint8 BGR image
        raise RuntimeError("PNG encoding of the measurement sheet failed")
    return encoded.tobytes()


def save_sheet(measurement, path, *, force: bool = False):
    """Render the sheet and write it as a PNG (atomically; refuses to overwrite unless ``force``).

    Parameters
    ----------
    measurement : Measurement
        :func:`gait_core.measure_walk`'s result.
    path : str or os.PathLike
        The PNG file to write.
    force : bool, optional
        Replace an existing file.

    Returns
    -------
    pathlib.Path
    """
    return write_bytes_atomic(path, sheet_png(measurement), force=force)
