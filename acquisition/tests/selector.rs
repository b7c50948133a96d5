//! The (item, action) selector: greedy picks the argmax (ties deterministic), stale and
//! invalid items are never chosen and are reported, requests for one item, epsilon-greedy at
//! 0 and 1, LinUCB shifting away from an action that keeps failing (with the lab's figures
//! and with a weak prior), top-two Thompson sampling (its Beta draws, its share of the
//! runner-up against epsilon-greedy's), and the AcquisitionTarget built from a selection.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use feeding_acquisition::actions::Action;
use feeding_acquisition::rng::Pcg32;
use feeding_acquisition::selector::{
    Features, LinUcbParams, Observed, Policy, Prior, ScoredItem, SelectError, Selector,
    SelectorError, SelectorParams, SkipReason, ThompsonParams,
};
use feeding_acquisition::{acquisition_target, frames::isometry_to_pose};
use feeding_msgs::builtin_interfaces::Time;
use feeding_msgs::feeding::{AcquisitionTrial, FoodItem};
use feeding_msgs::geometry_msgs::{Point, Pose, Quaternion};
use nalgebra::Isometry3;

const NOW_MS: i64 = 100_000;

fn t(ms: i64) -> Time {
    Time::from_nanos(ms * 1_000_000)
}

fn item(id: &str, label: &str, rates: [f32; 6], stamp_ms: i64) -> ScoredItem {
    ScoredItem::new(
        FoodItem {
            id: id.into(),
            label: label.into(),
            environment: FoodItem::ISOLATED,
            success_rates: rates.to_vec(),
            pose: Pose {
                position: Point {
                    x: 0.01,
                    y: -0.02,
                    z: 0.35,
                },
                orientation: Quaternion {
                    x: 0.0,
                    y: 0.0,
                    z: 0.0,
                    w: 1.0,
                },
            },
            ..FoodItem::default()
        },
        t(stamp_ms),
    )
}

fn selector(policy: Policy) -> Selector {
    Selector::new(SelectorParams {
        policy,
        max_age_s: 0.5,
        ..SelectorParams::default()
    })
    .unwrap()
}

fn random_rates(rng: &mut Pcg32) -> [f32; 6] {
    let mut r = [0.0f32; 6];
    for v in &mut r {
        *v = rng.next_f64() as f32;
    }
    r
}

/// The argmax over items and actions, computed here the obvious way.
fn argmax(items: &[ScoredItem]) -> (String, usize) {
    let mut best = (String::new(), 0, f32::MIN);
    for it in items {
        for (a, &r) in it.item.success_rates.iter().enumerate() {
            if r > best.2 {
                best = (it.item.id.clone(), a, r);
            }
        }
    }
    (best.0, best.1)
}

#[test]
fn greedy_picks_the_argmax() {
    let mut s = selector(Policy::Greedy);
    let items = vec![
        item("a", "carrot", [0.2, 0.3, 0.1, 0.4, 0.1, 0.2], NOW_MS),
        item("b", "banana", [0.1, 0.2, 0.3, 0.2, 0.9, 0.5], NOW_MS),
        item("c", "grape", [0.5, 0.5, 0.8, 0.1, 0.1, 0.1], NOW_MS),
    ];
    let sel = s.select(&items, t(NOW_MS), None).unwrap();
    assert_eq!((sel.item_id.as_str(), sel.action), ("b", Action::Ta0));
    assert_eq!(sel.index, 1);
    assert_eq!(sel.label, "banana");
    assert!((sel.predicted_success - 0.9).abs() < 1e-6);
    assert!(!sel.explored && sel.skipped.is_empty());
    // Over a random stream.
    let mut rng = Pcg32::new(7);
    for round in 0..500 {
        let n = 1 + rng.below(6);
        let items: Vec<ScoredItem> = (0..n)
            .map(|i| item(&format!("item{i}"), "apple", random_rates(&mut rng), NOW_MS))
            .collect();
        let sel = s.select(&items, t(NOW_MS), None).unwrap();
        let (id, a) = argmax(&items);
        assert_eq!(
            (sel.item_id.clone(), sel.action as usize),
            (id, a),
            "round {round}"
        );
    }
}

#[test]
fn ties_are_broken_deterministically() {
    let mut s = selector(Policy::Greedy);
    let rates = [0.7, 0.7, 0.2, 0.7, 0.1, 0.1];
    let a = item("b-item", "kiwi", rates, NOW_MS);
    let b = item("a-item", "kiwi", rates, NOW_MS);
    for items in [vec![a.clone(), b.clone()], vec![b.clone(), a.clone()]] {
        let sel = s.select(&items, t(NOW_MS), None).unwrap();
        assert_eq!(sel.item_id, "a-item");
        assert_eq!(sel.action, Action::Vs0);
    }
}

#[test]
fn stale_items_are_never_chosen() {
    let mut s = selector(Policy::Greedy);
    // The best item is 0.6 s old (limit 0.5 s).
    let items = vec![
        item("old", "carrot", [1.0; 6], NOW_MS - 600),
        item(
            "fresh",
            "carrot",
            [0.3, 0.2, 0.2, 0.2, 0.2, 0.2],
            NOW_MS - 100,
        ),
        item("future", "carrot", [1.0; 6], NOW_MS + 900),
    ];
    let sel = s.select(&items, t(NOW_MS), None).unwrap();
    assert_eq!(sel.item_id, "fresh");
    assert_eq!(sel.skipped.len(), 2);
    assert!(matches!(
        sel.skipped[0].reason,
        SkipReason::Stale { age_s, max_age_s } if (age_s - 0.6).abs() < 1e-9 && max_age_s == 0.5
    ));
    assert!(matches!(
        sel.skipped[1].reason,
        SkipReason::FromTheFuture { .. }
    ));
    // Everything stale: an error naming every item and why.
    let err = s.select(&items[..1], t(NOW_MS), None).unwrap_err();
    assert!(matches!(err, SelectError::NoCandidates { ref skipped } if skipped.len() == 1));
    assert!(
        err.to_string().contains("old: rates are 0.600 s old"),
        "{err}"
    );
    // A random stream with random ages, every policy, full exploration included.
    for policy in [
        Policy::Greedy,
        Policy::EpsilonGreedy { epsilon: 1.0 },
        Policy::LinUcb(LinUcbParams::default()),
    ] {
        let mut s = selector(policy);
        let mut rng = Pcg32::new(99);
        let mut chosen = 0;
        for _ in 0..400 {
            let items: Vec<ScoredItem> = (0..4)
                .map(|i| {
                    let age = (rng.next_f64() * 1000.0) as i64;
                    item(
                        &format!("i{i}"),
                        "grape",
                        random_rates(&mut rng),
                        NOW_MS - age,
                    )
                })
                .collect();
            match s.select(&items, t(NOW_MS), None) {
                Ok(sel) => {
                    chosen += 1;
                    let age = NOW_MS - items[sel.index].stamp.to_nanos() / 1_000_000;
                    assert!(age <= 500, "chose an item {age} ms old");
                }
                Err(SelectError::NoCandidates { skipped }) => {
                    assert!(skipped
                        .iter()
                        .all(|s| matches!(s.reason, SkipReason::Stale { .. })));
                }
                Err(e) => panic!("{e}"),
            }
        }
        assert!(chosen > 300);
    }
}

#[test]
fn items_without_pose_or_rates_are_skipped_with_a_reason() {
    let mut s = selector(Policy::Greedy);
    let mut no_depth = item("no-depth", "apple", [0.99; 6], NOW_MS);
    no_depth.item.pose.position.z = 0.0;
    let mut behind = item("behind", "apple", [0.99; 6], NOW_MS);
    behind.item.pose.position.z = -0.2;
    let mut nan = item("nan", "apple", [0.99; 6], NOW_MS);
    nan.item.pose.position.x = f64::NAN;
    let mut unscored = item("unscored", "apple", [0.99; 6], NOW_MS);
    unscored.item.success_rates.clear();
    let mut out_of_range = item("range", "apple", [0.99; 6], NOW_MS);
    out_of_range.item.success_rates[3] = 1.5;
    let mut nan_rate = item("nan-rate", "apple", [0.99; 6], NOW_MS);
    nan_rate.item.success_rates[0] = f32::NAN;
    let good = item("good", "apple", [0.1, 0.2, 0.3, 0.4, 0.5, 0.6], NOW_MS);
    let items = vec![
        no_depth,
        behind,
        nan,
        unscored,
        out_of_range,
        nan_rate,
        good,
    ];
    let sel = s.select(&items, t(NOW_MS), None).unwrap();
    assert_eq!((sel.item_id.as_str(), sel.action), ("good", Action::Ta90));
    let reasons: Vec<(String, String)> = sel
        .skipped
        .iter()
        .map(|s| (s.item_id.clone(), s.reason.to_string()))
        .collect();
    assert_eq!(reasons.len(), 6, "{reasons:?}");
    assert!(matches!(sel.skipped[0].reason, SkipReason::NoPose(_)));
    assert!(matches!(sel.skipped[1].reason, SkipReason::NoPose(_)));
    assert!(matches!(sel.skipped[2].reason, SkipReason::NoPose(_)));
    assert!(matches!(sel.skipped[3].reason, SkipReason::BadRates(_)));
    assert!(reasons[4].1.contains("TV90 = 1.5"), "{reasons:?}");
    assert!(matches!(sel.skipped[5].reason, SkipReason::BadRates(_)));
    eprintln!("skip reasons: {reasons:#?}");
}

#[test]
fn a_requested_item_gets_its_best_action_or_a_reason() {
    let mut s = selector(Policy::Greedy);
    let items = vec![
        item("a", "carrot", [0.2, 0.3, 0.1, 0.4, 0.1, 0.2], NOW_MS),
        item("b", "banana", [0.1, 0.2, 0.3, 0.2, 0.9, 0.5], NOW_MS),
        item("stale", "banana", [0.9; 6], NOW_MS - 5000),
    ];
    let sel = s.select(&items, t(NOW_MS), Some("a")).unwrap();
    assert_eq!((sel.item_id.as_str(), sel.action), ("a", Action::Tv90));
    assert!(matches!(
        s.select(&items, t(NOW_MS), Some("zz")),
        Err(SelectError::ItemNotFound { ref id }) if id == "zz"
    ));
    let err = s.select(&items, t(NOW_MS), Some("stale")).unwrap_err();
    assert!(matches!(
        err,
        SelectError::ItemUnusable {
            reason: SkipReason::Stale { .. },
            ..
        }
    ));
    assert!(err
        .to_string()
        .contains("\"stale\" cannot be chosen: rates are 5.000 s old"));
    // The same id in two frames: the newer one counts.
    let twice = vec![
        item("x", "kiwi", [0.9, 0.1, 0.1, 0.1, 0.1, 0.1], NOW_MS - 200),
        item("x", "kiwi", [0.1, 0.8, 0.1, 0.1, 0.1, 0.1], NOW_MS - 100),
    ];
    let sel = s.select(&twice, t(NOW_MS), Some("x")).unwrap();
    assert_eq!((sel.index, sel.action), (1, Action::Vs90));
}

#[test]
fn epsilon_zero_is_greedy_and_epsilon_one_is_uniform() {
    let mut greedy = selector(Policy::Greedy);
    let mut eps0 = selector(Policy::EpsilonGreedy { epsilon: 0.0 });
    let mut rng = Pcg32::new(3);
    for _ in 0..500 {
        let items: Vec<ScoredItem> = (0..3)
            .map(|i| item(&format!("i{i}"), "grape", random_rates(&mut rng), NOW_MS))
            .collect();
        let a = greedy.select(&items, t(NOW_MS), None).unwrap();
        let b = eps0.select(&items, t(NOW_MS), None).unwrap();
        assert_eq!((a.index, a.action, a.score), (b.index, b.action, b.score));
        assert!(!b.explored);
    }
    // epsilon 1 over 3 items x 6 actions: each of the 18 pairs about 1/18 of the time.
    let mut eps1 = selector(Policy::EpsilonGreedy { epsilon: 1.0 });
    let items: Vec<ScoredItem> = (0..3)
        .map(|i| item(&format!("i{i}"), "grape", random_rates(&mut rng), NOW_MS))
        .collect();
    let n = 18_000;
    let mut counts = [[0usize; 6]; 3];
    for _ in 0..n {
        let sel = eps1.select(&items, t(NOW_MS), None).unwrap();
        assert!(sel.explored);
        counts[sel.index][sel.action as usize] += 1;
    }
    let expected = n as f64 / 18.0;
    let chi2: f64 = counts
        .iter()
        .flatten()
        .map(|&c| (c as f64 - expected).powi(2) / expected)
        .sum();
    eprintln!("epsilon 1: counts {counts:?}, chi-square {chi2:.1} (17 dof; 99.9 % bound 40.8)");
    assert!(chi2 < 40.8, "chi-square {chi2}");
    // Same seed, same stream.
    let mut again = selector(Policy::EpsilonGreedy { epsilon: 1.0 });
    let mut other = selector(Policy::EpsilonGreedy { epsilon: 1.0 });
    for _ in 0..50 {
        let a = again.select(&items, t(NOW_MS), None).unwrap();
        let b = other.select(&items, t(NOW_MS), None).unwrap();
        assert_eq!((a.index, a.action), (b.index, b.action));
    }
    // epsilon 0.2: explores about a fifth of the time.
    let mut eps = selector(Policy::EpsilonGreedy { epsilon: 0.2 });
    let explored = (0..5000)
        .filter(|_| eps.select(&items, t(NOW_MS), None).unwrap().explored)
        .count();
    assert!((explored as f64 / 5000.0 - 0.2).abs() < 0.02, "{explored}");
}

#[test]
fn beta_draws_have_the_betas_mean_variance_and_shape() {
    let mut rng = Pcg32::new(11);
    // Shapes below and above 1, and the rates the selector sees (k p, k (1 - p)).
    for (a, b) in [(0.3, 0.7), (1.0, 1.0), (2.0, 5.0), (9.5, 0.5), (95.0, 5.0)] {
        let n = 100_000;
        let xs: Vec<f64> = (0..n).map(|_| rng.beta(a, b)).collect();
        assert!(
            xs.iter().all(|x| (0.0..=1.0).contains(x)),
            "Beta({a}, {b}) left [0, 1]"
        );
        let mean = xs.iter().sum::<f64>() / n as f64;
        let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n as f64;
        let (m0, v0) = (a / (a + b), a * b / ((a + b).powi(2) * (a + b + 1.0)));
        // Five standard errors of the mean; the variance within 3 %.
        assert!(
            (mean - m0).abs() < 5.0 * (v0 / n as f64).sqrt(),
            "Beta({a}, {b}) mean {mean}, expected {m0}"
        );
        assert!(
            (var / v0 - 1.0).abs() < 0.03,
            "Beta({a}, {b}) variance {var}, expected {v0}"
        );
    }
    // Beta(1, 1) is uniform: ten equal bins, chi-square with 9 dof (99.9 % bound 27.9).
    let n = 50_000;
    let mut bins = [0usize; 10];
    for _ in 0..n {
        bins[((rng.beta(1.0, 1.0) * 10.0) as usize).min(9)] += 1;
    }
    let e = n as f64 / 10.0;
    let chi2: f64 = bins.iter().map(|&c| (c as f64 - e).powi(2) / e).sum();
    assert!(chi2 < 27.9, "Beta(1, 1) bins {bins:?}, chi-square {chi2}");
}

/// The share of each action over `n` selections from one item with `rates`.
fn shares(policy: Policy, rates: [f32; 6], n: usize) -> [f64; 6] {
    let thompson = matches!(policy, Policy::Thompson(_));
    let mut s = selector(policy);
    let items = vec![item("bp", "unknown", rates, NOW_MS)];
    let mut counts = [0usize; 6];
    for _ in 0..n {
        let sel = s.select(&items, t(NOW_MS), None).unwrap();
        // Thompson's explored means: not the item's greedy action (VS90 here); epsilon-greedy's,
        // that the uniform draw was taken.
        if thompson {
            assert_eq!(sel.explored, sel.action != Action::Vs90);
        }
        assert_eq!(sel.predicted_success, rates[sel.action as usize] as f64);
        counts[sel.action as usize] += 1;
    }
    counts.map(|c| c as f64 / n as f64)
}

#[test]
fn top_two_thompson_tries_the_runner_up_far_more_than_epsilon_greedy() {
    // The fine-tuned model's rates for a bell pepper at the rim (bench/LOOP.md): VS90 first,
    // TV0 a close second, TA0 and TA90 far below.
    let rates = [0.60, 0.945, 0.805, 0.67, 0.19, 0.23];
    let n = 20_000;
    let tt = shares(Policy::Thompson(ThompsonParams::default()), rates, n);
    let plain = shares(
        Policy::Thompson(ThompsonParams {
            leader: 1.0,
            ..ThompsonParams::default()
        }),
        rates,
        n,
    );
    let eps = shares(Policy::EpsilonGreedy { epsilon: 0.8 }, rates, n);
    eprintln!("top-two {tt:.3?}\nplain {plain:.3?}\nepsilon 0.8 {eps:.3?}");
    // Epsilon-greedy at 0.8: every action 0.8 / 6 of the time beside the greedy one.
    assert!((eps[2] - 0.8 / 6.0).abs() < 0.015, "{eps:?}");
    // Top-two: the leader about half the time, the runner-up most of the rest.
    assert!((0.4..0.6).contains(&tt[1]), "{tt:?}");
    assert!(
        tt[2] > 2.0 * eps[2],
        "TV0: top-two {} against epsilon-greedy {}",
        tt[2],
        eps[2]
    );
    // The actions rated far below are seldom spent on (epsilon-greedy: 0.13 each).
    assert!(tt[4] < 0.02 && tt[5] < 0.03, "{tt:?}");
    // Plain Thompson sampling plays the leader most of the time, still the runner-up second.
    assert!(
        plain[1] > 0.75 && plain[2] > plain[0] && plain[2] > plain[3],
        "{plain:?}"
    );
    // A larger prior weight (more sure of the rates) explores less.
    let sure = shares(
        Policy::Thompson(ThompsonParams {
            prior_trials: 1000.0,
            leader: 1.0,
        }),
        rates,
        5000,
    );
    assert!(sure[1] > 0.99, "{sure:?}");
}

#[test]
fn thompson_picks_items_by_their_draws_reproducibly_and_checks_its_parameters() {
    // Two items: one all but sure to fail, the other likely to work: the first is seldom chosen.
    let items = vec![
        item("bad", "unknown", [0.05; 6], NOW_MS),
        item("good", "unknown", [0.2, 0.9, 0.3, 0.2, 0.1, 0.1], NOW_MS),
    ];
    let mut s = selector(Policy::Thompson(ThompsonParams::default()));
    let bad = (0..2000)
        .filter(|_| s.select(&items, t(NOW_MS), None).unwrap().item_id == "bad")
        .count();
    assert!(
        bad < 20,
        "the near-certain failure was chosen {bad} times in 2000"
    );
    // The same seed draws the same sequence; another seed another.
    let run = |seed| {
        let mut s = Selector::new(SelectorParams {
            policy: Policy::Thompson(ThompsonParams::default()),
            max_age_s: 0.5,
            seed,
            ..SelectorParams::default()
        })
        .unwrap();
        (0..200)
            .map(|_| s.select(&items, t(NOW_MS), None).unwrap().action)
            .collect::<Vec<_>>()
    };
    assert_eq!(run(5), run(5));
    assert_ne!(run(5), run(6));
    for bad in [
        ThompsonParams {
            prior_trials: 0.0,
            leader: 0.5,
        },
        ThompsonParams {
            prior_trials: f64::NAN,
            leader: 0.5,
        },
        ThompsonParams {
            prior_trials: 10.0,
            leader: 1.5,
        },
    ] {
        let err = Selector::new(SelectorParams {
            policy: Policy::Thompson(bad),
            ..SelectorParams::default()
        });
        assert!(
            matches!(err, Err(SelectorError::InvalidParams(_))),
            "{bad:?} accepted"
        );
    }
}

fn trial(food: &str, action: Action, success: bool) -> AcquisitionTrial {
    AcquisitionTrial {
        stamp: t(NOW_MS),
        food: food.into(),
        environment: FoodItem::ISOLATED,
        action: action.index(),
        success,
        peak_force_n: 8.0,
        item_id: String::new(),
        decided_by: AcquisitionTrial::DECIDED_BY_FORCE_CHECK,
    }
}

#[test]
fn trials_match_selections_by_item_and_a_persons_verdict_replaces_the_force_check() {
    let mut s = selector(Policy::LinUcb(LinUcbParams {
        lambda: 10.0,
        ..LinUcbParams::default()
    }));
    let piece = item("item-7", "unknown", [0.3, 0.6, 0.2, 0.2, 0.2, 0.2], NOW_MS);
    let sel = s
        .select(std::slice::from_ref(&piece), t(NOW_MS), None)
        .unwrap();
    assert_eq!(sel.action, Action::Vs90);
    let x = s.context(&piece).unwrap();
    let force_check = AcquisitionTrial {
        item_id: "item-7".into(),
        ..trial("unknown", Action::Vs90, true)
    };
    // Another item's trial matches nothing, whatever its label says.
    assert_eq!(
        s.observe(&AcquisitionTrial {
            item_id: "item-8".into(),
            ..force_check.clone()
        }),
        Observed::NoMatchingSelection
    );
    assert_eq!(s.observe(&force_check), Observed::Learnt);
    let after_force_check = s.bandit().unwrap().estimate(Action::Vs90, &x);
    let verdict = |success| AcquisitionTrial {
        success,
        decided_by: AcquisitionTrial::DECIDED_BY_PERSON,
        ..force_check.clone()
    };
    assert_eq!(s.observe(&verdict(true)), Observed::Confirmed);
    assert_eq!(
        s.observe(&AcquisitionTrial {
            stamp: t(NOW_MS + 1),
            ..verdict(false)
        }),
        Observed::NoMatchingSelection,
        "a verdict on a trial not learnt from"
    );
    assert_eq!(s.observe(&verdict(false)), Observed::Corrected);
    // What is learnt now is what a failure would have taught, and the trial counts once.
    let mut direct = selector(Policy::LinUcb(LinUcbParams {
        lambda: 10.0,
        ..LinUcbParams::default()
    }));
    direct.learn(Action::Vs90, &x, false);
    let b = s.bandit().unwrap();
    assert!(
        (b.estimate(Action::Vs90, &x) - direct.bandit().unwrap().estimate(Action::Vs90, &x)).abs()
            < 1e-12
    );
    assert!(b.estimate(Action::Vs90, &x) < after_force_check);
    assert_eq!(b.trials(Action::Vs90), 1);
    // The person changes their mind back: the success is learnt again.
    assert_eq!(s.observe(&verdict(true)), Observed::Corrected);
    assert!((s.bandit().unwrap().estimate(Action::Vs90, &x) - after_force_check).abs() < 1e-12);
    // Greedy learns nothing from a verdict.
    let mut g = selector(Policy::Greedy);
    assert_eq!(g.observe(&verdict(false)), Observed::NotLearning);
}

/// Scripted stream: one banana keeps failing with whatever the first choice was (the
/// argmax, VS0 here) and succeeds with any other. Returns (failures before the switch, the
/// action switched to).
fn failures_until_switch(params: LinUcbParams) -> (usize, Action) {
    let mut s = selector(Policy::LinUcb(params));
    let banana = item("banana-1", "banana", [0.8, 0.7, 0.5, 0.4, 0.3, 0.2], NOW_MS);
    let first = s
        .select(std::slice::from_ref(&banana), t(NOW_MS), None)
        .unwrap();
    assert_eq!(
        first.action,
        Action::Vs0,
        "before learning, LinUCB ranks as SPANet"
    );
    for failures in 0..10_000 {
        let sel = s
            .select(std::slice::from_ref(&banana), t(NOW_MS), None)
            .unwrap();
        if sel.action != first.action {
            // The new action succeeds: it keeps being chosen.
            for _ in 0..5 {
                assert_eq!(
                    s.observe(&trial("Banana", sel.action, true)),
                    Observed::Learnt
                );
                let again = s
                    .select(std::slice::from_ref(&banana), t(NOW_MS), None)
                    .unwrap();
                assert_eq!(again.action, sel.action);
            }
            return (failures, sel.action);
        }
        assert_eq!(
            s.observe(&trial("banana", sel.action, false)),
            Observed::Learnt
        );
    }
    panic!("LinUCB never moved away from {}", first.action);
}

#[test]
fn linucb_shifts_away_from_an_action_that_keeps_failing() {
    // The lab's figures: alpha 0.01, lambda 1000, SPANet's rates + bias as the context.
    let (n, to) = failures_until_switch(LinUcbParams::default());
    // Closed form (see the selector's docs): n ~ lambda (p0/p1 - 1) / |x|^2.
    let x2: f64 = [0.8f64, 0.7, 0.5, 0.4, 0.3, 0.2, 1.0]
        .iter()
        .map(|v| v * v)
        .sum();
    let predicted = 1000.0 * (0.8 / 0.7 - 1.0) / x2;
    eprintln!(
        "LinUCB (alpha 0.01, lambda 1000): VS0 failed {n} times before the switch to {to} \
         (closed form {predicted:.1})"
    );
    assert_eq!(to, Action::Vs90, "the runner-up");
    assert!((n as f64 - predicted).abs() < 3.0, "{n} vs {predicted}");
    // A weak prior (conban_spanet's default lambda 10): one failure is enough.
    let (n10, to10) = failures_until_switch(LinUcbParams {
        lambda: 10.0,
        ..LinUcbParams::default()
    });
    eprintln!("LinUCB (alpha 0.01, lambda 10): {n10} failure(s) before the switch to {to10}");
    assert!(n10 <= 2);
}

#[test]
fn linucb_learns_only_from_its_own_selections() {
    let mut s = selector(Policy::LinUcb(LinUcbParams::default()));
    let kiwi = item("k", "kiwi", [0.3, 0.6, 0.2, 0.2, 0.2, 0.2], NOW_MS);
    let sel = s
        .select(std::slice::from_ref(&kiwi), t(NOW_MS), None)
        .unwrap();
    assert_eq!(sel.action, Action::Vs90);
    // A trial of another food, environment or action matches nothing.
    assert_eq!(
        s.observe(&trial("apple", Action::Vs90, false)),
        Observed::NoMatchingSelection
    );
    assert_eq!(
        s.observe(&trial("kiwi", Action::Tv0, false)),
        Observed::NoMatchingSelection
    );
    let mut wall = trial("kiwi", Action::Vs90, false);
    wall.environment = FoodItem::WALL;
    assert_eq!(s.observe(&wall), Observed::NoMatchingSelection);
    assert_eq!(s.bandit().unwrap().trials(Action::Vs90), 0);
    assert_eq!(
        s.observe(&trial("kiwi", Action::Vs90, false)),
        Observed::Learnt
    );
    assert_eq!(s.bandit().unwrap().trials(Action::Vs90), 1);
    // Consumed: the same outcome again matches nothing.
    assert_eq!(
        s.observe(&trial("kiwi", Action::Vs90, false)),
        Observed::NoMatchingSelection
    );
    // Greedy does not learn, but still matches.
    let mut g = selector(Policy::Greedy);
    g.select(std::slice::from_ref(&kiwi), t(NOW_MS), None)
        .unwrap();
    assert_eq!(
        g.observe(&trial("kiwi", Action::Vs90, true)),
        Observed::NotLearning
    );
}

#[test]
fn linucb_with_custom_features() {
    let params = LinUcbParams {
        features: Features::Custom { dim: 3 },
        prior: Prior::Zero,
        lambda: 1.0,
        alpha: 0.5,
    };
    let mut s = selector(Policy::LinUcb(params));
    let mut a = item("a", "carrot", [0.5; 6], NOW_MS);
    a.features = Some(vec![1.0, 0.0, 1.0]);
    let mut no_features = item("b", "carrot", [0.9; 6], NOW_MS);
    no_features.features = None;
    let mut wrong = item("c", "carrot", [0.9; 6], NOW_MS);
    wrong.features = Some(vec![1.0; 4]);
    let items = vec![a, no_features, wrong];
    let sel = s.select(&items, t(NOW_MS), None).unwrap();
    assert_eq!(sel.item_id, "a");
    assert_eq!(sel.skipped.len(), 2);
    assert!(sel
        .skipped
        .iter()
        .all(|s| matches!(s.reason, SkipReason::BadFeatures(_))));
    // With a zero prior every action starts equal: the tie goes to VS0; after it fails,
    // its bonus and estimate drop and another action is tried.
    assert_eq!(sel.action, Action::Vs0);
    s.observe(&trial("carrot", Action::Vs0, false));
    let next = s.select(&items, t(NOW_MS), None).unwrap();
    assert_ne!(next.action, Action::Vs0);
}

#[test]
fn bad_parameters_are_refused() {
    let bad = |policy: Policy, max_age_s: f64| {
        Selector::new(SelectorParams {
            policy,
            max_age_s,
            ..SelectorParams::default()
        })
        .err()
    };
    assert!(bad(Policy::Greedy, 0.0).is_some());
    assert!(bad(Policy::EpsilonGreedy { epsilon: 1.5 }, 1.0).is_some());
    assert!(bad(
        Policy::LinUcb(LinUcbParams {
            lambda: 0.0,
            ..LinUcbParams::default()
        }),
        1.0
    )
    .is_some());
    assert!(bad(
        Policy::LinUcb(LinUcbParams {
            features: Features::Custom { dim: 4 },
            ..LinUcbParams::default()
        }),
        1.0
    )
    .is_some());
    assert!(bad(
        Policy::LinUcb(LinUcbParams {
            prior: Prior::Weights(vec![vec![0.0; 7]; 5]),
            ..LinUcbParams::default()
        }),
        1.0
    )
    .is_some());
    assert!(matches!(
        Policy::from_name(
            "softmax",
            0.1,
            LinUcbParams::default(),
            ThompsonParams::default()
        ),
        Err(SelectorError::InvalidParams(_))
    ));
    for name in ["greedy", "epsilon_greedy", "LinUCB", "Thompson"] {
        let p = Policy::from_name(
            name,
            0.1,
            LinUcbParams::default(),
            ThompsonParams::default(),
        )
        .unwrap();
        assert_eq!(p.name(), name.to_lowercase());
    }
}

#[test]
fn a_selection_becomes_an_acquisition_target() {
    let mut s = selector(Policy::Greedy);
    let items = vec![item(
        "c1",
        "Celery",
        [0.1, 0.2, 0.3, 0.2, 0.1, 0.65],
        NOW_MS,
    )];
    let sel = s.select(&items, t(NOW_MS), None).unwrap();
    let food = Isometry3::translation(0.45, 0.01, 0.02);
    let target = acquisition_target(&sel, &food, t(NOW_MS - 30), "j2n6s200_link_base");
    assert_eq!(target.item_id, "c1");
    assert_eq!(target.action, 5);
    assert!((target.expected_success - 0.65).abs() < 1e-6);
    // How hard to push is the arm's phase threshold, never the label's.
    assert_eq!(target.skewer_force_n, 0.0);
    assert_eq!(target.header.frame_id, "j2n6s200_link_base");
    assert_eq!(target.header.stamp, t(NOW_MS - 30));
    assert_eq!(target.food_pose, isometry_to_pose(&food));
    let unknown = vec![item("p", "pizza", [0.5; 6], NOW_MS)];
    let sel = s.select(&unknown, t(NOW_MS), None).unwrap();
    let target = acquisition_target(&sel, &food, t(NOW_MS), "base");
    assert_eq!(target.skewer_force_n, 0.0);
}

#[test]
fn random_action_takes_the_greedy_item_with_every_action_about_equally() {
    let mut s = selector(Policy::RandomAction);
    let items = vec![
        item("a", "carrot", [0.2, 0.3, 0.1, 0.4, 0.1, 0.2], NOW_MS),
        item("b", "banana", [0.1, 0.2, 0.3, 0.2, 0.9, 0.5], NOW_MS),
    ];
    let mut counts = [0usize; 6];
    for _ in 0..600 {
        let sel = s.select(&items, t(NOW_MS), None).unwrap();
        assert_eq!(sel.item_id, "b");
        assert!(sel.explored);
        assert!(
            (sel.predicted_success - items[1].item.success_rates[sel.action as usize] as f64).abs()
                < 1e-6
        );
        counts[sel.action as usize] += 1;
    }
    // 100 expected each; 60..140 is far outside chance for a uniform draw.
    assert!(
        counts.iter().all(|&c| (60..=140).contains(&c)),
        "{counts:?}"
    );
    assert_eq!(
        Policy::from_name(
            "random_action",
            0.0,
            LinUcbParams::default(),
            ThompsonParams::default()
        )
        .unwrap(),
        Policy::RandomAction
    );
}
