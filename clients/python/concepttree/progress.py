"""Progress display for training jobs: plain text on stderr, or tqdm when it is installed."""
from __future__ import annotations

import sys
from typing import Callable, Optional, TextIO, Union

from .records import TrainingJob

#: What ``Client.train(progress=...)`` takes: True (the default display), False (none), or a
#: callable that receives every update of the job.
Progress = Union[bool, Callable[[TrainingJob], None]]


class TextProgress:
    """A one-line progress bar, ``concept_layer [#####.....]  50.0%  loss 0.6163  eta 3s``.

    On a terminal the line is redrawn in place; otherwise (a log file, a test) a line is written
    only when the stage changes or its progress passes another tenth, so logs stay short.
    """

    def __init__(self, stream: Optional[TextIO] = None, width: int = 30) -> None:
        self._stream = stream if stream is not None else sys.stderr
        self._width = width
        self._tty = hasattr(self._stream, "isatty") and self._stream.isatty()
        self._last: Optional[tuple] = None

    def __call__(self, job: TrainingJob) -> None:
        frac = 1.0 if job.state == "succeeded" else min(max(job.fraction, 0.0), 1.0)
        filled = int(frac * self._width + 0.5)
        bar = "#" * filled + "." * (self._width - filled)
        line = f"{job.stage:<13} [{bar}] {frac * 100:5.1f}%  loss {job.loss:.4f}  eta {job.eta_s:4.0f}s"
        if self._tty:
            self._stream.write("\r" + line + " ")
            if job.done:
                self._stream.write("\n")
        else:
            key = (job.stage, int(frac * 10), job.done)
            if key == self._last:
                return
            self._last = key
            self._stream.write(line + "\n")
        self._stream.flush()


class TqdmProgress:
    """The same display through tqdm (one bar per stage), for notebooks and terminals."""

    def __init__(self) -> None:
        import tqdm  # noqa: F401  (checked by default_progress)
        self._tqdm = tqdm.tqdm
        self._bar = None
        self._stage = ""

    def __call__(self, job: TrainingJob) -> None:
        if job.stage != self._stage:
            self.close()
            self._stage = job.stage
            self._bar = self._tqdm(total=100, desc=job.stage, unit="%", leave=False)
        if self._bar is not None:
            self._bar.n = round(job.fraction * 100, 1)
            self._bar.set_postfix(loss=f"{job.loss:.4f}")
            self._bar.refresh()
        if job.done:
            self.close()

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()
            self._bar = None


def default_progress() -> Callable[[TrainingJob], None]:
    """tqdm's bar when tqdm is importable, else the plain-text bar on stderr."""
    try:
        return TqdmProgress()
    except ImportError:
        return TextProgress()


def resolve(progress: Progress) -> Optional[Callable[[TrainingJob], None]]:
    """The callable for a ``progress`` argument: None for False, the default display for True."""
    if progress is True:
        return default_progress()
    if progress is False or progress is None:
        return None
    return progress
