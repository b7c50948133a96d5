"""``feeding bag record`` writes MCAP files that standard ROS 2 tooling reads back.

While ``feeding-msg-probe publish`` runs, ``feeding bag record`` records its topics; the file
is then read with the ``mcap`` + ``mcap_ros2`` libraries (decoding from the schema text alone)
and with ``rosbags``, and every message must equal the probe's announced JSON. ``feeding bag
info`` must list every topic with its message count.
"""

import re
import subprocess
import time
from collections import Counter

import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rosbags.interfaces import QosDurability, QosReliability
from rosbags.rosbag2.metadata import parse_qos

from mujoco_bridge import ros2_types as rt
from conftest import wait_probe_catalogue

RECORD_SECONDS = 5.0


@pytest.fixture
def recording(launch, bin_path, tmp_path):
    """Record the probe's topics for a few seconds; returns (mcap path, probe catalogue)."""
    probe = launch([bin_path("feeding-msg-probe"), "publish"])
    feeding = bin_path("feeding")
    catalogue = wait_probe_catalogue(probe)
    topics = [line["topic"] for line in catalogue.values()]
    out = tmp_path / "probe.mcap"
    rec = launch([feeding, "bag", "record", "-o", out, "--topics", *topics], tag="record")
    time.sleep(RECORD_SECONDS)
    assert rec.running(), "feeding bag record exited early"
    code = rec.interrupt(timeout=10.0)
    assert code == 0, f"feeding bag record exited with {code} after SIGINT\n{rec.stderr()}"
    assert out.is_file(), f"{out} was not written"
    return out, catalogue, feeding


def _by_topic(catalogue):
    return {line["topic"]: (ros_type, line["value"]) for ros_type, line in catalogue.items()}


def test_mcap_reads_with_mcap_ros2(recording):
    path, catalogue, _ = recording
    topics = _by_topic(catalogue)
    counts = Counter()
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        assert reader.get_header().profile == "ros2"
        summary = reader.get_summary()
        assert summary is not None, "no summary section: the file was not finalised"
        channels = {c.topic: c for c in summary.channels.values()}
        assert set(topics) <= set(channels), f"topics not recorded: {set(topics) - set(channels)}"
        for topic, ch in channels.items():
            schema = summary.schemas[ch.schema_id]
            assert schema.encoding == "ros2msg", topic
            assert ch.message_encoding == "cdr", topic
            assert "offered_qos_profiles" in ch.metadata, f"{topic}: channel metadata {ch.metadata}"
            # rosbag2's YAML: the publishers' QoS; the probe offers reliable + transient local
            profiles = parse_qos(ch.metadata["offered_qos_profiles"])
            assert profiles, f"{topic}: empty offered_qos_profiles"
            for qos in profiles:
                assert qos.reliability == QosReliability.RELIABLE, (topic, qos)
                assert qos.durability == QosDurability.TRANSIENT_LOCAL, (topic, qos)
            if topic in topics:
                assert schema.name == topics[topic][0], topic
        for schema, channel, _message, decoded in reader.iter_decoded_messages():
            counts[channel.topic] += 1
            if channel.topic not in topics:
                continue
            ros_type, value = topics[channel.topic]
            if ros_type in rt.TYPES:
                rt.assert_plain_equal(ros_type, value, rt.to_plain(decoded))
        if summary.statistics is not None:
            by_id = {c.id: c.topic for c in summary.channels.values()}
            stats = {by_id[i]: n for i, n in summary.statistics.channel_message_counts.items()}
            assert stats == dict(counts), "summary statistics disagree with the messages"
    empty = [t for t in topics if counts[t] == 0]
    assert not empty, f"no messages recorded on {empty}"


def test_mcap_reads_with_rosbags(recording):
    from rosbags.highlevel import AnyReader

    path, catalogue, _ = recording
    topics = _by_topic(catalogue)
    # rosbags >= 0.10 opens a bare .mcap (no metadata.yaml) and builds the types from the
    # schemas in the file.
    with AnyReader([path]) as reader:
        seen = Counter()
        for conn, _t, raw in reader.messages():
            seen[conn.topic] += 1
            ros_type, value = topics.get(conn.topic, (None, None))
            assert ros_type is None or conn.msgtype == ros_type
            if ros_type in rt.TYPES:
                msg = reader.deserialize(raw, conn.msgtype)
                rt.assert_plain_equal(ros_type, value, rt.to_plain(msg))
    assert set(topics) <= set(seen)


def test_bag_info_lists_topics(recording):
    path, catalogue, feeding = recording
    with open(path, "rb") as f:
        counts = Counter(ch.topic for _s, ch, _m in make_reader(f).iter_messages())
    res = subprocess.run([str(feeding), "bag", "info", str(path)], capture_output=True,
                         text=True, timeout=30)
    assert res.returncode == 0, res.stderr
    lines = res.stdout.splitlines()
    for topic, n in counts.items():
        t = rf"(?<![\w/]){re.escape(topic)}(?![\w/])"  # the whole topic name
        pattern = re.compile(rf"{t}.*\b{n}\b|\b{n}\b.*{t}")
        assert any(pattern.search(ln) for ln in lines), \
            f"`feeding bag info` shows no line with {topic} and count {n}:\n{res.stdout}"
