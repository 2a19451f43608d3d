"""The standard model names and the studio camera are defined once, in gait_core.defaults:
no other module of the product (gait_core, blend_assets with its factory, addon) writes them out
(in code; docstrings may show them as examples)."""
from __future__ import annotations

import ast
from pathlib import Path

import pytest

from gait_core import defaults

ROOT = Path(__file__).resolve().parents[1]
PRODUCT = ("gait_core", "blend_assets", "addon")
# Numbers distinctive enough to be the studio's wherever they appear; the rest (5 m, 640 x 480)
# only as a camera's keyword argument.
STUDIO_NUMBERS = {defaults.STUDIO_SIDE_DISTANCE_M, defaults.STUDIO_FOCAL_PX, defaults.MODEL_REST_HEIGHT_M}
CAMERA_KEYWORDS = {"distance_m", "side_distance_m", "front_distance_m", "focal_px", "width_px", "height_px",
                   "camera_height_m"}


def _docstrings(tree) -> set[int]:
    """ids of the docstring constants of a module, its classes and functions."""
    found = set()
    for node in ast.walk(tree):
        body = getattr(node, "body", None)
        if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)) and body \
                and isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant):
            found.add(id(body[0].value))
    return found


@pytest.mark.parametrize("path", sorted(p for package in PRODUCT for p in (ROOT / package).rglob("*.py")
                                       if p != ROOT / "gait_core" / "defaults.py"),
                         ids=lambda p: str(p.relative_to(ROOT)))
def test_no_copy_of_the_studio_camera_or_the_model_name_lists(path):
    tree = ast.parse(path.read_text(encoding="utf-8"))
    docstrings = _docstrings(tree)
    copies = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Constant) and id(node) not in docstrings:
            value = node.value
            # blend_assets' joint-angle and bone tables are data in which 3.5 and 1.7 occur as angles
            # and coordinates: there only the keyword and model-name checks apply.
            if isinstance(value, (int, float)) and not isinstance(value, bool) and value in STUDIO_NUMBERS \
                    and path.relative_to(ROOT).parts[0] != "blend_assets":
                copies.append(f"line {node.lineno}: {value!r}")
        if isinstance(node, ast.keyword) and node.arg in CAMERA_KEYWORDS and isinstance(node.value, ast.Constant):
            copies.append(f"line {node.lineno}: {node.arg}={node.value.value!r}")
        if isinstance(node, (ast.Tuple, ast.List, ast.Set)):
            names = {e.value for e in node.elts if isinstance(e, ast.Constant) and isinstance(e.value, str)}
            # The body models' or (most of) the motion models' list, written out again.
            if names >= set(defaults.BODY_MODELS) or len(names & set(defaults.MOTION_MODELS)) >= 5:
                copies.append(f"line {node.lineno}: a list of model names")
    assert not copies, f"{path.name} re-types gait_core.defaults: " + "; ".join(copies)
