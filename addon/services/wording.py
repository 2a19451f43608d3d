"""The library's hints in the panel's words: ``--side`` becomes *Inputs > Side video*.

gait_core's messages serve its command line and its Python API (``--fps 30``,
``key_color=...``); a report in Blender names the field to change instead.  The command lines
(``addon.cli``, ``python -m gait_core``) print the library's own wording.
"""
from __future__ import annotations

import re

__all__ = ["PANEL_FIELDS", "in_panel_words"]

# Longest first, so that ``--side-background`` is not read as ``--side`` + "-background".
PANEL_FIELDS: tuple[tuple[str, str], ...] = (
    (r"python -m gait_core measure \.\.\. --out features\.json", "Measure (Gait > Measure)"),
    (r"Give the frame rate, e\.g\. --fps 30 \(fps=30 in Python\)", "Give the frame rate in Inputs > Camera > FPS "
                                                                      "(e.g. 30)"),
    (r"give --fps", "set Inputs > Camera > FPS"),
    (r"(?:pass|give|add) --force to replace (?:it|them|the results)", "tick Output > Overwrite"),
    (r"--side-background", "Inputs > Background > Side"),
    (r"--front-background", "Inputs > Background > Front"),
    (r"--side-distance-m", "Inputs > Camera > Side distance"),
    (r"--front-distance-m", "Inputs > Camera > Front distance"),
    (r"--key-tolerance", "Inputs > Key tolerance"),
    (r"--focal-px", "Inputs > Camera > Focal length (px)"),
    (r"--calibration", "Inputs > Camera > Calibration"),
    (r"--camera", "Inputs > Camera > Camera file"),
    (r"--side", "Inputs > Side video"),
    (r"--front", "Inputs > Front video"),
    (r"--fps", "Inputs > Camera > FPS"),
    (r"--key", "Inputs > Segmentation"),
    (r"--force", "Output > Overwrite"),
    (r"key_color=(?:\.\.\.|'[^']*'|\"[^\"]*\")", "Inputs > Segmentation / Key colour"),
    (r"key_tolerance=\S+", "Inputs > Key tolerance"),
    (r"fps=\d+(?: in Python)?", "Inputs > Camera > FPS"),
)
_PATTERNS = tuple((re.compile(rf"{pattern}(?![\w-])"), field) for pattern, field in PANEL_FIELDS)


def in_panel_words(text: str) -> str:
    """``text`` with command-line options and Python keywords replaced by panel fields."""
    for pattern, field in _PATTERNS:
        text = pattern.sub(field, text)
    return text
