"""Typed errors for bad input.

Every problem a user can cause (a missing file, a video with nobody in it, an impossible
camera parameter, a hand-edited features file) raises a subclass of :class:`GaitInputError`.
Its message is one line that names the file or parameter, says what is wrong and how to fix
it.  The CLI prints that line and exits with code 2; the add-on shows it as a Blender report.
Anything else escaping ``gait_core`` is a bug in ``gait_core``.
"""
from __future__ import annotations

__all__ = [
    "GaitInputError",
    "InputFileError",
    "VideoDecodeError",
    "NoPersonError",
    "WalkTooShortError",
    "CameraParameterError",
    "ViewMismatchError",
    "FeaturesFileError",
    "OutputFileError",
    "MeasurementCancelled",
]


class GaitInputError(ValueError):
    """Base class of every error caused by the user's input.

    Parameters
    ----------
    problem : str
        What is wrong, in one sentence.
    source : str, optional
        The file, folder or parameter it concerns; shown first.
    hint : str, optional
        What the user can do about it.
    """

    exit_code = 2

    def __init__(self, problem: str, *, source: str | None = None, hint: str | None = None):
        self.problem = problem
        self.source = source
        self.hint = hint
        super().__init__(self.message)

    @property
    def message(self) -> str:
        """The one line shown to the user: ``source: problem Hint: hint``."""
        text = f"{self.source}: {self.problem}" if self.source else self.problem
        if self.hint:
            text += f" Hint: {self.hint}"
        return text


class InputFileError(GaitInputError):
    """A path that is missing, unreadable, a directory where a file is needed, or the wrong kind."""


class VideoDecodeError(GaitInputError):
    """A video or image sequence that cannot be decoded, or holds no frames."""


class NoPersonError(GaitInputError):
    """No walker could be segmented, or the walker is never fully inside the frame."""


class WalkTooShortError(GaitInputError):
    """Too few usable full-body frames to measure (fewer than about 1.5 gait cycles)."""


class CameraParameterError(GaitInputError):
    """A camera parameter that is missing, zero, negative or physically absurd."""


class ViewMismatchError(GaitInputError):
    """Side and front views that do not belong together (frame rate, length, swapped views)."""


class FeaturesFileError(GaitInputError):
    """A features JSON that is malformed, of another schema version, or has an invalid value."""


class OutputFileError(GaitInputError):
    """An output path that exists already (without ``force``), or cannot be written."""


class MeasurementCancelled(Exception):
    """Raised inside a measurement when the caller's ``cancel`` callback asked it to stop.

    Not a :class:`GaitInputError`: nothing is wrong with the input.
    """
