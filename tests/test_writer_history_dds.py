"""A node's writers keep their QoS depth, not every sample, when nobody acknowledges.

RustDDS 0.15 kept a reliable writer's samples until every matched reader had acknowledged
them. A best-effort reader never acknowledges, and with no reader at all the "acknowledged
by all" point defaulted to zero, so in both cases the writer kept every sample it wrote, up
to its 8192-sample backstop, whatever its depth. `/rosout` (reliable, transient-local,
keep-last 1) is read by nobody on a robot unless someone runs `ros2 topic echo`: every log
line a node wrote stayed in its memory (about 20 KB per plate in arm_control and the
selector over the soak, bench/SOAK.md). The workspace builds RustDDS with a fix
(third_party/rustdds/FEEDING_PATCH.md); this test is its check, from the outside.

What a ROS user can see: a late-joining transient-local reader of `/rosout` gets the
writer's history. With keep-last 1 that is one sample per node, however many lines the
node logged before (RustDDS trims every 6 s: the test waits past one trim); before the fix
it was every line (up to the 10 s lifespan Cyclone applies).

feeding-arm-control runs with no action selector; each `feeding acquire` makes it log three
lines (goal accepted, no answer from the selector, goal done). After GOALS goals a Cyclone
DDS reader joins late and counts arm_control's lines.
"""

import os
import subprocess
import time
from dataclasses import dataclass

from conftest import REPO_ROOT, wait_until
from mujoco_bridge import ros2_types as rt

GOALS = 4
# RustDDS's writer cache-cleaning period (third_party/rustdds/src/rtps/writer.rs).
CLEANING_S = 6.0


def log_type():
    from cyclonedds.idl import IdlStruct
    from cyclonedds.idl.types import uint8, uint32

    @dataclass
    class Log(IdlStruct, typename="rcl_interfaces::msg::dds_::Log_"):
        stamp: rt.Time
        level: uint8
        name: str
        msg: str
        file: str
        function: str
        line: uint32

    return Log


def rosout_reader(participant, Log, reliable: bool, transient_local: bool):
    from cyclonedds.sub import DataReader
    from cyclonedds.topic import Topic

    topic = Topic(participant, "rt/rosout", Log)
    return DataReader(participant, topic, qos=rt.qos(reliable=reliable, transient_local=transient_local, depth=500))


def arm_lines(rd) -> list[str]:
    return [s.msg for s in rt.take_all(rd) if s.name == "arm_control"]


def run_goals(bin_path, domain_id, n):
    env = {**os.environ, "ROS_DOMAIN_ID": str(domain_id)}
    for _ in range(n):
        r = subprocess.run([str(bin_path("feeding")), "acquire", "--timeout", "10"], capture_output=True, text=True,
                           timeout=30, env=env, cwd=REPO_ROOT)
        assert "panicked" not in r.stderr, r.stderr[-3000:]


def start_arm(launch, bin_path):
    arm = launch([bin_path("feeding-arm-control"), "--ros-args", "--params-file", REPO_ROOT / "config/arm_control.yaml",
                  "-p", "selector_timeout_s:=0.5"], tag="arm")
    wait_until(lambda: "action /feeding/acquire_food" in arm.stderr() or not arm.running(), timeout=20,
               what="arm_control's action server")
    assert arm.running(), arm.describe()
    return arm


def late_joiner_count(participant, Log, arm) -> tuple[int, list[str]]:
    # RustDDS trims a writer's history every 6 s: what was written since then is still
    # there. Wait past one trim (and stay inside the 10 s lifespan of /rosout's lines).
    time.sleep(CLEANING_S + 1.0)
    late = rosout_reader(participant, Log, reliable=True, transient_local=True)
    got: list[str] = []

    def some():
        got.extend(arm_lines(late))
        return bool(got)

    wait_until(some, timeout=10, what="arm_control's /rosout history at a late-joining reader")
    time.sleep(1.5)  # let every historical sample arrive (repair of a reliable history)
    got.extend(arm_lines(late))
    assert arm.running(), arm.describe()
    return len(got), got


def test_rosout_read_by_nobody_keeps_its_depth(participant, launch, bin_path, domain_id):
    Log = log_type()
    arm = start_arm(launch, bin_path)
    run_goals(bin_path, domain_id, GOALS)
    logged = arm.stderr().count("goal done")
    assert logged == GOALS, arm.describe()
    n, got = late_joiner_count(participant, Log, arm)
    print(f"arm_control logged {GOALS} goals ({3 * GOALS}+ lines) with no /rosout reader; "
          f"a late transient-local reader got {n}: {got}")
    assert n == 1, f"keep-last 1 /rosout gave a late joiner {n} samples: the writer kept them all: {got}"
    assert got[0].startswith("goal done"), f"the sample kept is not the last line logged: {got}"


def test_a_best_effort_reader_does_not_pin_the_history(participant, launch, bin_path, domain_id):
    Log = log_type()
    live = rosout_reader(participant, Log, reliable=False, transient_local=False)
    arm = start_arm(launch, bin_path)
    run_goals(bin_path, domain_id, GOALS)
    wait_until(lambda: arm.stderr().count("goal done") == GOALS, timeout=10, what="the goals' logs")
    seen = arm_lines(live)
    n, got = late_joiner_count(participant, Log, arm)
    print(f"a best-effort reader saw {len(seen)} lines live; a late transient-local reader got {n}: {got}")
    assert len(seen) >= 3 * GOALS, f"the best-effort reader saw only {len(seen)} of arm_control's lines: {seen}"
    assert n == 1, f"with a best-effort reader matched, a late joiner got {n} samples: the writer kept them all: {got}"
