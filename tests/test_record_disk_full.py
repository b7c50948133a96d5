"""Disk full while recording (issue 8): `feeding bag record` writes camera images into a
4 MB tmpfs until it is full. The recorder stops by itself with a clear error (exit code 1,
"No space left", how many messages it kept), and the bag up to that point is readable:
`feeding bag info` summarises it as truncated, and Python's `mcap` stream reader (not this
project's code) decodes the messages it holds."""

import re
import subprocess
import time

import pytest
from mcap.stream_reader import StreamReader
from mcap.records import Message

from conftest import wait_until
from mujoco_bridge import ros2_types as rt

W, H = 320, 240


def test_recording_onto_a_full_disk_stops_cleanly_and_keeps_what_it_wrote(participant, launch, bin_path, tmp_path):
    mnt = tmp_path / "small"
    mnt.mkdir()
    r = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=4m", "tmpfs", str(mnt)], capture_output=True, text=True)
    if r.returncode != 0:
        pytest.skip(f"cannot mount a small tmpfs here: {r.stderr.strip()}")
    try:
        bag = mnt / "full.mcap"
        rec = launch([bin_path("feeding"), "bag", "record", "-o", bag, "--topics", "/test/image"], tag="recorder")
        w = rt.writer(participant, "sensor_msgs/msg/Image", "/test/image", rt.qos(depth=10))
        wait_until(lambda: "recording" in rec.stderr().lower() or not rec.running(), timeout=10,
                   what="the recorder to start")
        time.sleep(1.5)  # discovery
        sent = 0
        deadline = time.monotonic() + 30
        while rec.running() and time.monotonic() < deadline:
            data = bytes([sent % 251]) * (W * H * 3)  # 230 KB each: the disk fills after ~17
            w.write(rt.Image(header=rt.Header(stamp=rt.Time(sec=sent, nanosec=0), frame_id="cam"), height=H, width=W,
                             encoding="rgb8", is_bigendian=0, step=W * 3, data=data))
            sent += 1
            time.sleep(0.05)
        wait_until(lambda: not rec.running(), timeout=10, what="the recorder to stop by itself")
        err = rec.stderr()
        code = rec.popen.returncode
        print(f"sent {sent} images; recorder exit {code}: {err.strip().splitlines()[-1]}")
        assert code == 1, err
        assert "panicked" not in err
        assert "No space left" in err and "the bag up to there is readable" in err, err
        info = subprocess.run([str(bin_path("feeding")), "bag", "info", str(bag)], capture_output=True, text=True,
                              timeout=30)
        assert "panicked" not in info.stderr
        assert info.returncode == 0, info.stderr
        assert "/test/image" in info.stdout and "TRUNCATED" in info.stdout.upper(), info.stdout
        recorded = int(re.search(r"stopped after (\d+) messages", err).group(1))
        kept, partial = 0, 0
        with open(bag, "rb") as f:
            try:
                for record in StreamReader(f, skip_magic=False).records:
                    if isinstance(record, Message):
                        if len(record.data) > W * H * 3:
                            kept += 1
                        else:
                            partial += 1
            except Exception as e:  # the truncated end: everything before it was decoded
                print(f"mcap StreamReader stopped at the truncation: {type(e).__name__}")
        print(f"Python mcap read {kept} complete messages from the truncated bag ({partial} cut short at the end); "
              f"the recorder reported {recorded}")
        assert kept == recorded >= 3 and partial <= 1
    finally:
        subprocess.run(["umount", "-l", str(mnt)], capture_output=True)
