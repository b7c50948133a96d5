"""Process faults during simulated acquisitions (issue 8), the whole graph over DDS with
the MuJoCo bridge in simulated time, supervised by launch_scripts/run_graph.py:

- each node stopped for 1 s (SIGSTOP/SIGCONT) and resumed: its DDS still works, the next goal runs;
- kill -9 of each node in the middle of an attempt (while the arm approaches the food):
  the others keep running, the goal ends with a status (or, when arm control itself died,
  the client gives up with a clear message instead of hanging), the supervisor restarts
  the node, and the next goal runs;
- the simulator paused for 2 s (SIGSTOP) mid-attempt: simulated time stops with it, the
  attempt then completes;
- the camera dropping 70 % of its frames: an attempt still completes.
"""

import os
import re
import signal
import subprocess
import time

from conftest import REPO_ROOT, wait_until
from test_acquisition_faults_dds import Rig

SUCCESS, CANCELED = 0, 3
NODES = ["camera", "detection", "env_classifier", "spanet", "action_selector", "debug_image", "web_ui",
         "arm_control"]


def pid_of(rig, name):
    found = re.findall(rf"started {name} \(pid (\d+)\)", rig.graph.stderr())
    assert found, f"{name} never started"
    return int(found[-1])


def acquire_async(rig, *args):
    return subprocess.Popen([rig.feeding, "acquire", *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, cwd=REPO_ROOT, env=rig.env)


def wait_phase(proc, phase, timeout=40):
    """Reads the client's feedback lines until ``phase`` (returns the lines read)."""
    lines = []
    deadline = time.monotonic() + timeout
    for line in proc.stdout:
        lines.append(line)
        if f'"phase": "{phase}"' in line or '"result"' in line or time.monotonic() > deadline:
            break
    return lines


def finish(proc, timeout=60):
    out, err = proc.communicate(timeout=timeout)
    assert "panicked" not in err, err
    results = [ln for ln in out.splitlines() if '"result"' in ln]
    return (results[0] if results else None), proc.returncode, err


def test_killing_each_node_mid_attempt_and_pausing_the_simulator(participant, launch, bin_path, domain_id):
    rig = Rig(participant, launch, bin_path, domain_id)
    for name in NODES:
        rig.reset()
        pid = pid_of(rig, name)
        restarts = rig.graph.stderr().count(f"{name} exited")
        proc = acquire_async(rig, "--timeout", "20")
        lines = wait_phase(proc, "approaching")
        assert any('"approaching"' in ln for ln in lines), (name, lines)
        os.kill(pid, signal.SIGKILL)
        t0 = time.monotonic()
        result, code, err = finish(proc)
        took = time.monotonic() - t0
        if name == "arm_control":
            # The server died with the goal: no result; the client says so and exits 3.
            assert result is None and code == 3 and "no result" in err, (code, err)
        else:
            assert result is not None, (name, code, err)
        wait_until(lambda: rig.graph.stderr().count(f"{name} exited") > restarts, timeout=10,
                   what=f"the supervisor to see {name} die")
        wait_until(lambda: pid_of(rig, name) != pid, timeout=10, what=f"{name} restarted")
        if name == "arm_control":
            wait_until(lambda: rig.graph.stderr().count("action /feeding/acquire_food") >= 2, timeout=30,
                       what="arm control back")
        rig.reset()
        # The next goal runs (cancelled once it moves, to keep the test short).
        again, phases = rig.acquire("--cancel-in-phase", "approaching")
        assert again["status"] == CANCELED and "moving_above" in phases, (name, again, phases)
        assert rig.graph.running(), rig.graph.describe()
        print(f"kill -9 {name} mid-approach: first goal {result or f'no result (exit {code})'} after {took:.1f} s; "
              f"restarted; the next goal ran ({phases})")

    # The simulator paused for 2 s mid-attempt.
    rig.reset()
    bridge = pid_of(rig, "mujoco_bridge")
    proc = acquire_async(rig, "--timeout", "60")
    wait_phase(proc, "approaching")
    os.kill(bridge, signal.SIGSTOP)
    time.sleep(2.0)
    os.kill(bridge, signal.SIGCONT)
    result, code, err = finish(proc)
    assert result is not None and '"status": 0' in result, (result, code, err)
    print(f"simulator paused 2 s mid-approach: {result}")

    # The camera drops 70 % of its frames.
    rig.reset()
    rig.send_fault({"camera_drop": 0.7})
    time.sleep(1.0)
    result, phases = rig.acquire()
    rig.send_fault({"camera_drop": 0.0})
    assert result["status"] == SUCCESS and "returning" in phases, (result, phases)
    print(f"camera dropping 70 % of frames: {result}")
    assert rig.graph.running()


def test_each_node_paused_and_resumed_keeps_its_dds(participant, launch, bin_path, domain_id):
    """A node stopped for a moment (SIGSTOP/SIGCONT: the OS freezing it, a debugger or a
    profiler attaching) comes back with its DDS participant working. A wait in epoll that
    such a stop interrupts returns EINTR; RustDDS's event loops used to end on it, and the
    node went on running deaf and mute."""
    rig = Rig(participant, launch, bin_path, domain_id)
    for name in NODES:
        pid = pid_of(rig, name)
        os.kill(pid, signal.SIGSTOP)
        time.sleep(1.0)
        os.kill(pid, signal.SIGCONT)
        rig.reset()  # scored items again: camera, detection, env classifier and SPANet talk
        result, phases = rig.acquire("--cancel-in-phase", "approaching")
        assert result["status"] == CANCELED and "moving_above" in phases, (name, result, phases)
        log = rig.graph.stderr()
        for lost in ("poll failed", "Failed in waiting of poll"):
            assert lost not in log, (name, [ln for ln in log.splitlines() if lost in ln])
        assert pid_of(rig, name) == pid and rig.graph.running(), (name, rig.graph.describe())
        print(f"{name} paused 1 s and resumed: its DDS still works, the next goal ran ({phases})")
