"""The main job end to end (issues 6 and 24): the MuJoCo bridge with a plate of seven foods
of different kinds, the whole graph over DDS (launch_scripts/run_graph.py: camera,
detection, environment classifier, SPANet, action selector, arm control, debug image) in
simulated time, and `feeding clear-plate` sending AcquireFood goals until the plate is
empty or each item was tried three times. On the plate: a banana on lettuce at the rim and
a cantaloupe (read as "kiwi", the arm stopped at kiwi's 7 N short of its 15 N before), and
the detector's class names are shifted by one (apple is called banana, ...; lettuce keeps
its name, the base the person leaves): every label is wrong, and how hard the fork pushes
must not depend on it. Passes when the simulator's ground truth (read by a Cyclone DDS peer) says
every item was skewered and eaten with no session-ending stop; prints the success rate
per attempt."""

import json
import os
import subprocess
import time

from conftest import REPO_ROOT, start_sim_graph, wait_until
from mujoco_bridge import ros2_types as rt

SCENE = REPO_ROOT / "config" / "scenes" / "ci_clear_plate.yaml"


def shifted_class_names():
    """The detector card's class names, each food named as the next one (lettuce kept)."""
    import yaml

    names = yaml.safe_load((REPO_ROOT / "models" / "detector.card.yaml").read_text())["class_names"]
    foods = [n for n in names if n != "lettuce"]
    shifted = dict(zip(foods, foods[1:] + foods[:1]))
    return [shifted.get(n, n) for n in names]


def test_the_graph_clears_a_plate_with_a_mislabelled_item_and_one_on_lettuce_at_the_rim(
        participant, launch, bin_path, domain_id, tmp_path):
    bin_path("feeding-arm-control")
    truth = rt.reader(participant, "std_msgs/msg/String", "/sim/ground_truth", rt.qos(depth=5))
    contacts = rt.reader(participant, "std_msgs/msg/String", "/sim/skewer_attempts", rt.qos(transient_local=True, depth=100))
    params = tmp_path / "mislabel.yaml"
    params.write_text("detection:\n  ros__parameters:\n    class_names: " + json.dumps(shifted_class_names()) + "\n")
    # Outcome seed 25: every item's first draw is under 0.52 (the test is about clearing,
    # not about luck; bench/plates.py measures rates over many seeds).
    # Faster than real time, with frames only while the arm is at rest (no decision reads
    # the others), as bench/plates.py runs it; every node and the settle after each try
    # run on the simulator's clock.
    graph = start_sim_graph(launch, SCENE, "--outcome-seed 25 --real-time-factor 3 --camera-when-still",
                            ros_args=("--params-file", str(params)))
    report, image = tmp_path / "report.json", tmp_path / "plate.png"
    t0 = time.monotonic()
    r = subprocess.run([str(bin_path("feeding")), "clear-plate", "--report", str(report), "--image", str(image),
                        "--timeout", "600", "--ros-args", "-p", "use_sim_time:=true"],
                       capture_output=True, text=True, timeout=700, cwd=REPO_ROOT,
                       env={**os.environ, "ROS_DOMAIN_ID": str(domain_id)})
    wall = time.monotonic() - t0
    print(r.stdout)
    assert "panicked" not in r.stderr, r.stderr
    assert graph.running(), "a process of the graph stopped during the run\n" + graph.describe()
    docs = []

    def truth_came():
        docs.extend(json.loads(m.data) for m in rt.take_all(truth))
        return docs

    wait_until(truth_came, timeout=5, what="the simulator's ground truth")
    last = docs[-1]
    left = [f"{i['id']} ({i['food']})" for i in last["items"] if not i["eaten"]]
    rep = json.loads(report.read_text())
    per_attempt = rep["acquired"] / max(rep["tries"], 1)
    print(f"clear-plate: {rep['acquired']} acquired in {rep['tries']} tries, success rate per attempt "
          f"{per_attempt:.2f}, {wall:.0f} s; simulator: {last['attempts']} skewering attempts, "
          f"{last['eaten']} eaten")
    assert r.returncode == 0, f"exit {r.returncode}\n{r.stdout}\n{r.stderr[-3000:]}\n{graph.stderr()[-6000:]}"
    assert not left, f"left on the plate: {left}\n{r.stdout}"
    assert last["eaten"] == len(last["items"]) == 7
    stops = [a for a in rep["attempts"] if a["outcome"] in ("SAFETY STOP", "motion failed")]
    assert not stops, stops
    # Each try joined with the simulator's contact in its span: the items were taken under
    # labels that were not their food.
    sim = [json.loads(m.data) for m in rt.take_all(contacts)]
    joined = [(a["food"], c["food"]) for a in rep["attempts"] for c in sim
              if a["wall_span_s"][0] - 0.2 <= c["wall_time"] <= a["wall_span_s"][1] + 0.2 and c["success"]]
    print("label -> food:", joined)
    # The settle after each try (simulated seconds on /clock) let the person take the bite
    # before the next try: the fork never came down with food still on it.
    assert all(not c["on_fork"] for c in sim), [(c["item"], c["on_fork"]) for c in sim]
    assert len(joined) == 7, (joined, sim)
    assert sum(label != food for label, food in joined) >= 5, joined
    assert all(a["peak_force_n"] < 40.0 for a in rep["attempts"]), [a["peak_force_n"] for a in rep["attempts"]]
    # One line per attempt, as the report lists them; the tries are the simulator's eaten
    # items plus the misses.
    lines = [ln for ln in r.stdout.splitlines() if ln.startswith("attempt")]
    assert len(lines) == rep["tries"] == len(rep["attempts"]) >= 7
    assert rep["acquired"] == 7 and "summary:" in r.stdout
    assert all(a["action"] in ("VS0", "VS90", "TV0", "TV90", "TA0", "TA90") for a in rep["attempts"])
    assert image.stat().st_size > 10_000
