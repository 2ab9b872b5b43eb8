"""Runs an async source on its own thread so a node's loop can read it plainly."""

from __future__ import annotations

import asyncio
import queue
import threading

from ..core import PhoneSample
from .base import ImuSource


class SourceThread:
    """A source's batches through a bounded queue (the oldest dropped when full).

    Use as a context manager: entering starts the source's event loop on a
    daemon thread, leaving cancels it.
    """

    def __init__(self, source: ImuSource, queue_size: int = 1000) -> None:
        self.source = source
        self.dropped = 0
        self._queue: queue.Queue[list[PhoneSample]] = queue.Queue(queue_size)
        self._loop = asyncio.new_event_loop()
        self._task: asyncio.Task | None = None
        self._started = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def __enter__(self) -> SourceThread:
        self._thread.start()
        self._started.wait()
        return self

    def __exit__(self, *exc_info) -> None:
        task = self._task
        if task is not None:
            self._loop.call_soon_threadsafe(task.cancel)
        self._thread.join(5)

    def get(self, timeout_s: float) -> list[PhoneSample] | None:
        """The next batch, or ``None`` if none came within ``timeout_s``."""
        try:
            return self._queue.get(timeout=timeout_s)
        except queue.Empty:
            return None

    def _run(self) -> None:
        asyncio.set_event_loop(self._loop)
        self._task = self._loop.create_task(self._pump())
        self._started.set()
        try:
            self._loop.run_until_complete(self._task)
        except asyncio.CancelledError:
            pass
        finally:
            self._loop.close()

    async def _pump(self) -> None:
        async for batch in self.source.batches():
            while True:
                try:
                    self._queue.put_nowait(batch)
                    break
                except queue.Full:
                    self._queue.get_nowait()
                    self.dropped += 1
