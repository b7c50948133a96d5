"""The simulated robot (nodes/mujoco_bridge) against geometry and statistics a user would
check: depth agrees with the scene, colour and depth align, the arm reaches targets within
its speed limits, the wrench reads the contact force, skewering outcomes follow the
measured success table, the fork's pose is classified as the action it performs, and bad
commands are refused with the arm holding still."""

import math
import os

import numpy as np
import pytest

os.environ.setdefault("MUJOCO_GL", "osmesa")
mujoco = pytest.importorskip("mujoco")

from conftest import REPO_ROOT  # noqa: E402
from mujoco_bridge import scene as scene_mod  # noqa: E402
from mujoco_bridge.__main__ import home_pose  # noqa: E402
from mujoco_bridge.sim import ARM_JOINTS, PLATE_TOP, BridgeError, Sim, load_success_table  # noqa: E402

URDF = REPO_ROOT / "urdf" / "jaco_forque.urdf"
TABLE = REPO_ROOT / "config" / "food_success_rates.yaml"


@pytest.fixture(scope="module")
def table():
    return load_success_table(TABLE)


def make_sim(table, items=(), seed=0, **kw):
    sc = scene_mod.Scene(items=[scene_mod.ItemSpec(*it) for it in items])
    sim = Sim(sc, URDF, table, seed=seed, **kw)
    q, ep, er = home_pose(sim, 0.26)
    assert ep < 1e-3 and er < 1e-3, (ep, er)
    sim.set_arm(q)
    sim.step(100)
    return sim


def test_depth_agrees_with_plate_and_table_geometry(table):
    sim = make_sim(table)
    rgb, mm = sim.render()
    seg_r = mujoco.Renderer(sim.model, sim.intr.height, sim.intr.width)
    seg_r.enable_segmentation_rendering()
    seg_r.update_scene(sim.data, camera=sim.cam_id)
    seg = seg_r.render()[:, :, 0]
    pos, rot = sim.camera_pose()  # optical frame: z forward, x right, y down
    plate_geom = mujoco.mj_name2id(sim.model, mujoco.mjtObj.mjOBJ_GEOM, "plate_base")
    table_geom = mujoco.mj_name2id(sim.model, mujoco.mjtObj.mjOBJ_GEOM, "table")
    checked = {"plate": 0, "table": 0}
    errors = []
    for v in range(5, sim.intr.height, 25):
        for u in range(5, sim.intr.width, 25):
            g = seg[v, u]
            if g == plate_geom:
                z_plane, kind = PLATE_TOP, "plate"
            elif g == table_geom:
                z_plane, kind = 0.0, "table"
            else:
                continue
            ray = rot @ np.array([(u - sim.intr.cx) / sim.intr.fx, (v - sim.intr.cy) / sim.intr.fy, 1.0])
            s = (z_plane - pos[2]) / ray[2]
            expected_mm = s * 1000.0  # z-depth: the ray's z component in the optical frame is 1
            errors.append(abs(float(mm[v, u]) - expected_mm))
            checked[kind] += 1
    assert checked["plate"] > 20 and checked["table"] > 20, checked
    assert max(errors) <= 2.0, f"depth error up to {max(errors):.2f} mm over {len(errors)} pixels"


def test_colour_and_depth_align(table):
    sim = make_sim(table, items=[("carrot", 0.0, 0.0, 30.0, "isolated"), ("grape", 0.05, 0.04, 0.0, "isolated")])
    rgb, mm = sim.render()
    seg_r = mujoco.Renderer(sim.model, sim.intr.height, sim.intr.width)
    seg_r.enable_segmentation_rendering()
    seg_r.update_scene(sim.data, camera=sim.cam_id)
    seg = seg_r.render()[:, :, 0]
    item_geoms = np.array(sorted(sim.geom_item))
    item_mask = np.isin(seg, item_geoms)
    assert item_mask.sum() > 200, "the items are not in view from the home pose"
    # The plate is near white, the carrot orange and the grape green: colour picks the items.
    plate = np.isin(seg, [mujoco.mj_name2id(sim.model, mujoco.mjtObj.mjOBJ_GEOM, "plate_base")])
    region = plate | item_mask  # the plate's floor and what lies on it
    colour_mask = region & (rgb.astype(int).min(axis=2) < 150)
    plate_depth = np.median(mm[plate])
    depth_mask = region & (mm > 0) & (mm < plate_depth - 4)
    both = item_mask & depth_mask
    iou = both.sum() / (item_mask | depth_mask).sum()
    assert iou > 0.9, f"depth foreground vs item pixels IoU {iou:.3f}"
    col_iou = (item_mask & colour_mask).sum() / (item_mask | (colour_mask & depth_mask)).sum()
    assert col_iou > 0.85, f"colour vs item pixels IoU {col_iou:.3f}"


def test_arm_reaches_targets_and_respects_speed_limits(table):
    sim = make_sim(table)
    q0 = sim.q()
    target = q0 + np.array([0.4, -0.3, 0.3, 0.6, -0.5, 0.7])
    # Asked for in 0.2 s: far faster than the limits allow, so the limits must slow it.
    sim.set_trajectory(ARM_JOINTS, [(0.2, list(target))])
    peak = np.zeros(6)
    for _ in range(int(2.5 / sim.model.opt.timestep)):
        sim.step(1)
        peak = np.maximum(peak, np.abs(sim.qd()))
    assert np.all(np.abs(sim.q() - target) < 0.01), sim.q() - target
    assert np.all(peak <= sim.vmax * 1.02), (peak, sim.vmax)
    assert np.all(peak > sim.vmax * 0.8), "the move did not run at the speed limit"


def test_new_trajectory_replaces_the_old_one(table):
    sim = make_sim(table)
    q0 = sim.q()
    sim.set_trajectory(ARM_JOINTS, [(3.0, list(q0 + 0.5))])
    sim.step(250)
    second = q0 + np.array([-0.1, 0.1, -0.1, 0.1, -0.1, 0.1])
    sim.set_trajectory(ARM_JOINTS, [(1.0, list(second))])
    sim.step(int(2.0 / sim.model.opt.timestep))
    assert np.all(np.abs(sim.q() - second) < 0.01)


@pytest.mark.parametrize("names, points, words", [
    (["a", "b", "c", "d", "e", "f"], [(1.0, [0] * 6)], "do not match"),
    (ARM_JOINTS, [(1.0, [float("nan")] * 6)], "NaN"),
    (ARM_JOINTS, [], "empty trajectory rejected"),
    (ARM_JOINTS, [(1.0, [0, 0.1, 0.1, 0, 0, 0])], "outside the joint limits"),
    (ARM_JOINTS, [(1.0, [0, 3.0, 1.5, 0, 0, 0]), (0.5, [0, 3.0, 1.5, 0, 0, 0])], "not after"),
    (ARM_JOINTS[:5], [(1.0, [0] * 5)], "missing"),
])
def test_bad_trajectories_are_refused_and_the_arm_holds(table, names, points, words):
    sim = make_sim(table)
    q0 = sim.q()
    with pytest.raises(BridgeError, match=words):
        sim.set_trajectory(names, points)
    sim.step(500)
    assert np.all(np.abs(sim.q() - q0) < 0.002)


def press_on(sim, xy, z_stop, tine=(0, 0, -1), row=(0, 1, 0), speed=0.03, max_s=4.0, stop=None):
    """Moves the fork tip from 5 cm above ``xy`` down to ``z_stop`` along ``tine``,
    stepping until ``stop(sim)`` is true; returns whether it stopped."""
    rot = sim.fork_frame_rotation(tine, row)
    t = np.asarray(tine, float) / np.linalg.norm(tine)
    start = np.array([xy[0], xy[1], z_stop]) - t * 0.05
    q_start, ep, _ = sim.ik(start, rot, q0=sim.q())
    assert ep < 1e-3
    sim.set_arm(q_start)
    sim.step(50)
    n = 40
    pts = []
    q_prev = q_start
    for k in range(1, n + 1):
        p = start + t * (0.05 + 0.01) * k / n
        q_prev, _, _ = sim.ik(p, rot, q0=q_prev, iters=60)
        pts.append(((0.06 / speed) * k / n, list(q_prev)))
    sim.set_trajectory(ARM_JOINTS, pts)
    for _ in range(int(max_s / sim.model.opt.timestep)):
        sim.step(1)
        if stop is not None and stop(sim):
            return True
    return False


def fork_contact_force_in_sensor_frame(sim):
    f6 = np.zeros(6)
    total = np.zeros(3)
    for c in range(sim.data.ncon):
        con = sim.data.contact[c]
        g1, g2 = con.geom1, con.geom2
        if (g1 in sim.fork_geoms) == (g2 in sim.fork_geoms):
            continue
        mujoco.mj_contactForce(sim.model, sim.data, c, f6)
        frame = con.frame.reshape(3, 3)  # rows: normal, tangents; force acts on geom2
        f_world = frame.T @ f6[:3]
        total += f_world if g2 in sim.fork_geoms else -f_world
    _, r_ft = sim.body_pose(sim.ft_body)
    site = mujoco.mj_name2id(sim.model, mujoco.mjtObj.mjOBJ_SITE, "ft_site")
    r_site = sim.data.site_xmat[site].reshape(3, 3)
    return r_site.T @ total


def test_wrench_reads_the_fork_contact_force(table):
    sim = make_sim(table, ft_noise=(0.0, 0.0))
    cx, cy = sim.scene.plate_center
    sim.tare()
    pressed = press_on(sim, (cx + 0.05, cy), PLATE_TOP - 0.01, stop=lambda s: np.linalg.norm(s.wrench()[:3]) > 5.0)
    assert pressed, "the fork never pressed 5 N on the plate"
    sim.step(20)
    measured = sim.wrench()[:3]
    truth = fork_contact_force_in_sensor_frame(sim)
    err = np.linalg.norm(measured - truth) / np.linalg.norm(truth)
    assert err < 0.10, f"wrench {measured} vs contact force {truth} ({err:.1%})"
    # Pressing down on the plate: the plate pushes the fork up, against the tines.
    tine, _ = sim.fork_axes()
    site = mujoco.mj_name2id(sim.model, mujoco.mjtObj.mjOBJ_SITE, "ft_site")
    up_in_sensor = sim.data.site_xmat[site].reshape(3, 3).T @ np.array([0, 0, 1.0])
    # Within the friction cone of the contact (mu 0.8: 39 deg) around straight up.
    assert measured @ up_in_sensor > 0.75 * np.linalg.norm(measured)


# Tine direction and tine-row direction (world) for an item whose axis is world x.
ACTION_POSES = {
    "VS0": ((0, 0, -1), (1, 0, 0)),
    "VS90": ((0, 0, -1), (0, 1, 0)),
    "TV0": ((0, math.sin(0.5), -math.cos(0.5)), (1, 0, 0)),
    "TV90": ((-math.sin(0.5), 0, -math.cos(0.5)), (0, 1, 0)),
    "TA0": ((0, math.sin(1.1), -math.cos(1.1)), (1, 0, 0)),
    "TA90": ((0, math.sin(1.1), -math.cos(1.1)), (0, math.cos(1.1), math.sin(1.1))),
}


def attempt(sim, item, action):
    """Drives the fork into ``item`` (axis along world x) in the pose of ``action`` until
    the bridge decides an attempt; returns it (None if none was decided)."""
    tine, row = ACTION_POSES[action]
    p, _ = sim.body_pose(sim.item_body[item])
    n = len(sim.attempts)
    press_on(sim, p[:2], p[2] - 0.01, tine=tine, row=row, stop=lambda s: len(s.attempts) > n, max_s=4.0)
    return sim.attempts[n] if len(sim.attempts) > n else None


@pytest.mark.parametrize("action", ["VS0", "VS90", "TV0", "TV90", "TA0", "TA90"])
def test_fork_pose_is_classified_as_the_action_performed(table, action):
    sim = make_sim(table, items=[("honeydew", 0.0, 0.0, 0.0, "isolated")])
    a = attempt(sim, 0, action)
    assert a is not None, "no skewering attempt was decided"
    assert a.action == action, (a.action, a.tilt_rad, a.roll_deg)
    assert a.environment == "isolated"


def binomial_interval(n, p, level=0.99):
    """The central ``level`` interval [lo, hi] of Binomial(n, p) (exact, from the pmf)."""
    pmf = [math.comb(n, k) * p ** k * (1 - p) ** (n - k) for k in range(n + 1)]
    tail = (1 - level) / 2
    lo, acc = 0, 0.0
    while acc + pmf[lo] < tail:
        acc += pmf[lo]
        lo += 1
    hi, acc = n, 0.0
    while acc + pmf[hi] < tail:
        acc += pmf[hi]
        hi -= 1
    return lo, hi


# (food, item x, y from the plate centre, placement, action): one cell per environment.
CELLS = [
    ("celery", 0.0, 0.0, "isolated", "VS0"),
    ("banana", 0.0, 0.0, "stack", "TA0"),
    ("cantaloupe", 0.08, 0.0, "wall", "TV0"),
]
ATTEMPTS = int(os.environ.get("SKEWER_ATTEMPTS", "200"))


def scripted_attempts(table, food, x, y, placement, action, n, seed=11):
    """``n`` physical attempts of ``action`` on one item, reset between attempts; returns
    the attempts the bridge decided."""
    sim = make_sim(table, items=[(food, x, y, 0.0, placement)], seed=seed)
    tine, row = ACTION_POSES[action]
    p, _ = sim.body_pose(sim.item_body[0])
    t = np.asarray(tine, float) / np.linalg.norm(tine)
    rot = sim.fork_frame_rotation(tine, row)
    start = np.array([p[0], p[1], p[2] - 0.01]) - t * 0.05
    q_start, ep, _ = sim.ik(start, rot)
    assert ep < 1e-3
    pts, q_prev = [], q_start
    for k in range(1, 41):
        q_prev, _, _ = sim.ik(start + t * 0.06 * k / 40, rot, q0=q_prev, iters=60, restarts=0)
        pts.append((2.0 * k / 40, list(q_prev)))
    decided = []
    for _ in range(n):
        sim.reset_items()
        sim.set_arm(q_start)
        sim.step(25)
        before = len(sim.attempts)
        sim.set_trajectory(ARM_JOINTS, pts)
        for _ in range(int(2.5 / sim.model.opt.timestep)):
            sim.step(1)
            if len(sim.attempts) > before:
                break
        if len(sim.attempts) > before:
            decided.append(sim.attempts[before])
    return decided


@pytest.mark.parametrize("food, x, y, placement, action", CELLS)
def test_skewering_outcomes_follow_the_success_table(table, food, x, y, placement, action):
    decided = scripted_attempts(table, food, x, y, placement, action, ATTEMPTS)
    assert len(decided) == ATTEMPTS, f"only {len(decided)} of {ATTEMPTS} attempts were decided"
    env = {a.environment for a in decided}
    acts = {a.action for a in decided}
    assert env == {placement} and acts == {action}, (env, acts)
    rate = table[food][placement][action]
    k = sum(a.success for a in decided)
    lo, hi = binomial_interval(ATTEMPTS, rate)
    print(f"{food}/{placement}/{action}: {k}/{ATTEMPTS} successes, table rate {rate}, 99% interval [{lo}, {hi}]")
    assert lo <= k <= hi, f"{k}/{ATTEMPTS} successes outside [{lo}, {hi}] for rate {rate}"


def skewered_celery(table):
    """A sim with a celery stick on the fork (attempts repeated until one succeeds)."""
    sim = make_sim(table, items=[("celery", 0.0, 0.0, 0.0, "isolated")], seed=3)
    for _ in range(20):
        a = attempt(sim, 0, "VS0")
        if a is not None and a.success:
            return sim
        sim.reset_items()
    pytest.fail("no successful attempt in 20 tries")


def test_the_joint_limits_are_the_urdfs_to_the_bit_and_a_point_on_one_is_accepted(table):
    """Arm control plans to the URDF's limits; a simulator whose limits are rounded (MuJoCo
    writes 6 digits) refused a lift with joint 3 exactly on its lower limit, and the arm
    stayed in the food (plate 300019)."""
    import xml.etree.ElementTree as ET

    urdf = {j.get("name"): j.find("limit") for j in ET.parse(URDF).getroot().iter("joint")}
    sim = make_sim(table)
    checked = 0
    for k, name in enumerate(ARM_JOINTS):
        lim = urdf[name]
        if not sim.limited[k]:
            continue
        assert (sim.lower[k], sim.upper[k]) == (float(lim.get("lower")), float(lim.get("upper"))), name
        checked += 1
    assert checked >= 2
    j3 = ARM_JOINTS.index("j2n6s200_joint_3")
    q = sim.q()
    q[j3] = float(urdf["j2n6s200_joint_3"].get("lower"))
    sim.set_trajectory(ARM_JOINTS, [(1.0, list(q))])  # raises BridgeError if refused
    with pytest.raises(BridgeError, match="outside the joint limits"):
        q[j3] -= 1e-6
        sim.set_trajectory(ARM_JOINTS, [(1.0, list(q))])


def test_a_fork_held_on_an_item_it_did_not_skewer_draws_once(table):
    """One touch, one attempt: the fork stays pressed on a piece that cannot move away (the
    push is cancelled, as for a piece pinned at the rim); no second draw comes while the
    touch lasts, and one does when the fork touches it anew."""
    never = {food: {env: {a: 0.0 for a in acts} for env, acts in envs.items()} for food, envs in table.items()}
    sim = make_sim(never, items=[("cantaloupe", 0.0, 0.0, 0.0, "isolated")])
    p, _ = sim.body_pose(sim.item_body[0])
    assert press_on(sim, p[:2], p[2] - 0.03, stop=lambda s: len(s.attempts) == 1, max_s=4.0)
    sim.set_trajectory(ARM_JOINTS, [(0.01, list(sim.cmd))])  # the arm stops where it is
    adr = sim.model.jnt_dofadr[sim.model.body_jntadr[sim.item_body[0]]]
    touching = 0
    for _ in range(int(3.0 / sim.model.opt.timestep)):
        sim.data.qvel[adr:adr + 6] = 0.0
        sim.step(1)
        touching += 0 in sim.press
        if 0 not in sim.press:
            break
    assert touching * sim.model.opt.timestep > 2.0, "the fork did not stay on the item"
    assert len(sim.attempts) == 1, [(a.time, a.success) for a in sim.attempts]
    # Lift off, then press again: a new touch, a new draw.
    q_up, _, _ = sim.ik(sim.body_pose(sim.tip_body)[0] + np.array([0, 0, 0.06]),
                        sim.data.xmat[sim.tip_body].reshape(3, 3), q0=sim.q())
    sim.set_trajectory(ARM_JOINTS, [(1.0, list(q_up))])
    sim.step(int(1.5 / sim.model.opt.timestep))
    assert 0 not in sim.press
    p, _ = sim.body_pose(sim.item_body[0])
    assert press_on(sim, p[:2], p[2] - 0.03, stop=lambda s: len(s.attempts) == 2, max_s=4.0)


def test_a_leaf_on_its_bed_pressed_until_the_arm_stops_is_an_attempt(table):
    """Arm control ends a skewer at its force threshold. On a spinach leaf on lettuce the
    tines go through the leaf onto the bed: the force reaches 25 N within a few
    milliseconds, while the leaf itself takes 3 N. That touch is an attempt, decided by
    the force through the leaf, not a try "with no contact" (plate 300018)."""
    sim = make_sim(table, items=[("spinach", 0.0, 0.0, 0.0, "stack")])
    sim.step(1000)
    p, _ = sim.body_pose(sim.item_body[0])
    tine, row = ACTION_POSES["TV0"]

    def total_fork_force(s):
        return np.linalg.norm(fork_contact_force_in_sensor_frame(s))

    assert press_on(sim, p[:2], p[2] - 0.02, tine=tine, row=row, speed=0.05, max_s=3.0,
                    stop=lambda s: total_fork_force(s) >= 25.0 or len(s.attempts) > 0)
    # Arm control lifts at once, straight up.
    tip, rot = sim.body_pose(sim.tip_body)
    q_up, _, _ = sim.ik(tip + np.array([0, 0, 0.03]), rot, q0=sim.q())
    sim.set_trajectory(ARM_JOINTS, [(0.6, list(q_up))])
    sim.step(int(0.8 / sim.model.opt.timestep))
    assert 0 not in sim.press, "the fork did not leave the leaf"
    assert len(sim.attempts) == 1, "the touch was not decided"
    a = sim.attempts[0]
    assert (a.food, a.environment, a.action) == ("spinach", "stack", "TV0"), a
    # Decided by the force through the leaf (without it: by the 0.15 s fallback at 2 N,
    # or, with the tip never below the leaf's top as on plate 300018, not at all).
    assert a.force_n >= sim.items[0].kind.skewer_force_n, a.force_n


def test_a_skewered_item_lifts_with_the_fork(table):
    sim = skewered_celery(table)
    z0 = sim.body_pose(sim.item_body[0])[0][2]
    q = sim.q()
    lift, _, _ = sim.ik(sim.body_pose(sim.tip_body)[0] + np.array([0, 0, 0.08]), sim.data.xmat[sim.tip_body].reshape(3, 3), q0=q)
    sim.set_trajectory(ARM_JOINTS, [(1.5, list(lift))])
    sim.step(int(2.0 / sim.model.opt.timestep))
    assert sim.body_pose(sim.item_body[0])[0][2] > z0 + 0.06, "the skewered item did not lift with the fork"


def test_demo_plate_items_are_where_the_scene_says(table):
    sc = scene_mod.load(REPO_ROOT / "config" / "scenes" / "demo_plate.yaml")
    sim = Sim(sc, URDF, table)
    sim.step(1000)  # let everything settle
    measured = [sim.environment(i) for i in range(len(sc.items))]
    assert measured == [it.placement for it in sc.items]


def test_random_plates_are_reproducible_and_on_the_plate():
    a, b = scene_mod.random_scene(42), scene_mod.random_scene(42)
    assert a.to_yaml() == b.to_yaml()
    assert a.to_yaml() != scene_mod.random_scene(43).to_yaml()
    for seed in range(20):
        sc = scene_mod.random_scene(seed)
        assert 1 <= len(sc.items) <= 8
        for it in sc.items:
            assert math.hypot(it.x, it.y) < sc.plate_radius
        # The YAML it writes loads back to the same scene.
        import yaml

        assert scene_mod.parse(yaml.safe_load(sc.to_yaml())).to_yaml() == sc.to_yaml()


@pytest.mark.parametrize("doc, words", [
    ({"items": [{"food": "durian"}]}, "unknown food 'durian'"),
    ({"items": [{"food": "grape", "xy": [0.5, 0]}]}, "outside the plate"),
    ({"items": [{"food": "grape", "placement": "floating"}]}, "placement"),
    ({"plate": {"radius": "big"}}, "finite number"),
    ([1, 2], "expected a mapping"),
])
def test_bad_scenes_name_the_problem(doc, words):
    with pytest.raises(scene_mod.SceneError, match=words):
        scene_mod.parse(doc, "test.yaml")


def test_ground_truth_boxes_cover_the_items_pixels(table):
    sc = scene_mod.load(REPO_ROOT / "config" / "scenes" / "demo_plate.yaml")
    sim = Sim(sc, URDF, table)
    q, _, _ = home_pose(sim, 0.26)
    sim.set_arm(q)
    sim.step(500)
    seg_r = mujoco.Renderer(sim.model, sim.intr.height, sim.intr.width)
    seg_r.enable_segmentation_rendering()
    seg_r.update_scene(sim.data, camera=sim.cam_id)
    seg = seg_r.render()[:, :, 0]
    for i in range(len(sc.items)):
        box = sim.item_box_px(i)
        assert box is not None
        x, y, w, h = box
        mask = np.isin(seg, [g for g, it in sim.geom_item.items() if it == i])
        ys, xs = np.nonzero(mask)
        assert len(xs) > 30, f"item {i} not visible"
        inside = ((xs >= x - 1) & (xs <= x + w + 1) & (ys >= y - 1) & (ys <= y + h + 1)).mean()
        assert inside > 0.98, f"item {i}: only {inside:.0%} of its pixels inside its box"
        # Not much larger than the item either.
        assert w * h < 2.5 * (np.ptp(xs) + 1) * (np.ptp(ys) + 1), (box, np.ptp(xs), np.ptp(ys))


def test_the_person_takes_the_bite_only_when_the_fork_is_back_up_and_still(table):
    sim = skewered_celery(table)
    rot = sim.data.xmat[sim.tip_body].reshape(3, 3)
    lift, _, _ = sim.ik(sim.body_pose(sim.tip_body)[0] + np.array([0, 0, 0.08]), rot, q0=sim.q())
    sim.set_trajectory(ARM_JOINTS, [(1.5, list(lift))])
    sim.step(int(5.0 / sim.model.opt.timestep))  # lifted and held as long as the check
    assert not sim.eaten, "the bite was taken at the check height"
    home, _, _ = home_pose(sim, 0.26)
    sim.set_trajectory(ARM_JOINTS, [(2.0, list(home))])
    sim.step(int(1.5 / sim.model.opt.timestep))
    assert not sim.eaten, "the bite was taken while the arm was moving"
    sim.step(int(2.5 / sim.model.opt.timestep))
    assert [i for _, i in sim.eaten] == [0]
    p, _ = sim.body_pose(sim.item_body[0])
    assert np.linalg.norm(p[:2]) > 3.0, f"the eaten item is still near the plate at {p}"
    assert sim.environment(0) in ("isolated", "wall", "stack")  # still answers
    sim.reset_items()
    assert not sim.eaten and sim.body_pose(sim.item_body[0])[0][2] < 0.1


def test_outcome_draws_do_not_depend_on_the_noise_drawn_before(table):
    runs = []
    for noise_steps in (0, 777):
        sim = make_sim(table, items=[("banana", 0.0, 0.0, 0.0, "isolated")], seed=5)
        for _ in range(noise_steps):
            sim.wrench()  # draws sensor noise, as a faster or slower publisher would
        outcomes = []
        for _ in range(6):
            sim.reset_items()
            a = attempt(sim, 0, "VS0")
            outcomes.append(None if a is None else a.success)
        runs.append(outcomes)
    assert runs[0] == runs[1], runs
    assert None not in runs[0]


def test_each_item_is_measured_as_placed_while_the_fork_presses_it(table):
    """The environment an outcome is drawn from is the one the item was placed in: a piece
    on lettuce, one at the rim and one alone, after 120 s of simulated time, each while the
    fork presses it and after attempts on its neighbours (the fork pressing a piece into
    its bed once made it "isolated", and drew its outcome from the wrong row)."""
    placed = [("banana", -0.04, 0.03, 0.0, "stack"), ("cantaloupe", 0.083, 0.0, 0.0, "wall"),
              ("honeydew", -0.01, -0.05, 0.0, "isolated")]
    sim = make_sim(table, items=placed, bite_delay=None)
    sim.step(int(120.0 / sim.model.opt.timestep))
    assert [sim.environment(i) for i in range(3)] == ["stack", "wall", "isolated"]
    for i, (food, *_, placement) in enumerate(placed):
        a = attempt(sim, i, "VS0")
        assert a is not None, f"no attempt decided on the {food}"
        assert a.environment == placement, (food, a.environment, a.environment_now)
        assert a.rate == table[food][placement]["VS0"]
        if a.success:
            sim.take_bite(i)
        for j in range(i + 1, 3):
            assert sim.environment(j) == placed[j][4], (placed[j][0], sim.environment(j))


def test_the_rim_is_judged_by_the_items_surface_not_its_bounding_circle(table):
    """An item is at the wall when its surface comes within 1 cm of the rim, the robot's
    rule (DESIGN.md). The simulator once used the bounding circle (centre distance +
    half-length): a celery stick lying along the rim 2 cm inside it was "wall", and the
    robot's classifier, seeing a free ring around it, was counted wrong. The same stick
    pointing at the rim, its end 7 mm from it, is at the wall."""
    along = make_sim(table, items=[("celery", 0.075, 0.0, 90.0, "isolated")], bite_delay=None)
    assert along.environment(0) == "isolated"
    assert not along.near_rim(0)
    toward = make_sim(table, items=[("celery", 0.068, 0.0, 0.0, "wall")], bite_delay=None)
    assert toward.environment(0) == "wall"
    assert toward.near_rim(0)
