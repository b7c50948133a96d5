"""Graph visibility (issue 9): what `ros2 node list` shows comes from `ros_discovery_info`
(rmw_dds_common/msg/ParticipantEntitiesInfo, reliable, transient local), which each
participant publishes with its nodes and the Gids of their readers and writers. A Cyclone
DDS peer reads it with rmw_dds_common's own layout, in the Jazzy (16-byte Gid) and the
Humble (24-byte Gid) form:

- every node of the graph is listed under its name and namespace (and a remapped one under
  its new name);
- the participant's Gid is its DDS GUID, and a node's writer Gids include the GUID Cyclone's
  own discovery (DCPSPublication) reports for that node's publisher.
"""

import subprocess
import time
from dataclasses import dataclass, field

import pytest
from cyclonedds.idl import IdlStruct
from cyclonedds.idl import types as t

from conftest import NAMES, REPO_ROOT, wait_until

EXAMPLES = REPO_ROOT / "target" / "release" / "examples"


def gid_types(length: int):
    @dataclass
    class Gid(IdlStruct, typename="rmw_dds_common::msg::dds_::Gid_"):
        data: t.array[t.uint8, length] = field(default_factory=lambda: [0] * length)

    @dataclass
    class NodeEntitiesInfo(IdlStruct, typename="rmw_dds_common::msg::dds_::NodeEntitiesInfo_"):
        node_namespace: str = ""
        node_name: str = ""
        reader_gid_seq: t.sequence[Gid] = field(default_factory=list)
        writer_gid_seq: t.sequence[Gid] = field(default_factory=list)

    @dataclass
    class ParticipantEntitiesInfo(IdlStruct, typename="rmw_dds_common::msg::dds_::ParticipantEntitiesInfo_"):
        gid: Gid = field(default_factory=Gid)
        node_entities_info_seq: t.sequence[NodeEntitiesInfo] = field(default_factory=list)

    return ParticipantEntitiesInfo


def discovery_reader(participant, length: int):
    from cyclonedds.topic import Topic
    from cyclonedds.sub import DataReader
    from mujoco_bridge import ros2_types as rt

    topic = Topic(participant, "ros_discovery_info", gid_types(length))
    return DataReader(participant, topic, qos=rt.qos(reliable=True, transient_local=True, depth=100))


def nodes_seen(reader, store: dict) -> dict:
    """(namespace, name) -> (participant gid bytes, node info), from every sample so far."""
    from cyclonedds.internal import InvalidSample
    for s in reader.take(N=256):
        if isinstance(s, InvalidSample):
            continue
        for n in s.node_entities_info_seq:
            store[(n.node_namespace, n.node_name)] = (bytes(s.gid.data), n)
    return store


def publication_guids(participant, ros_type: str, ros_topic: str) -> set[bytes]:
    """GUIDs (16 bytes) of the writers a Cyclone reader of `ros_topic` matched, from
    Cyclone's own discovery data (DCPSPublication through the reader)."""
    from mujoco_bridge import ros2_types as rt
    rd = rt.reader(participant, ros_type, ros_topic, rt.qos(reliable=False))
    out: set[bytes] = set()
    deadline = time.monotonic() + 10
    while time.monotonic() < deadline and not out:
        for h in rd.get_matched_publications():
            out.add(rd.get_matched_publication_data(h).key.bytes)
        time.sleep(0.1)
    return out


def test_every_node_of_the_graph_is_listed(bin_path, participant, domain_id, tmp_path):
    """The eight nodes, started by run_graph.py (no simulator), each with a publisher."""
    import os
    import signal
    import sys
    for exe in ("feeding-camera", "feeding-detection", "feeding-env-classifier", "feeding-spanet",
                "feeding-action-selector", "feeding-arm-control", "feeding-debug-image", "feeding-web-ui"):
        bin_path(exe)
    rd = discovery_reader(participant, 16)
    log = open(tmp_path / "graph.log", "wb")
    graph = subprocess.Popen([sys.executable, REPO_ROOT / "launch_scripts" / "run_graph.py", "--max-restarts", "0"],
                             cwd=REPO_ROOT, stdout=log, stderr=log, env={**os.environ, "ROS_DOMAIN_ID": str(domain_id)})
    try:
        want = {("/", n) for n in ("camera", "detection", "env_classifier", "spanet", "action_selector",
                                   "arm_control", "debug_image", "web_ui")}
        seen: dict = {}
        wait_until(lambda: want <= set(nodes_seen(rd, seen)), 30,
                   what=f"all nodes in ros_discovery_info (have {sorted(seen)})")
        # The camera's publisher of /feeding/rgbd, as Cyclone's discovery sees it, is among the
        # camera node's writer Gids.
        rgbd = publication_guids(participant, "feeding_msgs/msg/RgbdFrame", NAMES["rgbd"])
        assert rgbd, "Cyclone did not discover the camera's /feeding/rgbd writer"
        _, camera = seen[("/", "camera")]
        camera_writers = {bytes(g.data) for g in camera.writer_gid_seq}
        assert rgbd & camera_writers, (rgbd, camera_writers)
    finally:
        graph.send_signal(signal.SIGINT)
        graph.wait(30)


@pytest.mark.parametrize("flavour, length", [("jazzy", 16), ("humble", 24)])
def test_gid_format_of_each_distro(flavour, length, participant, domain_id, tmp_path, launch):
    exe = EXAMPLES / ("discovery_node" if flavour == "jazzy" else "discovery_node_humble")
    if not exe.exists():
        pytest.fail(f"{exe} is missing: scripts/test.sh builds it") if __import__("conftest").in_ci() \
            else pytest.skip(f"{exe} missing")
    rd = discovery_reader(participant, length)
    node = launch([exe, "--ros-args", "-r", "__ns:=/robot", "-r", "__node:=wrist"], tag=f"node-{flavour}")
    seen: dict = {}
    wait_until(lambda: ("/robot", "wrist") in nodes_seen(rd, seen), 20,
               what=f"/robot/wrist in ros_discovery_info ({flavour}; have {sorted(seen)})")
    gid, info = seen[("/robot", "wrist")]
    assert len(gid) == length
    # The participant Gid is the GUID (prefix + participant entity id 0x000001c1), zero padded.
    assert gid[12:16] == bytes([0, 0, 1, 0xC1]), gid.hex()
    assert gid[16:] == bytes(length - 16)
    assert len(info.writer_gid_seq) >= 1 and len(info.reader_gid_seq) >= 1, info
    out = publication_guids(participant, "std_msgs/msg/Header", "/discovery_probe/out")
    assert out & {bytes(g.data)[:16] for g in info.writer_gid_seq}, (out, info.writer_gid_seq)
    assert node.running()
