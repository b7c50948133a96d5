"""DDS security (SROS2, issue 8): with ``ROS_SECURITY_ENABLE=true`` the nodes join only
participants whose identity the keystore's CA signed and whose signed permissions allow
the topic.

A keystore is made with ``scripts/make_keystore.sh`` (OpenSSL), plus a second, unrelated
("rogue") keystore, and a ``/viewer`` enclave of the real keystore that may only subscribe
to the debug image. Then, in one DDS domain:

- ``feeding-camera`` runs secured and is fed by a secured ``feeding bag play``; a secured
  ``feeding bag record`` reads ``/feeding/rgbd`` and the colour image. The rogue
  enclave, the viewer, a recorder without security and a Cyclone DDS participant (no
  security) try to read the same topics and must get nothing.
- A secured recorder stands in for the arm's controller on
  ``/jaco_arm_controller/joint_trajectory``. The rogue enclave, the viewer, a player
  without security and a Cyclone writer publish trajectories whose joint names say who
  sent them; only the certified enclave's trajectories may arrive.

Also: the configuration errors (enforced security without a keystore or with an
incomplete enclave, a misspelt strategy) stop a node with a message naming the problem.
"""

import os
import re
import subprocess
import time
from pathlib import Path

import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

from conftest import NAMES, REPO_ROOT, started_recording, wait_until
from mujoco_bridge import ros2_types as rt

MAKE_KEYSTORE = REPO_ROOT / "scripts" / "make_keystore.sh"
CAMERA_BAG = REPO_ROOT / "tests" / "golden" / "plate_demo.mcap"
TRAJECTORY = NAMES["joint_trajectory"]


def make_keystore(path: Path, enclaves: list[str], *options: str) -> None:
    subprocess.run(["bash", MAKE_KEYSTORE, *options, path, *enclaves], check=True, capture_output=True,
                   text=True)


@pytest.fixture(scope="module")
def keystores(tmp_path_factory):
    root = tmp_path_factory.mktemp("keystores")
    good, rogue = root / "keystore", root / "rogue_keystore"
    make_keystore(good, ["/feeding/camera", "/feeding/driver", "/feeding/recorder", "/feeding/arm_control"])
    make_keystore(good, ["/viewer"], "--read-only", NAMES["debug_image"])
    make_keystore(rogue, ["/feeding/recorder", "/feeding/driver", "/feeding/arm_control"], "--ca-name", "rogueCA")
    return good, rogue


def secure(keystore: Path, enclave: str) -> dict:
    return {"ROS_SECURITY_ENABLE": "true", "ROS_SECURITY_STRATEGY": "Enforce",
            "ROS_SECURITY_KEYSTORE": str(keystore), "ROS_SECURITY_ENCLAVE_OVERRIDE": enclave}


def recorded(path: Path) -> dict[str, list]:
    """Decoded messages per topic of a bag, read with Python's mcap + mcap_ros2."""
    out: dict[str, list] = {}
    with open(path, "rb") as f:
        for _schema, channel, _msg, decoded in make_reader(f, decoder_factories=[DecoderFactory()]) \
                .iter_decoded_messages():
            out.setdefault(channel.topic, []).append(decoded)
    return out


def test_only_certified_enclaves_read_the_camera(keystores, launch, bin_path, participant, tmp_path):
    good, rogue = keystores
    feeding = bin_path("feeding")
    topics = [NAMES["rgbd"], NAMES["color_image"]]
    camera = launch([bin_path("feeding-camera")], env=secure(good, "/feeding/camera"), tag="camera")
    readers = {
        "certified": secure(good, "/feeding/recorder"),
        "rogue_ca": secure(rogue, "/feeding/recorder"),
        "viewer": secure(good, "/viewer"),
        "no_security": {},
    }
    recorders = {name: launch([feeding, "bag", "record", "-o", tmp_path / f"{name}.mcap", "--topics", *topics,
                               "--duration", "32"], env=env, tag=f"record-{name}")
                 for name, env in readers.items()}
    cyclone = [rt.reader(participant, "feeding_msgs/msg/RgbdFrame", NAMES["rgbd"],
                         rt.qos(reliable=False, depth=50)),
               rt.reader(participant, "sensor_msgs/msg/Image", NAMES["color_image"],
                         rt.qos(reliable=False, depth=50))]
    # The camera's topics are volatile: frames written before the certified recorder has
    # authenticated and matched are not for it, and under load authenticating and discovering
    # a new participant has taken 6 s. So the player starts once the recorder has matched the
    # camera, and it plays until the recorders stop (their --duration), however long that took.
    wait_until(lambda: started_recording(recorders["certified"], [NAMES["rgbd"]]), timeout=20,
               what="the certified recorder to match the camera's /feeding/rgbd")
    player = launch([feeding, "bag", "play", CAMERA_BAG, "--loop", "--start-delay", "3"],
                    env=secure(good, "/feeding/driver"), tag="player")
    wait_until(lambda: started_recording(recorders["certified"], [NAMES["color_image"]]),
               timeout=20, what="the certified recorder to match the player's colour image")
    got_cyclone = [0, 0]
    deadline = time.monotonic() + 40.0
    while recorders["certified"].running() and time.monotonic() < deadline:
        for i, rd in enumerate(cyclone):
            got_cyclone[i] += len(rt.take_all(rd))
        time.sleep(0.1)
    player.interrupt()
    for name, rec in recorders.items():
        rec.popen.wait(timeout=30)
        if name == "viewer":
            # Its permissions do not grant these topics: its own participant refuses to
            # make the first it discovers (the camera's or the player's), and the recorder
            # stops with the reason.
            assert rec.popen.returncode == 1, rec.describe()
            assert re.search(r"Not allowed to create the topic rt/(feeding/rgbd|camera/color/image_raw)\b",
                             rec.stderr()), rec.describe()
            continue
        assert rec.popen.returncode == 0, f"{name} recorder failed:\n{rec.describe()}"
    bags = {name: recorded(tmp_path / f"{name}.mcap") if (tmp_path / f"{name}.mcap").exists() else {}
            for name in readers}
    counts = {name: {t: len(bags[name].get(t, [])) for t in topics} for name in readers}
    print("messages read:", counts, "cyclone (rgbd, image):", got_cyclone)
    assert counts["certified"][NAMES["rgbd"]] >= 5, counts
    assert counts["certified"][NAMES["color_image"]] >= 5, counts
    frame = bags["certified"][NAMES["rgbd"]][0]
    assert (frame.color.width, frame.color.height) == (640, 480)
    for name in ("rogue_ca", "viewer", "no_security"):
        assert counts[name] == {t: 0 for t in topics}, f"{name} read the camera: {counts}"
    assert got_cyclone == [0, 0], "a Cyclone participant without security read the camera"
    # The camera says why it would not talk to the rogue enclave.
    assert "Certificate signature verification failure" in camera.stderr(), camera.describe()
    assert camera.running()


def trajectory_bag(launch, bin_path, participant, path: Path, who: str) -> None:
    """A bag of 20 one-point trajectories whose joint name is ``who``, recorded without
    security from a Cyclone writer (before the secured part of the test starts)."""
    rec = launch([bin_path("feeding"), "bag", "record", "-o", path, "--topics", f"/make_bag/{who}",
                  "--duration", "5"], tag=f"make-{who}")
    w = rt.writer(participant, "trajectory_msgs/msg/JointTrajectory", f"/make_bag/{who}", rt.qos(depth=50))
    wait_until(lambda: started_recording(rec, [f"/make_bag/{who}"]), 10,
               what="the bag-making recorder to match")
    for _ in range(20):
        w.write(trajectory(who))
        time.sleep(0.05)
    rec.popen.wait(timeout=15)
    assert rec.popen.returncode == 0, rec.describe()


def trajectory(who: str):
    point = rt.JointTrajectoryPoint(positions=[0.0] * 6, time_from_start=rt.Duration(sec=1))
    return rt.JointTrajectory(joint_names=[who] * 6, points=[point])


def test_only_certified_enclaves_command_the_arm(keystores, launch, bin_path, participant, tmp_path):
    good, rogue = keystores
    feeding = bin_path("feeding")
    bags = {}
    for who in ("certified", "intruder"):
        bags[who] = tmp_path / f"{who}_trajectories.mcap"
        trajectory_bag(launch, bin_path, participant, bags[who], who)
    controller = launch([feeding, "bag", "record", "-o", tmp_path / "controller.mcap", "--topics", TRAJECTORY,
                         "--duration", "16"], env=secure(good, "/feeding/recorder"), tag="controller")
    remap = ["--ros-args", "-r", f"/make_bag/certified:={TRAJECTORY}"]
    intruder_remap = ["--ros-args", "-r", f"/make_bag/intruder:={TRAJECTORY}"]
    players = {
        "certified": ([feeding, "bag", "play", bags["certified"], "--loop", "--start-delay", "3", *remap],
                      secure(good, "/feeding/arm_control")),
        "rogue_ca": ([feeding, "bag", "play", bags["intruder"], "--loop", "--start-delay", "3", *intruder_remap],
                     secure(rogue, "/feeding/arm_control")),
        "viewer": ([feeding, "bag", "play", bags["intruder"], "--loop", "--start-delay", "3", *intruder_remap],
                   secure(good, "/viewer")),
        "no_security": ([feeding, "bag", "play", bags["intruder"], "--loop", "--start-delay", "3",
                         *intruder_remap], {}),
    }
    time.sleep(1.5)
    running = {name: launch(args, env=env, tag=f"play-{name}") for name, (args, env) in players.items()}
    w = rt.writer(participant, "trajectory_msgs/msg/JointTrajectory", TRAJECTORY, rt.qos(depth=10))
    # Everyone publishes until the controller's recording ends: authenticating and discovering
    # a new participant has taken 6 s under load, so a fixed window can end before it.
    deadline = time.monotonic() + 30.0
    while controller.running() and time.monotonic() < deadline:
        w.write(trajectory("cyclone"))
        time.sleep(0.1)
    viewer = running["viewer"]
    for proc in running.values():
        proc.interrupt()
    controller.popen.wait(timeout=20)
    assert controller.popen.returncode == 0, controller.describe()
    got = recorded(tmp_path / "controller.mcap").get(TRAJECTORY, [])
    senders = {m.joint_names[0] for m in got}
    print(f"trajectories received by the secured controller: {len(got)} from {sorted(senders)}")
    assert senders == {"certified"}, f"trajectories from {senders} reached the controller"
    assert len(got) >= 10
    # The viewer's own participant refuses to make the topic its permissions do not grant.
    assert viewer.popen.returncode == 1, viewer.describe()
    assert f"Not allowed to create the topic rt{TRAJECTORY}" in viewer.stderr(), viewer.describe()


@pytest.mark.parametrize("env, expected", [
    ({"ROS_SECURITY_STRATEGY": "Enforce"}, "ROS_SECURITY_KEYSTORE is not set"),
    ({"ROS_SECURITY_STRATEGY": "enforce", "ROS_SECURITY_KEYSTORE": "/nonexistent"},
     'ROS_SECURITY_STRATEGY="enforce": expected Enforce or Permissive'),
    ({"ROS_SECURITY_STRATEGY": "Enforce", "ROS_SECURITY_ENCLAVE_OVERRIDE": "/no/such/enclave"},
     "enclave /no/such/enclave in keystore"),
])
def test_enforced_security_refuses_to_start_without_its_files(keystores, bin_path, env, expected):
    good, _ = keystores
    full = {**os.environ, "ROS_DOMAIN_ID": "230", "ROS_SECURITY_ENABLE": "true"}
    if "ROS_SECURITY_KEYSTORE" not in env and "ENCLAVE_OVERRIDE" in str(env):
        full["ROS_SECURITY_KEYSTORE"] = str(good)
    full.update(env)
    p = subprocess.run([bin_path("feeding-camera")], env=full, capture_output=True, text=True, timeout=20)
    assert p.returncode == 2, p.stderr
    assert expected in p.stderr, p.stderr


def test_permissive_security_runs_without_and_says_so(bin_path, launch):
    cam = launch([bin_path("feeding-camera")], env={"ROS_SECURITY_ENABLE": "true",
                                                    "ROS_SECURITY_STRATEGY": "Permissive",
                                                    "ROS_SECURITY_KEYSTORE": "/nonexistent"}, tag="camera")
    wait_until(lambda: "started on ROS domain" in cam.stderr(), 10, what="the camera to start")
    assert "running WITHOUT security" in cam.stderr()
    assert cam.running()


def test_launcher_runs_each_node_in_its_own_enclave(keystores, bin_path, domain_id, tmp_path):
    """run_graph.py --keystore: every node enforced, enclave /feeding/<node>; a node whose
    enclave is missing stops the graph with the files it lacks."""
    import signal
    import sys
    good, _ = keystores
    bin_path("feeding-camera")
    bin_path("feeding-arm-control")
    launcher = REPO_ROOT / "launch_scripts" / "run_graph.py"
    env = {**os.environ, "ROS_DOMAIN_ID": str(domain_id)}
    log_path = tmp_path / "launcher.log"
    with open(log_path, "wb") as log:
        p = subprocess.Popen([sys.executable, launcher, "--keystore", good, "--only", "camera,arm_control",
                              "--max-restarts", "0"], cwd=REPO_ROOT, stdout=log, stderr=log, env=env)
        try:
            text = lambda: log_path.read_text(errors="replace")  # noqa: E731
            wait_until(lambda: text().count("started on ROS domain") >= 2 or p.poll() is not None, 30,
                       what="both nodes up")
            assert p.poll() is None, text()
            assert re.search(r"\[camera\].*secure \(enclave /feeding/camera\)", text()), text()
            assert re.search(r"\[arm_control\].*secure \(enclave /feeding/arm_control\)", text()), text()
            p.send_signal(signal.SIGINT)
            assert p.wait(30) == 0, text()
        finally:
            if p.poll() is None:
                p.kill()
    # No enclave for detection in this keystore: it exits 2 naming the files, the graph stops.
    bin_path("feeding-detection")
    p = subprocess.run([sys.executable, launcher, "--keystore", good, "--only", "detection", "--max-restarts", "0"],
                       cwd=REPO_ROOT, capture_output=True, text=True, env=env, timeout=60)
    assert p.returncode == 1, p.stderr
    assert "enclave /feeding/detection in keystore" in p.stderr and "missing" in p.stderr, p.stderr
    assert "detection exited with code 2" in p.stderr, p.stderr
    p = subprocess.run([sys.executable, launcher, "--keystore", good, "--sim"], cwd=REPO_ROOT,
                       capture_output=True, text=True, env=env, timeout=60)
    assert p.returncode == 2 and "the simulator speaks DDS without security" in p.stderr, p.stderr
