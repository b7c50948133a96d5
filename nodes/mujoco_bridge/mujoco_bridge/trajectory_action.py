"""The simulator's ``control_msgs/action/FollowJointTrajectory`` server, with the semantics
of ros2_controllers' joint_trajectory_controller (JTC) as an arm driver offers it beside
its ``~/joint_trajectory`` topic. DDS-free: ``transport.py`` moves the requests and replies
(rmw_cyclonedds layout), ``__main__.py`` calls :meth:`TrajectoryActionServer.step`.

What it does, as JTC (Humble 2.x, Jazzy 4.x) does:

- a goal is checked like a topic trajectory (``Sim.set_trajectory``: joint names, empty,
  times strictly increasing, finite positions within the limits) and rejected when bad;
- an accepted goal replaces the running one, which ends CANCELED with ``INVALID_GOAL`` and
  "Current goal cancelled due to new incoming action." (JTC's words);
- a cancel request ends the goal CANCELED (``SUCCESSFUL``) and holds the arm where it is;
- the goal succeeds once its last point's time has passed and the joints are within the
  goal tolerance (a tolerance of 0 is not checked, as JTC's default); past the end plus
  ``goal_time_tolerance`` outside it, it aborts with ``GOAL_TOLERANCE_VIOLATED``; a joint
  outside a non-zero ``path_tolerance`` while it runs aborts it with
  ``PATH_TOLERANCE_VIOLATED`` and holds;
- a trajectory on the topic while a goal runs replaces the goal's (the goal is CANCELED);
- feedback (desired, actual, error) at ``feedback_hz``; results wait for a terminal state.

Fault injection for tests (``/sim/faults``): ``{"fjt": "reject"}`` rejects every goal
until ``{"fjt": "normal"}``; ``{"fjt": "abort"}`` aborts the running goal with
``PATH_TOLERANCE_VIOLATED``, as a blocked arm would, and holds.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

# action_msgs/GoalStatus
ACCEPTED, EXECUTING, CANCELING, SUCCEEDED, CANCELED, ABORTED = 1, 2, 3, 4, 5, 6
TERMINAL = (SUCCEEDED, CANCELED, ABORTED)
# action_msgs/srv/CancelGoal return codes
ERROR_NONE, ERROR_REJECTED, ERROR_UNKNOWN_GOAL_ID, ERROR_GOAL_TERMINATED = 0, 1, 2, 3
# control_msgs/action/FollowJointTrajectory_Result error codes
SUCCESSFUL, INVALID_GOAL, INVALID_JOINTS, OLD_HEADER_TIMESTAMP = 0, -1, -2, -3
PATH_TOLERANCE_VIOLATED, GOAL_TOLERANCE_VIOLATED = -4, -5

PREEMPTED = "Current goal cancelled due to new incoming action."
KEEP_GOALS = 20  # finished goals whose status and result are kept


@dataclass
class Goal:
    goal_id: bytes
    accepted_at: float  # sim time, s
    end: float  # sim time the last point is due
    final: list  # final positions, in the arm's joint order
    goal_tol: dict  # joint -> position tolerance (rad), 0 = not checked
    path_tol: dict
    time_tol: float
    status: int = EXECUTING
    stamp_ns: int = 0  # when accepted, as the node stamps
    error_code: int = SUCCESSFUL
    error_string: str = ""
    waiting: list = field(default_factory=list)  # result requests not answered yet


def _tolerances(items, joints) -> dict:
    out = {}
    for tol in items:
        if tol.name in joints and math.isfinite(tol.position) and tol.position > 0:
            out[tol.name] = float(tol.position)
    return out


class TrajectoryActionServer:
    """One FollowJointTrajectory server on one simulated arm (``sim``: ``set_trajectory``,
    ``q()``, ``time``, ``traj``, ``_desired()``); ``joints`` is the arm's joint order."""

    def __init__(self, sim, joints, feedback_hz: float = 20.0):
        self.sim = sim
        self.joints = list(joints)
        self.goals: list[Goal] = []
        self.active: Goal | None = None
        self.reject_all = False
        self.feedback_period = 1.0 / feedback_hz
        self.next_feedback = 0.0
        self.status_changed = False
        self._active_traj = None  # the Sim.traj object the active goal set

    # --- requests -------------------------------------------------------------------

    def on_goal(self, goal_id: bytes, goal, stamp_start: float | None) -> tuple[bool, str]:
        """A SendGoal request. Returns (accepted, why not)."""
        if self.reject_all:
            return False, "fault injection: the controller rejects goals"
        tr = goal.trajectory
        if goal.multi_dof_trajectory.points:
            return False, "multi-DOF trajectories are not supported by this arm"
        pts = [(p.time_from_start.sec + p.time_from_start.nanosec * 1e-9, list(p.positions)) for p in tr.points]
        try:
            self.sim.set_trajectory(list(tr.joint_names), pts, stamp_start)
        except Exception as e:  # BridgeError: the arm holds where it was
            return False, str(e)
        now = self.sim.time
        if self.active is not None:
            self._finish(self.active, CANCELED, INVALID_GOAL, PREEMPTED)
        order = [list(tr.joint_names).index(j) for j in self.joints]
        final = [pts[-1][1][i] for i in order]
        start = now if stamp_start is None or stamp_start < now else stamp_start
        tt = goal.goal_time_tolerance
        g = Goal(goal_id=bytes(goal_id), accepted_at=now, end=start + pts[-1][0], final=final,
                 goal_tol=_tolerances(goal.goal_tolerance, self.joints),
                 path_tol=_tolerances(goal.path_tolerance, self.joints),
                 time_tol=max(0.0, tt.sec + tt.nanosec * 1e-9))
        self.goals.append(g)
        self.active = g
        self._active_traj = self.sim.traj
        self.status_changed = True
        self._trim()
        return True, ""

    def on_cancel(self, goal_id: bytes) -> tuple[int, list[Goal]]:
        """A CancelGoal request (a zero id cancels every goal). Returns (code, goals)."""
        everyone = not any(goal_id)
        hit = [g for g in self.goals if everyone or g.goal_id == bytes(goal_id)]
        if not hit:
            return ERROR_UNKNOWN_GOAL_ID, []
        running = [g for g in hit if g.status not in TERMINAL]
        if not running:
            return ERROR_GOAL_TERMINATED, []
        for g in running:
            self._finish(g, CANCELED, SUCCESSFUL, "goal canceled: holding position")
        self.hold()
        return ERROR_NONE, running

    def on_result_request(self, goal_id: bytes, request) -> list:
        """A GetResult request: answered at once for a finished goal, else kept. Returns the
        (request, goal) pairs to answer now."""
        g = self.find(goal_id)
        if g is None:
            return [(request, None)]
        if g.status in TERMINAL:
            return [(request, g)]
        g.waiting.append(request)
        return []

    def on_topic_trajectory(self):
        """A trajectory came on the topic (it has already replaced the arm's)."""
        if self.active is not None:
            self._finish(self.active, CANCELED, INVALID_GOAL, "replaced by a trajectory on the topic")

    def fault(self, what: str):
        if what == "reject":
            self.reject_all = True
        elif what == "normal":
            self.reject_all = False
        elif what == "abort":
            if self.active is not None:
                self._finish(self.active, ABORTED, PATH_TOLERANCE_VIOLATED,
                             "fault injection: the arm left the path tolerance")
                self.hold()
        else:
            raise ValueError(f"fjt: {what!r} is not reject, normal or abort")

    # --- time -------------------------------------------------------------------------

    def step(self):
        """After a physics step: ends the active goal when due. Returns the feedback to
        publish now, as (goal, desired, actual), or None."""
        g = self.active
        if g is None:
            return None
        if self.sim.traj is not self._active_traj:
            # Replaced by a topic trajectory (checked here too, whoever replaced it).
            self.on_topic_trajectory()
            return None
        t = self.sim.time
        q = [float(v) for v in self.sim.q()]
        desired = [float(v) for v in self.sim._desired()]
        for j, tol in g.path_tol.items():
            k = self.joints.index(j)
            if abs(desired[k] - q[k]) > tol:
                self._finish(g, ABORTED, PATH_TOLERANCE_VIOLATED,
                             f"{j} is {abs(desired[k] - q[k]):.4f} rad off the path (tolerance {tol})")
                self.hold()
                return None
        if t >= g.end:
            off = {j: abs(q[self.joints.index(j)] - g.final[self.joints.index(j)]) for j in g.goal_tol}
            bad = {j: d for j, d in off.items() if d > g.goal_tol[j]}
            if not bad:
                self._finish(g, SUCCEEDED, SUCCESSFUL, "")
                return None
            if t >= g.end + g.time_tol:
                j, d = max(bad.items(), key=lambda kv: kv[1])
                self._finish(g, ABORTED, GOAL_TOLERANCE_VIOLATED,
                             f"{j} ended {d:.4f} rad from the goal (tolerance {g.goal_tol[j]})")
                return None
        if t >= self.next_feedback:
            self.next_feedback = t + self.feedback_period
            return g, desired, q
        return None

    # --- helpers ------------------------------------------------------------------------

    def hold(self):
        """Hold the arm where it is (a one-point trajectory at the measured position)."""
        q = [float(v) for v in self.sim.q()]
        self.sim.set_trajectory(self.joints, [(0.05, q)], None)

    def find(self, goal_id: bytes) -> Goal | None:
        for g in self.goals:
            if g.goal_id == bytes(goal_id):
                return g
        return None

    def _finish(self, g: Goal, status: int, code: int, text: str):
        g.status, g.error_code, g.error_string = status, code, text
        if self.active is g:
            self.active = None
            self._active_traj = None
        self.status_changed = True

    def _trim(self):
        done = [g for g in self.goals if g.status in TERMINAL and not g.waiting]
        while len(self.goals) > KEEP_GOALS and done:
            self.goals.remove(done.pop(0))

    def answers_due(self) -> list:
        """(request, goal) for every kept result request whose goal has finished."""
        out = []
        for g in self.goals:
            if g.status in TERMINAL and g.waiting:
                out += [(r, g) for r in g.waiting]
                g.waiting = []
        return out
