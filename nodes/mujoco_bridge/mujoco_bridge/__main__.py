"""The MuJoCo bridge node: ``python -m mujoco_bridge [--scene FILE | --seed N] ...``.

Runs the simulation in real time (or at ``--real-time-factor``), renders the wrist camera
at ``--camera-rate`` Hz, publishes joint states and the forque wrench, follows joint
trajectories, serves the F/T tare, and publishes ground truth under ``/sim/``. Bad
commands are refused with one rate-limited log line; the arm holds its position.
"""

import argparse
import dataclasses
import json
import math
import os
import random
import signal
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[3]


# With --clock: the most simulated time stepped at once when the wall clock ran ahead (s).
MAX_LAG_S = 0.04
# --camera-when-still: the arm is at rest when no joint turns faster than this.
STILL_RAD_S = 0.02


def parse_args(argv):
    p = argparse.ArgumentParser(prog="mujoco_bridge", description=__doc__.split("\n\n")[0])
    g = p.add_mutually_exclusive_group()
    g.add_argument("--scene", type=Path, help="scene YAML (config/scenes/*.yaml)")
    g.add_argument("--seed", type=int, help="generate a random plate with this seed")
    p.add_argument("--items", type=int, default=None, help="items on a random plate (default 3..8)")
    p.add_argument("--foods", default=None,
                   help="comma-separated food kinds a random plate draws from, a kind named k times k times "
                        "as often (default: every kind, once)")
    p.add_argument("--urdf", type=Path, default=ROOT / "urdf" / "jaco_forque.urdf")
    p.add_argument("--success-table", type=Path, default=ROOT / "config" / "food_success_rates.yaml")
    p.add_argument("--camera-rate", type=float, default=15.0, help="camera frames per second (0: none)")
    p.add_argument("--image-size", default="640x480",
                   help="camera image WIDTHxHEIGHT (the D415's field of view is kept: fx scales with the width)")
    p.add_argument("--camera-when-still", action="store_true",
                   help="render camera frames only while the arm is at rest (a faster simulation for "
                        "benchmarks: no decision reads the frames taken while the arm moves)")
    p.add_argument("--wrench-rate", type=float, default=125.0)
    p.add_argument("--joint-rate", type=float, default=100.0)
    p.add_argument("--real-time-factor", type=float, default=1.0)
    p.add_argument("--clock", action="store_true", help="publish /clock and stamp with sim time")
    p.add_argument("--duration", type=float, default=None, help="stop after this many sim seconds")
    p.add_argument("--outcome-seed", type=int, default=0, help="seed of the success draws and sensor noise")
    p.add_argument("--transport", choices=("auto", "cyclonedds", "rclpy"), default="auto",
                   help="rclpy where a ROS 2 installation provides it (auto), else Cyclone DDS")
    p.add_argument("--bite-delay", type=float, default=1.0,
                   help="the person takes the food off the fork once it is held still this long above "
                        "--bite-height (s; negative: never)")
    p.add_argument("--bite-height", type=float, default=0.18, help="fork tip height above the plate for a bite (m)")
    p.add_argument("--home-height", type=float, default=0.26, help="fork tip height above the plate at start (m)")
    a = p.parse_args(argv)
    for name in ("camera_rate", "wrench_rate", "joint_rate", "real_time_factor"):
        v = getattr(a, name)
        if not math.isfinite(v) or v < 0 or (name != "camera_rate" and v == 0):
            p.error(f"--{name.replace('_', '-')} must be a positive number, got {v}")
    return a


def home_pose(sim, height, plate_pixel=(300.0, 200.0)):
    """The pose above the plate: tines straight down, the fork tip ``height`` above the
    plate, shifted sideways so the plate centre appears at ``plate_pixel`` in the wrist
    camera (the forque mount hides the lower right of the view, as on the real robot).
    Returns (q, position error m, orientation error rad)."""
    from .sim import PLATE_TOP

    cx, cy = sim.scene.plate_center
    centre = np.array([cx, cy, PLATE_TOP])
    rot = sim.fork_frame_rotation((0, 0, -1), (0, 1, 0))
    best = None
    for q0 in ([0, 3.0, 1.5, -2.0, 1.4, 0], [0, 2.9, 1.3, 4.2, 1.4, 1.4], [np.pi, 3.1, 1.0, 0, 1.0, 0]):
        q, ep, er = sim.ik((cx, cy, PLATE_TOP + height), rot, q0=np.array(q0, float))
        if best is None or ep + er < best[1] + best[2]:
            best = (q, ep, er)
    tip = np.array([cx, cy, PLATE_TOP + height])
    q = best[0]
    saved = sim.data.qpos.copy()
    for _ in range(6):
        sim.data.qpos[sim.qadr] = q
        import mujoco

        mujoco.mj_kinematics(sim.model, sim.data)
        pos, r = sim.camera_pose()
        pc = r.T @ (centre - pos)
        u = sim.intr.fx * pc[0] / pc[2] + sim.intr.cx
        v = sim.intr.fy * pc[1] / pc[2] + sim.intr.cy
        px = np.array([plate_pixel[0] - u, plate_pixel[1] - v])
        if np.max(np.abs(px)) < 0.5:
            break  # the plate centre is where it should be in the image
        err = px * pc[2] / sim.intr.fx
        # Moving the camera by d (optical x, y) moves the image of a fixed point by -d.
        shift = -(r[:, 0] * err[0] + r[:, 1] * err[1])
        shift[2] = 0.0
        tip = tip + shift
        q, ep, er = sim.ik(tip, rot, q0=q)
        best = (q, ep, er)
    sim.data.qpos[:] = saved
    mujoco.mj_kinematics(sim.model, sim.data)
    return best


def main(argv=None):
    os.environ.setdefault("MUJOCO_GL", "osmesa")
    args = parse_args(sys.argv[1:] if argv is None else argv)
    from . import scene as scene_mod
    from .sim import ARM_JOINTS, BridgeError, Intrinsics, Sim, load_success_table
    from .trajectory_action import INVALID_GOAL, TrajectoryActionServer
    from .transport import RateLimitedLog

    try:
        if args.scene:
            scene = scene_mod.load(args.scene)
        else:
            names = None
            if args.foods:
                from . import foods as foods_mod

                try:
                    # A kind named twice is drawn twice as often (a plate rich in some foods).
                    names = sorted(foods_mod.kind(f).name for f in args.foods.split(",") if f.strip())
                except foods_mod.UnknownFood as e:
                    raise scene_mod.SceneError(f"--foods: {e}") from None
            scene = scene_mod.random_scene(args.seed if args.seed is not None else 0, args.items, food_names=names)
        table = load_success_table(args.success_table)
    except (scene_mod.SceneError, OSError, KeyError) as e:
        print(f"mujoco_bridge: {e}", file=sys.stderr)
        return 2
    domain = os.environ.get("ROS_DOMAIN_ID", "0").strip() or "0"
    if not domain.isdigit() or int(domain) > 232:
        print(f"mujoco_bridge: ROS_DOMAIN_ID={domain!r} is not a domain id (0..232)", file=sys.stderr)
        return 2
    try:
        width, height = (int(x) for x in args.image_size.lower().split("x"))
        if not (16 <= width <= 4096 and 16 <= height <= 4096):
            raise ValueError
    except ValueError:
        print(f"mujoco_bridge: --image-size {args.image_size!r}: expected WIDTHxHEIGHT, 16..4096 each", file=sys.stderr)
        return 2
    intr = Intrinsics(width=width, height=height, fx=Intrinsics().fx * width / 640.0)
    sim = Sim(scene, args.urdf, table, seed=args.outcome_seed, intrinsics=intr,
              bite_delay=args.bite_delay if args.bite_delay >= 0 else None, bite_height=args.bite_height)
    q, ep, er = home_pose(sim, args.home_height)
    sim.set_arm(q)
    sim.step(200)
    sim.tare()
    log = RateLimitedLog()
    tx = make_transport(args.transport, int(domain), args.clock)
    print(f"[INFO] [mujoco_bridge]: {len(scene.items)} items on the plate "
          f"({', '.join(f'{i.food}/{i.placement}' for i in scene.items)}); home pose error "
          f"{ep * 1000:.1f} mm; ROS domain {domain}", file=sys.stderr, flush=True)

    stop = {"flag": False}
    signal.signal(signal.SIGINT, lambda *_: stop.update(flag=True))
    signal.signal(signal.SIGTERM, lambda *_: stop.update(flag=True))
    wall0 = time.monotonic()
    epoch_ns = time.time_ns()
    sim0 = sim.time
    periods = {"cam": 1.0 / args.camera_rate if args.camera_rate > 0 else math.inf,
               "ft": 1.0 / args.wrench_rate, "js": 1.0 / args.joint_rate, "gt": 0.1, "clock": 0.01}
    due = {k: sim.time for k in periods}
    if args.camera_rate == 0:
        due["cam"] = math.inf
    action = TrajectoryActionServer(sim, ARM_JOINTS)
    faults = Faults(action)
    sent_attempts = 0
    sent_bites = 0
    frames = 0

    def now_ns():
        if args.clock:
            return int(round(sim.time * 1e9))
        return epoch_ns + int(round((sim.time - sim0) / args.real_time_factor * 1e9))

    def take_trajectories(fjt=True):
        """Joint trajectory commands, checked between physics steps (a stop takes effect
        on the next 2 ms step, whatever the render and publish rates); the
        FollowJointTrajectory services too when ``fjt`` (every 10 ms: four reader takes on
        every step were a tenth of the bridge's time)."""
        for msg in tx.trajectories():
            pts = [(p.time_from_start.sec + p.time_from_start.nanosec * 1e-9, list(p.positions)) for p in msg.points]
            start = None
            st = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
            if st > 0 and args.clock:
                start = st
            faults.trajectory(sim.time, len(pts))
            try:
                sim.set_trajectory(list(msg.joint_names), pts, start)
            except BridgeError as e:
                log("trajectory", f"trajectory refused, arm holds: {e}")
        if fjt:
            serve_trajectory_action()

    def serve_trajectory_action():
        """FollowJointTrajectory requests, between physics steps like the topic's."""
        for req in tx.fjt_goal_requests():
            st = req.goal.trajectory.header.stamp
            start = st.sec + st.nanosec * 1e-9 if args.clock and (st.sec or st.nanosec) else None
            faults.trajectory(sim.time, len(req.goal.trajectory.points))
            ok, why = action.on_goal(bytes(req.goal_id.uuid), req.goal, start)
            if ok:
                action.active.stamp_ns = now_ns()
            else:
                log("fjt_goal", f"follow_joint_trajectory goal rejected, arm holds: {why}")
            tx.fjt_reply_goal(req, ok, now_ns())
        for req in tx.fjt_cancel_requests():
            code, goals = action.on_cancel(bytes(req.goal_info.goal_id.uuid))
            tx.fjt_reply_cancel(req, code, [(g.goal_id, g.stamp_ns) for g in goals])
        for req in tx.fjt_result_requests():
            for r, g in action.on_result_request(bytes(req.goal_id.uuid), req):
                if g is None:
                    tx.fjt_reply_result(r, 0, INVALID_GOAL, "unknown goal id")
                else:
                    tx.fjt_reply_result(r, g.status, g.error_code, g.error_string)

    def after_step():
        fb = action.step()
        if fb is not None:
            g, desired, actual = fb
            tx.fjt_feedback(g.goal_id, now_ns(), ARM_JOINTS, desired, actual)
        for r, g in action.answers_due():
            tx.fjt_reply_result(r, g.status, g.error_code, g.error_string)
        if action.status_changed:
            action.status_changed = False
            tx.fjt_status([(g.goal_id, g.stamp_ns, g.status) for g in action.goals])

    while not stop["flag"]:
        if args.duration is not None and sim.time - sim0 >= args.duration:
            break
        take_trajectories()
        for text in tx.faults():
            if faults.command(text, sim.time, log) == "reset":
                # Test set-up: every item back in its place, the arm at home, tared.
                sim.reset_items()
                sim.set_arm(q)
                sim.step(100)
                sim.tare()
        for req in tx.tare_requests():
            if req.data:
                sim.tare()
                tx.reply_tare(req, True, "F/T sensor tared")
            else:
                tx.reply_tare(req, True, "bias kept")
        target = sim0 + (time.monotonic() - wall0) * args.real_time_factor
        if args.clock and target - sim.time > MAX_LAG_S:
            # Simulated time: when the machine cannot keep up, slow down rather than
            # catch up in a burst (a burst lets /clock run ahead of the sensor streams).
            wall0 += (target - sim.time - MAX_LAG_S) / args.real_time_factor
            target = sim.time + MAX_LAG_S
        if sim.time >= target:
            time.sleep(min(0.002, sim.model.opt.timestep))
            continue
        steps = 0
        while sim.time < target and steps < 200:
            if steps:
                take_trajectories(fjt=steps % 5 == 0)
            sim.step(1)
            after_step()
            steps += 1
            if sim.time >= due["ft"]:
                w = faults.wrench(sim.time, sim.wrench_sample())
                if w is not None:
                    tx.publish_wrench(now_ns(), w)
                due["ft"] += periods["ft"]
            if sim.time >= due["js"]:
                tx.publish_joints(now_ns(), ARM_JOINTS, sim.q(), sim.qd())
                due["js"] += periods["js"]
            if args.clock and sim.time >= due["clock"]:
                tx.publish_clock(now_ns())
                due["clock"] += periods["clock"]
        if sim.time >= due["cam"]:
            if args.camera_when_still and float(np.max(np.abs(sim.qd()))) > STILL_RAD_S:
                pass  # the arm moves: no frame (--camera-when-still)
            elif not faults.drop_frame():
                rgb, mm = sim.render()
                tx.publish_camera(now_ns(), rgb, mm, sim.intr)
                frames += 1
            # Never queue frames: when rendering fell behind, the next one is due a full
            # period after this one (frames are dropped, never sent in a burst).
            due["cam"] += periods["cam"]
            if due["cam"] <= sim.time:
                due["cam"] = sim.time + periods["cam"]
        while sent_attempts < len(sim.attempts):
            a = sim.attempts[sent_attempts]
            tx.publish_attempt(dataclasses.asdict(a))
            print(f"[INFO] [mujoco_bridge]: skewering attempt on item_{a.item} ({a.food}, {a.environment}): "
                  f"the fork did {a.action} (tilt {math.degrees(a.tilt_rad):.0f} deg, roll {a.roll_deg:.0f} deg), "
                  f"rate {a.rate:.2f}: {'on the fork' if a.success else 'pushed off'}", file=sys.stderr, flush=True)
            # The same, whole, for reports (bench/plates.py joins it with the robot's view).
            print(f"[INFO] [mujoco_bridge]: sim_attempt {json.dumps(dataclasses.asdict(a))}", file=sys.stderr,
                  flush=True)
            sent_attempts += 1
        while sent_bites < len(sim.eaten):
            t, item = sim.eaten[sent_bites]
            print(f"[INFO] [mujoco_bridge]: the person took item_{item} ({sim.items[item].kind.name}) off the fork",
                  file=sys.stderr, flush=True)
            sent_bites += 1
        if sim.time >= due["gt"]:
            tx.publish_truth({**ground_truth(sim), **faults.report()})
            due["gt"] += periods["gt"]
    wall = time.monotonic() - wall0
    print(f"[INFO] [mujoco_bridge]: stopped: {sim.time - sim0:.1f} s simulated in {wall:.1f} s, "
          f"{frames} camera frames, {len(sim.attempts)} skewering attempts", file=sys.stderr, flush=True)
    return 0


class Faults:
    """Faults injected for tests through ``/sim/faults`` (std_msgs/String, JSON):
    ``{"wrench": "silent"}`` stops the F/T stream, ``{"wrench": "normal"}`` restarts it,
    ``{"spike_n": 30, "spike_s": 0.05}`` adds that force along the sensor's z for that
    long; ``{"fjt": "reject" | "abort" | "normal"}`` makes the FollowJointTrajectory server
    reject goals, abort the running one, or behave again (trajectory_action.py);
    ``{"camera_drop": 0.5}`` leaves out that fraction of camera frames; ``{"reset": true}`` (test set-up) puts the items back and the arm at home. The ground truth reports when each began and the trajectories received since
    (sim time, number of points), so a test can measure the stop delay."""

    def __init__(self, action=None):
        self.action = action
        self.silent = False
        self.spike = None  # (until, newtons)
        self.camera_drop = 0.0  # fraction of camera frames not published
        self._drop_rng = random.Random(0)
        self.log: list[dict] = []
        self.received: list[list] = []

    def command(self, text, t, log):
        try:
            doc = json.loads(text)
            if not isinstance(doc, dict):
                raise ValueError("not a JSON object")
            if doc.get("reset") is True:
                self.silent, self.spike, self.log, self.received = False, None, [], []
                if self.action is not None:
                    self.action.reject_all = False
                self.camera_drop = 0.0
                print(f"[INFO] [mujoco_bridge]: reset at {t:.3f} s: items back, arm at home", file=sys.stderr,
                      flush=True)
                return "reset"
            if "wrench" in doc:
                if doc["wrench"] not in ("silent", "normal"):
                    raise ValueError(f"wrench: {doc['wrench']!r} is not silent or normal")
                self.silent = doc["wrench"] == "silent"
                self.log.append({"kind": f"wrench_{doc['wrench']}", "t": round(t, 4)})
            if "fjt" in doc:
                if self.action is None:
                    raise ValueError("fjt: no FollowJointTrajectory server")
                self.action.fault(str(doc["fjt"]))
                self.log.append({"kind": f"fjt_{doc['fjt']}", "t": round(t, 4)})
            if "camera_drop" in doc:
                p = float(doc["camera_drop"])
                if not 0.0 <= p <= 1.0:
                    raise ValueError("camera_drop must be in [0, 1]")
                self.camera_drop = p
                self.log.append({"kind": "camera_drop", "t": round(t, 4), "p": p})
            if "spike_n" in doc:
                n, dur = float(doc["spike_n"]), float(doc.get("spike_s", 0.05))
                if not (math.isfinite(n) and math.isfinite(dur) and 0 < dur <= 10):
                    raise ValueError("spike_n and spike_s must be finite, 0 < spike_s <= 10")
                self.spike = (t + dur, n)
                self.log.append({"kind": "spike", "t": round(t, 4), "n": n})
            self.received = []
            print(f"[INFO] [mujoco_bridge]: fault injected at {t:.3f} s: {doc}", file=sys.stderr, flush=True)
            return "fault"
        except (ValueError, TypeError, KeyError) as e:
            log("faults", f"fault command ignored: {e}: {text[:200]!r}")
            return None

    def drop_frame(self):
        return self.camera_drop > 0 and self._drop_rng.random() < self.camera_drop

    def wrench(self, t, w):
        if self.silent:
            return None
        if self.spike is not None:
            if t <= self.spike[0]:
                w = w.copy()
                w[2] += self.spike[1]
            else:
                self.spike = None
        return w

    def trajectory(self, t, points):
        if self.log and len(self.received) < 50:
            self.received.append([round(t, 4), points])

    def report(self):
        return {"faults": self.log[-10:], "trajectories_since_fault": self.received}


def make_transport(choice, domain, clock):
    from .transport import Transport

    if choice in ("auto", "rclpy"):
        try:
            from .transport_rclpy import RclpyTransport

            return RclpyTransport(domain, clock=clock)
        except ImportError:
            if choice == "rclpy":
                raise
    return Transport(domain, clock=clock)


def ground_truth(sim) -> dict:
    items = []
    for i, spec in enumerate(sim.scene.items):
        p, r = sim.body_pose(sim.item_body[i])
        yaw = math.degrees(math.atan2(r[1, 0], r[0, 0]))
        items.append({"id": f"item_{i}", "food": spec.food, "placement": spec.placement,
                      "position": [round(float(x), 5) for x in p], "yaw_deg": round(yaw, 2),
                      "environment": sim.environment(i), "attached": i in sim.attached,
                      "eaten": sim.is_eaten(i),
                      "box_px": sim.item_box_px(i)})
    return {"time": round(sim.time, 4), "items": items, "attempts": len(sim.attempts),
            "eaten": len(sim.eaten)}


if __name__ == "__main__":
    sys.exit(main())
