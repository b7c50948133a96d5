"""Faults during acquisitions, the whole graph over DDS with the MuJoCo bridge in
simulated time (issue 6). One graph for all scenarios (starting it costs the most); the
bridge is reset (items back, arm at home) between them through ``/sim/faults``:

- a cancel in each phase of the attempt (taring, moving above the food, ... returning): the
  goal ends CANCELED and a one-point hold trajectory follows the cancel;
- the F/T stream stopping mid-skewer: SAFETY_STOP, and the bridge receives the hold within
  the wrench timeout (100 ms) plus one control period (10 ms) of the last sample, in sim time;
- a force spike over the free-space limit while moving above the food: SAFETY_STOP, the
  hold within one control period of the first spiking sample;
- the perception nodes stopped (SIGSTOP), then killed (SIGKILL) and restarted by the
  supervisor: while they are away a goal ends PERCEPTION_FAILED without a single
  trajectory command; once they are back the next goal runs.
"""

import json
import os
import re
import signal
import subprocess
import time

import pytest

from conftest import NAMES, REPO_ROOT, start_sim_graph, wait_until
from mujoco_bridge import ros2_types as rt

SCENE = REPO_ROOT / "config" / "scenes" / "ci_plate.yaml"
SUCCESS, CANCELED, PERCEPTION_FAILED, SAFETY_STOP = 0, 3, 4, 5
# The resolution of a delay measured in sim time: the bridge's wrench period, arm control's
# period, and the simulated time the bridge may step at once when the machine is behind
# (mujoco_bridge MAX_LAG_S): the hold, sent within a few wall-clock ms, can arrive that
# much later in sim time. The wall-clock stop delay itself is bench/control.py's figure.
WRENCH_PERIOD, CONTROL_PERIOD, SIM_STEP_LAG = 0.008, 0.01, 0.04


class Rig:
    def __init__(self, participant, launch, bin_path, domain_id):
        self.feeding = str(bin_path("feeding"))
        self.env = {**os.environ, "ROS_DOMAIN_ID": str(domain_id)}
        self.truth = rt.reader(participant, "std_msgs/msg/String", "/sim/ground_truth", rt.qos(depth=5))
        self.cmds = rt.reader(participant, "trajectory_msgs/msg/JointTrajectory",
                              NAMES["joint_trajectory"], rt.qos(depth=100))
        self.faults = rt.writer(participant, "std_msgs/msg/String", "/sim/faults", rt.qos(depth=10))
        self.scored = rt.reader(participant, "feeding_msgs/msg/FoodItemArray", NAMES["items_scored"],
                                rt.qos(depth=5))
        self.graph = start_sim_graph(launch, SCENE, max_restarts=3)
        self.wait_scored()

    def wait_scored(self, timeout=30):
        rt.take_all(self.scored)
        wait_until(lambda: any(len(m.items) > 0 for m in rt.take_all(self.scored)), timeout=timeout,
                   what="scored items")

    def send_fault(self, doc):
        self.faults.write(rt.String(data=json.dumps(doc)))

    def reset(self):
        self.send_fault({"reset": True})
        time.sleep(1.0)
        self.wait_scored()

    def truth_after_fault(self, settle_s=0.5):
        """The ground truth from at least ``settle_s`` (sim) after the last fault."""
        docs = []

        def came():
            docs.extend(json.loads(m.data) for m in rt.take_all(self.truth))
            return any(d.get("faults") and d["time"] >= d["faults"][-1]["t"] + settle_s for d in docs)

        wait_until(came, timeout=10, what="ground truth after the fault")
        return docs[-1]

    def hold_delay(self):
        """Sim time from the last fault to the first one-point trajectory the bridge got."""
        truth = self.truth_after_fault()
        holds = [t for t, n in truth["trajectories_since_fault"] if n == 1]
        assert holds, truth
        return holds[0] - truth["faults"][-1]["t"]

    def acquire(self, *args, on_phase=None, timeout=90):
        """Runs `feeding acquire`; ``on_phase(phase)`` is called on every feedback line.
        Returns (result dict, phases seen)."""
        p = subprocess.Popen([self.feeding, "acquire", "--timeout", "60", *args], stdout=subprocess.PIPE,
                             stderr=subprocess.PIPE, text=True, cwd=REPO_ROOT, env=self.env)
        phases, result = [], None
        deadline = time.monotonic() + timeout
        for line in p.stdout:
            if time.monotonic() > deadline:
                break
            if not line.startswith("{"):
                continue
            doc = json.loads(line)
            if "feedback" in doc:
                ph = doc["feedback"]["phase"]
                if not phases or phases[-1] != ph:
                    phases.append(ph)
                    if on_phase:
                        on_phase(ph)
            if "result" in doc:
                result = doc["result"]
        p.wait(timeout=30)
        err = p.stderr.read()
        assert "panicked" not in err, err
        assert result is not None, f"no result; phases {phases}; stderr {err}\n{self.graph.stderr()[-5000:]}"
        return result, phases


@pytest.fixture
def rig(participant, launch, bin_path, domain_id):
    return Rig(participant, launch, bin_path, domain_id)


def one_point(traj):
    return len(traj.points) == 1


def test_faults_during_acquisitions_stop_the_arm_and_the_run_recovers(rig):
    # 1. Cancel in every phase: CANCELED, and the hold comes after the cancel.
    for phase in ["taring", "moving_above", "approaching", "skewering", "lifting", "checking", "returning"]:
        rig.reset()
        rt.take_all(rig.cmds)
        result, phases = rig.acquire("--cancel-in-phase", phase)
        assert phase in phases, (phase, phases)
        assert result["status"] == CANCELED, (phase, result, phases)
        sent = rt.take_all(rig.cmds)
        holds = [k for k, t in enumerate(sent) if one_point(t)]
        # Cancelled while taring (the first feedback), before any motion: the hold comes
        # first; otherwise after the motion it stops.
        first_hold = 0 if phase == "taring" and phases[-2:] == ["taring", "backing_away"] else 1
        assert holds and holds[0] >= first_hold, \
            f"{phase}: no hold after the motion: {[len(t.points) for t in sent]}"
        print(f"cancel in {phase}: CANCELED after phases {phases}; commands {[len(t.points) for t in sent]}")

    # 2. The F/T stream stops mid-skewer.
    rig.reset()

    def silence(ph):
        if ph == "skewering":
            rig.send_fault({"wrench": "silent"})

    result, phases = rig.acquire(on_phase=silence)
    delay = rig.hold_delay()
    rig.send_fault({"wrench": "normal"})
    assert result["status"] == SAFETY_STOP, (result, phases)
    print(f"F/T silent mid-skewer: SAFETY_STOP, hold received {delay * 1000:.0f} ms (sim) after the stream stopped (timeout 100 ms)")
    assert 0.085 <= delay <= 0.1 + WRENCH_PERIOD + CONTROL_PERIOD + SIM_STEP_LAG, \
        f"hold {delay:.3f} s after the wrench went silent"

    # 3. A force spike in free space (moving above the food).
    rig.reset()

    def spike(ph):
        if ph == "moving_above":
            time.sleep(0.3)
            rig.send_fault({"spike_n": 12.0, "spike_s": 0.2})

    result, phases = rig.acquire(on_phase=spike)
    delay = rig.hold_delay()
    assert result["status"] == SAFETY_STOP, (result, phases)
    print(f"force spike in free space: SAFETY_STOP, hold received {delay * 1000:.0f} ms (sim) after the spike")
    assert delay <= WRENCH_PERIOD + CONTROL_PERIOD + SIM_STEP_LAG, f"hold {delay:.3f} s after the spike began"

    # 4. Perception away: no motion, PERCEPTION_FAILED; back: the run resumes.
    rig.reset()
    log = rig.graph.stderr()
    pids = {name: int(pid) for name, pid in re.findall(r"started (\w+) \(pid (\d+)\)", log)}
    perception = [pids[n] for n in ("detection", "env_classifier", "spanet")]
    for pid in perception:
        os.kill(pid, signal.SIGSTOP)
    try:
        time.sleep(2.0)  # older than max_age_s (1 s): the newest scored items are stale
        rt.take_all(rig.cmds)
        result, phases = rig.acquire()
        assert result["status"] == PERCEPTION_FAILED, (result, phases)
        assert rt.take_all(rig.cmds) == [], "the arm was commanded without fresh perception"
        print(f"perception stopped: PERCEPTION_FAILED, no command sent (phases {phases})")
    finally:
        for pid in perception:
            os.kill(pid, signal.SIGKILL)
    wait_until(lambda: rig.graph.stderr().count("restart 1/3") >= 3, timeout=10, what="the supervisor's restarts")
    rig.wait_scored(timeout=60)
    result, phases = rig.acquire()
    assert result["status"] == SUCCESS, (result, phases)
    assert "returning" in phases, phases
    print(f"perception back (killed and restarted by the supervisor): the next goal ran, "
          f"food on fork {result['food_on_fork']}")
    assert rig.graph.running()
