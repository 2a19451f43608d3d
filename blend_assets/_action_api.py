"""The one place that writes and reads layered (slotted) actions, for Blender 4.5 LTS and 5.0.

Blender 4.4 made actions layered (slots, layers, keyframe strips, channelbags) and 5.0 removed
the legacy ``Action.fcurves``; an action assigned without a slot animates nothing.  The two
versions the add-on supports still differ in details, handled here by asking the API what it
has (RNA introspection), not by version numbers:

- ``ActionChannelbagFCurves.new()`` takes ``group_name`` in 5.0 only; on 4.5 the F-curve is
  put in its group through ``ActionChannelbag.groups`` afterwards.
- ``bpy_extras.anim_utils.action_ensure_channelbag_for_slot`` exists in 5.0 only; the layer,
  keyframe strip and channelbag are made directly (the same on both).

Everything else that touches channelbags, F-curves or ``action_slot`` goes through this module.
"""
from __future__ import annotations

import bpy

__all__ = ["new_action", "replace_action", "channelbag", "new_fcurve", "fcurves", "assign", "assigned",
           "restore", "other_users", "keep_aside"]


def _has_parameter(rna_type, function: str, parameter: str) -> bool:
    try:
        return parameter in rna_type.bl_rna.functions[function].parameters.keys()
    except (AttributeError, KeyError):
        return False


# 5.0: new(data_path, index=0, group_name=""); 4.5: new(data_path, index=0).
_FCURVE_NEW_TAKES_GROUP = _has_parameter(bpy.types.ActionChannelbagFCurves, "new", "group_name")


def channelbag(action, slot, *, ensure: bool = False):
    """The channelbag of ``slot`` in ``action``'s first layer's keyframe strip.

    With ``ensure`` the layer, strip and channelbag are created when missing; otherwise
    ``None`` when there is none.
    """
    if not action.layers:
        if not ensure:
            return None
        action.layers.new("Layer")
    layer = action.layers[0]
    if not layer.strips:
        if not ensure:
            return None
        layer.strips.new(type="KEYFRAME")
    return layer.strips[0].channelbag(slot, ensure=ensure)


def new_action(name: str, *, slot_name: str, id_type: str = "OBJECT"):
    """A new action ``name`` with one slot and its (empty) channelbag.

    Parameters
    ----------
    name : str
        Action name (Blender adds ``.001`` if it is taken).
    slot_name : str
        Slot name without the id-type prefix, usually the animated object's name.
    id_type : str
        What the slot animates (``'OBJECT'``).

    Returns
    -------
    (bpy.types.Action, bpy.types.ActionSlot, bpy.types.ActionChannelbag)
    """
    action = bpy.data.actions.new(name)
    slot = action.slots.new(id_type=id_type, name=slot_name)
    return action, slot, channelbag(action, slot, ensure=True)


def replace_action(name: str, owner, *, id_type: str = "OBJECT"):
    """Like :func:`new_action`, for ``owner`` (slot named after it), replacing an action ``name``.

    The old action is deleted only when nothing but ``owner`` (as its active action) and its
    fake user uses it; if another object, an NLA strip or anything else does, it is kept,
    renamed ``<name>.previous`` (:func:`keep_aside`), so nobody's animation is lost.  A
    linked (library) action is never touched.
    """
    old = bpy.data.actions.get(name)
    if old is not None and old.library is None:
        if other_users(old, owner):
            keep_aside(old)
        else:
            bpy.data.actions.remove(old)
    return new_action(name, slot_name=owner.name, id_type=id_type)


def new_fcurve(bag, data_path: str, *, index: int = 0, group: str | None = None):
    """A new F-curve in channelbag ``bag``, in channel group ``group`` (created when missing)."""
    if _FCURVE_NEW_TAKES_GROUP:
        return bag.fcurves.new(data_path, index=index, group_name=group or "")
    fcurve = bag.fcurves.new(data_path, index=index)
    if group:
        found = bag.groups.get(group) or bag.groups.new(group)
        fcurve.group = found
    return fcurve


def fcurves(action, slot=None) -> list:
    """Every F-curve of ``action`` (of ``slot`` only, if given), layer by layer."""
    found = []
    for layer in action.layers:
        for strip in layer.strips:
            for bag in getattr(strip, "channelbags", ()):
                if slot is None or bag.slot_handle == slot.handle:
                    found.extend(bag.fcurves)
    return found


def _suitable_slot(action, id_type: str):
    for slot in action.slots:
        if slot.target_id_type in {id_type, "UNSPECIFIED"}:
            return slot
    return None


def assign(obj, action, slot=None) -> None:
    """Make ``action`` animate ``obj`` through ``slot`` (default: the slot already chosen when
    it belongs to ``action``, else its first slot for this kind of data)."""
    ad = obj.animation_data or obj.animation_data_create()
    ad.action = action
    if action is None:
        return
    if slot is None:
        current = ad.action_slot
        if current is not None and current.handle in {s.handle for s in action.slots}:
            return
        slot = _suitable_slot(action, obj.id_type if hasattr(obj, "id_type") else "OBJECT")
    if slot is not None:
        ad.action_slot = slot


def assigned(obj):
    """``(action, slot)`` animating ``obj`` now (``(None, None)`` without animation data)."""
    ad = obj.animation_data
    if ad is None:
        return None, None
    return ad.action, ad.action_slot


def restore(obj, previous) -> None:
    """Put back what :func:`assigned` returned."""
    action, slot = previous
    ad = obj.animation_data or obj.animation_data_create()
    ad.action = action
    if action is not None and slot is not None:
        ad.action_slot = slot


def other_users(action, owner=None) -> int:
    """How many users ``action`` has besides its fake user and ``owner``'s active action.

    NLA strips, other objects' animation data, drivers' targets... all count; so does an NLA
    strip of ``owner`` itself (an animator put it there).
    """
    users = action.users - (1 if action.use_fake_user else 0)
    if owner is not None and owner.animation_data is not None and owner.animation_data.action == action:
        users -= 1
    return max(0, users)


def keep_aside(action, *, suffix: str = "previous") -> str:
    """Rename ``action`` out of the way (``<name>.<suffix>``, numbered if taken); returns the name."""
    stem = f"{action.name}.{suffix}"
    name, n = stem, 1
    while bpy.data.actions.get(name) is not None:
        n += 1
        name = f"{stem}.{n}"
    action.name = name
    return action.name
