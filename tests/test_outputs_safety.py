"""Outputs are atomic and exclusive; OS errors, signals and hostile logs give one line, exit 2.

Full and read-only disks use a small tmpfs when ``mount`` works (root in a container), else a
writer that raises ENOSPC / an ``os.open`` that raises EROFS.
"""
from __future__ import annotations

import errno
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import zstandard

from usv_mj import cli, recording
from usv_mj.recording import mcap_writer

from kinds import GOOD

ROOT = Path(__file__).resolve().parent.parent
ENV = {**os.environ, "PYTHONPATH": str(ROOT)}


def _scenario(tmp_path, text=GOOD, name="s.toml"):
    path = tmp_path / name
    path.write_text(text)
    return path


def _run(*argv):
    return cli.main(["run", *map(str, argv), "--quiet"])


def _one_line(capsys) -> str:
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1, lines
    return lines[0]


@pytest.fixture
def tmpfs(tmp_path):
    """A 300 KiB tmpfs (skipped where mount is not allowed)."""
    mnt = tmp_path / "mnt"
    mnt.mkdir()
    if subprocess.run(["mount", "-t", "tmpfs", "-o", "size=300k", "tmpfs", str(mnt)], capture_output=True).returncode:
        pytest.skip("mount -t tmpfs not allowed here")
    yield mnt
    subprocess.run(["umount", "-l", str(mnt)], check=False)


# -- exclusive --------------------------------------------------------------------------------------
def test_a_second_concurrent_run_into_the_same_folder_fails_at_once(tmp_path):
    path = _scenario(tmp_path, GOOD.replace("duration = 0.5", "duration = 600.0"))
    out = tmp_path / "o"
    first = subprocess.Popen([sys.executable, "-m", "usv_mj.cli", "run", str(path), "--out", str(out), "--quiet"],
                             cwd=ROOT, env=ENV, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and not (out / "run.mcap.partial").exists():
            time.sleep(0.1)
        second = subprocess.run([sys.executable, "-m", "usv_mj.cli", "run", str(path), "--out", str(out), "--quiet",
                                 "--force"], cwd=ROOT, env=ENV, capture_output=True, text=True, timeout=120)
        assert second.returncode == 2
        assert second.stderr.strip().splitlines() == [
            f"usv-mj: error: --out {out}: another usv-mj command is writing into this folder"]
    finally:
        first.send_signal(signal.SIGINT)
        first.communicate(timeout=60)
    assert first.returncode == 130
    assert recording.read_metadata(out / "run.mcap", recording.END_NAME) == {
        "status": "interrupted", "reason": "SIGINT",
        "last_logged_time": recording.read_metadata(out / "run.mcap", recording.END_NAME)["last_logged_time"]}


# -- symlinks ---------------------------------------------------------------------------------------
def test_a_dangling_symlink_is_refused_and_with_force_replaced_not_followed(tmp_path, capsys):
    out = tmp_path / "o"
    out.mkdir()
    target = tmp_path / "elsewhere.mcap"
    (out / "run.mcap").symlink_to(target)
    assert _run(_scenario(tmp_path), "--out", out) == 2
    assert "run.mcap already exists; pass --force" in _one_line(capsys)
    assert not target.exists()
    victim = tmp_path / "victim.json"
    victim.write_text("keep me")
    (out / "metrics.json").symlink_to(victim)
    assert _run(_scenario(tmp_path), "--out", out, "--force") == 0
    assert not target.exists() and victim.read_text() == "keep me"
    assert not (out / "run.mcap").is_symlink() and not (out / "metrics.json").is_symlink()
    assert recording.read_metadata(out / "run.mcap", recording.END_NAME)["status"] == "completed"


def test_a_symlinked_partial_file_is_never_written_through(tmp_path):
    target = tmp_path / "target"
    (tmp_path / "x.mcap.partial").symlink_to(target)
    with pytest.raises(FileExistsError):
        recording.Recorder(tmp_path / "x.mcap", vessels=["a"], partial=True)
    assert not target.exists()


# -- OS errors --------------------------------------------------------------------------------------
def test_out_below_a_file_is_one_line(tmp_path, capsys):
    (tmp_path / "afile").write_text("")
    assert _run(_scenario(tmp_path), "--out", tmp_path / "afile" / "sub") == 2
    assert "Not a directory" in _one_line(capsys)


def test_a_full_disk_is_one_line_and_leaves_no_torn_output(tmpfs, tmp_path, capsys):
    path = _scenario(tmp_path, GOOD.replace("duration = 0.5", "duration = 30.0"))
    assert _run(path, "--out", tmpfs / "o") == 2
    line = _one_line(capsys)
    assert "No space left on device" in line, line
    assert not (tmpfs / "o" / "metrics.json").exists() and not (tmpfs / "o" / "run.mcap").exists()
    for leftover in (tmpfs / "o").iterdir():  # only the lock and the kept partial log
        assert leftover.name in (".usv-mj.lock", "run.mcap.partial"), leftover
    os.unlink(tmpfs / "o" / "run.mcap.partial")
    assert _run(_scenario(tmp_path), "--out", tmpfs / "o") == 0  # the retry is not blocked


@pytest.mark.filterwarnings("error::pytest.PytestUnraisableExceptionWarning")
def test_a_writer_raising_enospc_is_one_line(tmp_path, capsys, monkeypatch):
    def full(self, data):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), "run.mcap.partial")
    monkeypatch.setattr(mcap_writer.WriteThrough, "write", full)
    assert _run(_scenario(tmp_path), "--out", tmp_path / "o") == 2
    assert _one_line(capsys) == "usv-mj: error: run.mcap.partial: No space left on device"
    assert sorted(p.name for p in (tmp_path / "o").iterdir()) == [".usv-mj.lock"]  # nothing torn left
    import gc
    gc.collect()  # no recorder finalizer left to fail again later


def test_a_read_only_filesystem_is_one_line_for_run_plot_and_recover(tmpfs, tmp_path, capsys):
    assert _run(_scenario(tmp_path), "--out", tmp_path / "o") == 0
    log = tmp_path / "o" / "run.mcap"
    subprocess.run(["mount", "-o", "remount,ro", str(tmpfs)], check=True)
    assert _run(_scenario(tmp_path), "--out", tmpfs / "o") == 2
    assert "Read-only file system" in _one_line(capsys)
    assert cli.main(["recover", str(log), "--out", str(tmpfs / "r.mcap")]) == 2
    assert "Read-only file system" in _one_line(capsys)
    assert cli.main(["plot", str(log), "--out", str(tmpfs)]) == 2
    assert "Read-only file system" in _one_line(capsys)


def test_recover_on_a_full_disk_leaves_nothing_that_blocks_the_retry(tmpfs, tmp_path, capsys):
    path = _scenario(tmp_path, GOOD.replace("duration = 0.5", "duration = 20.0"))
    assert _run(path, "--out", tmp_path / "o") == 0
    assert (tmp_path / "o" / "run.mcap").stat().st_size > 300 * 1024
    assert cli.main(["recover", str(tmp_path / "o" / "run.mcap"), "--out", str(tmpfs / "r.mcap")]) == 2
    assert "No space left on device" in _one_line(capsys)
    assert list(tmpfs.iterdir()) == []


# -- overwriting --------------------------------------------------------------------------------------
def test_plot_and_run_figures_refuse_to_overwrite_without_force(tmp_path, capsys):
    assert _run(_scenario(tmp_path), "--out", tmp_path / "o", "--figures") == 0
    capsys.readouterr()
    figures = sorted(p.name for p in (tmp_path / "o").glob("*.png"))
    assert figures
    log = tmp_path / "o" / "run.mcap"
    assert cli.main(["plot", str(log), "--out", str(tmp_path / "o")]) == 2
    assert "already exists; pass --force" in _one_line(capsys)
    assert cli.main(["plot", str(log), "--out", str(tmp_path / "o"), "--force"]) == 0
    (tmp_path / "o2").mkdir()
    for name in figures:
        (tmp_path / "o2" / name).write_text("mine")
    assert _run(_scenario(tmp_path), "--out", tmp_path / "o2", "--figures") == 2
    assert "already exists; pass --force" in capsys.readouterr().err
    assert all((tmp_path / "o2" / name).read_text() == "mine" for name in figures)
    assert [p.name for p in (tmp_path / "o2").iterdir() if p.name.startswith(".figures")] == []


# -- signals ------------------------------------------------------------------------------------------
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_a_second_signal_cannot_cut_the_footer(tmp_path, sig):
    path = _scenario(tmp_path, GOOD.replace("duration = 0.5", "duration = 600.0"))
    out = tmp_path / "o"
    proc = subprocess.Popen([sys.executable, "-m", "usv_mj.cli", "run", str(path), "--out", str(out), "--quiet"],
                            cwd=ROOT, env=ENV, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and not (out / "run.mcap.partial").exists():
        time.sleep(0.1)
    time.sleep(1.0)
    for _ in range(5):  # one, then four more within ~4 ms
        proc.send_signal(sig)
        time.sleep(0.001)
    _, err = proc.communicate(timeout=60)
    name = signal.Signals(sig).name
    assert proc.returncode == (130 if sig == signal.SIGINT else 143)
    assert err.decode().strip().splitlines() == [
        f"usv-mj: interrupted by {name}; the log so far is kept: {out / 'run.mcap'} (status interrupted)"]
    log = out / "run.mcap"
    assert log.read_bytes()[-8:] == b"\x89MCAP0\r\n"
    assert "status:    complete" in recording.info(log)
    assert recording.read_metadata(log, recording.END_NAME)["reason"] == name


def test_sigint_before_the_log_exists_says_nothing_was_written(tmp_path, monkeypatch, capsys):
    from usv_mj import run
    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt
    monkeypatch.setattr(run, "simulate", interrupted)
    assert _run(_scenario(tmp_path), "--out", tmp_path / "o") == 130
    assert _one_line(capsys) == "usv-mj: interrupted by SIGINT before the log was started; nothing was written"


# -- hostile logs ---------------------------------------------------------------------------------------
def _log(tmp_path) -> Path:
    assert _run(_scenario(tmp_path), "--out", tmp_path / "o") == 0
    return tmp_path / "o" / "run.mcap"


def _bomb(path: Path, declared: int | None = None) -> None:
    """A valid MCAP whose one chunk (49 KiB of zstd) decompresses to 3 GB of zeros."""
    from mcap.records import Chunk, Footer, Header
    from mcap.data_stream import RecordBuilder
    zeros = zstandard.ZstdCompressor(level=19).compressobj()
    compressed = b"".join(zeros.compress(b"\0" * (1 << 24)) for _ in range(180)) + zeros.flush()
    rb = RecordBuilder()
    Header("", "bomb").write(rb)
    Chunk(compression="zstd", data=compressed, message_start_time=0, message_end_time=0,
          uncompressed_crc=0, uncompressed_size=declared or 180 << 24).write(rb)
    Footer(0, 0, 0).write(rb)
    path.write_bytes(b"\x89MCAP0\r\n" + rb.end() + b"\x89MCAP0\r\n")


@pytest.mark.parametrize("declared", [None, 1000])
def test_a_zstd_bomb_is_refused_without_decompressing_it(tmp_path, capsys, declared):
    import resource
    bomb = tmp_path / "bomb.mcap"
    _bomb(bomb, declared)
    assert bomb.stat().st_size < 200_000
    before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    assert cli.main(["info", str(bomb)]) == 2
    assert "not a usable usv-mj log" in _one_line(capsys)
    grown_kib = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - before
    assert grown_kib < 200 * 1024  # the cap is 64 MiB; the bomb would take 3 GiB


def _rewritten(src: Path, out: Path, *, state: bytes | None = None, attachment: bytes | None = None) -> Path:
    """``src``'s messages and metadata copied into ``out``, plus one extra /usv0/state message
    ``state``; its attachments kept, or replaced by one ``s.toml`` holding ``attachment``."""
    from mcap.writer import Writer
    scan = recording.reader.Scan()
    with open(out, "wb") as f:
        w = Writer(f)
        w.start()
        ids = {}
        for m in recording.reader.messages(src, scan):
            ch = scan.channels[m.channel_id]
            if ch.id not in ids:
                sc = scan.schemas.get(ch.schema_id)
                sid = w.register_schema(sc.name, sc.encoding, sc.data) if sc else 0
                ids[ch.id] = w.register_channel(ch.topic, ch.message_encoding, sid)
            w.add_message(ids[ch.id], m.log_time, m.data, m.publish_time)
        if state is not None:
            channel = next(i for c, i in ids.items() if scan.channels[c].topic == "/usv0/state")
            w.add_message(channel, 10**9, state, 10**9)
        if attachment is None:
            for a in scan.attachments:
                w.add_attachment(a.create_time, a.log_time, a.name, a.media_type, a.data)
        for md in scan.metadata:
            w.add_metadata(md.name, dict(md.metadata))
        if attachment is not None:
            w.add_attachment(0, 0, "s.toml", "application/toml", attachment)
        w.finish()
    return out


def _with_state_message(tmp_path, data: bytes) -> Path:
    """A log with one extra /usv0/state message ``data``."""
    return _rewritten(_log(tmp_path), tmp_path / "hostile.mcap", state=data)


@pytest.mark.parametrize("data, expected", [
    (b"[" * 100_000 + b"]" * 100_000, "nested too deeply"),
    (b'{"t": NaN, "eta": [0, 0, 0]}', "no finite time"),
    (b'{"t": 1.0, "eta": [[[0]], 0, 0]}', "eta"),
])
def test_hostile_state_messages_are_one_line(tmp_path, capsys, data, expected):
    log = _with_state_message(tmp_path, data)
    capsys.readouterr()
    assert cli.main(["replay", str(log), "--video", str(tmp_path / "v.mp4")]) == 2
    line = _one_line(capsys)
    assert expected in line, line
    assert not (tmp_path / "v.mp4").exists()


def _with_attachment(tmp_path, data: bytes) -> Path:
    """A complete log whose scenario attachment is ``data``."""
    out = tmp_path / "att.mcap"
    recording.recover(_log(tmp_path), out)
    text = recording.read_attachment(out, "s.toml")
    assert text is not None and out.read_bytes().count(text) == 1
    return _rewritten(out, tmp_path / "att2.mcap", attachment=data)


_FLEET = "".join(f'[[vessels]]\nname = "v{i}"\neta0 = [{i}.0, 0.0, 0.0]\n'
                 'controller = { kind = "open_loop", tau = [0.0, 0.0, 0.0] }\n' for i in range(3000))


@pytest.mark.parametrize("data, expected", [
    (b"[simulation\n", "cannot be rebuilt"),
    (b"\xff\xfe not utf-8", "cannot be rebuilt"),
    (GOOD.replace("usv0", "other").encode(), "are not the attachment's vessels"),
    (GOOD.replace("0.001", "-1.0").encode(), "simulation.timestep"),
    (_FLEET.encode(), "vessels"),
])
def test_hostile_attachments_are_one_line(tmp_path, capsys, data, expected):
    log = _with_attachment(tmp_path, data)
    capsys.readouterr()
    assert cli.main(["replay", str(log), "--video", str(tmp_path / "v.mp4")]) == 2
    line = _one_line(capsys)
    assert expected in line, line


# -- names -------------------------------------------------------------------------------------------
def test_vessels_named_boat_and_boat_2_each_get_their_own_thrusters(tmp_path, capsys):
    text = """
[simulation]
duration = 0.2
timestep = 0.001
log_rate = 100.0
"""
    for name, x in (("boat", 0.0), ("boat_2", 5.0)):
        text += f"""
[[vessels]]
name = "{name}"
eta0 = [{x}, 0.0, 0.0]
controller = {{ kind = "open_loop", tau = [1.0, 0.0, 0.0] }}
actuators = {{ kind = "thrusters" }}
"""
    assert _run(_scenario(tmp_path, text), "--out", tmp_path / "o") == 0, capsys.readouterr().err
    log = recording.read(tmp_path / "o" / "run.mcap")
    assert log["boat"]["ctrl"].shape == log["boat_2"]["ctrl"].shape


# -- sweeps -------------------------------------------------------------------------------------------
def test_a_billion_runs_are_refused_by_the_cap(tmp_path, capsys):
    sweep = tmp_path / "sw.toml"
    sweep.write_text('scenario = "open_loop_turn"\n[sweep]\nruns = 1000000000\n')
    assert cli.main(["sweep", str(sweep), "--out", str(tmp_path / "o")]) == 2
    assert "sweep.runs = 1000000000: expected an integer >= 1 and <= 100000" in _one_line(capsys)


def test_a_sweep_into_a_locked_folder_fails_at_once(tmp_path, capsys):
    from usv_mj.recording.files import lock_folder
    sweep = tmp_path / "sw.toml"
    sweep.write_text('scenario = "open_loop_turn"\n[sweep]\nruns = 2\nsimulation = { duration = 0.1 }\n')
    (tmp_path / "o").mkdir()
    held = lock_folder(tmp_path / "o")  # as another usv-mj process would hold it
    try:
        assert cli.main(["sweep", str(sweep), "--out", str(tmp_path / "o")]) == 2
    finally:
        os.close(held)
    assert _one_line(capsys) == f"usv-mj: error: {tmp_path / 'o'}: another usv-mj command is writing into this folder"
    assert not (tmp_path / "o" / "results.csv").exists()
