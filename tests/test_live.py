"""``usv-mj live``: a WebSocket client subscribes to the Foxglove server and decodes the run's messages."""
import json
import os
import struct
import subprocess
import sys
import time
from pathlib import Path

import pytest
from foxglove_schemas_protobuf.FrameTransforms_pb2 import FrameTransforms

pytest.importorskip("foxglove")
websockets_sync = pytest.importorskip("websockets.sync.client")

_ROOT = Path(__file__).resolve().parents[1]
_MESSAGE_DATA = 0x01  # Foxglove WebSocket protocol: binary opcode of a message


def _advertised(ws, topics):
    channels = {}
    while not set(topics) <= set(channels):
        message = json.loads(ws.recv(timeout=30))
        if message["op"] == "advertise":
            channels.update({c["topic"]: c for c in message["channels"]})
    return channels


def test_live_server_streams_state_and_tf_to_a_websocket_client():
    env = {**os.environ, "PYTHONPATH": str(_ROOT)}
    proc = subprocess.Popen([sys.executable, "-m", "usv_mj.cli", "live", "head_on", "--port", "0", "--realtime",
                             "--duration", "30"], env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        line = proc.stdout.readline()
        assert line.startswith("live: serving head_on on ws://127.0.0.1:"), line + proc.stderr.read()
        url = line.split()[-1]
        with websockets_sync.connect(url, subprotocols=["foxglove.sdk.v1", "foxglove.websocket.v1"]) as ws:
            channels = _advertised(ws, ["/usv0/state", "/tf", "/scene"])
            assert channels["/usv0/state"]["encoding"] == "json"
            assert channels["/tf"]["schemaName"] == "foxglove.FrameTransforms"
            ws.send(json.dumps({"op": "subscribe", "subscriptions": [
                {"id": 1, "channelId": channels["/usv0/state"]["id"]}, {"id": 2, "channelId": channels["/tf"]["id"]}]}))
            states, tfs = [], []
            deadline = time.monotonic() + 60
            while (len(states) < 3 or not tfs) and time.monotonic() < deadline:
                raw = ws.recv(timeout=30)
                if isinstance(raw, str):
                    continue
                opcode, subscription, log_time = struct.unpack_from("<BIQ", raw)
                assert opcode == _MESSAGE_DATA
                payload = raw[13:]
                if subscription == 1:
                    states.append((log_time, json.loads(payload)))
                else:
                    tfs.append(FrameTransforms.FromString(payload))
    except Exception as exc:
        proc.terminate()
        raise AssertionError(f"{exc!r}; server stderr: {proc.communicate(timeout=30)[1][-2000:]}") from exc
    finally:
        if proc.poll() is None:
            proc.terminate()
        proc.wait(timeout=30)
    times = [s["t"] for _, s in states]
    assert times == sorted(times) and len(set(times)) == len(times)  # streamed as it simulates
    assert all(ns == round(s["t"] * 1e9) for ns, s in states)      # stamped with sim time
    assert len(states[0][1]["eta"]) == 3
    assert [t.child_frame_id for t in tfs[0].transforms] == ["usv0", "usv1"]


def test_live_rejects_a_bad_port(capsys):
    from usv_mj import cli
    assert cli.main(["live", "head_on", "--port", "70000"]) == 2
    assert capsys.readouterr().err.strip() == "usv-mj: error: --port 70000: expected 0..65535"
