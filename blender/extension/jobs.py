"""obbcage runs on a worker thread, so that Blender's UI stays live: the thread sees only
numpy arrays, never bpy, and the operator's modal timer reads its progress and result."""

from __future__ import annotations

import threading
from typing import Any, Callable, Optional


class Job:
    """One call of an obbcage function on a thread of its own, with the module's progress and
    cancel hooks. `stage` and `fraction` follow the run; once `done`, `result` or `error`
    holds its outcome (`obbcage.Cancelled` after `cancel()`)."""

    def __init__(self, function: Callable[..., Any], *args: Any, **kwargs: Any) -> None:
        self.stage = "starting"
        self.fraction = 0.0
        self.result: Any = None
        self.error: Optional[BaseException] = None
        self._cancel = threading.Event()
        self._thread = threading.Thread(
            target=self._run, args=(function, args, kwargs), daemon=True)
        self._thread.start()

    def _progress(self, stage: str, fraction: float) -> None:
        self.stage, self.fraction = stage, fraction

    def _run(self, function: Callable[..., Any], args: tuple[Any, ...],
             kwargs: dict[str, Any]) -> None:
        try:
            self.result = function(*args, progress=self._progress, cancel=self._cancel,
                                   **kwargs)
        except BaseException as error:  # handed to the main thread, reported there
            self.error = error

    @property
    def done(self) -> bool:
        return not self._thread.is_alive()

    def cancel(self) -> None:
        self._cancel.set()

    def wait(self, timeout: Optional[float] = None) -> bool:
        """Waits for the end (at most `timeout` seconds); true once done."""
        self._thread.join(timeout)
        return self.done
