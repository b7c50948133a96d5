//! Where arm_control's joint trajectories go (parameter `trajectory_output`): the
//! controller's `~/joint_trajectory` topic, or its `control_msgs/action/FollowJointTrajectory`
//! action, as ros2_controllers' joint_trajectory_controller offers both. The action's
//! answers are read here and turned into failures the attempt stops on
//! ([`feeding_arm_control::fjt`]); with the topic nothing comes back.

use std::collections::VecDeque;

use feeding_arm_control::command::Command;
use feeding_arm_control::fjt::{Event, GoalTracker};
use feeding_msgs::control_msgs::{
    FollowJointTrajectoryFeedback, FollowJointTrajectoryGoal, FollowJointTrajectoryResult,
};
use feeding_msgs::trajectory_msgs::JointTrajectory;
use feeding_node_shell::drain::drain_calls;
use feeding_node_shell::logging::RateLimiter;
use feeding_node_shell::names;
use feeding_node_shell::node::{Wire, WireActionClient};
use feeding_node_shell::NodeShell;
use ros2_client::action::GoalId;
use ros2_client::service::request_id::RmwRequestId;
use ros2_client::Publisher;

/// The default names, the real controller's.
pub const TOPIC: &str = names::JOINT_TRAJECTORY;
/// The controller's action.
pub const ACTION: &str = names::FOLLOW_JOINT_TRAJECTORY;

type FjtClient = WireActionClient<
    FollowJointTrajectoryGoal,
    FollowJointTrajectoryResult,
    FollowJointTrajectoryFeedback,
>;

/// The trajectory output.
pub enum CommandSink {
    /// `trajectory_msgs/JointTrajectory` on the topic.
    Topic(Box<Publisher<JointTrajectory>>),
    /// One FollowJointTrajectory goal per command.
    Action {
        client: Box<FjtClient>,
        goals: GoalTracker<RmwRequestId>,
        /// The ids of the last goals sent (to ask for a result by id).
        ids: VecDeque<GoalId>,
    },
}

impl CommandSink {
    /// The topic output.
    pub fn topic(shell: &mut NodeShell) -> anyhow::Result<Self> {
        Ok(Self::Topic(Box::new(shell.publisher::<JointTrajectory>(
            TOPIC,
            &feeding_node_shell::qos::reliable(10),
        )?)))
    }

    /// The action output; `mapping` as the controller's RMW needs it, `timeout_s` for
    /// each goal's answer.
    pub fn action(
        shell: &mut NodeShell,
        mapping: ros2_client::ServiceMapping,
        timeout_s: f64,
    ) -> anyhow::Result<Self> {
        let client = shell.action_client_with(
            ACTION,
            "control_msgs/action/FollowJointTrajectory",
            mapping,
        )?;
        Ok(Self::Action {
            client: Box::new(client),
            goals: GoalTracker::new((timeout_s * 1e9) as u64),
            ids: VecDeque::with_capacity(17),
        })
    }

    /// What the output is, for the log.
    pub fn describe(&self) -> String {
        match self {
            Self::Topic(_) => format!("topic {TOPIC}"),
            Self::Action { .. } => {
                format!("action {ACTION} (control_msgs/action/FollowJointTrajectory)")
            }
        }
    }

    /// Sends `cmd` at `now_ns` (monotonic ns, for the answer timeout). Only a [`Command`]
    /// can be sent: a trajectory the gate checked ([`feeding_arm_control::command`]).
    pub fn send(&mut self, cmd: Command, now_ns: u64, limiter: &mut RateLimiter) {
        let hold = cmd.is_hold();
        let cmd = cmd.into_trajectory();
        match self {
            Self::Topic(p) => {
                if let Err(e) = p.publish(cmd) {
                    limiter.warn(
                        "command",
                        format_args!("cannot publish a joint trajectory: {e:?}"),
                    );
                }
            }
            Self::Action { client, goals, ids } => {
                let goal = FollowJointTrajectoryGoal {
                    trajectory: cmd,
                    ..FollowJointTrajectoryGoal::default()
                };
                match client.send_goal(Wire(goal)) {
                    Ok((req, id)) => {
                        goals.sent(req, *id.uuid.as_bytes(), now_ns, hold);
                        if ids.len() >= 16 {
                            ids.pop_front();
                        }
                        ids.push_back(id);
                    }
                    Err(e) => limiter.warn(
                        "command",
                        format_args!("cannot send a follow_joint_trajectory goal: {e:?}"),
                    ),
                }
            }
        }
    }

    /// Reads the action's answers (nothing for the topic). Returns the failures of the
    /// last goal: the caller stops the attempt on each; `true` with it when the failed
    /// goal was a hold, and every goal has been canceled instead (the controller holds).
    pub fn poll(&mut self, now_ns: u64, limiter: &mut RateLimiter) -> Vec<(String, bool)> {
        let Self::Action { client, goals, ids } = self else {
            return Vec::new();
        };
        let mut events = Vec::new();
        drain_calls(
            100,
            limiter,
            || client.goal_client().receive_response(),
            |_, (req, resp)| events.extend(goals.goal_response(&req, resp.accepted)),
            |limiter, e| {
                limiter.warn(
                    "fjt_goal",
                    format_args!("a follow_joint_trajectory goal response does not decode: {e:?}"),
                )
            },
        );
        drain_calls(
            100,
            limiter,
            || client.result_client().receive_response(),
            |_, (req, resp)| {
                let Wire(r) = resp.result;
                events.extend(goals.result(&req, resp.status as i8, r.error_code, &r.error_string));
            },
            |limiter, e| {
                limiter.warn(
                    "fjt_result",
                    format_args!("a follow_joint_trajectory result does not decode: {e:?}"),
                )
            },
        );
        // Cancel answers carry nothing the node acts on; feedback neither (the joint
        // states are read directly): drain both so they do not pile up.
        while let Ok(Some(_)) = client.cancel_client().receive_response() {}
        while let Ok(Some(_)) = client.feedback_subscription().take() {}
        events.extend(goals.poll(now_ns));
        let mut failures = Vec::new();
        for e in events {
            match e {
                Event::RequestResult(id) => {
                    let Some(goal_id) = ids.iter().find(|g| *g.uuid.as_bytes() == id) else {
                        continue; // older than the last 16 goals: long replaced
                    };
                    match client.request_result(*goal_id) {
                        Ok(req) => goals.result_requested(req, id),
                        Err(e) => limiter.warn(
                            "fjt_result_request",
                            format_args!("cannot ask for a follow_joint_trajectory result: {e:?}"),
                        ),
                    }
                }
                Event::Failed { reason, was_hold } => {
                    if was_hold {
                        self_cancel_all(client, goals, limiter);
                    }
                    failures.push((reason, was_hold));
                }
            }
        }
        failures
    }
}

fn self_cancel_all(
    client: &FjtClient,
    goals: &mut GoalTracker<RmwRequestId>,
    limiter: &mut RateLimiter,
) {
    goals.canceled_all();
    if let Err(e) = client.cancel_all_goals() {
        limiter.warn(
            "fjt_cancel",
            format_args!("cannot cancel the follow_joint_trajectory goals: {e:?}"),
        );
    }
}
