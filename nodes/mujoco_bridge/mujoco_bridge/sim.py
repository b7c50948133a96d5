"""The simulated robot: the JACO + forque URDF in MuJoCo on a table with a plate and food,
a wrist camera with the D415's intrinsics, a 6-axis F/T sensor at the forque, position
servos that follow joint trajectories within the joint and speed limits, and skewering.

Skewering: contact forces come from MuJoCo. When the fork presses on an item with at least
that food's skewering force, the attempt is decided: the fork's actual tilt and roll
against the item's axis at contact are mapped to the nearest of the six actions, the
item's actual environment is measured from the scene geometry, and success is drawn from
the measured success rate of (food, environment, action). Success welds the item to the
fork (it lifts with it); failure pushes it aside. One touch is one attempt: an item is
decided again only after the fork has left it and touched it anew.

The environment an attempt draws from is the one the item was in just before the fork
touched it: every item's environment is measured at rest (every ``ENV_PERIOD_S`` while the
fork does not touch it) and the last measurement before the first touch is the one used.
Stacking is geometry, not height: an item lies on a stack when its centre is over a
lettuce bed or it rests on another item, so pressing a piece into its bed does not make it
isolated. The beds are part of the plate, not food items. Nothing of this is told to the robot
side: it sees only the camera and the wrench. ``attempts`` records every decision. Each
draw has its own generator seeded by (outcome seed, item, attempt on that item), so the
outcomes of a run do not depend on timing or on the sensor noise drawn before.

The person's bite: food held on the fork high above the plate (``bite_height`` over the
plate surface) and still for ``bite_delay`` seconds is taken off the fork and leaves the
scene (``eaten``), as when the arm brings the bite back to the person.

Action conventions (shared with arm control): the sim's forque has straight tines; an
action is known by the tines' tilt from vertical, VS 0, TV 0.5 rad (the lab's extra 0.5 rad
about the fork's x axis), TA 1.1 rad (tines nearly horizontal on a diagonal approach), and
by the roll of the tine row against the item's major axis (0 or 90 deg).
"""

import math
import tempfile
import time
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

import mujoco
import numpy as np

from . import foods
from .scene import Scene

ARM_JOINTS = [f"j2n6s200_joint_{i}" for i in range(1, 7)]
ACTIONS = ["VS0", "VS90", "TV0", "TV90", "TA0", "TA90"]
TILTS = {"VS": 0.0, "TV": 0.5, "TA": 1.1}
ENVIRONMENTS = {1: "isolated", 2: "wall", 3: "stack"}
PLATE_TOP = 0.010  # plate surface height above the table (m)
BED_HALF = 0.003  # lettuce bed half-thickness (m)
RIM_HEIGHT = 0.018
RIM_WIDTH = 0.02
NEAR_RIM_M = 0.01  # an item whose surface comes this close to the rim is at the wall
FT_BODY = "forque_ft_sensor"
TIP_BODY = "forkTip"
CAMERA_BODY = "camera_color_optical_frame"


class BridgeError(ValueError):
    """A command the simulated robot refuses (the message says why; the arm holds)."""


@dataclass
class Intrinsics:
    width: int = 640
    height: int = 480
    fx: float = 615.0

    @property
    def fy(self) -> float:
        return self.fx

    @property
    def cx(self) -> float:
        return (self.width - 1) / 2.0

    @property
    def cy(self) -> float:
        return (self.height - 1) / 2.0

    @property
    def fovy_deg(self) -> float:
        return math.degrees(2 * math.atan(self.height / 2.0 / self.fx))


ENV_PERIOD_S = 0.05  # how often the resting environment of each item is measured (s)


@dataclass
class Attempt:
    """One decided skewering attempt (ground truth for tests and reports)."""

    time: float
    item: int
    food: str
    environment: str  # measured just before the fork first touched the item
    action: str
    tilt_rad: float
    roll_deg: float
    rate: float
    success: bool
    force_n: float
    # What the measurement at the moment of the decision would say (the fork pressing the
    # item): kept to show the difference, never drawn from.
    environment_now: str = ""
    wall_time: float = 0.0  # time.time() at the decision, to join with the robot's log
    best_rate: float = 0.0  # the best action's rate for this food in this environment
    best_action: str = ""
    placement: str = ""  # what the scene file says
    # Items still on the fork when it touched this one (the person had not taken the last
    # bite yet: the next try came too soon).
    on_fork: list = field(default_factory=list)
    # The roll against the item's axis as it lay when the fork first touched it (the item
    # may turn under the pressing fork before the decision).
    roll_at_touch_deg: float = 0.0


@dataclass
class Trajectory:
    start: float
    times: np.ndarray  # absolute sim times of the points
    points: np.ndarray  # (n, 6) in ARM_JOINTS order
    q0: np.ndarray  # command at the start

    def __post_init__(self):
        # The knots with the start, for the interpolation of every physics step.
        self.knot_t = np.concatenate([[self.start], self.times])
        self.knot_q = np.vstack([self.q0, self.points])


def _sub(parent, tag, **attrs):
    e = ET.SubElement(parent, tag)
    for k, v in attrs.items():
        e.set(k, v if isinstance(v, str) else " ".join(f"{x:.6g}" for x in np.ravel(v)))
    return e


def load_success_table(path) -> dict:
    """food -> environment -> action -> rate, from config/food_success_rates.yaml."""
    import yaml

    doc = yaml.safe_load(Path(path).read_text())
    table = {}
    for food, envs in doc["foods"].items():
        table[food] = {}
        for env, actions in envs.items():
            table[food][env] = {a: float(actions[a]["rate"]) for a in ACTIONS}
    return table


class Sim:
    def __init__(self, scene: Scene, urdf: str | Path, success_table: dict, seed: int = 0,
                 timestep: float = 0.002, intrinsics: Intrinsics | None = None,
                 ft_noise: tuple = (0.03, 0.0015), bite_delay: float | None = 1.0,
                 bite_height: float = 0.18):
        self.scene = scene
        self.seed = seed
        self.rng = np.random.default_rng(seed)
        self.bite_delay = bite_delay
        self.bite_height = bite_height
        self.table = success_table
        self.intr = intrinsics or Intrinsics()
        self.ft_noise = ft_noise
        self.beds: list[tuple] = []  # (x, y, semi-axis a, semi-axis b, yaw rad) in the world
        item_rng = np.random.default_rng(scene.seed * 7919 + 1)
        self.items = [foods.make_item(it.food, item_rng) for it in scene.items]
        self.xml = self._build_xml(Path(urdf), timestep)
        self.model = mujoco.MjModel.from_xml_string(self.xml)
        self.data = mujoco.MjData(self.model)
        self._rest_items_on_support()
        m = self.model
        self.qadr = np.array([m.jnt_qposadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, j)] for j in ARM_JOINTS])
        self.dadr = np.array([m.jnt_dofadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, j)] for j in ARM_JOINTS])
        jids = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, j) for j in ARM_JOINTS]
        self.limited = np.array([bool(m.jnt_limited[j]) for j in jids])
        self.lower = np.array([m.jnt_range[j][0] if m.jnt_limited[j] else -np.inf for j in jids])
        self.upper = np.array([m.jnt_range[j][1] if m.jnt_limited[j] else np.inf for j in jids])
        self.vmax = np.array(self._velocity_limits)
        self.ft_body = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, FT_BODY)
        self.tip_body = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, TIP_BODY)
        self.cam_id = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_CAMERA, "wrist")
        self.item_body = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, f"item_{i}") for i in range(len(self.items))]
        self.item_weld = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_EQUALITY, f"grasp_{i}") for i in range(len(self.items))]
        self.fork_bodies = self._subtree(self.ft_body)
        self.fork_geoms = {g for g in range(m.ngeom) if m.geom_bodyid[g] in self.fork_bodies}
        self.geom_item = {g: self.item_body.index(m.geom_bodyid[g]) for g in range(m.ngeom) if m.geom_bodyid[g] in self.item_body}
        self.item_geoms = [[g for g, it in self.geom_item.items() if it == i] for i in range(len(self.items))]
        self.rim_geoms = [g for g in range(m.ngeom)
                          if (mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, g) or "").startswith("rim_")]
        self.f_sensor = m.sensor_adr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SENSOR, "ft_force")]
        self.t_sensor = m.sensor_adr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SENSOR, "ft_torque")]
        self.cmd = np.zeros(6)
        self.traj: Trajectory | None = None
        self.attached: set[int] = set()
        self.eaten: list[tuple[float, int]] = []  # (time, item) of each bite taken
        self._item_alpha = {g: float(m.geom_rgba[g][3]) for g in self.geom_item}
        self._still_since: float | None = None
        self.decided: dict[int, float] = {}  # item -> time of its last decision
        self.decided_this_touch: set[int] = set()  # items decided since the fork last touched them
        self.attempts: list[Attempt] = []
        self.press: dict[int, float] = {}  # item -> fork contact normal force this step
        self.contact_since: dict[int, float] = {}  # item -> when the fork first touched it
        self.rest_env: dict[int, str] = {}  # item -> environment at its last measurement at rest
        self.touch_env: dict[int, str] = {}  # item -> its resting environment when the fork touched it
        self.touch_axis: dict[int, np.ndarray] = {}  # item -> its major axis (world) when the fork touched it
        self._env_due = 0.0
        self._wrench_sum = np.zeros(6)  # wrench summed over the steps since the last sample
        self._wrench_n = 0
        self.bias = np.zeros(6)
        self._renderer = None
        self._depth_renderer = None
        mujoco.mj_forward(m, self.data)

    # --- model ---------------------------------------------------------------------------

    def _build_xml(self, urdf: Path, timestep: float) -> str:
        base = mujoco.MjModel.from_xml_path(str(urdf))
        self._velocity_limits = self._urdf_velocity_limits(urdf)
        with tempfile.TemporaryDirectory() as d:
            p = Path(d) / "arm.xml"
            mujoco.mj_saveLastXML(str(p), base)
            root = ET.fromstring(p.read_text())
        # MuJoCo writes its XML with 6 significant digits: joint_3's lower limit
        # 0.3316125578789226 comes back as 0.331613, 0.44 urad inside the URDF's. Arm
        # control plans to the URDF's limits (IK clamps a joint exactly onto one), so the
        # rounded range refused its trajectories ("outside the joint limits") and the arm
        # held where it was. The ranges are the URDF's, to the bit.
        for name, (lo, hi) in self._urdf_position_limits(urdf).items():
            for j in root.iter("joint"):
                if j.get("name") == name and j.get("range") is not None:
                    j.set("range", f"{lo!r} {hi!r}")
        for tag in ("option", "visual"):
            for e in root.findall(tag):
                root.remove(e)
        opt = ET.Element("option", timestep=f"{timestep}", integrator="implicitfast", cone="elliptic")
        root.insert(0, opt)
        vis = ET.Element("visual")
        _sub(vis, "quality", shadowsize="0", offsamples="0")
        _sub(vis, "global", offwidth=str(self.intr.width), offheight=str(self.intr.height))
        _sub(vis, "headlight", ambient="0.35 0.35 0.35", diffuse="0.55 0.55 0.55", specular="0.05 0.05 0.05")
        _sub(vis, "map", znear="0.01", zfar="50")
        root.insert(1, vis)
        world = root.find("worldbody")
        # Gravity compensation on the arm (the JACO's controller compensates gravity).
        for b in world.iter("body"):
            b.set("gravcomp", "1")
        fork_names = set()
        for b in world.iter("body"):
            if b.get("name") == FT_BODY:
                for c in b.iter("body"):
                    fork_names.add(c.get("name"))
                fork_names.add(FT_BODY)
        for b in world.iter("body"):
            n = b.get("name")
            if n == CAMERA_BODY:
                _sub(b, "camera", name="wrist", pos="0 0 0", quat="0 1 0 0", fovy=f"{self.intr.fovy_deg:.6f}")
            if n == FT_BODY:
                _sub(b, "site", name="ft_site", pos="0 0 0", size="0.005")
        _sub(world, "light", pos="0.45 0 1.5", dir="0 0 -1", castshadow="false", diffuse="0.5 0.5 0.5")
        # Table (top at z = 0) and plate.
        _sub(world, "geom", name="table", type="box", pos="0.45 0 -0.02", size="0.7 0.7 0.02", rgba="0.55 0.42 0.30 1")
        cx, cy = self.scene.plate_center
        R = self.scene.plate_radius
        plate = _sub(world, "body", name="plate", pos=f"{cx} {cy} 0")
        _sub(plate, "geom", name="plate_base", type="cylinder", size=f"{R + RIM_WIDTH} {PLATE_TOP / 2}",
             pos=f"0 0 {PLATE_TOP / 2}", rgba="0.96 0.96 0.94 1")
        n_rim = 48
        for k in range(n_rim):
            a = 2 * math.pi * k / n_rim
            seg = (R + RIM_WIDTH / 2) * math.pi / n_rim * 1.05
            _sub(plate, "geom", name=f"rim_{k}", type="box",
                 size=f"{RIM_WIDTH / 2} {seg:.5f} {RIM_HEIGHT / 2}",
                 pos=f"{(R + RIM_WIDTH / 2) * math.cos(a):.5f} {(R + RIM_WIDTH / 2) * math.sin(a):.5f} {PLATE_TOP + RIM_HEIGHT / 2 - 0.002}",
                 euler=f"0 0 {a:.5f}", rgba="0.93 0.93 0.91 1")
        asset = root.find("asset")
        if asset is None:
            asset = ET.SubElement(root, "asset")
        equality = root.find("equality")
        if equality is None:
            equality = ET.SubElement(root, "equality")
        for i, (spec, item) in enumerate(zip(self.scene.items, self.items)):
            hx, hy, hz = item.half_extents
            z = PLATE_TOP + hz + 0.0005
            if spec.placement == "stack":
                bed = foods.make_item("lettuce", np.random.default_rng(i + 100))
                bx, by = max(hx, hy) * 1.6 + 0.01, max(hx, hy) * 1.3 + 0.008
                self.beds.append((cx + spec.x, cy + spec.y, bx, by, math.radians(spec.yaw_deg + 20)))
                # What the camera sees is a lettuce leaf (an ellipsoid, no contacts); what the
                # food rests on is a flat disc as high as the leaf's top, hidden from the
                # camera (geom group 3): a piece sits where it was put instead of creeping
                # down the ellipsoid's slope and off its bed.
                _sub(plate, "geom", name=f"bed_{i}", type="ellipsoid", size=f"{bx} {by} {BED_HALF}",
                     pos=f"{spec.x} {spec.y} {PLATE_TOP + BED_HALF * 0.6}", contype="0", conaffinity="0",
                     euler=f"0 0 {math.radians(spec.yaw_deg + 20):.4f}", rgba=" ".join(f"{c:.3f}" for c in bed.parts[0].rgba))
                _sub(plate, "geom", name=f"bed_{i}_support", type="cylinder", size=f"{by} {BED_HALF}",
                     pos=f"{spec.x} {spec.y} {PLATE_TOP + BED_HALF * 0.6}", group="3", rgba="0.5 0.8 0.35 1")
                z += BED_HALF * 1.6
            body = _sub(world, "body", name=f"item_{i}", pos=f"{cx + spec.x} {cy + spec.y} {z}",
                        euler=f"0 0 {math.radians(spec.yaw_deg):.5f}")
            _sub(body, "freejoint", name=f"item_{i}_free")
            _sub(body, "inertial", pos="0 0 0", mass=f"{item.mass:.5f}",
                 diaginertia=" ".join(f"{item.mass / 3 * (a * a + b * b):.3e}" for a, b in ((hy, hz), (hx, hz), (hx, hy))))
            # Rolling friction (condim 6): real food sits where it was put; a MuJoCo
            # capsule, sphere or ellipsoid without it rolls off its bed or across the plate.
            contact = dict(friction="0.8 0.02 0.02", condim="6", solref="0.004 1", mass="0")
            for j, part in enumerate(item.parts):
                _sub(body, "geom", name=f"item_{i}_{j}", type=part.kind,
                     size=" ".join(f"{s:.5f}" for s in part.size), pos=" ".join(f"{p:.5f}" for p in part.pos),
                     euler=" ".join(f"{math.radians(e):.5f}" for e in part.euler),
                     rgba=" ".join(f"{c:.3f}" for c in part.rgba), **contact)
            _sub(equality, "weld", name=f"grasp_{i}", body1=TIP_BODY, body2=f"item_{i}", active="false",
                 solref="0.01 1")
        actuator = root.find("actuator")
        if actuator is None:
            actuator = ET.SubElement(root, "actuator")
        for j in ARM_JOINTS:
            _sub(actuator, "position", name=f"servo_{j}", joint=j, kp="400", kv="30")
        sensor = root.find("sensor")
        if sensor is None:
            sensor = ET.SubElement(root, "sensor")
        _sub(sensor, "force", name="ft_force", site="ft_site")
        _sub(sensor, "torque", name="ft_torque", site="ft_site")
        # Joint damping and armature for stable servos.
        for jn in world.iter("joint"):
            if jn.get("name") in ARM_JOINTS:
                jn.set("damping", "2")
                jn.set("armature", "0.05")
        return ET.tostring(root, encoding="unicode")

    def _rest_items_on_support(self) -> None:
        """Lowers (or raises) each item so that its lowest geom point is 0.5 mm above what
        it rests on (the plate, or its bed's top): an item whose parts do not fill its
        nominal box (a floret's stem and buds) would otherwise drop and tumble at the start."""
        m, d = self.model, self.data
        mujoco.mj_forward(m, d)
        signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], float)
        for i, spec in enumerate(self.scene.items):
            body = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, f"item_{i}")
            lowest = math.inf
            for g in range(m.ngeom):
                if m.geom_bodyid[g] != body:
                    continue
                c, half = m.geom_aabb[g][:3], m.geom_aabb[g][3:]
                r = d.geom_xmat[g].reshape(3, 3)
                lowest = min(lowest, float(((c + signs * half) @ r.T + d.geom_xpos[g])[:, 2].min()))
            support = PLATE_TOP + (BED_HALF * 1.6 if spec.placement == "stack" else 0.0)
            adr = m.jnt_qposadr[m.body_jntadr[body]]
            shift = support + 0.0005 - lowest
            m.qpos0[adr + 2] += shift
            d.qpos[adr + 2] += shift
        mujoco.mj_forward(m, d)

    @staticmethod
    def _urdf_position_limits(urdf: Path) -> dict:
        """Each limited (revolute) joint's URDF lower and upper limit, rad, as written."""
        out = {}
        for j in ET.parse(urdf).getroot().iter("joint"):
            lim = j.find("limit")
            if j.get("type") == "revolute" and lim is not None and lim.get("lower") is not None:
                out[j.get("name")] = (float(lim.get("lower")), float(lim.get("upper")))
        return out

    @staticmethod
    def _urdf_velocity_limits(urdf: Path) -> list:
        root = ET.parse(urdf).getroot()
        out = []
        for name in ARM_JOINTS:
            j = root.find(f"joint[@name='{name}']")
            lim = j.find("limit") if j is not None else None
            if lim is None or lim.get("velocity") is None:
                raise BridgeError(f"{urdf}: joint {name} has no velocity limit")
            out.append(float(lim.get("velocity")))
        return out

    def _subtree(self, root_body: int) -> set:
        m = self.model
        out = {root_body}
        for b in range(m.nbody):
            p = b
            while p > 0:
                if p == root_body:
                    out.add(b)
                    break
                p = m.body_parentid[p]
        return out

    # --- state ---------------------------------------------------------------------------

    @property
    def time(self) -> float:
        return float(self.data.time)

    def q(self) -> np.ndarray:
        return self.data.qpos[self.qadr].copy()

    def qd(self) -> np.ndarray:
        return self.data.qvel[self.dadr].copy()

    def set_arm(self, q) -> None:
        """Teleport the arm (setup and tests only) and hold it there."""
        q = np.asarray(q, float)
        self.data.qpos[self.qadr] = q
        self.data.qvel[self.dadr] = 0
        self.cmd = q.copy()
        self.data.ctrl[:6] = q
        self.traj = None
        mujoco.mj_forward(self.model, self.data)

    def body_pose(self, body: int):
        return self.data.xpos[body].copy(), self.data.xmat[body].reshape(3, 3).copy()

    # --- trajectories --------------------------------------------------------------------

    def set_trajectory(self, joint_names, points, start_time: float | None = None) -> None:
        """Replace the current trajectory. ``points``: [(time_from_start s, positions)].
        Raises BridgeError (and keeps the arm where it is) when the command is invalid."""
        names = list(joint_names)
        if sorted(names) != sorted(ARM_JOINTS):
            unknown = sorted(set(names) - set(ARM_JOINTS))
            missing = sorted(set(ARM_JOINTS) - set(names))
            raise BridgeError(f"trajectory joint names {names} do not match the arm's "
                              f"(unknown {unknown}, missing {missing})")
        if not points:
            raise BridgeError("empty trajectory rejected (it does not stop the arm; send a one-point "
                              "trajectory at the current position to stop)")
        order = [names.index(j) for j in ARM_JOINTS]
        times, qs = [], []
        last = -1.0
        for k, (t, pos) in enumerate(points):
            if not math.isfinite(t) or t <= last or t < 0:
                raise BridgeError(f"point {k}: time_from_start {t} s is not after the previous point's")
            if len(pos) != len(names):
                raise BridgeError(f"point {k}: {len(pos)} positions for {len(names)} joints")
            q = np.array([pos[i] for i in order], float)
            if not np.all(np.isfinite(q)):
                raise BridgeError(f"point {k}: positions contain NaN or infinity")
            bad = [ARM_JOINTS[j] for j in range(6) if self.limited[j] and not (self.lower[j] - 1e-9 <= q[j] <= self.upper[j] + 1e-9)]
            if bad:
                raise BridgeError(f"point {k}: {', '.join(bad)} outside the joint limits")
            times.append(t)
            qs.append(q)
            last = t
        start = self.time if start_time is None or start_time < self.time else start_time
        self.traj = Trajectory(start, start + np.array(times), np.array(qs), self.cmd.copy())

    def _desired(self) -> np.ndarray:
        tr = self.traj
        if tr is None:
            return self.cmd
        t = self.time
        if t <= tr.start:
            return tr.q0
        ts, qs = tr.knot_t, tr.knot_q
        if t >= ts[-1]:
            return qs[-1]
        k = int(np.searchsorted(ts, t, side="right")) - 1
        a = (t - ts[k]) / (ts[k + 1] - ts[k])
        return qs[k] + a * (qs[k + 1] - qs[k])

    # --- stepping ------------------------------------------------------------------------

    def step(self, n: int = 1) -> None:
        m, d = self.model, self.data
        dt = m.opt.timestep
        for _ in range(n):
            want = self._desired()
            step_max = self.vmax * dt * 0.98
            self.cmd = self.cmd + np.clip(want - self.cmd, -step_max, step_max)
            d.ctrl[:6] = self.cmd
            mujoco.mj_step(m, d)
            # The sensor's force and torque, summed in place (negated in wrench_sample).
            self._wrench_sum[:3] += d.sensordata[self.f_sensor:self.f_sensor + 3]
            self._wrench_sum[3:] += d.sensordata[self.t_sensor:self.t_sensor + 3]
            self._wrench_n += 1
            if self.time >= self._env_due:
                self._measure_resting()
                self._env_due = self.time + ENV_PERIOD_S
            self._check_skewer()
            self._check_bite()

    def _check_skewer(self) -> None:
        m, d = self.model, self.data
        press: dict[int, float] = {}
        # The fork pressing down on a support (the plate, a lettuce bed): (height, force).
        down: list[tuple[float, float]] = []
        f6 = np.zeros(6)
        for c in range(d.ncon):
            con = d.contact[c]
            g1, g2 = con.geom1, con.geom2
            if (g1 in self.fork_geoms) == (g2 in self.fork_geoms):
                continue
            other = g2 if g1 in self.fork_geoms else g1
            mujoco.mj_contactForce(m, d, c, f6)
            if other in self.geom_item:
                item = self.geom_item[other]
                press[item] = press.get(item, 0.0) + abs(f6[0])
            elif abs(con.frame[2]) > 0.7:
                down.append((float(con.pos[2]), abs(f6[0])))
        self.press = press
        for item in list(self.contact_since):
            if item not in press:
                del self.contact_since[item]
                self.touch_env.pop(item, None)
                self.touch_axis.pop(item, None)
                self.decided_this_touch.discard(item)
        for item, force in press.items():
            # One touch, one draw: a fork held against an item it failed to skewer (a
            # stopped arm, a piece pinned at the rim) does not draw again every second.
            if item in self.attached or item in self.decided_this_touch:
                continue
            if item not in self.contact_since:
                self.contact_since[item] = self.time
                self.touch_env[item] = self.rest_env.get(item) or self.measure_environment(item)
                self.touch_axis[item] = self.body_pose(self.item_body[item])[1][:, 0].copy()
            last = self.decided.get(item)
            if last is not None and self.time - last < 1.0:
                continue
            if down and self._tip_inside(item, below_top=False):
                # A fork on a thin piece (a leaf on its bed) also presses on what lies
                # under the piece, and that force goes through the piece. Without it a
                # fork stopped at 25 N on a spinach leaf had pressed the leaf itself with
                # 1.5 N and the bed with 17 N, its tip never below the leaf's top, and
                # the try was "no contact" (plate 300018, three times).
                z_item = self.body_pose(self.item_body[item])[0][2]
                force += sum(f for z, f in down if z < z_item)
            if force >= self.items[item].kind.skewer_force_n:
                self._decide(item, force)
            elif self.time - self.contact_since[item] >= 0.15 and self._tip_inside(item):
                # A light item is pushed rather than pressed (a diagonal approach): the
                # attempt is decided once the tines have moved into its volume.
                self._decide(item, force)

    def _tip_inside(self, item: int, below_top: bool = True) -> bool:
        """Whether the fork tip lies within the item's footprint (and, with ``below_top``,
        below its top)."""
        hx, hy, hz = self.items[item].half_extents
        p_item, r_item = self.body_pose(self.item_body[item])
        p_tip, _ = self.body_pose(self.tip_body)
        local = r_item.T @ (p_tip - p_item)
        over = abs(local[0]) <= hx + 0.005 and abs(local[1]) <= hy + 0.005
        return over and (not below_top or local[2] <= hz)

    # --- skewering -----------------------------------------------------------------------

    def fork_axes(self):
        """(tine direction, tine-row direction) in the world frame."""
        p_ft, _ = self.body_pose(self.ft_body)
        p_tip, r_tip = self.body_pose(self.tip_body)
        tine = p_tip - p_ft
        tine /= np.linalg.norm(tine)
        # The tine row: spread of the fork geoms near the tip, perpendicular to the tines.
        centers = np.array([self.data.geom_xpos[g] for g in self.fork_geoms
                            if np.linalg.norm(self.data.geom_xpos[g] - p_tip) < 0.04])
        if len(centers) >= 2:
            c = centers - centers.mean(axis=0)
            c -= np.outer(c @ tine, tine)
            row = np.linalg.svd(c)[2][0]
        else:
            row = r_tip[:, 0]
        row -= tine * (row @ tine)
        return tine, row / np.linalg.norm(row)

    def classify(self, item: int, axis=None):
        """(action, tilt rad, roll deg) of the fork against ``item``'s major axis (``axis``,
        world frame; default: the item's axis now)."""
        tine, row = self.fork_axes()
        tilt = math.acos(float(np.clip(-tine[2], -1, 1)))
        base = min(TILTS, key=lambda k: abs(TILTS[k] - tilt))
        if axis is None:
            axis = self.body_pose(self.item_body[item])[1][:, 0]
        a = np.array([axis[0], axis[1]])
        b = np.array([row[0], row[1]])
        if np.linalg.norm(a) < 1e-6 or np.linalg.norm(b) < 1e-6:
            roll = 0.0
        else:
            cosang = abs(a @ b) / (np.linalg.norm(a) * np.linalg.norm(b))
            roll = math.degrees(math.acos(float(np.clip(cosang, 0, 1))))
        return f"{base}{0 if roll < 45 else 90}", tilt, roll

    def _measure_resting(self) -> None:
        """The environment of every item the fork is not touching (nor holding)."""
        for i in range(len(self.items)):
            if i in self.attached or i in self.contact_since or self.is_eaten(i):
                continue
            self.rest_env[i] = self.measure_environment(i)

    def environment(self, item: int) -> str:
        """The item's environment as placed: while the fork touches it, the one measured
        just before the touch; otherwise the last measurement at rest."""
        if item in self.contact_since and item in self.touch_env:
            return self.touch_env[item]
        return self.rest_env.get(item) or self.measure_environment(item)

    def on_bed(self, item: int) -> bool:
        """Whether the item's centre lies over one of the plate's lettuce beds."""
        p, _ = self.body_pose(self.item_body[item])
        for bx, by, a, b, yaw in self.beds:
            dx, dy = p[0] - bx, p[1] - by
            u = dx * math.cos(yaw) + dy * math.sin(yaw)
            v = -dx * math.sin(yaw) + dy * math.cos(yaw)
            if (u / a) ** 2 + (v / b) ** 2 <= 1.0 and p[2] > PLATE_TOP:
                return True
        return False

    def measure_environment(self, item: int) -> str:
        """Where the item is now, from the geometry: stack (over a lettuce bed, or resting
        on food), wall (rim or touching food), isolated."""
        hx, hy, hz = self.items[item].half_extents
        p, _ = self.body_pose(self.item_body[item])
        bottom = p[2] - hz
        if self.on_bed(item):
            return "stack"
        if bottom > PLATE_TOP + 0.003 and self._rests_on_food(item):
            return "stack"
        if self.near_rim(item):
            return "wall"
        for j, other in enumerate(self.items):
            if j == item or j in self.attached:
                continue
            q, _ = self.body_pose(self.item_body[j])
            # The footprints' bounding circles first (a box's corner is hypot(hx, hy) out).
            gap = math.hypot(q[0] - p[0], q[1] - p[1]) - math.hypot(hx, hy) - math.hypot(*other.half_extents[:2])
            if gap < 0.005 and abs(q[2] - p[2]) < 0.03 and self._surface_gap(item, j) < 0.005:
                return "wall"
        return "isolated"

    def near_rim(self, item: int) -> bool:
        """Whether the item's surface comes within ``NEAR_RIM_M`` of the rim, the robot's own
        near-rim rule (DESIGN.md: any item pixel within 1 cm of the rim). This was once the
        item's bounding circle (centre distance + half-length), which put a stick lying
        along the rim 2 cm inside it at the wall: 14 of the 20 items at rest the robot called
        isolated at the wall were 1.0..1.9 cm from the rim (150 plates, seeds 430001..)."""
        hx, hy, _ = self.items[item].half_extents
        p, _ = self.body_pose(self.item_body[item])
        cx, cy = self.scene.plate_center
        if math.hypot(p[0] - cx, p[1] - cy) + math.hypot(hx, hy) < self.scene.plate_radius - NEAR_RIM_M:
            return False  # not even the footprint's bounding circle reaches that far
        return self._geoms_gap(self.item_geoms[item], self.rim_geoms, NEAR_RIM_M) < NEAR_RIM_M

    def _surface_gap(self, a: int, b: int) -> float:
        """The smallest distance between the geoms of items ``a`` and ``b`` (m; up to 1 cm)."""
        return self._geoms_gap(self.item_geoms[a], self.item_geoms[b], 0.01)

    def _geoms_gap(self, geoms_a, geoms_b, up_to: float) -> float:
        """The smallest distance between any geom of ``geoms_a`` and any of ``geoms_b`` (m;
        ``up_to`` when none is closer)."""
        m, d = self.model, self.data
        fromto = np.zeros(6)
        return min((mujoco.mj_geomDistance(m, d, g1, g2, up_to, fromto) for g1 in geoms_a for g2 in geoms_b),
                   default=up_to)

    def _rests_on_food(self, item: int) -> bool:
        """Whether one of the item's geoms touches a lower item's geom."""
        d = self.data
        z = self.body_pose(self.item_body[item])[0][2]
        for c in range(d.ncon):
            g1, g2 = d.contact[c].geom1, d.contact[c].geom2
            a, b = self.geom_item.get(g1), self.geom_item.get(g2)
            other = b if a == item else a if b == item else None
            if other is not None and other != item and self.body_pose(self.item_body[other])[0][2] < z:
                return True
        return False

    def _decide(self, item: int, force: float) -> None:
        action, tilt, roll = self.classify(item)
        roll_touch = self.classify(item, self.touch_axis.get(item))[2]
        env = self.environment(item)
        food = self.items[item].kind.name
        rate = self.table[food][env][action]
        nth = sum(1 for a in self.attempts if a.item == item)
        draw = np.random.default_rng([self.seed, item, nth])
        success = bool(draw.random() < rate)
        self.decided[item] = self.time
        self.decided_this_touch.add(item)
        best_action = max(ACTIONS, key=lambda a: self.table[food][env][a])
        self.attempts.append(Attempt(self.time, item, food, env, action, tilt, roll, rate, success, force,
                                     environment_now=self.measure_environment(item), wall_time=time.time(),
                                     best_rate=self.table[food][env][best_action], best_action=best_action,
                                     placement=self.scene.items[item].placement,
                                     on_fork=sorted(i for i in self.attached if i != item and not self.is_eaten(i)),
                                     roll_at_touch_deg=roll_touch))
        if success:
            self.attach(item)
        else:
            # Pushed aside: a shove across the fork's tine row.
            _, row = self.fork_axes()
            adr = self.model.jnt_dofadr[self.model.body_jntadr[self.item_body[item]]]
            v = row * (0.15 if draw.random() < 0.5 else -0.15)
            self.data.qvel[adr:adr + 3] += v

    def attach(self, item: int) -> None:
        m, d = self.model, self.data
        eq = self.item_weld[item]
        p1, r1 = self.body_pose(self.tip_body)
        p2, r2 = self.body_pose(self.item_body[item])
        rel_p = r1.T @ (p2 - p1)
        rel_r = r1.T @ r2
        quat = np.zeros(4)
        mujoco.mju_mat2Quat(quat, rel_r.ravel())
        # weld eq_data: anchor(3), relpose position(3), relpose quaternion(4), torquescale.
        m.eq_data[eq][0:3] = 0
        m.eq_data[eq][3:6] = rel_p
        m.eq_data[eq][6:10] = quat
        m.eq_data[eq][10] = 1
        d.eq_active[eq] = 1
        self.attached.add(item)
        # The skewered item no longer collides with the fork.
        for g, it in self.geom_item.items():
            if it == item:
                m.geom_contype[g] = 0
                m.geom_conaffinity[g] = 0

    def _check_bite(self) -> None:
        held = [i for i in self.attached if not self.is_eaten(i)]
        if self.bite_delay is None or not held:
            self._still_since = None
            return
        p_tip, _ = self.body_pose(self.tip_body)
        speed = float(np.linalg.norm(self.qd()))
        if p_tip[2] < PLATE_TOP + self.bite_height or speed > 0.02:
            self._still_since = None
            return
        if self._still_since is None:
            self._still_since = self.time
        elif self.time - self._still_since >= self.bite_delay:
            for item in held:
                self.take_bite(item)
            self._still_since = None

    def is_eaten(self, item: int) -> bool:
        return any(i == item for _, i in self.eaten)

    def take_bite(self, item: int) -> None:
        """The person takes ``item`` off the fork: it leaves the scene (parked far from the
        table, weightless, without contacts, invisible)."""
        m, d = self.model, self.data
        d.eq_active[self.item_weld[item]] = 0
        body = self.item_body[item]
        adr = m.jnt_qposadr[m.body_jntadr[body]]
        dadr = m.jnt_dofadr[m.body_jntadr[body]]
        d.qpos[adr:adr + 3] = [5.0 + 0.2 * item, 5.0, 0.5]
        d.qvel[dadr:dadr + 6] = 0
        m.body_gravcomp[body] = 1.0
        for g, it in self.geom_item.items():
            if it == item:
                m.geom_contype[g] = 0
                m.geom_conaffinity[g] = 0
                m.geom_rgba[g][3] = 0.0
        self.eaten.append((self.time, item))
        mujoco.mj_forward(m, d)

    def reset_items(self) -> None:
        """Puts every item back where the scene placed it, detached (scripted trials)."""
        m, d = self.model, self.data
        for i in range(len(self.items)):
            d.eq_active[self.item_weld[i]] = 0
            adr = m.jnt_qposadr[m.body_jntadr[self.item_body[i]]]
            dadr = m.jnt_dofadr[m.body_jntadr[self.item_body[i]]]
            d.qpos[adr:adr + 7] = m.qpos0[adr:adr + 7]
            d.qvel[dadr:dadr + 6] = 0
        for g in self.geom_item:
            m.geom_contype[g] = 1
            m.geom_conaffinity[g] = 1
        for _, item in self.eaten:
            m.body_gravcomp[self.item_body[item]] = 0.0
        for g in self.geom_item:
            m.geom_rgba[g][3] = self._item_alpha[g]
        self.eaten.clear()
        self.attached.clear()
        self.decided.clear()
        self.decided_this_touch.clear()
        self.contact_since.clear()
        self.touch_env.clear()
        self.touch_axis.clear()
        self.rest_env.clear()
        self._env_due = 0.0
        mujoco.mj_forward(m, d)

    # --- sensors -------------------------------------------------------------------------

    def wrench_raw(self) -> np.ndarray:
        """External force and torque on the forque in the sensor frame (N, Nm), noiseless,
        untared: what the tool pushes into the sensor, gravity of the tool included."""
        f = self.data.sensordata[self.f_sensor:self.f_sensor + 3]
        t = self.data.sensordata[self.t_sensor:self.t_sensor + 3]
        return -np.concatenate([f, t])

    def _noise(self) -> np.ndarray:
        return np.concatenate([self.rng.normal(0, self.ft_noise[0], 3), self.rng.normal(0, self.ft_noise[1], 3)])

    def wrench(self) -> np.ndarray:
        return self.wrench_raw() - self.bias + self._noise()

    def wrench_sample(self) -> np.ndarray:
        """One F/T sample as a real sensor gives it: the mean of the wrench over the physics
        steps since the last sample (the Nano25's DAQ samples far faster than it publishes
        and filters), minus the tare, plus noise. MuJoCo's stiff food contacts ring for a
        step or two when the tines land (35 N for 2 ms on a 10 N broccoli floret); an
        instantaneous reading caught such a spike or missed it by the sampling phase."""
        mean = -self._wrench_sum / self._wrench_n if self._wrench_n else self.wrench_raw()
        self._wrench_sum = np.zeros(6)
        self._wrench_n = 0
        return mean - self.bias + self._noise()

    def tare(self) -> None:
        self.bias = self.wrench_raw().copy()

    # --- camera --------------------------------------------------------------------------

    def render(self):
        """(rgb uint8 HxWx3, depth uint16 mm HxW) from the wrist camera."""
        if self._renderer is None:
            self._renderer = mujoco.Renderer(self.model, self.intr.height, self.intr.width)
            self._depth_renderer = mujoco.Renderer(self.model, self.intr.height, self.intr.width)
            self._depth_renderer.enable_depth_rendering()
        self._renderer.update_scene(self.data, camera=self.cam_id)
        rgb = self._renderer.render()
        self._depth_renderer.update_scene(self.data, camera=self.cam_id)
        depth_m = self._depth_renderer.render()
        mm = np.where((depth_m > 0.1) & (depth_m < 10.0), np.rint(depth_m * 1000.0), 0).astype(np.uint16)
        return rgb, mm

    def camera_pose(self):
        """Optical frame pose in the world (z forward, x right, y down)."""
        return self.body_pose(mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, CAMERA_BODY))

    def item_box_px(self, item: int):
        """The item's bounding box in the wrist camera image, [x, y, width, height] in
        pixels (its oriented box's corners projected and clipped), or None when it is not
        in view. Occlusion is not considered."""
        cam_p, cam_r = self.camera_pose()
        signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], float)
        pts = []
        for g, it in self.geom_item.items():
            if it != item:
                continue
            # Each geom's own bounding box (MuJoCo's geom_aabb: centre and half sizes in the geom frame).
            c, half = self.model.geom_aabb[g][:3], self.model.geom_aabb[g][3:]
            r = self.data.geom_xmat[g].reshape(3, 3)
            pts.append((c + signs * half) @ r.T + self.data.geom_xpos[g])
        pc = (np.vstack(pts) - cam_p) @ cam_r
        if np.any(pc[:, 2] <= 0.01):
            return None
        u = self.intr.fx * pc[:, 0] / pc[:, 2] + self.intr.cx
        v = self.intr.fy * pc[:, 1] / pc[:, 2] + self.intr.cy
        x0, x1 = max(0.0, u.min()), min(self.intr.width - 1.0, u.max())
        y0, y1 = max(0.0, v.min()), min(self.intr.height - 1.0, v.max())
        if x1 <= x0 or y1 <= y0:
            return None
        return [int(x0), int(y0), int(math.ceil(x1 - x0)), int(math.ceil(y1 - y0))]

    # --- kinematics helpers --------------------------------------------------------------

    def fork_frame_rotation(self, tine, row) -> np.ndarray:
        """The forkTip body rotation that points the tines along ``tine`` with the tine row
        along ``row`` (both world vectors; row is made perpendicular to tine)."""
        if not hasattr(self, "_local_axes"):
            t_w, r_w = self.fork_axes()
            _, r_tip = self.body_pose(self.tip_body)
            t_l, r_l = r_tip.T @ t_w, r_tip.T @ r_w
            self._local_axes = np.column_stack([t_l, r_l, np.cross(t_l, r_l)])
        t = np.asarray(tine, float) / np.linalg.norm(tine)
        r = np.asarray(row, float) - t * (np.asarray(row, float) @ t)
        r /= np.linalg.norm(r)
        return np.column_stack([t, r, np.cross(t, r)]) @ self._local_axes.T

    def ik(self, target_pos, target_rot, iters=400, q0=None, restarts=30):
        """Joint angles that put the forkTip body at ``target_pos`` with rotation
        ``target_rot`` (damped least squares on MuJoCo's Jacobian, restarted from other
        wrist angles when it stalls; setup and tests only).
        Returns (q, position error m, orientation error rad)."""
        start = self.q() if q0 is None else np.asarray(q0, float)
        best = self._ik_once(target_pos, target_rot, iters, start)
        rng = np.random.default_rng(12345)
        for k in range(restarts):
            if best[1] < 1e-4 and best[2] < 1e-4:
                break
            seed = start.copy()
            if k % 2 == 0:  # other wrist angles near this arm pose
                seed[3:] += rng.uniform(-np.pi, np.pi, 3)
                seed[:3] += rng.uniform(-0.4, 0.4, 3)
            else:  # anywhere in the joint ranges
                lo = np.where(self.limited, self.lower, -np.pi)
                hi = np.where(self.limited, self.upper, np.pi)
                seed = rng.uniform(lo, hi)
            cand = self._ik_once(target_pos, target_rot, iters, seed)
            if cand[1] + cand[2] < best[1] + best[2]:
                best = cand
        return best

    def _ik_once(self, target_pos, target_rot, iters, q0):
        m = self.model
        d = mujoco.MjData(m)
        d.qpos[:] = self.data.qpos
        if q0 is not None:
            d.qpos[self.qadr] = q0
        target_pos = np.asarray(target_pos, float)
        jacp = np.zeros((3, m.nv))
        jacr = np.zeros((3, m.nv))
        e = np.ones(6)
        for _ in range(iters):
            mujoco.mj_kinematics(m, d)
            mujoco.mj_comPos(m, d)
            p_tip = d.xpos[self.tip_body]
            r_cur = d.xmat[self.tip_body].reshape(3, 3)
            e_p = target_pos - p_tip
            e_r = 0.5 * sum(np.cross(r_cur[:, i], target_rot[:, i]) for i in range(3))
            e = np.concatenate([e_p, e_r])
            if np.linalg.norm(e_p) < 1e-5 and np.linalg.norm(e_r) < 1e-5:
                break
            mujoco.mj_jacBody(m, d, jacp, jacr, self.tip_body)
            J = np.vstack([jacp[:, self.dadr], jacr[:, self.dadr]])
            dq = J.T @ np.linalg.solve(J @ J.T + 1e-4 * np.eye(6), e)
            d.qpos[self.qadr] += np.clip(dq, -0.2, 0.2)
            for j in range(6):
                if self.limited[j]:
                    d.qpos[self.qadr[j]] = np.clip(d.qpos[self.qadr[j]], self.lower[j], self.upper[j])
        return d.qpos[self.qadr].copy(), float(np.linalg.norm(e[:3])), float(np.linalg.norm(e[3:]))
