"""The recorder's instants between ``write_state`` and the file: a block being filled, and (with
``background=True``) the process's writer thread, which encodes and writes full blocks off the
caller's thread.

The thread spends most of a block in code that releases the GIL (the compiled encoder,
``usv_mj.recording.bulk.encode_block``; zstd; the file write). It and the caller never touch the
MCAP writer at the same time: before the recorder writes anything itself (scene, event, flush,
the footer) it waits until the thread has written every block handed over (:meth:`Pending.settle`);
a block still in the caller's hands when the thread is idle is then written by the caller itself
(no thread wake-up to wait for). At most ``DEPTH`` full blocks wait for the thread; a caller that
outruns it waits for a free one, so a SIGKILL loses at most those, the block being filled and the
open chunk (each block is also handed over every ``FLUSH_INTERVAL_S`` of wall time, see
``usv_mj.recording.recorder``, and whenever the caller offers it to an idle thread, :meth:`Pending.offer`).
An error on the thread (e.g. a full disk) is raised in the caller at its next hand-over.

One writer thread serves every recorder of a process (started with the first, in order of
hand-over; a forked child starts its own): starting a thread per run cost ~0.6 ms of the
caller's time (cProfile of repeated logged runs, 2026-12-24). A recorder finalized on that thread
(by the garbage collector there) is finished behind its own blocks (:func:`off_writer_thread`).
"""
from __future__ import annotations

import functools
import os
import queue
import signal
import threading

DEPTH = 2  # full blocks that may wait for the writer thread
OFFER_FRACTION = 16  # Pending.offer hands a block over from capacity // OFFER_FRACTION instants on


class _Thread:
    """The process's writer thread: runs each job (a callable that raises nothing), in order."""

    jobs: queue.SimpleQueue | None = None
    thread: threading.Thread | None = None
    lock = threading.Lock()

    @classmethod
    def submit(cls, job) -> None:
        if cls.jobs is None:
            with cls.lock:
                if cls.jobs is None:
                    jobs: queue.SimpleQueue = queue.SimpleQueue()
                    cls.thread = threading.Thread(target=cls._run, args=(jobs,), name="usv-mj recorder", daemon=True)
                    cls.thread.start()
                    cls.jobs = jobs
        cls.jobs.put(job)

    @staticmethod
    def _run(jobs) -> None:
        # SIGINT/SIGTERM go to the caller's thread only: the recorder holds them off there while it
        # writes the footer, which a signal taken by this thread would otherwise interrupt.
        signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT, signal.SIGTERM})
        while True:
            job = jobs.get()
            job()
            del job

    @classmethod
    def forget(cls) -> None:  # in a forked child: the parent's thread is not there
        cls.jobs, cls.thread, cls.lock = None, None, threading.Lock()


os.register_at_fork(after_in_child=_Thread.forget)


def off_writer_thread(fn, *args) -> None:
    """``fn(*args)`` (a recorder's finalizer), or, called on the writer thread itself (the garbage
    collector finalizing a recorder there), queued behind the blocks already handed to it, which
    it would otherwise wait for forever; an error there leaves the file unfinished (recoverable)."""
    if threading.current_thread() is not _Thread.thread:
        fn(*args)
        return

    def job():
        try:
            fn(*args)
        except BaseException:  # noqa: BLE001 (no caller to raise it in)
            pass
    _Thread.submit(job)


class Pending:
    """The blocks of one recorder; ``make_block()`` builds an empty
    :class:`usv_mj.recording.blocks.StateBlocks` (whose ``spare()`` builds another like it)."""

    def __init__(self, writer, make_block, *, background: bool):
        self.writer = writer
        self.block = make_block()
        self._background = background
        if background:
            self._free: queue.SimpleQueue = queue.SimpleQueue()
            for _ in range(DEPTH):
                self._free.put(self.block.spare())
            self._busy = 0  # blocks handed over and not yet written
            # a block is offered from 1/16 full on: each block costs ~0.15 ms of encoder set-up, a block
            # left for close costs its whole encoding there (serialized, with its sea surfaces)
            self._offered = max(1, self.block.capacity // OFFER_FRACTION)
            self._idle = threading.Condition(threading.Lock())
            self._error: BaseException | None = None
            self._failed = False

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

    def offer(self) -> None:
        """Hand the block over now if the thread is idle (nothing handed over still unwritten) and the
        block holds at least ``capacity // OFFER_FRACTION`` instants: it encodes while the caller
        computes (a compiled call releases the GIL) instead of at the next full block or at
        ``close``, where the caller would wait for it; a busy thread is left alone (the block
        grows: fewer, larger hand-overs)."""
        if self._background and len(self.block) >= self._offered and not self._busy:
            self.hand_over(flush=False)

    def later(self, channel: int, ns: int, make) -> None:
        """A message whose payload ``make()`` is computed with the block (on the thread, if any),
        after its instants so far. (Handing the block over at once measured costlier in process CPU
        time: more blocks, more thread wake-ups.)"""
        self.block.later(channel, ns, make)

    def hand_over(self, *, flush: bool) -> None:
        """Encode and write the block (on the thread, if any); ``flush``: then cut the chunk."""
        if not self._background:
            if len(self.block):
                self.writer.add_encoded(*self.block.encode())
            if flush:
                self.writer.flush()
            return
        self._raise()
        with self._idle:
            self._busy += 1
        _Thread.submit(functools.partial(self._written, self.block, flush))
        self.block = self._free.get()

    def settle(self) -> None:
        """Everything added so far is in the writer's chunk; the thread has nothing of it left."""
        if not self._background:
            self.hand_over(flush=False)
            return
        with self._idle:
            while self._busy:
                self._idle.wait()
        self._raise()
        if len(self.block):  # the thread is idle: the caller writes the block itself
            self._write(self.block, False)
            self._raise()

    def close(self) -> None:
        """Settle (the recorder's finalizer, before the footer)."""
        self.settle()

    def _raise(self) -> None:
        if self._error is not None:
            error, self._error = self._error, None
            raise error

    def _write(self, block, flush: bool) -> None:
        """Encode and write ``block`` (then cut the chunk if ``flush``) and empty it; an error is
        kept for the caller (:meth:`_raise`) and the blocks after it are dropped (the file is lost)."""
        try:
            if not self._failed:
                if len(block):
                    self.writer.add_encoded(*block.encode())
                if flush:
                    self.writer.flush()
        except BaseException as exc:  # raised in the caller (_raise)
            self._error, self._failed = exc, True
        finally:
            block.clear()

    def _written(self, block, flush: bool) -> None:
        """The writer thread's job: :meth:`_write`, then ``block`` is free again."""
        try:
            self._write(block, flush)
        finally:
            self._free.put(block)
            with self._idle:
                self._busy -= 1
                self._idle.notify_all()
