"""The Foxglove layout in docs/ names only topics, fields and frames that flights carry."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from impc.io.schema import FRAME_BODY, FRAME_BODY_GROUND_TRUTH, MSG_TF, TOPIC_SPECS, TOPIC_TF
from impc.io.writer import typestore

LAYOUT = Path(__file__).resolve().parents[3] / "docs" / "foxglove" / "impc-flight.json"
FUNCTIONS = {"@rpy": {"roll", "pitch", "yaw"}, "@degrees": set()}


def _panels(node: Any) -> list[str]:
    if isinstance(node, str):
        return [node]
    return _panels(node["first"]) + _panels(node["second"])


def _check_path(path: str) -> None:
    """``/topic.field.sub[.@fn[.member]]``: every field must exist in the message type."""
    topic, *fields = path.split(".")
    assert topic in TOPIC_SPECS, f"{path}: {topic} is not a schema topic"
    ts = typestore()
    msgtype = TOPIC_SPECS[topic].msgtype
    i = 0
    while i < len(fields) and not fields[i].startswith("@"):
        names = {name: t for name, t in ts.fielddefs[msgtype][1]}
        assert fields[i] in names, f"{path}: {msgtype} has no field {fields[i]!r}"
        kind, ref = names[fields[i]]
        msgtype = ref if isinstance(ref, str) else ref[0] if kind != 1 else ""
        i += 1
    for fn in fields[i:]:
        if fn.startswith("@"):
            assert fn in FUNCTIONS, f"{path}: unknown Foxglove function {fn}"
            last = fn
        else:
            assert fn in FUNCTIONS[last], f"{path}: {last} has no member {fn}"
    if "@rpy" in fields:
        assert msgtype == "geometry_msgs/msg/Quaternion", f"{path}: @rpy needs a quaternion"


def test_layout_panels_topics_and_fields_exist() -> None:
    doc = json.loads(LAYOUT.read_text(encoding="utf-8"))
    panels = _panels(doc["layout"])
    assert sorted(panels) == sorted(doc["configById"])
    kinds = {p.split("!")[0] for p in panels}
    assert kinds == {"3D", "Plot"}
    titles = " ".join(doc["configById"][p].get("title", "") for p in panels)
    for word in ("attitude", "rates", "control", "wind"):
        assert word in titles
    paths = [s["value"] for p in panels if p.startswith("Plot")
             for s in doc["configById"][p]["paths"]]  # fmt: skip
    assert len(paths) >= 20
    for path in paths:
        _check_path(path)
    three_d = doc["configById"]["3D!vehicle"]
    assert three_d["followTf"] == FRAME_BODY
    assert set(three_d["topics"]) == {TOPIC_TF}
    assert {f"frame:{FRAME_BODY}", f"frame:{FRAME_BODY_GROUND_TRUTH}"} <= set(three_d["transforms"])
    assert MSG_TF in typestore().types


def test_path_checker_rejects_a_wrong_field() -> None:
    import pytest

    with pytest.raises(AssertionError, match="no field 'orientaton'"):
        _check_path("/estimate.pose.pose.orientaton.@rpy.roll")
    with pytest.raises(AssertionError, match="not a schema topic"):
        _check_path("/odom.pose")
