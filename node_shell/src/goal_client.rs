//! One action goal from the client's side, as a state machine that never blocks: send the
//! goal (again every `resend` while the server has not answered: a request sent before the
//! server matched is lost), then ask for the result (again every `result_reask`, for the
//! same reason), pass on feedback, cancel when asked (before acceptance: at acceptance), at
//! `goal_timeout` after acceptance, and give up `give_up_after_cancel` after a cancel that
//! brought no result. A result with STATUS_UNKNOWN means the server does not have the goal
//! (it restarted since it accepted it): the goal is lost, its default result is not one.
//!
//! The transport is the [`ActionTransport`] trait, so the machine is tested without DDS;
//! [`WireActionClient`] implements it. `feeding acquire`, `feeding clear-plate` and the web
//! page all drive their goals through [`GoalClient`].

use std::time::{Duration, Instant};

use ros2_client::action_msgs::GoalStatusEnum;

use crate::node::{Wire, WireActionClient};

/// The transport failed (DDS), or an answer did not decode: what it said.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{0}")]
pub struct TransportError(pub String);

/// Why [`GoalClient::send`] sent nothing.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SendError {
    /// One goal at a time.
    #[error("a goal is already running")]
    Busy,
    /// The transport refused the goal.
    #[error("the goal could not be sent: {0}")]
    Transport(TransportError),
}

/// What the client needs from an action transport (a ROS 2 action client).
pub trait ActionTransport<G, R, F> {
    /// A request's id (to match its answer).
    type Request: Copy + PartialEq;
    /// A goal's id.
    type Goal: Copy + PartialEq;
    /// Sends a goal.
    fn send_goal(&self, goal: &G) -> Result<(Self::Request, Self::Goal), TransportError>;
    /// The answer to goal request `req`: Some(accepted) once it came.
    fn goal_response(&self, req: Self::Request) -> Result<Option<bool>, TransportError>;
    /// Asks for a goal's result.
    fn request_result(&self, goal: Self::Goal) -> Result<Self::Request, TransportError>;
    /// The answer to result request `req`, once it came.
    fn result(&self, req: Self::Request) -> Result<Option<(GoalStatusEnum, R)>, TransportError>;
    /// The next feedback of a goal, if any.
    fn feedback(&self, goal: Self::Goal) -> Result<Option<F>, TransportError>;
    /// Asks the server to cancel a goal.
    fn cancel(&self, goal: Self::Goal) -> Result<(), TransportError>;
}

/// The client's timing.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GoalTiming {
    /// Send the goal again when the server has not answered it in this long.
    pub resend: Duration,
    /// No answer to the goal in this long from the first send: no server.
    pub server_wait: Duration,
    /// Ask for the result again this often.
    pub result_reask: Duration,
    /// Cancel the goal this long after its acceptance (None: never).
    pub goal_timeout: Option<Duration>,
    /// After a cancel, give up waiting for the result in this long.
    pub give_up_after_cancel: Duration,
}

impl Default for GoalTiming {
    fn default() -> Self {
        Self {
            resend: Duration::from_secs(1),
            server_wait: Duration::from_secs(10),
            result_reask: Duration::from_secs(2),
            goal_timeout: None,
            give_up_after_cancel: Duration::from_secs(20),
        }
    }
}

/// How a goal ended.
#[derive(Debug, Clone, PartialEq)]
pub enum GoalEnd<R> {
    /// The server's result and final status.
    Result {
        /// SUCCEEDED, CANCELED or ABORTED.
        status: GoalStatusEnum,
        /// The result.
        result: R,
    },
    /// No answer to the goal within `server_wait`.
    NoServer,
    /// The server refused the goal.
    Rejected,
    /// The server does not have the goal any more (STATUS_UNKNOWN): it restarted.
    Lost,
    /// Cancelled, and no result within `give_up_after_cancel`.
    NoResult,
    /// The transport failed or an answer did not decode (what, and why).
    Failed(String),
}

/// What happened to the goal in one [`GoalClient::poll`].
#[derive(Debug, Clone, PartialEq)]
pub enum GoalEvent<R, F> {
    /// The server accepted the goal.
    Accepted,
    /// A feedback message.
    Feedback(F),
    /// A cancel went out (asked for, or at the goal timeout).
    CancelSent,
    /// The goal is over.
    Done(GoalEnd<R>),
}

/// A goal sent and not answered yet.
struct Sending<G, Q, K> {
    goal: G,
    req: Q,
    id: K,
    sent: Instant,
    first_sent: Instant,
    cancel: bool,
}

/// An accepted goal.
struct Running<Q, K> {
    id: K,
    result_req: Q,
    last_ask: Instant,
    accepted: Instant,
    canceled_at: Option<Instant>,
}

enum State<G, Q, K> {
    Idle,
    Sending(Sending<G, Q, K>),
    Running(Running<Q, K>),
}

/// One goal at a time (see the module doc).
pub struct GoalClient<G, Q, K> {
    state: State<G, Q, K>,
    timing: GoalTiming,
}

impl<G: Clone, Q: Copy + PartialEq, K: Copy + PartialEq> GoalClient<G, Q, K> {
    /// An idle client.
    pub fn new(timing: GoalTiming) -> Self {
        Self {
            state: State::Idle,
            timing,
        }
    }

    /// Whether a goal is being sent or running.
    pub fn busy(&self) -> bool {
        !matches!(self.state, State::Idle)
    }

    /// Whether the running goal was accepted.
    pub fn accepted(&self) -> bool {
        matches!(self.state, State::Running(_))
    }

    /// Sends `goal` at `now`. Refused while another goal is busy or when it cannot be sent.
    pub fn send<R, F, T>(&mut self, t: &T, goal: G, now: Instant) -> Result<(), SendError>
    where
        T: ActionTransport<G, R, F, Request = Q, Goal = K>,
    {
        if self.busy() {
            return Err(SendError::Busy);
        }
        let (req, id) = t.send_goal(&goal).map_err(SendError::Transport)?;
        self.state = State::Sending(Sending {
            goal,
            req,
            id,
            sent: now,
            first_sent: now,
            cancel: false,
        });
        Ok(())
    }

    /// Cancels the goal: at once when it runs (once), at its acceptance while it is being
    /// sent. Returns [`GoalEvent::CancelSent`] when a cancel went out now.
    pub fn cancel<R, F, T>(&mut self, t: &T, now: Instant) -> Option<GoalEvent<R, F>>
    where
        T: ActionTransport<G, R, F, Request = Q, Goal = K>,
    {
        match &mut self.state {
            State::Idle => None,
            State::Sending(s) => {
                s.cancel = true;
                None
            }
            State::Running(r) => {
                if r.canceled_at.is_some() {
                    return None;
                }
                r.canceled_at = Some(now);
                if let Err(e) = t.cancel(r.id) {
                    log::error!(target: "feeding", "cannot cancel the goal: {e}");
                }
                Some(GoalEvent::CancelSent)
            }
        }
    }

    /// Advances the goal at `now`: what happened, in order (the last one [`GoalEvent::Done`]
    /// when it ended; the client is then idle).
    pub fn poll<R, F, T>(&mut self, t: &T, now: Instant) -> Vec<GoalEvent<R, F>>
    where
        T: ActionTransport<G, R, F, Request = Q, Goal = K>,
    {
        let mut events = Vec::new();
        let done = match &mut self.state {
            State::Idle => None,
            State::Sending(s) => match t.goal_response(s.req) {
                Ok(Some(true)) => {
                    events.push(GoalEvent::Accepted);
                    let cancel = s.cancel;
                    match t.request_result(s.id) {
                        Ok(result_req) => {
                            self.state = State::Running(Running {
                                id: s.id,
                                result_req,
                                last_ask: now,
                                accepted: now,
                                canceled_at: None,
                            });
                            if cancel {
                                events.extend(self.cancel(t, now));
                            }
                            None
                        }
                        Err(e) => Some(GoalEnd::Failed(format!("cannot ask for the result: {e}"))),
                    }
                }
                Ok(Some(false)) => Some(GoalEnd::Rejected),
                Ok(None) if now.duration_since(s.first_sent) >= self.timing.server_wait => {
                    Some(GoalEnd::NoServer)
                }
                // A goal sent before the server matched is lost: send it again.
                Ok(None) if now.duration_since(s.sent) >= self.timing.resend => {
                    match t.send_goal(&s.goal) {
                        Ok((req, id)) => {
                            (s.req, s.id, s.sent) = (req, id, now);
                            None
                        }
                        Err(e) => Some(GoalEnd::Failed(format!("the goal could not be sent: {e}"))),
                    }
                }
                Ok(None) => None,
                Err(e) => Some(GoalEnd::Failed(format!(
                    "the goal's answer does not decode: {e}"
                ))),
            },
            State::Running(r) => {
                // Every feedback that came; one that does not decode is not the result.
                let id = r.id;
                crate::drain::drain_calls(
                    1000,
                    &mut events,
                    || t.feedback(id),
                    |events, f| events.push(GoalEvent::Feedback(f)),
                    |_, e| log::warn!(target: "feeding", "feedback does not decode: {e}"),
                );
                match t.result(r.result_req) {
                    Ok(Some((GoalStatusEnum::Unknown, _))) => Some(GoalEnd::Lost),
                    Ok(Some((status, result))) => Some(GoalEnd::Result { status, result }),
                    Err(e) => Some(GoalEnd::Failed(format!("the result does not decode: {e}"))),
                    Ok(None)
                        if r.canceled_at.is_some_and(|c| {
                            now.duration_since(c) >= self.timing.give_up_after_cancel
                        }) =>
                    {
                        Some(GoalEnd::NoResult)
                    }
                    Ok(None) => {
                        // The result request may have gone out before the server matched:
                        // ask again now and then (the server answers every request once the
                        // goal is done).
                        if now.duration_since(r.last_ask) >= self.timing.result_reask {
                            if let Ok(q) = t.request_result(r.id) {
                                r.result_req = q;
                            }
                            r.last_ask = now;
                        }
                        if self
                            .timing
                            .goal_timeout
                            .is_some_and(|g| now.duration_since(r.accepted) >= g)
                        {
                            events.extend(self.cancel(t, now));
                        }
                        None
                    }
                }
            }
        };
        if let Some(end) = done {
            self.state = State::Idle;
            events.push(GoalEvent::Done(end));
        }
        events
    }
}

/// The ROS 2 action client as the transport.
impl<G, R, F> ActionTransport<G, R, F> for WireActionClient<G, R, F>
where
    G: Clone + serde::Serialize + serde::de::DeserializeOwned + 'static,
    R: Clone + serde::Serialize + serde::de::DeserializeOwned + 'static,
    F: serde::Serialize + serde::de::DeserializeOwned + 'static,
{
    type Request = ros2_client::service::request_id::RmwRequestId;
    type Goal = ros2_client::action_msgs::GoalId;

    fn send_goal(&self, goal: &G) -> Result<(Self::Request, Self::Goal), TransportError> {
        ros2_client::dds::ActionClient::send_goal(self, Wire(goal.clone()))
            .map_err(|e| TransportError(format!("{e:?}")))
    }

    fn goal_response(&self, req: Self::Request) -> Result<Option<bool>, TransportError> {
        self.receive_goal_response(req)
            .map(|r| r.map(|r| r.accepted))
            .map_err(|e| TransportError(format!("{e:?}")))
    }

    fn request_result(&self, goal: Self::Goal) -> Result<Self::Request, TransportError> {
        ros2_client::dds::ActionClient::request_result(self, goal)
            .map_err(|e| TransportError(format!("{e:?}")))
    }

    fn result(&self, req: Self::Request) -> Result<Option<(GoalStatusEnum, R)>, TransportError> {
        self.receive_result(req)
            .map(|r| r.map(|(s, Wire(r))| (s, r)))
            .map_err(|e| TransportError(format!("{e:?}")))
    }

    fn feedback(&self, goal: Self::Goal) -> Result<Option<F>, TransportError> {
        self.receive_feedback(goal)
            .map(|f| f.map(|Wire(f)| f))
            .map_err(|e| TransportError(format!("{e:?}")))
    }

    fn cancel(&self, goal: Self::Goal) -> Result<(), TransportError> {
        self.cancel_goal(goal)
            .map(|_| ())
            .map_err(|e| TransportError(format!("{e:?}")))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::cell::RefCell;
    use std::collections::VecDeque;

    /// An in-memory server: answers goals and results as scripted.
    #[derive(Default)]
    struct Fake {
        next: RefCell<u32>,
        goals_sent: RefCell<Vec<u32>>,
        /// Goal answers by request, when the server has answered.
        goal_answers: RefCell<Vec<(u32, bool)>>,
        results_asked: RefCell<Vec<(u32, u32)>>,
        results: RefCell<Vec<(u32, (GoalStatusEnum, &'static str))>>,
        feedback: RefCell<VecDeque<&'static str>>,
        cancels: RefCell<Vec<u32>>,
        fail_send: bool,
    }

    impl Fake {
        fn id(&self) -> u32 {
            let mut n = self.next.borrow_mut();
            *n += 1;
            *n
        }
        /// The server accepts (or not) the last goal sent.
        fn answer_last_goal(&self, accepted: bool) {
            let req = *self.goals_sent.borrow().last().unwrap();
            self.goal_answers.borrow_mut().push((req, accepted));
        }
        /// The server answers every result request asked so far.
        fn finish(&self, status: GoalStatusEnum, r: &'static str) {
            for (req, _) in self.results_asked.borrow().iter() {
                self.results.borrow_mut().push((*req, (status, r)));
            }
        }
    }

    impl ActionTransport<&'static str, &'static str, &'static str> for Fake {
        type Request = u32;
        type Goal = u32;
        fn send_goal(&self, _goal: &&'static str) -> Result<(u32, u32), TransportError> {
            if self.fail_send {
                return Err(TransportError("no writer".into()));
            }
            let id = self.id();
            self.goals_sent.borrow_mut().push(id);
            // The goal id is the request id: easy to follow.
            Ok((id, id))
        }
        fn goal_response(&self, req: u32) -> Result<Option<bool>, TransportError> {
            Ok(self
                .goal_answers
                .borrow()
                .iter()
                .find(|(r, _)| *r == req)
                .map(|(_, a)| *a))
        }
        fn request_result(&self, goal: u32) -> Result<u32, TransportError> {
            let req = self.id();
            self.results_asked.borrow_mut().push((req, goal));
            Ok(req)
        }
        fn result(
            &self,
            req: u32,
        ) -> Result<Option<(GoalStatusEnum, &'static str)>, TransportError> {
            Ok(self
                .results
                .borrow()
                .iter()
                .find(|(r, _)| *r == req)
                .map(|(_, x)| *x))
        }
        fn feedback(&self, _goal: u32) -> Result<Option<&'static str>, TransportError> {
            Ok(self.feedback.borrow_mut().pop_front())
        }
        fn cancel(&self, goal: u32) -> Result<(), TransportError> {
            self.cancels.borrow_mut().push(goal);
            Ok(())
        }
    }

    type Ev = GoalEvent<&'static str, &'static str>;

    fn at(t0: Instant, ms: u64) -> Instant {
        t0 + Duration::from_millis(ms)
    }

    #[test]
    fn a_goal_lost_before_the_server_matched_is_sent_again_then_runs_to_its_result() {
        let (f, t0) = (Fake::default(), Instant::now());
        let mut c = GoalClient::new(GoalTiming::default());
        c.send(&f, "item-1", t0).unwrap();
        assert!(c.busy() && !c.accepted());
        assert_eq!(
            c.send(&f, "item-2", t0),
            Err(SendError::Busy),
            "one goal at a time"
        );
        assert_eq!(c.poll(&f, at(t0, 500)), Vec::<Ev>::new());
        assert_eq!(f.goals_sent.borrow().len(), 1);
        // No answer in a second: sent again; the server answers the second one.
        assert_eq!(c.poll(&f, at(t0, 1000)), Vec::<Ev>::new());
        assert_eq!(f.goals_sent.borrow().len(), 2);
        f.answer_last_goal(true);
        f.feedback.borrow_mut().extend(["moving", "skewering"]);
        assert_eq!(c.poll(&f, at(t0, 1100)), vec![GoalEvent::Accepted]);
        assert!(c.accepted());
        assert_eq!(
            c.poll(&f, at(t0, 1200)),
            vec![
                GoalEvent::Feedback("moving"),
                GoalEvent::Feedback("skewering")
            ]
        );
        // The result request is asked again every 2 s; any of them may be answered.
        c.poll(&f, at(t0, 3100));
        assert_eq!(f.results_asked.borrow().len(), 2);
        assert_eq!(
            f.results_asked.borrow()[1].1,
            2,
            "for the accepted goal, the second sent"
        );
        f.finish(GoalStatusEnum::Succeeded, "on the fork");
        assert_eq!(
            c.poll(&f, at(t0, 3200)),
            vec![GoalEvent::Done(GoalEnd::Result {
                status: GoalStatusEnum::Succeeded,
                result: "on the fork"
            })]
        );
        assert!(!c.busy());
        assert_eq!(c.poll(&f, at(t0, 3300)), Vec::<Ev>::new());
    }

    #[test]
    fn no_server_a_refusal_and_a_send_that_fails_end_the_goal() {
        let (f, t0) = (Fake::default(), Instant::now());
        let mut c = GoalClient::new(GoalTiming::default());
        c.send(&f, "x", t0).unwrap();
        for s in 1..10 {
            assert!(c.poll(&f, at(t0, s * 1000)).is_empty());
        }
        assert_eq!(
            c.poll(&f, at(t0, 10_000)),
            vec![GoalEvent::Done(GoalEnd::NoServer)]
        );
        assert_eq!(
            f.goals_sent.borrow().len(),
            10,
            "sent once a second until then"
        );
        c.send(&f, "x", t0).unwrap();
        f.answer_last_goal(false);
        assert_eq!(c.poll(&f, t0), vec![GoalEvent::Done(GoalEnd::Rejected)]);
        let broken = Fake {
            fail_send: true,
            ..Fake::default()
        };
        assert_eq!(
            c.send(&broken, "x", t0),
            Err(SendError::Transport(TransportError("no writer".into())))
        );
        assert!(!c.busy());
    }

    #[test]
    fn status_unknown_is_a_lost_goal_not_its_default_result() {
        let (f, t0) = (Fake::default(), Instant::now());
        let mut c = GoalClient::new(GoalTiming::default());
        c.send(&f, "x", t0).unwrap();
        f.answer_last_goal(true);
        c.poll(&f, t0);
        f.finish(GoalStatusEnum::Unknown, "");
        assert_eq!(c.poll(&f, t0), vec![GoalEvent::Done(GoalEnd::Lost)]);
    }

    #[test]
    fn a_cancel_before_acceptance_goes_out_at_acceptance_and_once() {
        let (f, t0) = (Fake::default(), Instant::now());
        let mut c = GoalClient::new(GoalTiming::default());
        assert_eq!(
            c.cancel::<&str, &str, _>(&f, t0),
            None,
            "idle: nothing to cancel"
        );
        c.send(&f, "x", t0).unwrap();
        assert_eq!(c.cancel::<&str, &str, _>(&f, t0), None);
        assert!(f.cancels.borrow().is_empty());
        f.answer_last_goal(true);
        assert_eq!(
            c.poll(&f, at(t0, 10)),
            vec![GoalEvent::Accepted, GoalEvent::CancelSent]
        );
        assert_eq!(*f.cancels.borrow(), vec![1]);
        assert_eq!(c.cancel::<&str, &str, _>(&f, at(t0, 20)), None, "once");
        f.finish(GoalStatusEnum::Canceled, "canceled");
        let ev = c.poll(&f, at(t0, 30));
        assert!(matches!(
            ev.as_slice(),
            [GoalEvent::Done(GoalEnd::Result {
                status: GoalStatusEnum::Canceled,
                ..
            })]
        ));
    }

    #[test]
    fn the_goal_timeout_cancels_and_no_result_after_the_cancel_gives_up() {
        let (f, t0) = (Fake::default(), Instant::now());
        let timing = GoalTiming {
            goal_timeout: Some(Duration::from_secs(5)),
            give_up_after_cancel: Duration::from_secs(3),
            ..GoalTiming::default()
        };
        let mut c = GoalClient::new(timing);
        c.send(&f, "x", t0).unwrap();
        f.answer_last_goal(true);
        assert_eq!(c.poll(&f, t0), vec![GoalEvent::Accepted]);
        assert!(c.poll(&f, at(t0, 4_999)).is_empty());
        assert_eq!(c.poll(&f, at(t0, 5_000)), vec![GoalEvent::CancelSent]);
        assert!(
            c.poll(&f, at(t0, 7_999)).is_empty(),
            "waits for the canceled result"
        );
        assert_eq!(
            c.poll(&f, at(t0, 8_000)),
            vec![GoalEvent::Done(GoalEnd::NoResult)]
        );
        assert_eq!(f.cancels.borrow().len(), 1);
    }
}
