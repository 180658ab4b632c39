"""A watchdog for a local Ray instance: if the driver dies (even by SIGKILL), Ray's processes die too.

``ray.init`` starts the GCS, raylet, dashboard and runtime-env agents and workers as separate
processes; ``ray.shutdown`` stops them, but a driver killed with SIGKILL never calls it, and they
stay alive. :func:`watch` starts a small process in its own session holding the read end of a
pipe whose write end only the driver has: when the driver exits for any reason the pipe closes,
and the watchdog kills the given processes and all their descendants.
"""
from __future__ import annotations

import os
import subprocess
import sys

_WATCHDOG = r"""
import os, select, signal, sys, time
roots = [int(p) for p in sys.stdin.readline().split()]
def table():
    # pid -> (ppid, start time): the start time tells a reused pid from the process we saw
    out = {}
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                with open(f"/proc/{entry}/stat") as f:
                    fields = f.read().rsplit(")", 1)[1].split()
                out[int(entry)] = (int(fields[1]), fields[19])
            except (OSError, IndexError, ValueError):
                pass
    return out
known = {}
def refresh():
    # Ray's processes may exit on their own when the driver dies, orphaning their children
    # before we look: so the tree is noted every second while the driver lives, and kept.
    procs = table()
    children = {}
    for pid, (ppid, _) in procs.items():
        children.setdefault(ppid, []).append(pid)
    todo = [p for p in roots + list(known) if p in procs]
    while todo:
        pid = todo.pop()
        if pid not in known:
            known[pid] = procs[pid][1]
            todo += children.get(pid, [])
    return procs
refresh()
while True:
    ready, _, _ = select.select([sys.stdin], [], [], 1.0)
    if ready and not os.read(sys.stdin.fileno(), 65536):
        break  # EOF: the driver is gone (or done)
    refresh()
for sig in (signal.SIGTERM, signal.SIGKILL):
    procs = refresh() if sig == signal.SIGTERM else table()
    for pid, start in known.items():
        if procs.get(pid, (None, None))[1] == start:
            try:
                os.kill(pid, sig)
            except OSError:
                pass
    time.sleep(0.5)
"""


def node_pids() -> list[int]:
    """PIDs of the processes of the Ray node this driver started (none if it joined a cluster)."""
    from ray._private import worker
    node = getattr(worker, "_global_node", None)
    if node is None:
        return []
    return [info.process.pid for infos in node.all_processes.values() for info in infos
            if getattr(info, "process", None) is not None]


def watch(pids: list[int]):
    """Start the watchdog for ``pids``; returns its Popen (close its stdin to release it)."""
    if not pids or not os.path.isdir("/proc"):
        return None
    proc = subprocess.Popen([sys.executable, "-c", _WATCHDOG], stdin=subprocess.PIPE, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL, start_new_session=True, close_fds=True)
    proc.stdin.write((" ".join(map(str, pids)) + "\n").encode())
    proc.stdin.flush()
    return proc


def release(proc) -> None:
    """After a clean ``ray.shutdown``: the watchdog sweeps up any straggler and exits."""
    if proc is not None:
        proc.stdin.close()
        proc.wait(timeout=30)
