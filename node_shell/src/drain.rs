//! Draining a subscription (or anything polled by a call: service requests and answers,
//! action goals), written once: every sample waiting, up to a budget (so one busy
//! topic cannot starve a node's other work), each handed to the caller; a sample that does
//! not decode is handed to the caller's error report and the drain goes on with the next.

use std::fmt::Debug;

/// What one drain took.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Drained {
    /// Samples handed to the caller.
    pub taken: usize,
    /// Samples that did not decode (reported).
    pub bad: usize,
}

/// Something samples can be taken from (a ros2-client subscription; a queue in tests).
pub trait Take {
    /// The sample.
    type Item;
    /// The error of a sample that cannot be taken or decoded.
    type Error: Debug;
    /// The next sample, or `None` when none is waiting.
    fn take_one(&self) -> Result<Option<Self::Item>, Self::Error>;
}

impl<T: 'static> Take for ros2_client::Subscription<T>
where
    T: serde::de::DeserializeOwned,
{
    type Item = T;
    type Error = ros2_client::ReadError;
    fn take_one(&self) -> Result<Option<T>, Self::Error> {
        self.take().map(|s| s.map(|(m, _)| m))
    }
}

/// Takes up to `budget` samples from `sub`: each to `each`, each error to `bad`.
pub fn drain<S: Take>(
    sub: &S,
    budget: usize,
    mut each: impl FnMut(S::Item),
    mut bad: impl FnMut(&S::Error),
) -> Drained {
    drain_with(sub, budget, &mut (), |_, m| each(m), |_, e| bad(e))
}

/// [`drain`] for handlers that share state (a node's counters and its rate-limited
/// logger): both get `ctx`.
pub fn drain_with<S: Take, C: ?Sized>(
    sub: &S,
    budget: usize,
    ctx: &mut C,
    each: impl FnMut(&mut C, S::Item),
    bad: impl FnMut(&mut C, &S::Error),
) -> Drained {
    drain_calls(budget, ctx, || sub.take_one(), each, bad)
}

/// [`drain_with`] over any source polled by a call (a service's requests or answers, an
/// action's goals): `next` until it has nothing, up to `budget` calls.
pub fn drain_calls<T, E, C: ?Sized>(
    budget: usize,
    ctx: &mut C,
    mut next: impl FnMut() -> Result<Option<T>, E>,
    mut each: impl FnMut(&mut C, T),
    mut bad: impl FnMut(&mut C, &E),
) -> Drained {
    let mut d = Drained::default();
    for _ in 0..budget {
        match next() {
            Ok(Some(m)) => {
                d.taken += 1;
                each(ctx, m);
            }
            Ok(None) => break,
            Err(e) => {
                d.bad += 1;
                bad(ctx, &e);
            }
        }
    }
    d
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::cell::RefCell;
    use std::collections::VecDeque;

    struct Queue(RefCell<VecDeque<Result<u32, String>>>);

    impl Take for Queue {
        type Item = u32;
        type Error = String;
        fn take_one(&self) -> Result<Option<u32>, String> {
            self.0.borrow_mut().pop_front().transpose()
        }
    }

    fn queue(items: &[Result<u32, &str>]) -> Queue {
        Queue(RefCell::new(
            items.iter().map(|r| r.map_err(|e| e.to_string())).collect(),
        ))
    }

    #[test]
    fn takes_everything_waiting_and_goes_on_after_a_bad_sample() {
        let q = queue(&[Ok(1), Err("bad cdr"), Ok(3)]);
        let (mut got, mut errs) = (Vec::new(), Vec::new());
        let d = drain(&q, 100, |m| got.push(m), |e| errs.push(e.clone()));
        assert_eq!(got, [1, 3]);
        assert_eq!(errs, ["bad cdr"]);
        assert_eq!(d, Drained { taken: 2, bad: 1 });
    }

    #[test]
    fn stops_at_the_budget_and_leaves_the_rest_waiting() {
        let q = queue(&[Ok(1), Ok(2), Ok(3)]);
        let mut got = Vec::new();
        assert_eq!(drain(&q, 2, |m| got.push(m), |_| {}).taken, 2);
        assert_eq!(got, [1, 2]);
        assert_eq!(drain(&q, 2, |m| got.push(m), |_| {}).taken, 1);
        assert_eq!(drain(&q, 2, |m| got.push(m), |_| {}), Drained::default());
    }

    #[test]
    fn both_handlers_share_the_callers_state() {
        #[derive(Default)]
        struct Node {
            sum: u32,
            log: Vec<String>,
        }
        let q = queue(&[Ok(2), Err("short"), Ok(5)]);
        let mut node = Node::default();
        let d = drain_with(
            &q,
            10,
            &mut node,
            |n, m| n.sum += m,
            |n, e| n.log.push(format!("dropped: {e}")),
        );
        assert_eq!(
            (node.sum, node.log.as_slice()),
            (7, ["dropped: short".to_string()].as_slice())
        );
        assert_eq!(d, Drained { taken: 2, bad: 1 });
    }
}
