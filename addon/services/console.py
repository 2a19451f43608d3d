"""The terminal while a headless run renders: one progress line, Blender's own output in a log.

Blender's renderer and file writer print from C straight to file descriptors 1 and 2 (a
"Video append frame" line per frame, "Saved ..." lines): :func:`blender_output_to` points
those descriptors at a log file while a block runs.  :class:`ProgressLine` keeps a copy of
the terminal's descriptor taken before any redirection, so its one updating line (tqdm) and
the run's own messages still reach the user.
"""
from __future__ import annotations

import contextlib
import os
import sys
from pathlib import Path

__all__ = ["blender_output_to", "ProgressLine"]


@contextlib.contextmanager
def blender_output_to(log_path: Path):
    """Send everything written to file descriptors 1 and 2 to ``log_path`` (appended).

    A log that cannot be opened (a read-only folder, one that cannot be made) leaves the output where it
    was: the work itself must not fail on the log's account.
    """
    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(Exception):
            stream.flush()
    try:
        Path(log_path).parent.mkdir(parents=True, exist_ok=True)
        log = open(log_path, "ab")
    except OSError:
        yield None
        return
    saved = (os.dup(1), os.dup(2))
    try:
        with log:
            os.dup2(log.fileno(), 1)
            os.dup2(log.fileno(), 2)
            try:
                yield Path(log_path)
            finally:
                for stream in (sys.stdout, sys.stderr):
                    with contextlib.suppress(Exception):
                        stream.flush()
                os.dup2(saved[0], 1)
                os.dup2(saved[1], 2)
    finally:
        for fd in saved:
            os.close(fd)


class ProgressLine:
    """One progress line (tqdm) for a run of stages, on the terminal the run started from.

    Call it as ``progress(fraction, stage)`` (fraction of the whole run, 0..1); :meth:`say`
    prints a message above the line.  On a terminal the line updates in place; elsewhere (a
    log, a pipe) each stage gets one line, not hundreds of carriage returns.
    """

    def __init__(self, *, prefix: str = "", quiet: bool = False, stream=None):
        self.quiet = quiet
        self.prefix = prefix
        self._own_stream = False
        if stream is None:
            try:
                # A copy of the descriptor, taken now: later redirections of fd 2 do not move it.
                stream = os.fdopen(os.dup(sys.stderr.fileno()), "w", buffering=1, encoding="utf-8",
                                   errors="replace")
                self._own_stream = True
            except (AttributeError, OSError, ValueError):   # sys.stderr is no file (captured, replaced)
                stream = sys.stderr
        self._stream = stream
        self._live = bool(getattr(self._stream, "isatty", lambda: False)())
        self._bar = None
        self._stage = None

    def _ensure_bar(self):
        if self._bar is None and self._live and not self.quiet:
            from tqdm import tqdm

            self._bar = tqdm(total=100, file=self._stream, leave=True, dynamic_ncols=True,
                             bar_format="{desc} {percentage:3.0f}%|{bar}| {elapsed}")
        return self._bar

    def __call__(self, fraction: float, stage: str) -> None:
        if self.quiet:
            return
        percent = int(100.0 * min(max(float(fraction), 0.0), 1.0))
        bar = self._ensure_bar()
        if bar is not None:
            bar.set_description_str(f"{self.prefix}{stage:<28.28}", refresh=False)
            if percent != bar.n:
                bar.update(percent - bar.n)
            else:
                bar.refresh()
        elif stage != self._stage:
            print(f"{self.prefix}{stage}", file=self._stream, flush=True)
        self._stage = stage

    def say(self, line: str) -> None:
        """A message above the progress line (not shown with ``quiet``)."""
        if self.quiet:
            return
        if self._bar is not None:
            self._bar.write(f"{self.prefix}{line}", file=self._stream)
        else:
            print(f"{self.prefix}{line}", file=self._stream, flush=True)

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()
            self._bar = None
        if self._own_stream:
            with contextlib.suppress(OSError):
                self._stream.close()

    def __enter__(self):
        return self

    def __exit__(self, *_exc):
        self.close()
