"""A small BVH (Biovision hierarchy) reader and the sagittal joint angles of a walk, in numpy.

Used to check the standard motion models against real motion capture
(``blend_assets/factory/check_motion.py``); no bpy.

Reading (:func:`read_bvh`, :func:`joint_positions`):

- ``HIERARCHY``: ``ROOT``/``JOINT`` blocks with ``OFFSET`` and ``CHANNELS``, ``End Site`` blocks
  (kept as offsets only); ``MOTION``: ``Frames``, ``Frame Time`` and one row of channel values
  per frame.
- Each joint's local transform is ``T(t) @ R1(a1) @ R2(a2) @ R3(a3)`` with the rotation axes
  in the order the channels list them (e.g. ``Zrotation Xrotation Yrotation`` -> Rz Rx Ry),
  angles in degrees.  ``t`` is the joint's position channels where it has them (these files
  repeat the bone offset there, so they *replace* ``OFFSET``), else its ``OFFSET``.
- Positions come out in metres (``unit_m`` per file unit) in a Z-up frame: file Y (up)
  becomes Z, file Z becomes -Y.

Walk angles (:func:`gait_landmarks`, :func:`sagittal_angles_deg`, :func:`right_heel_strikes`,
:func:`cycle_average`) work on named landmark positions (``pelvis``, ``neck``, and per side
``hip``, ``knee``, ``ankle``, ``toe``, ``shoulder``, ``elbow``, ``wrist``), so the same code
measures a BVH file and the character (``gait_kinematics.landmarks``).  Angles are measured
in the sagittal plane spanned by the vertical and the walking direction:

- ``thigh``: thigh (hip -> knee) from vertical, knee forward +.
- ``knee``: flexion, 180 deg minus the hip-knee-ankle angle (3-D).
- ``ankle``: dorsiflexion: ``-(shank tilt) - (foot pitch - its mid-stance value)``; the shank
  tilt is the knee->ankle line from vertical, ankle forward +; the foot pitch is the
  ankle->toe (ball) line below horizontal.  The zero is the
  foot as it lies in mid-stance (15-40 % of the cycle) with a vertical shank, so rigs whose
  ankle and ball joints sit at different heights compare fairly.
- ``shoulder``: upper arm (shoulder -> elbow) from the trunk line, elbow forward +.
- ``elbow``: flexion, 180 deg minus the shoulder-elbow-wrist angle.
- ``trunk_lean``: pelvis -> neck base from vertical, forward +.
"""
from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np

__all__ = [
    "Bvh",
    "read_bvh",
    "joint_positions", "joint_transforms",
    "BANDAI_LANDMARKS",
    "XIA_LANDMARKS",
    "gait_landmarks",
    "walking_direction",
    "sagittal_angles_deg",
    "right_heel_strikes",
    "cycle_average",
    "walk_cycle_curves",
]


@dataclass(frozen=True, eq=False)
class Bvh:
    """A parsed BVH file.

    Attributes
    ----------
    joints : tuple of str
        Joint names in file order (parents first).  End Sites are not joints.
    parents : (J,) int
        Index of each joint's parent, -1 for the root.
    offsets : (J, 3) float
        ``OFFSET`` of each joint, file units.
    channels : tuple of tuple of str
        Each joint's channel names, e.g. ``('Xposition', ..., 'Yrotation')``.
    channel_start : (J,) int
        Column of each joint's first channel in ``motion``.
    frame_time_s : float
    motion : (F, C) float
        Channel values per frame (file units and degrees).
    source : str
        The file it was read from (for messages).
    """

    joints: tuple
    parents: np.ndarray
    offsets: np.ndarray
    channels: tuple
    channel_start: np.ndarray
    frame_time_s: float
    motion: np.ndarray
    source: str = ""

    @property
    def n_frames(self) -> int:
        return int(self.motion.shape[0])

    @property
    def fps(self) -> float:
        return 1.0 / self.frame_time_s


def _bvh_error(path, problem, hint=None):
    from gait_core.errors import InputFileError

    return InputFileError(problem, source=os.fspath(path),
                          hint=hint or "give a BVH motion-capture file (HIERARCHY then MOTION)")


def read_bvh(path) -> Bvh:
    """Parse a BVH file.

    Raises
    ------
    gait_core.errors.InputFileError
        Missing or unreadable file, or a file that is not well-formed BVH.
    """
    try:
        with open(path, encoding="utf-8", errors="replace") as handle:
            text = handle.read()
    except OSError as exc:
        raise _bvh_error(path, f"cannot be read ({exc.strerror or exc})",
                         hint="check the path and the file's permissions") from None
    head, sep, tail = text.partition("MOTION")
    if not sep or "HIERARCHY" not in head:
        raise _bvh_error(path, "is not a BVH file (no HIERARCHY/MOTION sections)")
    tokens = head.split()
    joints, parents, offsets, channels = [], [], [], []
    stack: list[int] = []
    pending_end = False
    i = tokens.index("HIERARCHY") + 1
    try:
        while i < len(tokens):
            tok = tokens[i]
            if tok in ("ROOT", "JOINT"):
                joints.append(tokens[i + 1])
                parents.append(stack[-1] if stack else -1)
                offsets.append([0.0, 0.0, 0.0])
                channels.append(())
                i += 2
            elif tok == "End":
                pending_end = True
                i += 2  # "End Site"
            elif tok == "{":
                stack.append(-2 if pending_end else len(joints) - 1)
                pending_end = False
                i += 1
            elif tok == "}":
                stack.pop()
                i += 1
            elif tok == "OFFSET":
                values = [float(v) for v in tokens[i + 1:i + 4]]
                if stack and stack[-1] >= 0:
                    offsets[stack[-1]] = values
                i += 4
            elif tok == "CHANNELS":
                count = int(tokens[i + 1])
                channels[stack[-1]] = tuple(tokens[i + 2:i + 2 + count])
                i += 2 + count
            else:
                raise ValueError(f"unexpected token {tok!r}")
    except (ValueError, IndexError) as exc:
        raise _bvh_error(path, f"has a malformed HIERARCHY ({exc})") from None
    if not joints:
        raise _bvh_error(path, "has no joints")
    lines = tail.strip().splitlines()
    try:
        n_frames = int(lines[0].split(":")[1])
        frame_time = float(lines[1].split(":")[1])
        rows = [np.array(line.split(), float) for line in lines[2:2 + n_frames] if line.strip()]
        motion = np.vstack(rows) if rows else np.zeros((0, 0))
    except (ValueError, IndexError) as exc:
        raise _bvh_error(path, f"has a malformed MOTION section ({exc})") from None
    n_channels = sum(len(c) for c in channels)
    if motion.shape != (n_frames, n_channels) or frame_time <= 0:
        raise _bvh_error(
            path, f"MOTION has {motion.shape[0]} frames of {motion.shape[1] if motion.ndim == 2 else 0} "
                  f"values; the header says {n_frames} frames of {n_channels} channels")
    starts = np.cumsum([0] + [len(c) for c in channels[:-1]])
    return Bvh(tuple(joints), np.array(parents), np.array(offsets, float), tuple(channels),
               starts.astype(int), frame_time, motion, os.fspath(path))


def _axis_rotations(axis: str, degrees: np.ndarray) -> np.ndarray:
    a = np.radians(degrees)
    c, s = np.cos(a), np.sin(a)
    out = np.zeros(a.shape + (3, 3))
    i = "XYZ".index(axis)
    j, k = (i + 1) % 3, (i + 2) % 3
    out[..., i, i] = 1.0
    out[..., j, j] = c
    out[..., k, k] = c
    out[..., k, j] = s
    out[..., j, k] = -s
    return out


def joint_transforms(bvh: Bvh) -> tuple[np.ndarray, np.ndarray]:
    """Forward kinematics: world positions and orientations of every joint, in file axes.

    Position channels replace the joint's ``OFFSET``; rotations compose in channel order.

    Parameters
    ----------
    bvh : Bvh

    Returns
    -------
    positions : (F, J, 3) float
        File units and axes (Y up).
    rotations : (F, J, 3, 3) float
        Each joint frame's orientation (columns = its local axes), file axes.
    """
    n = bvh.n_frames
    n_joints = len(bvh.joints)
    rot = np.empty((n, n_joints, 3, 3))
    pos = np.empty((n, n_joints, 3))
    for j in range(n_joints):
        start = bvh.channel_start[j]
        translation = np.broadcast_to(bvh.offsets[j], (n, 3)).copy()
        local = np.broadcast_to(np.eye(3), (n, 3, 3)).copy()
        for c, name in enumerate(bvh.channels[j]):
            values = bvh.motion[:, start + c]
            if name.endswith("position"):
                translation[:, "XYZ".index(name[0])] = values
            elif name.endswith("rotation"):
                local = local @ _axis_rotations(name[0], values)
        p = bvh.parents[j]
        if p < 0:
            rot[:, j], pos[:, j] = local, translation
        else:
            rot[:, j] = rot[:, p] @ local
            pos[:, j] = pos[:, p] + np.einsum("nij,nj->ni", rot[:, p], translation)
    return pos, rot


def joint_positions(bvh: Bvh, *, unit_m: float = 0.01) -> np.ndarray:
    """World positions of all joints over time.

    Parameters
    ----------
    bvh : Bvh
    unit_m : float
        Metres per file unit (0.01 for centimetres).

    Returns
    -------
    (F, J, 3) float
        Metres, Z up (file Y -> Z, file Z -> -Y, file X -> X).
    """
    pos = joint_transforms(bvh)[0] * unit_m
    return np.stack([pos[..., 0], -pos[..., 2], pos[..., 1]], axis=-1)


# Landmark name -> joint name (file) for the two datasets in ../shared/data.
BANDAI_LANDMARKS = {
    "pelvis": "Hips", "neck": "Neck", "head": "Head",
    **{f"{k}.{s}": f"{v}_{s}" for s in ("L", "R") for k, v in (
        ("hip", "UpperLeg"), ("knee", "LowerLeg"), ("ankle", "Foot"), ("toe", "Toes"),
        ("shoulder", "UpperArm"), ("elbow", "LowerArm"), ("wrist", "Hand"))},
}
XIA_LANDMARKS = {
    "pelvis": "Hips", "neck": "Neck1", "head": "Head",
    **{f"{k}.{s}": f"{side}{v}" for s, side in (("L", "Left"), ("R", "Right")) for k, v in (
        ("hip", "UpLeg"), ("knee", "Leg"), ("ankle", "Foot"), ("toe", "ToeBase"),
        ("shoulder", "Arm"), ("elbow", "ForeArm"), ("wrist", "Hand"))},
}


def gait_landmarks(bvh: Bvh, mapping: dict, *, unit_m: float = 0.01) -> dict[str, np.ndarray]:
    """Landmark positions ``name -> (F, 3)`` metres (Z up) from a BVH and a name mapping."""
    positions = joint_positions(bvh, unit_m=unit_m)
    missing = [j for j in mapping.values() if j not in bvh.joints]
    if missing:
        raise _bvh_error(bvh.source, f"has no joint(s) {', '.join(missing)}",
                         hint="use a landmark mapping that matches this skeleton")
    return {name: positions[:, bvh.joints.index(joint)] for name, joint in mapping.items()}


def walking_direction(marks: dict[str, np.ndarray]) -> np.ndarray:
    """Unit horizontal walking direction ``(3,)``: the pelvis's net displacement."""
    travel = marks["pelvis"][-1] - marks["pelvis"][0]
    travel[2] = 0.0
    norm = np.linalg.norm(travel)
    if norm < 1e-6:
        return np.array([0.0, -1.0, 0.0])
    return travel / norm


def _tilt_deg(vec, forward, *, down: bool):
    f = vec @ forward
    v = vec[..., 2]
    return np.degrees(np.arctan2(f, -v if down else v))


def _inner_angle_deg(a, b, c):
    u, w = a - b, c - b
    cos = (u * w).sum(-1) / (np.linalg.norm(u, axis=-1) * np.linalg.norm(w, axis=-1))
    return np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))


def sagittal_angles_deg(marks: dict[str, np.ndarray], *, forward=None) -> dict[str, np.ndarray]:
    """Sagittal angles over time (see the module docstring), each ``(F,)`` degrees.

    Keys ``thigh.L/R``, ``knee.L/R``, ``shank.L/R`` (tilt), ``foot_pitch.L/R``,
    ``shoulder.L/R``, ``elbow.L/R``, ``trunk_lean``; the ankle needs the gait cycle for its
    zero, see :func:`walk_cycle_curves`.
    """
    forward = walking_direction(marks) if forward is None else np.asarray(forward, float)
    trunk = marks["neck"] - marks["pelvis"]
    out = {"trunk_lean": _tilt_deg(trunk, forward, down=False)}
    for s in ("L", "R"):
        hip, knee, ankle, toe = (marks[f"{k}.{s}"] for k in ("hip", "knee", "ankle", "toe"))
        out[f"thigh.{s}"] = _tilt_deg(knee - hip, forward, down=True)
        out[f"shank.{s}"] = _tilt_deg(ankle - knee, forward, down=True)
        out[f"knee.{s}"] = 180.0 - _inner_angle_deg(hip, knee, ankle)
        foot = toe - ankle
        out[f"foot_pitch.{s}"] = np.degrees(np.arctan2(-foot[..., 2], foot @ forward))
        shoulder, elbow, wrist = (marks[f"{k}.{s}"] for k in ("shoulder", "elbow", "wrist"))
        out[f"shoulder.{s}"] = _tilt_deg(elbow - shoulder, forward, down=True) + out["trunk_lean"]
        out[f"elbow.{s}"] = 180.0 - _inner_angle_deg(shoulder, elbow, wrist)
    return out


def right_heel_strikes(marks: dict[str, np.ndarray], *, fps: float, forward=None,
                       min_cycle_s: float = 0.7) -> np.ndarray:
    """Frames of right heel strikes (sub-frame, float), after Zeni et al. (2008).

    A heel strike is taken where the right ankle is farthest ahead of the pelvis along the
    walking direction (J. A. Zeni, J. G. Richards, J. S. Higginson, "Two simple methods for
    determining gait events during treadmill and overground walking using kinematic data",
    Gait & Posture 27:710-714, 2008, which uses heel and sacrum markers).  Peaks are refined
    by a parabola through the three samples around them.
    """
    forward = walking_direction(marks) if forward is None else np.asarray(forward, float)
    ahead = (marks["ankle.R"] - marks["pelvis"]) @ forward
    min_gap = max(1, int(round(min_cycle_s * fps)))
    peaks = []
    for i in range(1, len(ahead) - 1):
        if ahead[i] >= ahead[i - 1] and ahead[i] > ahead[i + 1]:
            window = ahead[max(0, i - min_gap // 2):i + min_gap // 2 + 1]
            if ahead[i] >= window.max() and ahead[i] > np.median(ahead):
                denom = ahead[i - 1] - 2 * ahead[i] + ahead[i + 1]
                shift = 0.5 * (ahead[i - 1] - ahead[i + 1]) / denom if denom != 0 else 0.0
                peaks.append(i + float(np.clip(shift, -0.5, 0.5)))
    return np.array(peaks, float)


def cycle_average(signal, strikes, *, n_points: int = 101):
    """Cut ``signal (F,)`` into cycles between consecutive ``strikes`` and average them.

    Returns
    -------
    mean : (n_points,) float
        At 0..100 % of the cycle.
    cycles : (K, n_points) float
        Each cycle, time-normalized by linear interpolation.
    """
    signal = np.asarray(signal, float)
    frames = np.arange(len(signal))
    pct = np.linspace(0.0, 1.0, n_points)
    cycles = [np.interp(a + pct * (b - a), frames, signal) for a, b in zip(strikes[:-1], strikes[1:])]
    if not cycles:
        raise ValueError("cycle_average: fewer than two heel strikes")
    cycles = np.array(cycles)
    return cycles.mean(axis=0), cycles


def walk_cycle_curves(marks: dict[str, np.ndarray], *, fps: float, strikes=None,
                      n_points: int = 101, steady_fraction: float = 0.0):
    """Cycle-averaged sagittal curves of a walk (right side, 0 % = right heel strike).

    Parameters
    ----------
    marks : dict of landmark -> (F, 3)
    fps : float
    strikes : (K,) float, optional
        Right heel strike frames; found with :func:`right_heel_strikes` if omitted.
    n_points : int
        Samples per cycle (0..100 %).
    steady_fraction : float
        Drop cycles that start in the first or end in the last this fraction of the recording
        (gait initiation and termination).

    Returns
    -------
    curves : dict
        ``thigh``, ``knee``, ``ankle``, ``shoulder``, ``elbow`` (right side), ``trunk_lean``,
        each ``(n_points,)`` degrees.
    info : dict
        ``strikes`` (frames), ``n_cycles``, ``period_s``, ``speed_mps`` (pelvis, along the
        walking direction), ``stride_m``.
    """
    forward = walking_direction(marks)
    angles = sagittal_angles_deg(marks, forward=forward)
    if strikes is None:
        strikes = right_heel_strikes(marks, fps=fps, forward=forward)
    strikes = np.asarray(strikes, float)
    n_frames = len(marks["pelvis"])
    if steady_fraction > 0:
        lo, hi = steady_fraction * n_frames, (1 - steady_fraction) * n_frames
        keep = [(a, b) for a, b in zip(strikes[:-1], strikes[1:]) if a >= lo and b <= hi]
        strikes = np.array(sorted({x for pair in keep for x in pair}))
    if len(strikes) < 2:
        raise ValueError("walk_cycle_curves: fewer than two right heel strikes in the walk")
    curves = {}
    for key, name in (("thigh", "thigh.R"), ("knee", "knee.R"), ("shoulder", "shoulder.R"),
                      ("elbow", "elbow.R"), ("trunk_lean", "trunk_lean"),
                      ("shank", "shank.R"), ("foot_pitch", "foot_pitch.R")):
        curves[key] = cycle_average(angles[name], strikes, n_points=n_points)[0]
    pct = np.linspace(0, 100, n_points)
    flat = (pct >= 15) & (pct <= 40)
    flat_pitch = float(np.median(curves["foot_pitch"][flat]))
    curves["ankle"] = -curves["shank"] - (curves["foot_pitch"] - flat_pitch)
    progress = marks["pelvis"] @ forward
    a, b = strikes[0], strikes[-1]
    frames = np.arange(n_frames)
    period_s = float(np.mean(np.diff(strikes))) / fps
    travel = np.interp(b, frames, progress) - np.interp(a, frames, progress)
    info = {"strikes": strikes, "n_cycles": len(strikes) - 1, "period_s": period_s,
            "speed_mps": float(travel / ((b - a) / fps)),
            "stride_m": float(travel / (len(strikes) - 1))}
    return curves, info
