"""The viewer's walk, made a few frames ahead on a background thread, off the render thread's critical path.

`Walker.next_frame()` is cheap on average but not every frame: footskate cleanup solves 8 frames at a time and a
steering controller re-plans at the nodes where it has a choice (a few ms). On the render thread that cost lands in
the frame that needs the pose. Here a worker thread keeps up to `depth` frames ready and the render thread takes
them in order; it runs while the render thread waits for the rasteriser or the swap (both release the GIL).

Everything else that touches the walker or its controller (graph swaps, options, new steering targets) runs under
`lock`, which the worker holds while it makes a frame, so that no frame is made half under old and half under new
settings; such changes take effect `depth` frames later than they would in step (the recorder and tests walk in
step: no WalkAhead). An exception in the worker is raised in the next `next_frame()`.
"""

from __future__ import annotations

import threading
from collections import deque


class WalkAhead:
    """Up to `depth` frames of `walker` made ahead on a daemon thread; `next_frame()` hands them out in order."""

    def __init__(self, walker, depth: int = 2):
        self.walker = walker
        self.depth = max(int(depth), 1)
        self.lock = threading.Lock()           # the walker and its controller
        self._cond = threading.Condition()     # the queue
        self._ready: deque = deque()
        self._error: BaseException | None = None
        self._closed = False
        self._thread = threading.Thread(target=self._run, name="walk-ahead", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while True:
            with self._cond:
                while len(self._ready) >= self.depth and not self._closed:
                    self._cond.wait()
                if self._closed:
                    return
            try:
                with self.lock:
                    frame = self.walker.next_frame()
            except BaseException as exc:  # noqa: BLE001 (handed to the render thread, which raises it)
                with self._cond:
                    self._error = exc
                    self._cond.notify_all()
                return
            with self._cond:
                self._ready.append(frame)
                self._cond.notify_all()

    def next_frame(self):
        """The walk's next frame (waits for the worker if none is ready)."""
        with self._cond:
            while not self._ready and self._error is None:
                self._cond.wait()
            if not self._ready:
                raise self._error
            frame = self._ready.popleft()
            self._cond.notify_all()
            return frame

    def close(self) -> None:
        with self._cond:
            self._closed = True
            self._cond.notify_all()
        self._thread.join(timeout=5.0)
