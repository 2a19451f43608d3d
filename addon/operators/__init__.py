"""Operators (``gait_character.*``), one per user action; the logic is in ``..services``."""
from . import character, library, measure, output, results, retarget

__all__ = ["CLASSES"]

CLASSES = (*measure.CLASSES, *results.CLASSES, *character.CLASSES, *output.CLASSES, *retarget.CLASSES, *library.CLASSES)
