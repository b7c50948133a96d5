//! An action server's bookkeeping, free of DDS: each goal's status (for the
//! transient-local status topic), the results of finished goals kept for clients that ask
//! late, and the result requests waiting for their goal to finish. A result request for a
//! goal the server does not have (never had, or no longer keeps) is answered at once with
//! STATUS_UNKNOWN, as rclcpp's servers answer, so that no client waits forever. `Q` is the
//! transport's request id; arm control's [`GoalBook`] is driven by its node core.

use std::collections::VecDeque;

use ros2_client::action_msgs::{GoalInfo, GoalStatus, GoalStatusEnum};
use ros2_client::builtin_interfaces::Time;
use ros2_client::unique_identifier_msgs::UUID;

/// The answer to a result request that is due.
#[derive(Debug, Clone, PartialEq)]
pub struct ResultAnswer<R, Q> {
    /// The result request answered.
    pub request: Q,
    /// The goal's final status (`Unknown` for a goal the server does not have).
    pub status: GoalStatusEnum,
    /// Its result (the default for an unknown goal).
    pub result: R,
}

/// Statuses, kept results and waiting result requests of up to `keep` goals.
#[derive(Debug, Clone)]
pub struct GoalBook<R, Q> {
    keep: usize,
    statuses: VecDeque<GoalStatus>,
    results: VecDeque<(UUID, GoalStatusEnum, R)>,
    waiting: Vec<(UUID, Q)>,
}

impl<R: Clone + Default, Q: Copy> GoalBook<R, Q> {
    /// A book of the last `keep` goals (at least one).
    pub fn new(keep: usize) -> Self {
        Self {
            keep: keep.max(1),
            statuses: VecDeque::new(),
            results: VecDeque::new(),
            waiting: Vec::new(),
        }
    }

    /// Sets a goal's status (a new goal is stamped `stamp`; the oldest beyond `keep` go).
    pub fn set_status(&mut self, goal: UUID, status: GoalStatusEnum, stamp: Time) {
        if let Some(s) = self
            .statuses
            .iter_mut()
            .find(|s| s.goal_info.goal_id == goal)
        {
            s.status = status;
            return;
        }
        self.statuses.push_back(GoalStatus {
            goal_info: GoalInfo {
                goal_id: goal,
                stamp,
            },
            status,
        });
        while self.statuses.len() > self.keep {
            self.statuses.pop_front();
        }
    }

    /// A goal finished with `status` and `result`: its status is final, its result kept.
    pub fn finish(&mut self, goal: UUID, status: GoalStatusEnum, result: R) {
        if let Some(s) = self
            .statuses
            .iter_mut()
            .find(|s| s.goal_info.goal_id == goal)
        {
            s.status = status;
        }
        self.results.push_back((goal, status, result));
        while self.results.len() > self.keep {
            self.results.pop_front();
        }
    }

    /// A result request for `goal`, answered by [`GoalBook::due`].
    pub fn on_result_request(&mut self, goal: UUID, request: Q) {
        self.waiting.push((goal, request));
    }

    /// The result requests that can be answered now: finished goals with their kept
    /// result, and goals the server does not have with STATUS_UNKNOWN. Requests for
    /// `running` (the goal still executing) wait.
    pub fn due(&mut self, running: Option<UUID>) -> Vec<ResultAnswer<R, Q>> {
        let mut due = Vec::new();
        let results = &self.results;
        self.waiting.retain(|(goal, request)| {
            let (status, result) = match results.iter().find(|(g, _, _)| g == goal) {
                Some((_, status, result)) => (*status, result.clone()),
                None if running == Some(*goal) => return true,
                None => (GoalStatusEnum::Unknown, R::default()),
            };
            due.push(ResultAnswer {
                request: *request,
                status,
                result,
            });
            false
        });
        due
    }

    /// The kept goals' statuses, oldest first.
    pub fn statuses(&self) -> Vec<GoalStatus> {
        self.statuses.iter().cloned().collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn results_wait_for_their_goal_and_an_unknown_goal_is_answered_at_once() {
        let (a, b, never) = (UUID::new_random(), UUID::new_random(), UUID::new_random());
        let mut book: GoalBook<String, u32> = GoalBook::new(2);
        book.set_status(a, GoalStatusEnum::Executing, Time::ZERO);
        book.on_result_request(a, 1);
        book.on_result_request(never, 2);
        let due = book.due(Some(a));
        assert_eq!(due.len(), 1, "the running goal's request waits");
        assert_eq!(
            (due[0].request, due[0].status),
            (2, GoalStatusEnum::Unknown)
        );
        book.finish(a, GoalStatusEnum::Succeeded, "ok".into());
        let due = book.due(None);
        assert_eq!(
            (due[0].request, due[0].status, due[0].result.as_str()),
            (1, GoalStatusEnum::Succeeded, "ok")
        );
        assert!(book.due(None).is_empty(), "each request answered once");
        assert_eq!(book.statuses()[0].status, GoalStatusEnum::Succeeded);
        // Only the last two goals are kept: the first is then unknown.
        book.set_status(b, GoalStatusEnum::Executing, Time::ZERO);
        book.finish(b, GoalStatusEnum::Aborted, "no".into());
        let c = UUID::new_random();
        book.set_status(c, GoalStatusEnum::Executing, Time::ZERO);
        book.finish(c, GoalStatusEnum::Canceled, "stop".into());
        assert_eq!(book.statuses().len(), 2);
        book.on_result_request(a, 3);
        book.on_result_request(b, 4);
        let due = book.due(None);
        assert_eq!(due[0].status, GoalStatusEnum::Unknown);
        assert_eq!(
            (due[1].status, due[1].result.as_str()),
            (GoalStatusEnum::Aborted, "no")
        );
    }
}
