"""Every JSON-schema property of every channel a run logs says what it is, with its unit.

The protobuf channels (``/tf``, ``/<vessel>/pose``, ``/scene``) use Foxglove's published
schemas (``foxglove.FrameTransforms`` ...), documented by Foxglove; the JSON channels are ours.
"""
import json
import tomllib

import numpy as np
import pytest
from mcap.reader import make_reader

from usv_mj import recording, scenario, sim
from usv_mj.recording import channels

_UNITS = ("(", "[")  # a unit is written in parentheses or brackets: "(m, m, rad)", "[m/s]"


def _json_schemas(path):
    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()
    return {c.topic: json.loads(summary.schemas[c.schema_id].data)
            for c in summary.channels.values() if summary.schemas[c.schema_id].encoding == "jsonschema"}


def _described(schema, where):
    for name, prop in schema["properties"].items():
        assert prop.get("description", "").strip(), f"{where}: {name} has no description"
    if isinstance(schema.get("additionalProperties"), dict):
        assert schema["additionalProperties"].get("description"), f"{where}: additionalProperties"


def test_every_json_channel_of_a_log_with_a_contact_describes_every_property(tmp_path):
    path = tmp_path / "run.mcap"
    with recording.Recorder(path, vessels=["usv0", "usv1"]) as rec:
        rec.write_state(0.0, {"eta": np.zeros((2, 3)), "nu": np.zeros((2, 3)), "mine": np.zeros(2)})
        rec.write_event(0.1, "/events/contact", {"body1": "usv0", "body2": "usv1", "impact_speed": 0.5})
        rec.write_event(0.2, "/trials/results", {"advance": 3.0})
    schemas = _json_schemas(path)
    assert set(schemas) == {"/usv0/state", "/usv1/state", "/events/contact", "/trials/results"}
    for topic, schema in schemas.items():
        _described(schema, topic)
    contact = schemas["/events/contact"]["properties"]
    assert set(contact) == {"t", "body1", "body2", "impact_speed"}  # before: {"type": "object"}, no fields
    assert "[m/s]" in contact["impact_speed"]["description"] and "[s]" in contact["t"]["description"]
    assert "caller's own" in schemas["/usv0/state"]["properties"]["mine"]["description"]


def test_the_contact_schema_names_what_the_simulation_writes():
    """ContactMonitor's event dict has exactly the schema's fields."""
    sc = scenario.load("harbour_obstacles")
    events = []

    class Sink:
        def write_state(self, t, state):
            pass

        def write_event(self, t, channel, payload):
            events.append((channel, payload))
    s = sim.Simulation(sc)
    s.contacts._record(s.data, (1, 2), np.array([1.0, 0.0, 0.0]), Sink())
    assert [set(p) for _, p in events] == [set(channels.EVENTS["/events/contact"])]


_BUNDLED = sorted(p.stem for p in scenario.SCENARIOS_DIR.glob("*.toml")
                  if "scenario" not in tomllib.loads(p.read_text()))  # not the sweep files


@pytest.mark.parametrize("name", _BUNDLED)
def test_every_state_field_of_a_bundled_scenario_is_described_with_units(name):
    s = sim.Simulation(scenario.load(name), compiled=False)
    record = s.log_record(0.0, s.step_control(0.0))
    missing = [k for k in record if k not in channels.FIELDS]
    assert not missing, f"{name}: state fields without a description in recording.channels.FIELDS: {missing}"
    for key in record:
        assert any(u in channels.FIELDS[key] for u in _UNITS) or key in ("steer_sign", "saturated"), key
