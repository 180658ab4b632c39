"""``usv-mj run --live`` and ``usv-mj live``: a WebSocket client subscribes to the Foxglove server
and decodes the run's messages while it simulates.

No race by design: ``--port 0`` (the bound port is read from the printed URL) and
``--wait-for-client``: the URL is printed once the run's first instant is done (every channel of
it exists, so the client is told of them all when it connects), the run is held there until the
client has subscribed, what was held is then sent, and the server stays up after the run until
the client leaves. So the client gets every message of the run, whatever the machine's load.

The earlier version of this test (a 30 s ``--realtime`` run the client joined at its own pace)
lost its server twice in full runs: nothing tied the end of the run to the client, so a client
starved of CPU for the run's length (or a run that burst through after a JIT compile) found the
server gone. And a subscription sent right after a channel was advertised to a connected client
can be refused by the SDK 0.30 server ("attempted to subscribe to unknown channel"): seen while
writing this test, it left the client waiting forever.
"""
import json
import os
import struct
import subprocess
import sys
from pathlib import Path

import pytest
from foxglove_schemas_protobuf.FrameTransforms_pb2 import FrameTransforms
from mcap.reader import make_reader

pytest.importorskip("foxglove")
websockets_sync = pytest.importorskip("websockets.sync.client")

from usv_mj import cli  # noqa: E402
from usv_mj.recording.live import SCENE_REPEAT_S, Pacer  # noqa: E402

_ROOT = Path(__file__).resolve().parents[1]
_MESSAGE_DATA = 0x01  # Foxglove WebSocket protocol: binary opcode of a message
_SUBPROTOCOLS = ["foxglove.sdk.v1", "foxglove.websocket.v1"]
_LOG_PERIOD_S = 0.02  # head_on logs at 50 Hz
_TIMEOUT_S = 120  # per receive: generous for a loaded 2-core machine; a hang fails, it does not wait forever


class Client:
    """A Foxglove WebSocket client: advertised channels, subscriptions, decoded messages."""

    def __init__(self, ws):
        self.ws, self.channels, self.subscribed = ws, {}, {}  # topic -> channel; subscription id -> topic
        self.messages: dict[str, list[tuple[int, bytes]]] = {}  # topic -> [(log time ns, payload)]

    def _handle(self, raw) -> None:
        if isinstance(raw, str):
            message = json.loads(raw)
            if message["op"] == "advertise":
                self.channels.update({c["topic"]: c for c in message["channels"]})
            return
        opcode, subscription, log_time = struct.unpack_from("<BIQ", raw)
        assert opcode == _MESSAGE_DATA
        self.messages.setdefault(self.subscribed[subscription], []).append((log_time, bytes(raw[13:])))

    def receive_until(self, done) -> None:
        while not done():
            self._handle(self.ws.recv(timeout=_TIMEOUT_S))

    def subscribe(self, topics) -> None:
        subs = []
        for topic in topics:
            sid = len(self.subscribed) + 1
            self.subscribed[sid] = topic
            subs.append({"id": sid, "channelId": self.channels[topic]["id"]})
        self.ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))


def _serve(argv):
    env = {**os.environ, "PYTHONPATH": str(_ROOT)}
    return subprocess.Popen([sys.executable, "-m", "usv_mj.cli", *argv], env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)


def _watch_whole_run(proc, name: str, vessels: list[str], duration: float, also=()) -> Client:
    """Connect, subscribe to every channel, receive until every vessel's state and pose and
    ``/tf`` (and the topics ``also``) at ``duration`` have come, and leave (the server then stops)."""
    try:
        line = proc.stdout.readline()
        assert line.startswith(f"live: serving {name} on ws://127.0.0.1:"), line + proc.stderr.read()
        url = line.split()[4]
        with websockets_sync.connect(url, subprotocols=_SUBPROTOCOLS) as ws:
            client = Client(ws)
            states = [f"/{v}/state" for v in vessels]
            client.receive_until(lambda: set(states) <= set(client.channels))
            client.subscribe(["/scene", *(t for t in client.channels if t != "/scene")])
            end = round(duration * 1e9)
            last = [*states, *(f"/{v}/pose" for v in vessels), "/tf", *also]
            client.receive_until(lambda: all(any(ns == end for ns, _ in client.messages.get(t, ()))
                                             for t in last))
    except Exception as exc:
        proc.terminate()
        raise AssertionError(f"{exc!r}; server stderr: {proc.communicate(timeout=60)[1][-2000:]}") from exc
    finally:
        if proc.poll() is None:
            try:
                proc.wait(timeout=_TIMEOUT_S)
            finally:
                if proc.poll() is None:
                    proc.kill()
    return client


def _log_messages(path: Path) -> dict[str, list[tuple[int, bytes]]]:
    out = {}
    with open(path, "rb") as f:
        for _, channel, message in make_reader(f).iter_messages(log_time_order=False):
            out.setdefault(channel.topic, []).append((message.log_time, message.data))
    return out


@pytest.mark.parametrize("name, vessels, also", [("head_on", ["usv0", "usv1"], ()),
                                                 ("station_keeping_storm", ["usv0"], ["/sea/surface"])])  # waves
def test_run_live_serves_every_logged_message_to_a_websocket_client(tmp_path, name, vessels, also):
    duration = 2.0
    proc = _serve(["run", name, "--out", str(tmp_path), "--duration", str(duration), "--quiet",
                   "--live", "--port", "0", "--wait-for-client"])
    client = _watch_whole_run(proc, name, vessels, duration, also)
    assert proc.returncode == 0, proc.stderr.read()[-2000:]
    log = _log_messages(tmp_path / "run.mcap")
    assert set(client.channels) == set(log)  # the same channels as the log
    for topic, messages in log.items():
        received = client.messages[topic]
        if topic == "/scene":  # sent again every SCENE_REPEAT_S for late clients: the same bytes
            assert {data for _, data in received} == {data for _, data in messages}
            assert received[0] == messages[0]
            gaps = [b[0] - a[0] for a, b in zip(received, received[1:])]
            assert len(gaps) >= 1 and all(SCENE_REPEAT_S * 1e9 <= g <= (SCENE_REPEAT_S + _LOG_PERIOD_S) * 1e9 + 1
                                          for g in gaps), gaps
        else:  # every message of the log, in order, the same bytes, stamped with sim time
            assert received == messages, topic
    first = json.loads(client.messages["/usv0/state"][0][1])
    assert first["t"] == 0.0 and len(first["eta"]) == 3
    tf = FrameTransforms.FromString(client.messages["/tf"][-1][1])
    assert [t.child_frame_id for t in tf.transforms] == vessels
    assert len(client.messages["/usv0/state"]) == 101  # 2 s at a 50 Hz log rate, both ends
    if name == "station_keeping_storm":
        assert {"/sea/components", "/sea/surface"} <= set(client.channels)


def test_live_serves_a_run_without_a_log(tmp_path):
    proc = _serve(["live", "head_on", "--duration", "1", "--port", "0", "--wait-for-client"])
    client = _watch_whole_run(proc, "head_on", ["usv0", "usv1"], 1.0)
    assert proc.returncode == 0
    times = [json.loads(data)["t"] for _, data in client.messages["/usv1/state"]]
    assert times == sorted(times) and times[0] == 0.0 and times[-1] == pytest.approx(1.0, abs=1e-12)  # 1 + 7e-16
    assert all(ns == round(json.loads(data)["t"] * 1e9) for ns, data in client.messages["/usv1/state"])


def test_pacer_sleeps_to_wall_clock_and_re_anchors_when_behind():
    now, slept = [100.0], []

    def sleep(s):
        slept.append(s)
        now[0] += s
    pace = Pacer(2.0, clock=lambda: now[0], sleep=sleep)
    pace(0.0)                      # anchors: sim 0 = wall 100
    pace(1.0)                      # 1 sim s at speed 2 = 0.5 wall s ahead
    assert slept == [0.5] and now[0] == 100.5
    now[0] += 3.0                  # a 3 s stall (a JIT compile)
    pace(1.2)                      # 2.9 s behind: re-anchored, no sleep, no burst afterwards
    pace(1.4)                      # 0.1 wall s after the re-anchored 1.2
    assert slept == [0.5, pytest.approx(0.1)]


@pytest.mark.parametrize("argv, message", [
    (["live", "head_on", "--port", "70000"], "--port 70000: expected 0..65535"),
    (["run", "head_on", "--out", "X", "--live", "--port", "-1"], "--port -1: expected 0..65535"),
    (["run", "head_on", "--out", "X", "--realtime"], "--realtime needs --live"),
    (["run", "head_on", "--out", "X", "--port", "9000"], "--port needs --live"),
])
def test_bad_live_options_are_one_line_and_exit_2(argv, message, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert cli.main(argv) == 2
    assert capsys.readouterr().err.strip() == f"usv-mj: error: {message}"
    assert not (tmp_path / "X").exists()  # refused before anything was written
