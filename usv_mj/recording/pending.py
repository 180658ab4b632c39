"""The recorder's instants between ``write_state`` and the file: a block being filled, and (with
``background=True``) a writer thread that encodes and writes full blocks off the caller's thread.

The thread spends most of a block in code that releases the GIL (the compiled encoder,
``usv_mj.recording.bulk.encode_block``; zstd; the file write). It and the caller never touch the
MCAP writer at the same time: before the recorder writes anything itself (scene, event, flush,
the footer) it waits until the thread has written every block handed over (:meth:`Pending.settle`).
At most ``DEPTH`` full blocks wait for the thread; a caller that outruns it waits for a free one,
so a SIGKILL loses at most those, the block being filled and the open chunk (each block is also
handed over every ``FLUSH_INTERVAL_S`` of wall time, see ``usv_mj.recording.recorder``).
An error on the thread (e.g. a full disk) is raised in the caller at its next hand-over.
"""
from __future__ import annotations

import queue
import signal
import threading

DEPTH = 2  # full blocks that may wait for the writer thread


class Pending:
    """The blocks of one recorder; ``make_block()`` builds an empty
    :class:`usv_mj.recording.blocks.StateBlocks`."""

    def __init__(self, writer, make_block, *, background: bool):
        self.writer = writer
        self.block = make_block()
        self._thread = None
        if background:
            self._free: queue.Queue = queue.Queue()
            for _ in range(DEPTH):
                self._free.put(make_block())
            self._todo: queue.Queue = queue.Queue()
            self._error: BaseException | None = None
            self._failed = False
            self._thread = threading.Thread(target=self._run, name="usv-mj recorder", daemon=True)
            self._thread.start()

    def add(self, t: float, ns: int, state) -> None:
        """One instant into the block; a full block is handed over."""
        if self.block.add(t, ns, state):
            self.hand_over(flush=False)

    def add_block(self, t, ns, fields) -> None:
        """Many instants (``t``, ``ns`` (m,), ``fields`` (m, n, k)) into the blocks, as :meth:`add` each."""
        start = 0
        while start < len(t):
            start, full = self.block.add_block(t, ns, fields, start)
            if full:
                self.hand_over(flush=False)

    def later(self, channel: int, ns: int, make) -> None:
        """A message whose payload ``make()`` is computed with the block (on the thread, if any),
        after its instants so far. (Handing the block over at once measured costlier in process CPU
        time: more blocks, more thread wake-ups.)"""
        self.block.later(channel, ns, make)

    def hand_over(self, *, flush: bool) -> None:
        """Encode and write the block (on the thread, if any); ``flush``: then cut the chunk."""
        if self._thread is None:
            if len(self.block):
                self.writer.add_encoded(*self.block.encode())
            if flush:
                self.writer.flush()
            return
        self._raise()
        self._todo.put((self.block, flush))
        self.block = self._free.get()

    def settle(self) -> None:
        """Everything added so far is in the writer's chunk; the thread is idle."""
        if self._thread is None:
            self.hand_over(flush=False)
            return
        if len(self.block):
            self.hand_over(flush=False)
        self._todo.join()
        self._raise()

    def close(self) -> None:
        """Settle and stop the thread (the recorder's finalizer, before the footer)."""
        try:
            self.settle()
        finally:
            if self._thread is not None and self._thread.is_alive():
                self._todo.put(None)
                self._thread.join()

    def _raise(self) -> None:
        if self._error is not None:
            error, self._error = self._error, None
            raise error

    def _run(self) -> None:
        # SIGINT/SIGTERM go to the caller's thread only: the recorder holds them off there while it
        # writes the footer, which a signal taken by this thread would otherwise interrupt.
        signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT, signal.SIGTERM})
        while True:
            item = self._todo.get()
            if item is None:
                self._todo.task_done()
                return
            block, flush = item
            try:
                if not self._failed:  # after an error the file is lost: drop what comes
                    if len(block):
                        self.writer.add_encoded(*block.encode())
                    if flush:
                        self.writer.flush()
            except BaseException as exc:  # raised in the caller (_raise)
                self._error, self._failed = exc, True
            finally:
                block.clear()
                self._free.put(block)
                self._todo.task_done()
