"""A SIGKILLed sweep driver leaves none of its local Ray's processes behind (the watchdog)."""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
_DRIVER = textwrap.dedent("""
    import os, time
    from usv_mj.sweep import ray_watchdog
    from usv_mj.sweep.execute import local_ray
    with local_ray(1) as ray:
        print(" ".join(map(str, ray_watchdog.node_pids())), flush=True)
        time.sleep(600)
""")


def _tree(pids):
    table = {}
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                parent = int(Path(f"/proc/{entry}/stat").read_text().rsplit(")", 1)[1].split()[1])
            except (OSError, IndexError, ValueError):
                continue
            table.setdefault(parent, []).append(int(entry))
    todo, seen = list(pids), []
    while todo:
        pid = todo.pop()
        seen.append(pid)
        todo += table.get(pid, [])
    return seen


def _cmdline(pid) -> str:
    try:
        return Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode()[:120]
    except OSError:
        return "?"


def _alive(pid) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


@pytest.mark.ray
def test_a_sigkilled_driver_leaves_no_ray_process(tmp_path):
    pytest.importorskip("ray", reason="the optional Ray extra is not installed")
    if not os.path.isdir("/proc"):
        pytest.skip("needs /proc")
    driver = subprocess.Popen([sys.executable, "-c", _DRIVER], cwd=tmp_path, stdout=subprocess.PIPE, text=True,
                              env={**os.environ, "PYTHONPATH": str(ROOT)})
    try:
        pids = [int(p) for p in driver.stdout.readline().split()]
        assert pids, "no Ray node processes reported"
        time.sleep(2.0)  # let the raylet start its agents
        tree = [p for p in _tree(pids) if _alive(p)]
        assert len(tree) > len(pids) - 1
    finally:
        driver.send_signal(signal.SIGKILL)
        driver.wait()
    deadline = time.monotonic() + 30
    while time.monotonic() < deadline and any(_alive(p) for p in tree):
        time.sleep(0.2)
    survivors = {p: _cmdline(p) for p in tree if _alive(p)}
    assert survivors == {}
