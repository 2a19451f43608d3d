"""A procedural 2-D walker with known answers: a test and benchmark fixture (not shipped).

:class:`SyntheticWalker` draws a side view and a front view of a stylised person (head,
neck, trunk, two two-segment legs with feet, two two-segment arms with hands) walking along
a straight line, as anti-aliased filled shapes on chroma green.  Every quantity the
measurement recovers is a parameter, so :meth:`SyntheticWalker.truth` knows the answers:
height, body width and thickness, gait period, speed, step length, walking direction,
leg-phase asymmetry, arm swing and trunk lean.

World and cameras (the virtual studio's conventions, see ``gait_core.camera``):

- The walking line is the world X axis; the walker's root moves along ``+X`` (``direction =
  "right"`` in the side image) or ``-X`` (``"left"``) at ``speed_m_per_s``.
- The side camera sits ``side_camera.distance_m`` from the line, its optical axis
  horizontal and perpendicular to it, at ``side_camera.camera_height_m`` (default 1.0 m),
  principal point at the image centre.  The walker's near side is its left when it walks
  to the left of the image, its right when it walks to the right.
- The front camera sits on the walking line, 3 m beyond the end of the 4 m capture section
  (``front_direction = "toward"``, the walker approaches and is seen from the front) or 3 m
  before its start (``"away"``, seen from behind), so the walker is 3–7 m away within the
  section.  Its silhouette grows or shrinks by the pinhole model.
- Every body point is projected with its own depth (near limbs a little larger and lower
  in the side image, which is what the near-leg test of the method relies on).

Gait phase ``psi`` (cycles): 0 = right heel strike (double support, right leg in front),
0.25 = right mid-stance (single support, legs crossing, arms closest to the body), 0.5 =
left heel strike, 0.75 = left mid-stance.  ``asymmetry_frames`` = N makes the left leg's
swing (right heel strike to left heel strike) last N frames longer than the right's, by a
smooth monotone time warp of the phase.

Nothing here is random: the same parameters give the same pixels.
"""
from __future__ import annotations

import functools
import json
import math
from dataclasses import dataclass, field, replace
from pathlib import Path

import cv2
import numpy as np

from gait_core import defaults
from gait_core.camera import CameraSetup, ViewCamera
from gait_core.volume import GSV_HEIGHT_PX, GSV_WIDTH_PX, SilhouetteVolume

__all__ = ["SyntheticWalker", "volume_from_masks", "CHROMA_GREEN_BGR", "SECTION_LENGTH_M"]

CHROMA_GREEN_BGR = (64, 177, 0)
SECTION_LENGTH_M = 4.0          # capture section, centred on the side camera's axis
FRONT_CAMERA_BEYOND_M = 3.0     # front camera beyond the end (or before the start) of it

# Body proportions as fractions of height H, after Drillis & Contini's segment lengths
# (shoulder 0.818 H, elbow 0.630 H, wrist 0.485 H, hip 0.530 H, knee 0.285 H, ankle 0.039 H).
_HIP_Z = 0.530
_SHOULDER_Z = 0.818
_PELVIS_BOTTOM_Z = 0.440        # bottom of the buttocks/pelvis block
_NECK_BASE_Z = 0.850
_CHIN_Z = 0.870
_THIGH = 0.530 - 0.285
_SHANK = 0.285 - 0.039
_ANKLE_Z = 0.039
_UPPER_ARM = 0.818 - 0.630
_FOREARM = 0.630 - 0.485
_HAND = 0.108
_ARM_WIDTH = 0.045              # front-view width of every arm segment (and side-view 2*radius)
_HIP_LAT = 0.053                # lateral offset of the hip joints
_FOOT_LAT = 0.036               # lateral offset of the feet while walking (narrow base)

# Colours (BGR) of the drawn person; far limbs are shaded darker.
_SKIN = (140, 170, 215)
_SHIRT = (150, 60, 40)
_TROUSERS = (70, 50, 45)
_SHOES = (30, 30, 35)
_HAIR = (30, 35, 45)


def _default_side_camera() -> ViewCamera:
    return CameraSetup.studio(fps=defaults.STUDIO_FPS).side


def _default_front_camera() -> ViewCamera:
    # The studio's, placed by this walker's section (the same 5 m for the studio's 4 m section).
    return replace(CameraSetup.studio(fps=defaults.STUDIO_FPS).front,
                   distance_m=SECTION_LENGTH_M / 2 + FRONT_CAMERA_BEYOND_M)


def _periodic_bump(phase: float, centre: float, width: float) -> float:
    """A smooth periodic bump of height 1 at ``centre`` (cycles) and std ``width`` (cycles)."""
    d = (phase - centre + 0.5) % 1.0 - 0.5
    return math.exp(-0.5 * (d / width) ** 2)


@dataclass(frozen=True)
class SyntheticWalker:
    """Parameters of a synthetic walk, and its renderer.

    Parameters
    ----------
    height_m : float
        Standing height (top of head to sole).
    width_m : float
        Front-view width of the silhouette in the abdomen band (0.33–0.55 of the height from
        the top) with the arms hanging at the sides, arms included (the method's body width;
        the trunk itself is ``width_m - 2 * 0.045 * height_m`` wide).
    thickness_m : float
        Side-view depth of the trunk and pelvis (front to back), constant over the abdomen band.
    period_s : float
        Gait cycle (two steps).
    speed_m_per_s : float
        Walking speed along the line.
    fps : float
        Frame rate of both views.
    n_frames : int or None
        Frames to draw; None: the time to walk the 4 m capture section.
    arm_forward_left_deg, arm_backward_left_deg, arm_forward_right_deg, arm_backward_right_deg : float
        Peak shoulder flexion (forward) and extension (backward) of each arm.
    asymmetry_frames : float
        Left leg's swing duration minus the right leg's, in frames.
    lean_deg : float
        Forward lean of the trunk from vertical (stoop), degrees.
    upper_back_curvature_deg : float
        Forward bend of the upper trunk from 0.60 H to the neck base along a circular arc
        (hunched upper back), degrees in all.
    direction : {"left", "right"}
        Direction of travel in the side image.
    front_direction : {"toward", "away"}
        Whether the walker approaches or leaves the front camera.
    start_x_m : float or None
        Root position along the walking line at frame 0, metres from the side camera's axis
        (positive = right in the side image); None: the start of the capture section.
    phase0 : float
        Gait phase at frame 0, cycles (0 = right heel strike).
    step_length_m : float or None
        Used only to choose the hip swing so the stance foot hardly slides; None: from speed
        and period.
    side_camera, front_camera : ViewCamera
        Pinhole cameras (camera_height_m used; principal point at the image centre).
    height_px : float or None
        When given, the side camera's focal length is chosen so the walker is this many
        pixels tall at the walking line (a convenience for small test images).
    """

    height_m: float = 1.70
    width_m: float = 0.46
    thickness_m: float = 0.24
    period_s: float = 1.1
    speed_m_per_s: float = 1.2
    fps: float = 30.0
    n_frames: int | None = None
    arm_forward_left_deg: float = 20.0
    arm_backward_left_deg: float = 15.0
    arm_forward_right_deg: float = 20.0
    arm_backward_right_deg: float = 15.0
    asymmetry_frames: float = 0.0
    lean_deg: float = 0.0
    upper_back_curvature_deg: float = 0.0
    direction: str = "left"
    front_direction: str = "toward"
    start_x_m: float | None = None
    phase0: float = 0.0
    step_length_m: float | None = None
    side_camera: ViewCamera = field(default_factory=_default_side_camera)
    front_camera: ViewCamera = field(default_factory=_default_front_camera)
    height_px: float | None = None

    def __post_init__(self):
        if self.direction not in ("left", "right"):
            raise ValueError(f"direction must be 'left' or 'right', got {self.direction!r}")
        if self.front_direction not in ("toward", "away"):
            raise ValueError(f"front_direction must be 'toward' or 'away', got {self.front_direction!r}")
        if self.height_px is not None:
            focal = self.height_px * self.side_camera.distance_m / self.height_m
            object.__setattr__(self, "side_camera", replace(self.side_camera, focal_px=focal))
        half_swing = self.asymmetry_frames / (2.0 * self.period_frames)
        if abs(half_swing) >= 0.2:
            raise ValueError("asymmetry_frames must be smaller than 40 % of the period")

    # ------------------------------------------------------------------ timing
    @property
    def period_frames(self) -> float:
        return self.period_s * self.fps

    @property
    def frame_count(self) -> int:
        if self.n_frames is not None:
            return int(self.n_frames)
        return int(round(SECTION_LENGTH_M / self.speed_m_per_s * self.fps))

    @property
    def _dir(self) -> float:
        return -1.0 if self.direction == "left" else 1.0

    @property
    def _start_x(self) -> float:
        if self.start_x_m is not None:
            return float(self.start_x_m)
        return -self._dir * SECTION_LENGTH_M / 2

    @property
    def _step_length(self) -> float:
        if self.step_length_m is not None:
            return float(self.step_length_m)
        return self.speed_m_per_s * self.period_s / 2

    def _warp(self, phi: float) -> float:
        """Gait phase psi from uniform phase phi (cycles): left heel strike moved by the asymmetry.

        psi = phi + a (1 - cos 2 pi phi) is smooth, monotone (|a| < 1 / 2 pi) and maps
        phi = 0.5 + e to psi = 0.5, where e = N / (2 P) makes the left swing N frames longer.
        """
        e = self.asymmetry_frames / (2.0 * self.period_frames)
        a = -e / (1.0 + math.cos(2 * math.pi * e))
        whole = math.floor(phi)
        frac = phi - whole
        return whole + frac + a * (1.0 - math.cos(2 * math.pi * frac))

    def _unwarp(self, psi: float) -> float:
        """Inverse of :meth:`_warp` (bisection; it is monotone)."""
        whole = math.floor(psi)
        target = psi - whole
        low, high = 0.0, 1.0
        for _ in range(60):
            mid = 0.5 * (low + high)
            if self._warp(mid) < target:
                low = mid
            else:
                high = mid
        return whole + 0.5 * (low + high)

    def phase(self, frame: float) -> float:
        """Gait phase psi (cycles, 0 = right heel strike) at a frame (float frames)."""
        return self._warp(self.phase0 + frame / self.period_frames)

    def phase_frames(self, psi_mod: float) -> np.ndarray:
        """Frames (float) within the walk at which the gait phase is ``psi_mod`` modulo 1."""
        out = []
        k = math.floor(self._warp(self.phase0)) - 1
        while True:
            psi = k + psi_mod
            frame = (self._unwarp(psi) - self.phase0) * self.period_frames
            if frame > self.frame_count - 1:
                break
            if frame >= 0:
                out.append(frame)
            k += 1
        return np.array(out)

    # ------------------------------------------------------------------ pose
    def _joint_angles(self, psi: float) -> dict:
        """Sagittal angles in radians for the right and left limbs at gait phase psi."""
        hip_amp = math.asin(min(0.9, self._step_length / (2 * (_THIGH + _SHANK) * self.height_m)))
        angles = {}
        for side, offset in (("R", 0.0), ("L", 0.5)):
            p = (psi - offset) % 1.0
            # Hip flexion: most flexed at this leg's heel strike, most extended half a cycle later.
            hip = hip_amp * math.cos(2 * math.pi * p) + math.radians(2.0)
            # Knee flexion: small bump in loading response, large peak early in swing.
            knee = math.radians(4.0 + 14.0 * _periodic_bump(p, 0.13, 0.06)
                                + 58.0 * _periodic_bump(p, 0.72, 0.11))
            # Arm: swings opposite to the same-side leg; forward / backward amplitudes apart.
            swing = -math.cos(2 * math.pi * p)
            side_name = "right" if side == "R" else "left"
            forward = getattr(self, f"arm_forward_{side_name}_deg")
            backward = getattr(self, f"arm_backward_{side_name}_deg")
            arm = math.radians(forward * swing if swing > 0 else backward * swing)
            elbow = math.radians(12.0 + 18.0 * max(swing, 0.0))
            angles[side] = {"hip": hip, "knee": knee, "arm": arm, "elbow": elbow}
        return angles

    def _pose(self, frame: float) -> dict:
        """Body geometry at a frame in the walker's own sagittal frame, metres.

        Returns points as (a, z, lat): a forward along the direction of travel, z up from the
        floor, lat toward the walker's left.  Also the root position along the line.
        """
        H = self.height_m
        psi = self.phase(frame)
        angles = self._joint_angles(psi)
        legs = {}
        lowest = []
        for side in ("R", "L"):
            hip, knee = angles[side]["hip"], angles[side]["knee"]
            knee_pt = np.array([math.sin(hip), -math.cos(hip)]) * _THIGH * H
            shank_angle = hip - knee
            ankle_pt = knee_pt + np.array([math.sin(shank_angle), -math.cos(shank_angle)]) * _SHANK * H
            # Foot flat on the floor while the shank is within -12..+4 deg of vertical (mid-stance),
            # then rolling with it: toe up at heel strike, heel up at push-off.
            pitch = shank_angle - min(max(shank_angle, math.radians(-12.0)), math.radians(4.0))
            c, s = math.cos(pitch), math.sin(pitch)
            foot_local = np.array([[-0.035, 0.0], [-0.04, -_ANKLE_Z], [0.11, -_ANKLE_Z],
                                   [0.115, -_ANKLE_Z + 0.018], [0.05, -0.01]]) * H
            rot = np.array([[c, s], [-s, c]])
            foot = ankle_pt + foot_local @ rot.T
            legs[side] = {"knee": knee_pt, "ankle": ankle_pt, "foot": foot}
            lowest.append(-foot[:, 1].min())
        hip_z = max(lowest)  # the lower foot stands on the floor
        psi_frac = psi % 1.0
        root_x = self._start_x + self._dir * self.speed_m_per_s * frame / self.fps
        return {"psi": psi_frac, "angles": angles, "legs": legs, "hip_z": hip_z, "root_x": root_x}

    def _trunk_line(self, hip_z: float, n: int = 24) -> tuple[np.ndarray, np.ndarray]:
        """Centre line of pelvis and trunk from the pelvis bottom to the neck base.

        Returns (points (n, 2) as (a, z), direction angles (n,) radians from vertical, forward
        positive).  The whole trunk leans by ``lean_deg`` about the hip joint; from 0.60 H up
        (the thoracic spine) it bends forward along a circular arc, by
        ``upper_back_curvature_deg`` in all at the neck base (a hunched upper back).
        """
        H = self.height_m
        s = np.linspace(_PELVIS_BOTTOM_Z - _HIP_Z, _NECK_BASE_Z - _HIP_Z, n) * H
        s_bend = (0.60 - _HIP_Z) * H
        s_top = s[-1]
        lean = math.radians(self.lean_deg)
        bend = math.radians(self.upper_back_curvature_deg)
        beta = lean + bend * np.clip((s - s_bend) / (s_top - s_bend), 0, 1)
        pts = np.zeros((n, 2))
        pts[0] = [s[0] * math.sin(lean), hip_z + s[0] * math.cos(lean)]
        for i in range(1, n):
            mid = 0.5 * (beta[i] + beta[i - 1])
            ds = s[i] - s[i - 1]
            pts[i] = pts[i - 1] + ds * np.array([math.sin(mid), math.cos(mid)])
        return pts, beta

    def _point_on_trunk(self, pts, beta, z_fraction: float, hip_z: float):
        H = self.height_m
        s_all = np.linspace(_PELVIS_BOTTOM_Z - _HIP_Z, _NECK_BASE_Z - _HIP_Z, len(pts)) * H
        s = (z_fraction - _HIP_Z) * H
        i = int(np.clip(np.searchsorted(s_all, s), 1, len(s_all) - 1))
        w = (s - s_all[i - 1]) / (s_all[i] - s_all[i - 1])
        return pts[i - 1] * (1 - w) + pts[i] * w, beta[i - 1] * (1 - w) + beta[i] * w

    # ------------------------------------------------------------------ side view
    def _side_project(self, a, z, lat, root_x):
        """Side camera: (a, z, lat) metres -> (u, v) pixels (edge coordinates) and px/m scale."""
        cam = self.side_camera
        # The near side is the walker's left when walking left: lat > 0 is nearer then.
        depth = cam.distance_m - lat if self.direction == "left" else cam.distance_m + lat
        x = root_x + self._dir * a
        scale = cam.focal_px / depth
        u = cam.width_px / 2 + x * scale
        v = cam.height_px / 2 - (z - (cam.camera_height_m or 1.0)) * scale
        return u, v, scale

    def _side_shapes(self, frame: float) -> list:
        """Drawing list for the side view, back to front: (kind, points (N, 2) px, colour)."""
        H = self.height_m
        pose = self._pose(frame)
        hip_z, root_x = pose["hip_z"], pose["root_x"]
        near = "L" if self.direction == "left" else "R"
        far = "R" if near == "L" else "L"
        lat = {"L": 1.0, "R": -1.0}
        shapes = []

        def project(points_az, lat_m):
            uv = [self._side_project(a, z, lat_m, root_x) for a, z in points_az]
            return np.array([[u, v] for u, v, _ in uv]), uv[0][2]

        def leg(side, shade):
            geo = pose["legs"][side]
            hip_pt = np.array([0.0, hip_z])
            knee = hip_pt + geo["knee"]
            ankle = hip_pt + geo["ankle"]
            foot = hip_pt + geo["foot"]
            lat_hip, lat_foot = lat[side] * _HIP_LAT * H, lat[side] * _FOOT_LAT * H
            lat_knee = 0.5 * (lat_hip + lat_foot)
            (p_hip, p_knee), sc = project([hip_pt, knee], lat_knee)
            (p_ankle,), _ = project([ankle], lat_foot)
            trousers = _shade(_TROUSERS, shade)
            shapes.append(("poly", _tapered_capsule(p_hip, p_knee, 0.044 * H * sc, 0.031 * H * sc), trousers))
            shapes.append(("poly", _tapered_capsule(p_knee, p_ankle, 0.031 * H * sc, 0.020 * H * sc), trousers))
            foot_px, _ = project(foot, lat_foot)
            shapes.append(("poly", foot_px, _shade(_SHOES, shade)))

        trunk_pts, trunk_beta = self._trunk_line(hip_z)
        shoulder, _ = self._point_on_trunk(trunk_pts, trunk_beta, _SHOULDER_Z, hip_z)

        def arm(side, shade):
            ang = pose["angles"][side]
            a1 = ang["arm"]
            elbow = shoulder + _UPPER_ARM * H * np.array([math.sin(a1), -math.cos(a1)])
            a2 = a1 + ang["elbow"]
            wrist = elbow + _FOREARM * H * np.array([math.sin(a2), -math.cos(a2)])
            hand = wrist + 0.8 * _HAND * H * np.array([math.sin(a2 + 0.1), -math.cos(a2 + 0.1)])
            lat_sh = lat[side] * (self._trunk_width / 2 + _ARM_WIDTH * H / 2)
            (p_sh, p_el, p_wr, p_ha), sc = project([shoulder, elbow, wrist, hand], lat_sh)
            shirt = _shade(_SHIRT, shade)
            r = 0.5 * _ARM_WIDTH * H * sc
            shapes.append(("poly", _tapered_capsule(p_sh, p_el, r * 1.05, r * 0.9), shirt))
            shapes.append(("poly", _tapered_capsule(p_el, p_wr, r * 0.9, r * 0.75), _shade(_SKIN, shade)))
            shapes.append(("poly", _tapered_capsule(p_wr, p_ha, r * 0.85, r * 0.7), _shade(_SKIN, shade)))

        arm(far, 0.65)
        leg(far, 0.65)
        # Trunk: front outline up, back outline down.
        pts, beta = trunk_pts, trunk_beta
        z_rel = np.linspace(_PELVIS_BOTTOM_Z, _NECK_BASE_Z, len(pts))
        half = 0.5 * self.thickness_m
        neck_half = 0.034 * H
        # Back stays straight up to the shoulders; the chest tapers earlier (a human profile).
        back_half = np.where(z_rel <= 0.82, half, half + (neck_half - half) * (z_rel - 0.82) / 0.03)
        front_half = np.where(z_rel <= 0.75, half,
                              half + (neck_half - half) * np.clip((z_rel - 0.75) / 0.10, 0, 1) ** 1.5)
        normal = np.stack([np.cos(beta), -np.sin(beta)], axis=1)  # forward normal of the line
        front = pts + normal * front_half[:, None]
        back = pts - normal * back_half[:, None]
        # Rounded buttocks/pelvis bottom.
        bottom = [pts[0] + normal[0] * half * math.cos(t) - np.array([math.sin(beta[0]), math.cos(beta[0])])
                  * 0.04 * H * math.sin(t) for t in np.linspace(0.0, math.pi, 9)]
        outline = np.vstack([front, back[::-1], np.array(bottom)[1:-1][::-1]])
        trunk_px, _ = project(outline, 0.0)
        # Neck and head follow the top of the trunk.
        top, top_beta = pts[-1], beta[-1]
        up = np.array([math.sin(top_beta), math.cos(top_beta)])
        fwd = np.array([math.cos(top_beta), -math.sin(top_beta)])
        neck_top = top + up * (_CHIN_Z - _NECK_BASE_Z + 0.01) * H
        neck = np.array([top + fwd * neck_half, neck_top + fwd * neck_half,
                         neck_top - fwd * neck_half, top - fwd * neck_half])
        head_centre = top + up * (0.935 - _NECK_BASE_Z) * H + fwd * 0.012 * H
        head = _ellipse_points(head_centre, 0.057 * H, 0.065 * H, -top_beta)
        neck_px, _ = project(neck, 0.0)
        head_px, _ = project(head, 0.0)
        shapes.append(("poly", neck_px, _SKIN))
        shapes.append(("poly", trunk_px, _SHIRT))
        shapes.append(("poly", head_px, _SKIN))
        # Hair: the back-top cap of the head (inside its outline, so not part of the mask).
        # (2 % smaller: the head's 40-gon lies inside the true ellipse.)
        hair = _ellipse_points(head_centre, 0.98 * 0.057 * H, 0.98 * 0.065 * H, -top_beta,
                               arc=(0.3 * math.pi, 1.3 * math.pi))
        hair_px, _ = project(hair, 0.0)
        shapes.append(("hair", hair_px, _HAIR))
        leg(near, 1.0)
        arm(near, 1.0)
        return shapes

    @property
    def _trunk_width(self) -> float:
        return max(self.width_m - 2 * _ARM_WIDTH * self.height_m, 0.05)

    # ------------------------------------------------------------------ front view
    def _front_geometry(self):
        """(camera x on the line, sign of depth per forward metre, sign of image x per lateral metre)."""
        beyond = SECTION_LENGTH_M / 2 + FRONT_CAMERA_BEYOND_M
        if self.front_direction == "toward":
            return self._dir * beyond, -1.0, 1.0
        return -self._dir * beyond, 1.0, -1.0

    def front_distance_m(self, frame: float) -> float:
        """Distance from the front camera to the walker's root at a frame, metres."""
        cam_x, _, _ = self._front_geometry()
        return abs(cam_x - self._pose(frame)["root_x"])

    def _front_shapes(self, frame: float) -> list:
        H = self.height_m
        pose = self._pose(frame)
        hip_z = pose["hip_z"]
        cam = self.front_camera
        cam_x, depth_sign, lat_sign = self._front_geometry()
        distance = abs(cam_x - pose["root_x"])
        cam_z = cam.camera_height_m or 1.0

        def project(points):
            """points (N, 3) as (a, z, lat) -> (N, 2) px and the scale at their mean depth."""
            points = np.asarray(points, dtype=float)
            depth = distance + depth_sign * points[:, 0]
            scale = cam.focal_px / depth
            u = cam.width_px / 2 + lat_sign * points[:, 2] * scale
            v = cam.height_px / 2 - (points[:, 1] - cam_z) * scale
            return np.stack([u, v], axis=1), float(scale.mean()), float(depth.mean())

        # (depth, kind, points, colour); the legs go first, behind the pelvis they hang from.
        items = []
        leg_depth_offset = 100.0
        lat = {"L": 1.0, "R": -1.0}
        # Legs: thigh, shank and foot as tapered capsules from hip to sole.
        for side in ("R", "L"):
            geo = pose["legs"][side]
            hip = np.array([0.0, hip_z])
            knee, ankle, foot = hip + geo["knee"], hip + geo["ankle"], hip + geo["foot"]
            l_hip, l_foot = lat[side] * _HIP_LAT * H, lat[side] * _FOOT_LAT * H
            l_knee = 0.5 * (l_hip + l_foot)
            (p_hip, p_knee), sc, d1 = project([[0, hip[1], l_hip], [knee[0], knee[1], l_knee]])
            (p_ankle,), _, d2 = project([[ankle[0], ankle[1], l_foot]])
            items.append((d1 + leg_depth_offset, "poly",
                          _tapered_capsule(p_hip, p_knee, 0.040 * H * sc, 0.029 * H * sc), _TROUSERS))
            items.append((0.5 * (d1 + d2) + leg_depth_offset, "poly",
                          _tapered_capsule(p_knee, p_ankle, 0.029 * H * sc, 0.019 * H * sc), _TROUSERS))
            sole = foot[:, 1].min()
            toe_a = foot[:, 0].max() if self.front_direction == "toward" else foot[:, 0].min()
            shoe = np.array([[ankle[0], ankle[1], l_foot - 0.028 * H], [ankle[0], ankle[1], l_foot + 0.028 * H],
                             [toe_a, sole, l_foot + 0.032 * H], [toe_a, sole, l_foot - 0.032 * H]])
            shoe_px, _, d3 = project(shoe)
            items.append((d3 + leg_depth_offset, "poly", cv2.convexHull(shoe_px.astype(np.float32)).reshape(-1, 2),
                          _SHOES))
        # Trunk (constant width over the abdomen band; shoulders rounded into the arms).
        pts, beta = self._trunk_line(hip_z, n=12)
        half = 0.5 * self._trunk_width
        z_top = pts[-1][1]
        z_sh = self._point_on_trunk(pts, beta, _SHOULDER_Z, hip_z)[0][1]
        neck_half = 0.032 * H
        a_mid = float(np.mean(pts[:, 0]))
        outline = [[a_mid, pts[0][1] - 0.03 * H, -half * 0.95], [a_mid, pts[0][1] - 0.03 * H, half * 0.95],
                   [a_mid, pts[0][1], half],
                   [a_mid, z_sh - 0.02 * H, half], [a_mid, z_sh + 0.01 * H, half * 0.85],
                   [a_mid, z_top, neck_half * 1.6], [a_mid, z_top + 0.02 * H, neck_half],
                   [a_mid, z_top + 0.02 * H, -neck_half], [a_mid, z_top, -neck_half * 1.6],
                   [a_mid, z_sh + 0.01 * H, -half * 0.85], [a_mid, z_sh - 0.02 * H, -half],
                   [a_mid, pts[0][1], -half]]
        trunk_px, _, d_trunk = project(outline)
        items.append((d_trunk, "poly", trunk_px, _SHIRT))
        top, top_beta = pts[-1], beta[-1]
        head_c = top + np.array([math.sin(top_beta), math.cos(top_beta)]) * (0.935 - _NECK_BASE_Z) * H
        (hc,), sc_head, d_head = project([[head_c[0], head_c[1], 0.0]])
        head_px = _ellipse_points(hc, 0.047 * H * sc_head, 0.065 * H * sc_head, 0.0)
        neck_px, _, _ = project([[top[0], top[1], -neck_half], [top[0], top[1], neck_half],
                                 [head_c[0], head_c[1], neck_half], [head_c[0], head_c[1], -neck_half]])
        items.append((d_head + 0.01, "poly", neck_px, _SKIN))
        items.append((d_head - 0.01, "poly", head_px, _SKIN if self.front_direction == "toward" else _HAIR))
        if self.front_direction == "toward":
            # Image y points down: the top cap is around t = 3 pi / 2.
            hair = _ellipse_points(hc, 0.98 * 0.047 * H * sc_head, 0.98 * 0.065 * H * sc_head, 0.0,
                                   arc=(1.1 * math.pi, 1.9 * math.pi))
            items.append((d_head - 0.02, "hair", hair, _HAIR))
        # Arms hang touching the trunk sides and swing in the sagittal plane.
        shoulder, _ = self._point_on_trunk(pts, beta, _SHOULDER_Z, hip_z)
        for side in ("R", "L"):
            ang = pose["angles"][side]
            a1, a2 = ang["arm"], ang["arm"] + ang["elbow"]
            elbow = shoulder + _UPPER_ARM * H * np.array([math.sin(a1), -math.cos(a1)])
            wrist = elbow + _FOREARM * H * np.array([math.sin(a2), -math.cos(a2)])
            hand = wrist + 0.8 * _HAND * H * np.array([math.sin(a2 + 0.1), -math.cos(a2 + 0.1)])
            l_arm = lat[side] * (half + 0.5 * _ARM_WIDTH * H)
            segs = [(shoulder, elbow, _SHIRT), (elbow, wrist, _SKIN), (wrist, hand, _SKIN)]
            for p, q, colour in segs:
                (pp, pq), sc, d = project([[p[0], p[1], l_arm], [q[0], q[1], l_arm]])
                w = 0.5 * _ARM_WIDTH * H * sc
                items.append((d - 0.001, "poly", _flat_segment(pp, pq, w), colour))
        items.sort(key=lambda item: -item[0])
        return [(kind, points, colour) for _, kind, points, colour in items]

    # ------------------------------------------------------------------ rendering
    def render(self, view: str = "side", *, frames=None, colour: bool = True) -> tuple[np.ndarray, np.ndarray]:
        """Draw the walk.

        Parameters
        ----------
        view : {"side", "front"}
        frames : iterable of int, optional
            Frame numbers to draw; default all ``frame_count``.
        colour : bool, optional
            Also draw the colour frames (about half the time); False: ``bgr`` is None.

        Returns
        -------
        alpha : (T, H, W) float32
            Anti-aliased silhouette coverage in [0, 1].
        bgr : (T, H, W, 3) uint8
            Colour frames on chroma green.
        """
        if view not in ("side", "front"):
            raise ValueError(f"view must be 'side' or 'front', got {view!r}")
        cam = self.side_camera if view == "side" else self.front_camera
        frames = range(self.frame_count) if frames is None else list(frames)
        alphas, images = [], []
        for n in frames:
            shapes = self._side_shapes(n) if view == "side" else self._front_shapes(n)
            alpha, image = _rasterize(shapes, cam.width_px, cam.height_px, colour=colour)
            alphas.append(alpha)
            images.append(image)
        return np.array(alphas), (np.array(images) if colour else None)

    def volume(self, view: str = "side") -> SilhouetteVolume:
        """The view's silhouette volume built from the exact rendered masks (cached)."""
        return _cached_volume(self, view)

    def camera_setup(self) -> CameraSetup:
        """The cameras as written to ``camera.json``."""
        side = replace(self.side_camera, fps=self.fps)
        front = replace(self.front_camera, fps=self.fps)
        return CameraSetup(side=side, front=front)

    def write_videos(self, folder, *, views=("side", "front")) -> dict:
        """Write ``side.mp4``, ``front.mp4`` (MPEG-4 Part 2, 'mp4v'), ``camera.json`` and
        ``truth.json`` into ``folder``; returns the truth dictionary."""
        folder = Path(folder)
        folder.mkdir(parents=True, exist_ok=True)
        for view in views:
            cam = self.side_camera if view == "side" else self.front_camera
            writer = cv2.VideoWriter(str(folder / f"{view}.mp4"), cv2.VideoWriter_fourcc(*"mp4v"),
                                     float(self.fps), (cam.width_px, cam.height_px))
            if not writer.isOpened():
                raise OSError(f"cannot open a video writer for {folder / f'{view}.mp4'}")
            try:
                for n in range(self.frame_count):
                    _, bgr = self.render(view, frames=[n])
                    writer.write(bgr[0])
            finally:
                writer.release()
        (folder / "camera.json").write_text(json.dumps(self.camera_setup().to_dict(), indent=2) + "\n",
                                            encoding="utf-8")
        truth = self.truth()
        (folder / "truth.json").write_text(json.dumps(truth, indent=2) + "\n", encoding="utf-8")
        return truth

    # ------------------------------------------------------------------ truth
    def _limb_separation(self, frame: float) -> tuple[float, float]:
        """Forward distance right minus left of the ankles and of the wrists, metres."""
        pose = self._pose(frame)
        legs = pose["legs"]["R"]["ankle"][0] - pose["legs"]["L"]["ankle"][0]
        wrists = []
        H = self.height_m
        for side in ("R", "L"):
            ang = pose["angles"][side]
            a1, a2 = ang["arm"], ang["arm"] + ang["elbow"]
            wrists.append(_UPPER_ARM * H * math.sin(a1) + _FOREARM * H * math.sin(a2))
        return float(legs), float(wrists[0] - wrists[1])

    def drawn_key_frames(self, *, step: float = 0.05) -> dict:
        """Key phases of the drawing, in float frames, from the limb geometry.

        SSP: the two ankles (legs) or wrists (arms) pass each other (their forward
        separation changes sign); DSP: that separation is largest in magnitude.

        Returns
        -------
        dict with ``leg_ssp``, ``leg_dsp``, ``arm_ssp``, ``arm_dsp`` : (N,) float arrays
        """
        times = np.arange(0.0, self.frame_count - 1 + 1e-9, step)
        seps = np.array([self._limb_separation(t) for t in times])
        out = {}
        for column, name in ((0, "leg"), (1, "arm")):
            sep = seps[:, column]
            sign = np.sign(sep)
            crossing = np.flatnonzero(sign[:-1] * sign[1:] < 0)
            # Linear interpolation of the zero crossing.
            ssp = times[crossing] + step * sep[crossing] / (sep[crossing] - sep[crossing + 1])
            mag = np.abs(sep)
            peaks = np.flatnonzero((mag[1:-1] > mag[:-2]) & (mag[1:-1] >= mag[2:])) + 1
            out[f"{name}_ssp"] = ssp
            out[f"{name}_dsp"] = times[peaks]
        return out

    def truth(self) -> dict:
        """The known answers (plain JSON types).

        Keys: ``height_m``, ``width_m``, ``thickness_m``, ``period_s``, ``period_frames``,
        ``cadence_steps_per_min``, ``speed_m_per_s``, ``step_length_m``, ``stride_length_m``,
        ``direction``, ``front_direction``, ``near_side`` ("left"/"right"),
        ``asymmetry_frames`` (left swing minus right swing), the four arm amplitudes in
        degrees, ``lean_deg``, ``upper_back_curvature_deg``, ``fps``, ``n_frames``, and the
        drawn key phases in (float) frames (see :meth:`drawn_key_frames`): ``ssp_frames`` /
        ``dsp_frames`` (legs), ``arm_ssp_frames`` / ``arm_dsp_frames``, and the gait events
        ``right_heel_strike_frames`` (phase 0), ``left_heel_strike_frames`` (phase 0.5).
        """
        right_hs = self.phase_frames(0.0)
        left_hs = self.phase_frames(0.5)
        drawn = self.drawn_key_frames()
        return {
            "height_m": self.height_m, "width_m": self.width_m, "thickness_m": self.thickness_m,
            "period_s": self.period_s, "period_frames": self.period_frames,
            "cadence_steps_per_min": 120.0 / self.period_s,
            "speed_m_per_s": self.speed_m_per_s,
            "step_length_m": self.speed_m_per_s * self.period_s / 2,
            "stride_length_m": self.speed_m_per_s * self.period_s,
            "direction": self.direction, "front_direction": self.front_direction,
            "near_side": "left" if self.direction == "left" else "right",
            "asymmetry_frames": self.asymmetry_frames,
            "arm_forward_left_deg": self.arm_forward_left_deg,
            "arm_backward_left_deg": self.arm_backward_left_deg,
            "arm_forward_right_deg": self.arm_forward_right_deg,
            "arm_backward_right_deg": self.arm_backward_right_deg,
            "lean_deg": self.lean_deg, "upper_back_curvature_deg": self.upper_back_curvature_deg,
            "fps": self.fps, "n_frames": self.frame_count,
            "ssp_frames": drawn["leg_ssp"].tolist(), "dsp_frames": drawn["leg_dsp"].tolist(),
            "arm_ssp_frames": drawn["arm_ssp"].tolist(), "arm_dsp_frames": drawn["arm_dsp"].tolist(),
            "right_heel_strike_frames": right_hs.tolist(),
            "left_heel_strike_frames": left_hs.tolist(),
        }


# ---------------------------------------------------------------------- drawing helpers
_SUPERSAMPLE = 4  # sub-pixels per pixel and axis: coverage exact to 1/16 of a pixel


def _rasterize(shapes, width: int, height: int, *, colour: bool = True):
    """Draw polygons back to front with exact-area anti-aliasing (supersampling).

    OpenCV's own anti-aliased fill widens shapes by about a pixel, which would bias every
    size measured from the masks; so each polygon is filled without anti-aliasing on a
    4x finer grid around the walker, and the fine pixels are averaged.

    Returns ``alpha`` (H, W) float32 coverage of the non-hair shapes and ``bgr`` (H, W, 3)
    uint8 (None without ``colour``).
    """
    k = _SUPERSAMPLE
    all_points = np.vstack([np.asarray(points, float).reshape(-1, 2) for _, points, _ in shapes])
    x0 = int(np.clip(np.floor(all_points[:, 0].min()) - 2, 0, width))
    x1 = int(np.clip(np.ceil(all_points[:, 0].max()) + 2, 0, width))
    y0 = int(np.clip(np.floor(all_points[:, 1].min()) - 2, 0, height))
    y1 = int(np.clip(np.ceil(all_points[:, 1].max()) + 2, 0, height))
    alpha = np.zeros((height, width), np.float32)
    image = fine_image = None
    if colour:
        image = np.empty((height, width, 3), np.uint8)
        image[:] = CHROMA_GREEN_BGR
    if x1 <= x0 or y1 <= y0:
        return alpha, image
    fine_mask = np.zeros(((y1 - y0) * k, (x1 - x0) * k), np.uint8)
    if colour:
        fine_image = np.empty(fine_mask.shape + (3,), np.uint8)
        fine_image[:] = CHROMA_GREEN_BGR
    origin = np.array([x0, y0], float)
    for kind, points, colour_bgr in shapes:
        # Edge coordinates -> fine grid, where OpenCV's integer coordinate is a pixel centre.
        # OpenCV fills every fine pixel whose centre lies on or inside the outline, one fine
        # pixel too many per span: inset the outline by half a fine pixel to make it exact.
        fine = _inset((np.asarray(points, float).reshape(-1, 2) - origin) * k, 0.5) - 0.5
        pts = np.round(fine * 16).astype(np.int32).reshape(-1, 1, 2)
        if kind != "hair":  # hair is drawn over the head, inside the silhouette
            cv2.fillPoly(fine_mask, [pts], 1, lineType=cv2.LINE_8, shift=4)
        if fine_image is not None:
            cv2.fillPoly(fine_image, [pts], colour_bgr, lineType=cv2.LINE_8, shift=4)
    h, w = y1 - y0, x1 - x0
    # INTER_AREA with an integer factor is the exact block mean.
    alpha[y0:y1, x0:x1] = cv2.resize(fine_mask.astype(np.float32), (w, h), interpolation=cv2.INTER_AREA)
    if colour:
        image[y0:y1, x0:x1] = cv2.resize(fine_image, (w, h), interpolation=cv2.INTER_AREA)
    return alpha, image


def _inset(points: np.ndarray, distance: float) -> np.ndarray:
    """Move each vertex of a closed polygon inward by ``distance`` (mitred offset of its edges)."""
    pts = np.asarray(points, float)
    if len(pts) < 3:
        return pts
    nxt = np.concatenate([pts[1:], pts[:1]])
    area2 = np.sum(pts[:, 0] * nxt[:, 1] - nxt[:, 0] * pts[:, 1])
    edges = nxt - pts
    lengths = np.hypot(edges[:, 0], edges[:, 1])
    keep = lengths > 1e-9
    if keep.sum() < 3:
        return pts
    pts, edges, lengths = pts[keep], edges[keep], lengths[keep]
    # Inward normal of each edge (depends on the winding).
    sign = 1.0 if area2 > 0 else -1.0
    normals = sign * np.stack([-edges[:, 1], edges[:, 0]], axis=1) / lengths[:, None]
    previous = np.concatenate([normals[-1:], normals[:-1]])
    bisector = normals + previous
    norm = np.hypot(bisector[:, 0], bisector[:, 1])
    norm[norm < 1e-9] = 1.0
    bisector /= norm[:, None]
    cos_half = np.clip((bisector * normals).sum(axis=1), 0.3, 1.0)  # limit spikes at sharp corners
    return pts + bisector * (distance / cos_half)[:, None]


def _shade(colour, factor):
    return tuple(int(round(c * factor)) for c in colour)


def _circle(centre, radius, n=16, start=0.0, stop=2 * math.pi):
    t = np.linspace(start, stop, n, endpoint=False)
    return np.stack([centre[0] + radius * np.cos(t), centre[1] + radius * np.sin(t)], axis=1)


def _tapered_capsule(p, q, radius_p, radius_q) -> np.ndarray:
    """Convex hull of two discs: a limb segment with rounded ends, (N, 2) px."""
    points = np.vstack([_circle(p, radius_p), _circle(q, radius_q)]).astype(np.float32)
    return cv2.convexHull(points).reshape(-1, 2).astype(float)


def _flat_segment(p, q, half_width) -> np.ndarray:
    """A front-view arm segment: a strip of constant width with rounded lower end."""
    p, q = np.asarray(p, float), np.asarray(q, float)
    points = np.vstack([[p[0] - half_width, p[1]], [p[0] + half_width, p[1]],
                        _circle(q, half_width, n=12, start=0.0, stop=math.pi)]).astype(np.float32)
    return cv2.convexHull(points).reshape(-1, 2).astype(float)


def _ellipse_points(centre, half_width, half_height, angle, n=40, arc=None) -> np.ndarray:
    """Ellipse outline (n, 2), rotated by ``angle`` radians (counter-clockwise in a, z).

    ``arc = (start, stop)`` in parametric radians gives only that arc (closed by its chord:
    a cap that always lies inside the ellipse).
    """
    if arc is None:
        t = np.linspace(0, 2 * math.pi, n, endpoint=False)
    else:
        t = np.linspace(arc[0], arc[1], n)
    x, y = half_width * np.cos(t), half_height * np.sin(t)
    c, s = math.cos(angle), math.sin(angle)
    return np.stack([centre[0] + c * x - s * y, centre[1] + s * x + c * y], axis=1)


@functools.lru_cache(maxsize=32)
def _cached_volume(walker: SyntheticWalker, view: str) -> SilhouetteVolume:
    alpha, _ = walker.render(view, colour=False)
    return volume_from_masks(alpha, fps=walker.fps, source_name=f"<synthetic {view}>")


# ---------------------------------------------------------------------- masks -> GSV
def volume_from_masks(alpha, *, fps: float, source_name: str = "<synthetic>",
                      threshold: float = 0.5, frame_index=None) -> SilhouetteVolume:
    """Build a :class:`~gait_core.volume.SilhouetteVolume` from per-frame silhouette masks.

    A stand-in for the silhouette stage when the masks are known (synthetic walks): each
    mask is cropped to its box, scaled to 128 rows keeping the aspect ratio, centred on its
    centroid and padded to 88 columns.

    Parameters
    ----------
    alpha : (T, H, W) float in [0, 1] or bool
        Silhouette coverage per pixel.
    fps : float
        Frame rate.
    threshold : float, optional
        Coverage above which a pixel is foreground.
    frame_index : (T,) int, optional
        Source frame numbers; default ``0 .. T-1``.

    Returns
    -------
    SilhouetteVolume
        ``top_px`` / ``bottom_px`` are sub-pixel: the extreme rows' coverage is used as the
        fraction of the row that the silhouette fills.
    """
    alpha = np.asarray(alpha, dtype=np.float32)
    count, height, width = alpha.shape
    frames = np.zeros((count, GSV_HEIGHT_PX, GSV_WIDTH_PX), bool)
    box = np.full((count, 5), np.nan)
    has_person = np.zeros(count, bool)
    touches = np.zeros(count, bool)
    for n in range(count):
        a = alpha[n]
        fg = a > threshold
        if fg.sum() < 20:
            continue
        rows = np.flatnonzero(a.max(axis=1) > 0.02)
        cols = np.flatnonzero(a.max(axis=0) > 0.02)
        r0, r1, c0, c1 = rows[0], rows[-1] + 1, cols[0], cols[-1] + 1
        row_cov, col_cov = a.max(axis=1), a.max(axis=0)
        top = r0 + 1.0 - row_cov[r0]
        bottom = r1 - 1.0 + row_cov[r1 - 1]
        left = c0 + 1.0 - col_cov[c0]
        right = c1 - 1.0 + col_cov[c1 - 1]
        xs = np.arange(width) + 0.5
        centroid = float((a.sum(axis=0) * xs).sum() / a.sum())
        box[n] = [top, bottom, left, right, centroid]
        has_person[n] = True
        touches[n] = r0 == 0 or c0 == 0 or r1 == height or c1 == width
        crop = a[r0:r1, c0:c1]
        scale = GSV_HEIGHT_PX / (r1 - r0)
        new_w = max(1, int(round((c1 - c0) * scale)))
        resized = cv2.resize(crop, (new_w, GSV_HEIGHT_PX), interpolation=cv2.INTER_AREA) > threshold
        cx = (centroid - c0) * scale
        offset = int(round(GSV_WIDTH_PX / 2 - cx))
        dst0, src0 = max(offset, 0), max(-offset, 0)
        n_cols = min(new_w - src0, GSV_WIDTH_PX - dst0)
        if n_cols > 0:
            frames[n, :, dst0:dst0 + n_cols] = resized[:, src0:src0 + n_cols]
    index = np.arange(count) if frame_index is None else np.asarray(frame_index, int)
    return SilhouetteVolume(frames=frames, frame_index=index, top_px=box[:, 0], bottom_px=box[:, 1],
                            left_px=box[:, 2], right_px=box[:, 3], centroid_x_px=box[:, 4],
                            has_person=has_person, touches_border=touches, fps=float(fps),
                            image_width_px=width, image_height_px=height, source_name=source_name)
