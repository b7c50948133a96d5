//! Bookkeeping of the `control_msgs/action/FollowJointTrajectory` goals arm_control sends
//! when `trajectory_output` is `action` (DDS-free; `command_sink.rs` moves the messages).
//!
//! Every command becomes a goal, and each new goal replaces the one before it in the
//! controller (joint_trajectory_controller preempts the running goal), so only the goal
//! sent last matters: its refusal, its abort (path or goal tolerance), or no answer to it
//! within the timeout is a failure the attempt must stop on. Answers about older goals are
//! expected (they end canceled by the preemption) and ignored. A failed goal that was a
//! hold (one point) cannot be answered with another hold: the caller cancels every goal
//! instead, which the controller answers by holding where the arm is.

/// A goal id (`unique_identifier_msgs/UUID`).
pub type GoalId = [u8; 16];

/// `action_msgs/GoalStatus` values the bookkeeping reads.
pub mod status {
    /// The goal reached its end within tolerance.
    pub const SUCCEEDED: i8 = 4;
    /// Canceled (by a cancel request or a newer goal).
    pub const CANCELED: i8 = 5;
    /// Aborted by the controller.
    pub const ABORTED: i8 = 6;
}

/// What the caller must do.
#[derive(Debug, Clone, PartialEq)]
pub enum Event {
    /// The goal was accepted: ask for its result.
    RequestResult(GoalId),
    /// The last goal failed: stop the attempt with `reason`. `was_hold`: it was a hold
    /// (cancel every goal rather than send another).
    Failed {
        /// What the controller said, or that it said nothing.
        reason: String,
        /// The failed goal was a one-point hold.
        was_hold: bool,
    },
}

#[derive(Debug, Clone)]
struct Pending<R> {
    request: R,
    goal: GoalId,
    sent_ns: u64,
    hold: bool,
}

/// The goals in flight; `R` is the request id type of the DDS layer.
#[derive(Debug, Clone)]
pub struct GoalTracker<R> {
    pending: Vec<Pending<R>>,
    results: Vec<(R, GoalId)>,
    current: Option<GoalId>,
    current_is_hold: bool,
    timeout_ns: u64,
}

/// At most this many unanswered requests are kept (older ones are dropped as unanswered).
const MAX_IN_FLIGHT: usize = 64;

impl<R: PartialEq + Clone> GoalTracker<R> {
    /// A tracker that gives up on a goal response after `timeout_ns`.
    pub fn new(timeout_ns: u64) -> Self {
        Self {
            pending: Vec::new(),
            results: Vec::new(),
            current: None,
            current_is_hold: false,
            timeout_ns,
        }
    }

    /// The goal the controller should be running (the last one sent).
    pub fn current(&self) -> Option<GoalId> {
        self.current
    }

    /// Goals sent and not answered yet.
    pub fn unanswered(&self) -> usize {
        self.pending.len()
    }

    /// Goal `goal` went out at `now_ns` as request `request`; `hold`: a one-point hold.
    pub fn sent(&mut self, request: R, goal: GoalId, now_ns: u64, hold: bool) {
        if self.pending.len() >= MAX_IN_FLIGHT {
            self.pending.remove(0);
        }
        self.pending.push(Pending {
            request,
            goal,
            sent_ns: now_ns,
            hold,
        });
        self.current = Some(goal);
        self.current_is_hold = hold;
    }

    /// The controller's answer to goal request `request`.
    pub fn goal_response(&mut self, request: &R, accepted: bool) -> Option<Event> {
        let k = self.pending.iter().position(|p| p.request == *request)?;
        let p = self.pending.remove(k);
        let is_current = self.current == Some(p.goal);
        match (accepted, is_current) {
            (true, true) => Some(Event::RequestResult(p.goal)),
            (true, false) => None,
            (false, true) => Some(Event::Failed {
                reason: "the trajectory was rejected".to_string(),
                was_hold: p.hold,
            }),
            (false, false) => None,
        }
    }

    /// The result of `goal` was asked for with request `request`.
    pub fn result_requested(&mut self, request: R, goal: GoalId) {
        if self.results.len() >= MAX_IN_FLIGHT {
            self.results.remove(0);
        }
        self.results.push((request, goal));
    }

    /// The result answering request `request`: `status` (`action_msgs/GoalStatus`),
    /// `error_code` and `error_string` of the FollowJointTrajectory result.
    pub fn result(
        &mut self,
        request: &R,
        status: i8,
        error_code: i32,
        error_string: &str,
    ) -> Option<Event> {
        let k = self.results.iter().position(|(r, _)| r == request)?;
        let (_, goal) = self.results.remove(k);
        let hold = self.current_is_hold;
        if self.current != Some(goal) {
            return None; // replaced by a newer goal: its end is expected
        }
        if status == status::SUCCEEDED && error_code == 0 {
            return None;
        }
        let what = match status {
            status::CANCELED => "canceled by the controller",
            status::ABORTED => "aborted",
            status::SUCCEEDED => "succeeded with an error code",
            _ => "ended",
        };
        let code = feeding_msgs::control_msgs::FollowJointTrajectoryResult::code_name(error_code);
        let text = if error_string.is_empty() {
            String::new()
        } else {
            format!(": {}", error_string.chars().take(300).collect::<String>())
        };
        Some(Event::Failed {
            reason: format!("the trajectory was {what} ({code}{text})"),
            was_hold: hold,
        })
    }

    /// Time passing: the last goal unanswered after the timeout has failed.
    pub fn poll(&mut self, now_ns: u64) -> Option<Event> {
        let timeout = self.timeout_ns;
        let late: Vec<Pending<R>> = self
            .pending
            .iter()
            .filter(|p| now_ns.saturating_sub(p.sent_ns) > timeout)
            .cloned()
            .collect();
        self.pending
            .retain(|p| now_ns.saturating_sub(p.sent_ns) <= timeout);
        let current = self.current;
        late.into_iter()
            .find(|p| Some(p.goal) == current)
            .map(|p| Event::Failed {
                reason: format!(
                    "no answer to the trajectory goal within {:.2} s (is the controller's \
                     follow_joint_trajectory action there, on the same RMW?)",
                    timeout as f64 / 1e9
                ),
                was_hold: p.hold,
            })
    }

    /// Every goal was canceled (the fallback stop): nothing in flight is current any more.
    pub fn canceled_all(&mut self) {
        self.current = None;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: u64 = 1_000_000;

    fn id(k: u8) -> GoalId {
        [k; 16]
    }

    #[test]
    fn an_accepted_goal_asks_for_its_result_and_success_is_quiet() {
        let mut t = GoalTracker::new(500 * MS);
        t.sent(1, id(1), 0, false);
        assert_eq!(t.goal_response(&1, true), Some(Event::RequestResult(id(1))));
        t.result_requested(10, id(1));
        assert_eq!(t.result(&10, status::SUCCEEDED, 0, ""), None);
        assert_eq!(t.poll(10_000 * MS), None);
    }

    #[test]
    fn a_rejected_last_goal_fails_and_says_whether_it_was_a_hold() {
        let mut t = GoalTracker::new(500 * MS);
        t.sent(1, id(1), 0, true);
        assert_eq!(
            t.goal_response(&1, false),
            Some(Event::Failed {
                reason: "the trajectory was rejected".into(),
                was_hold: true
            })
        );
    }

    #[test]
    fn answers_about_replaced_goals_are_ignored() {
        let mut t = GoalTracker::new(500 * MS);
        t.sent(1, id(1), 0, false);
        assert!(matches!(
            t.goal_response(&1, true),
            Some(Event::RequestResult(_))
        ));
        t.result_requested(10, id(1));
        t.sent(2, id(2), 5 * MS, false);
        // The controller preempts goal 1: canceled, INVALID_GOAL. Not a failure.
        assert_eq!(t.result(&10, status::CANCELED, -1, "preempted"), None);
        // A late refusal of an old goal is not a failure either.
        t.sent(3, id(3), 6 * MS, false);
        assert_eq!(t.goal_response(&2, false), None);
        assert_eq!(t.current(), Some(id(3)));
    }

    #[test]
    fn an_abort_of_the_last_goal_names_the_error() {
        let mut t = GoalTracker::new(500 * MS);
        t.sent(1, id(1), 0, false);
        t.goal_response(&1, true);
        t.result_requested(10, id(1));
        let e = t.result(&10, status::ABORTED, -4, "joint 2 off the path");
        let Some(Event::Failed { reason, was_hold }) = e else {
            panic!("{e:?}")
        };
        assert!(!was_hold);
        assert!(
            reason.contains("aborted (PATH_TOLERANCE_VIOLATED: joint 2 off the path)"),
            "{reason}"
        );
    }

    #[test]
    fn no_answer_to_the_last_goal_fails_after_the_timeout() {
        let mut t = GoalTracker::new(500 * MS);
        t.sent(1, id(1), 0, false);
        t.sent(2, id(2), 100 * MS, false);
        assert_eq!(t.poll(550 * MS), None, "goal 1 is late but not the last");
        assert_eq!(t.unanswered(), 1);
        let e = t.poll(601 * MS);
        assert!(
            matches!(&e, Some(Event::Failed { reason, was_hold: false }) if reason.contains("no answer")),
            "{e:?}"
        );
        assert_eq!(t.unanswered(), 0);
    }

    #[test]
    fn unknown_request_ids_are_ignored() {
        let mut t: GoalTracker<u32> = GoalTracker::new(500 * MS);
        assert_eq!(t.goal_response(&7, false), None);
        assert_eq!(t.result(&7, status::ABORTED, -4, ""), None);
    }

    #[test]
    fn in_flight_requests_are_bounded() {
        let mut t = GoalTracker::new(500 * MS);
        for k in 0..200u32 {
            t.sent(k, id((k % 250) as u8), 0, false);
            t.result_requested(k, id(0));
        }
        assert!(t.unanswered() <= MAX_IN_FLIGHT);
        assert!(t.results.len() <= MAX_IN_FLIGHT);
    }
}
