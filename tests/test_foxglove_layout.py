"""docs/foxglove/usv-mj-layout.json: a layout Foxglove imports ("Layouts" menu, "Import from
file...": the exported format, ``configById`` + ``layout`` mosaic tree + ``userNodes``), whose every
topic is a channel of a bundled scenario's log and whose every plotted field exists there."""
import importlib.util
import json
import re
from pathlib import Path

import pytest
from mcap.reader import make_reader

from usv_mj import run
from usv_mj.cli.common import load

_LAYOUT = Path(__file__).resolve().parents[1] / "docs" / "foxglove" / "usv-mj-layout.json"
# Short logs whose channels together cover the layout: two vessels, three, and a sea state.
_SCENARIOS = ("head_on", "paper_fig13_15_formation", "station_keeping_storm")
_SEA_TOPICS = {"/sea/surface", "/sea/components"}  # logged where usv_mj.recording.sea exists (branch seaview)
_PANEL_TYPES = {"3D", "Plot", "RawMessages"}


@pytest.fixture(scope="module")
def layout():
    return json.loads(_LAYOUT.read_text())


@pytest.fixture(scope="module")
def logged(tmp_path_factory):
    """topic -> JSON schema (None for protobuf) over the short logs of _SCENARIOS."""
    out = {}
    for name in _SCENARIOS:
        folder = tmp_path_factory.mktemp(name)
        run.simulate(load(name, duration=0.6), folder)
        with open(folder / "run.mcap", "rb") as f:
            summary = make_reader(f).get_summary()
        for c in summary.channels.values():
            schema = summary.schemas[c.schema_id]
            out[c.topic] = json.loads(schema.data) if schema.encoding == "jsonschema" else None
    return out


def _tree_ids(node):
    if isinstance(node, str):
        return [node]
    assert node["direction"] in ("row", "column") and 0 < node.get("splitPercentage", 50) < 100
    return _tree_ids(node["first"]) + _tree_ids(node["second"])


def _script(layout):
    (node,) = layout["userNodes"].values()
    source = node["sourceCode"]
    inputs = json.loads(re.search(r"export const inputs = (\[.*?\]);", source).group(1))
    output = re.search(r'export const output = "([^"]+)";', source).group(1)
    return inputs, output, source


def _path_topic(path: str) -> str:
    return re.match(r"(/[^.{]+)", path).group(1)


def test_the_layout_is_foxglove_exported_format(layout):
    assert set(layout) == {"configById", "globalVariables", "userNodes", "playbackConfig", "layout"}
    ids = _tree_ids(layout["layout"])
    assert sorted(ids) == sorted(layout["configById"])  # every panel placed once, none missing
    assert {i.split("!")[0] for i in ids} == _PANEL_TYPES  # a 3D panel, plots, a raw messages panel
    inputs, output, _ = _script(layout)
    assert output.startswith("/studio_script/")  # Foxglove's namespace for script outputs


def _named_topics(layout):
    """Every topic the layout reads, with where it is named."""
    inputs, output, _ = _script(layout)
    named = [(t, "userNodes inputs") for t in inputs]
    for pid, cfg in layout["configById"].items():
        named += [(t, pid) for t in cfg.get("topics", {})]
        named += [(_path_topic(p["value"]), pid) for p in cfg.get("paths", [])]
        if "topicPath" in cfg:
            named.append((_path_topic(cfg["topicPath"]), pid))
    return [(t, where) for t, where in named if t != output]


def test_every_topic_the_layout_names_is_a_logged_channel(layout, logged):
    sea_logged = importlib.util.find_spec("usv_mj.recording.sea") is not None
    for topic, where in _named_topics(layout):
        if topic in _SEA_TOPICS and not sea_logged:
            continue
        assert topic in logged, f"{where}: {topic} is not a channel of {_SCENARIOS}'s logs ({sorted(logged)})"


def test_every_plotted_state_field_and_index_exists(layout, logged):
    _, output, source = _script(layout)
    output_type = re.search(r"type Output = \{(.*?)\};", source).group(1)
    script_fields = {f.split(":")[0].strip() for f in output_type.split(";") if f.strip()}
    for cfg in layout["configById"].values():
        for p in cfg.get("paths", []):
            topic = _path_topic(p["value"])
            rest = p["value"][len(topic):]
            if topic == output:  # /studio_script/tracking_error{vessel=="usv0"}.position
                m = re.fullmatch(r'\{vessel=="(usv\d)"\}\.(\w+)', rest)
                assert m and m.group(2) in script_fields and f"/{m.group(1)}/state" in logged, p["value"]
                continue
            field, index = re.fullmatch(r"\.(\w+)\[(\d+)\]", rest).groups()
            prop = logged[topic]["properties"][field]
            assert int(index) < prop["maxItems"], p["value"]
    inputs, _, _ = _script(layout)
    for topic in inputs:  # the script reads eta and eta_d
        assert {"eta", "eta_d"} <= set(logged[topic]["properties"]), topic
