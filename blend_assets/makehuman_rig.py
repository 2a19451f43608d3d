"""A skinned MakeHuman human with one of MPFB's rigs, built from the CC0 files in
``../shared/data/makehuman_rigs/`` (base mesh, rig definitions, weights).

Someone else's character for the retarget tests and benchmarks: its proportions, rest pose
(A-pose arms), bone names, rolls and axes are MPFB's, not ours.  The base mesh's ``body``
group becomes the skin, in Blender axes ((x, -z, y) x 0.1 from the OBJ's decimetres, Y up),
feet on the floor; bones are placed as the rig file says (CUBE: the centre of a joint cube's
vertices; MEAN: the mean of vertices; VERTEX: one vertex), with the file's roll and parents;
the weight file's lists become vertex groups, and an Armature modifier deforms the skin.
"""
from __future__ import annotations

import gzip
import json
from pathlib import Path

import numpy as np

__all__ = ["DATA_DIR", "RIGS", "read_base_mesh", "build_makehuman"]

DATA_DIR = Path(__file__).resolve().parents[2] / "shared" / "data" / "makehuman_rigs"
RIGS = ("mixamo", "game_engine", "default")


def read_base_mesh(folder=None):
    """``(vertices (V, 3) metres Blender axes, {group: face list}, {group: vertex index set})``."""
    folder = Path(folder or DATA_DIR)
    verts, groups, current = [], {}, None
    with gzip.open(folder / "base.obj.gz", "rt", encoding="utf-8") as fh:
        for line in fh:
            if line.startswith("v "):
                verts.append([float(x) for x in line.split()[1:4]])
            elif line.startswith("g "):
                current = line.split()[1]
                groups.setdefault(current, [])
            elif line.startswith("f ") and current is not None:
                groups[current].append([int(t.split("/")[0]) - 1 for t in line.split()[1:]])
    v = np.array(verts, float)
    v = np.stack([v[:, 0], -v[:, 2], v[:, 1]], axis=1) * 0.1
    members = {g: {i for face in faces for i in face} for g, faces in groups.items()}
    return v, groups, members


def _point(spec, verts, members):
    strategy = spec.get("strategy")
    if strategy == "CUBE":
        idx = sorted(members[spec["cube_name"]])
        return verts[idx].mean(axis=0)
    if strategy == "MEAN":
        return verts[list(spec["vertex_indices"])].mean(axis=0)
    if strategy == "VERTEX":
        return verts[int(spec["vertex_index"])]
    return np.array(spec["default_position"], float)


def build_makehuman(rig: str = "mixamo", *, name: str | None = None, folder=None, collection=None):
    """Build the MakeHuman base mesh skinned to MPFB's ``rig``; returns ``(armature, mesh)``.

    Parameters
    ----------
    rig : {'mixamo', 'game_engine', 'default'}
        Which rig (``default`` has no weight file: its skin is parented without weights).
    name : str, optional
        Object name stem (default ``MakeHuman.<rig>``).
    folder : path, optional
        The ``makehuman_rigs`` folder (default ``../shared/data/makehuman_rigs``).
    collection : bpy.types.Collection, optional
        Default the scene's master collection.
    """
    import bpy

    folder = Path(folder or DATA_DIR)
    name = name or f"MakeHuman.{rig}"
    verts, groups, members = read_base_mesh(folder)
    rig_doc = json.load(gzip.open(folder / f"rig.{rig}.json.gz", "rt", encoding="utf-8"))
    bones = rig_doc.get("bones", rig_doc)
    body_faces = groups["body"]
    used = sorted({i for face in body_faces for i in face})
    floor = verts[used, 2].min()
    verts = verts - np.array([0.0, 0.0, floor])
    remap = {old: new for new, old in enumerate(used)}
    collection = collection or bpy.context.scene.collection

    mesh = bpy.data.meshes.new(name)
    mesh.from_pydata(verts[used].tolist(), [], [[remap[i] for i in face] for face in body_faces])
    mesh.update()
    body = bpy.data.objects.new(name + ".body", mesh)
    arm_data = bpy.data.armatures.new(name)
    arm = bpy.data.objects.new(name, arm_data)
    collection.objects.link(arm)
    collection.objects.link(body)

    view_layer = bpy.context.view_layer
    previous = view_layer.objects.active
    view_layer.objects.active = arm
    bpy.ops.object.mode_set(mode="EDIT")
    try:
        for bone_name, spec in bones.items():
            eb = arm_data.edit_bones.new(bone_name)
            eb.head = tuple(_point(spec["head"], verts, members))
            eb.tail = tuple(_point(spec["tail"], verts, members))
            eb.roll = float(spec.get("roll", 0.0))
        for bone_name, spec in bones.items():
            parent = spec.get("parent")
            if parent:
                eb = arm_data.edit_bones[bone_name]
                eb.parent = arm_data.edit_bones[parent]
                eb.use_connect = bool(spec.get("use_connect", False))
    finally:
        bpy.ops.object.mode_set(mode="OBJECT")
        view_layer.objects.active = previous

    weights_path = folder / f"weights.{rig}.json.gz"
    if weights_path.exists():
        weights = json.load(gzip.open(weights_path, "rt", encoding="utf-8"))["weights"]
        for bone_name, pairs in weights.items():
            group = body.vertex_groups.new(name=bone_name)
            by_weight = {}
            for index, weight in pairs:
                if int(index) in remap:
                    by_weight.setdefault(float(weight), []).append(remap[int(index)])
            for weight, indices in by_weight.items():
                group.add(indices, weight, "REPLACE")
    body.parent = arm
    modifier = body.modifiers.new("Armature", "ARMATURE")
    modifier.object = arm
    return arm, body
