//! Control-loop timing of the AcquireFood controller over simulated attempts (the tests'
//! kinematic fake arm and scripted forque, `tests/support`): the wall-clock duration of
//! every `tick` (p50 / p99 / max) and of every `on_wrench` call that returned the hold
//! command (a force over the limit, or the skewering force reached): the delay from a
//! wrench sample to the stop command, against the 10 ms target. Prints one JSON object.
//!
//! `cargo run --release -p feeding-arm-control --example control_loop_timing [attempts]`

#[path = "../tests/support/mod.rs"]
mod support;

use feeding_acquisition::actions::{plan_candidates, Action, ActionGeometry};
use feeding_arm_control::{Controller, ControllerConfig, Phase, Target};
use feeding_msgs::feeding::FoodItem;
use support::{chain, food_pose, home_q, FoodScene, Sim, MS};

fn percentile(sorted: &[u64], p: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let i = ((sorted.len() - 1) as f64 * p).round() as usize;
    sorted[i.min(sorted.len() - 1)] as f64 / 1e3
}

fn main() -> Result<(), String> {
    let attempts: usize = std::env::args()
        .nth(1)
        .and_then(|a| a.parse().ok())
        .unwrap_or(10);
    let ch = chain()?;
    let q = home_q(&ch)?;
    let mut ticks = Vec::new();
    let mut stops = Vec::new();
    let mut outcomes = Vec::new();
    let mut on_fork = 0;
    for k in 0..attempts {
        let action = [Action::Vs0, Action::Vs90, Action::Ta0][k % 3];
        let x = 0.42 + 0.01 * (k % 7) as f64;
        let y = -0.04 + 0.012 * (k % 6) as f64;
        let mut scene = FoodScene::apple(x, y);
        if action == Action::Ta0 {
            scene.stiffness = 300.0;
        }
        let cfg = ControllerConfig {
            check_s: 2.0,
            ..ControllerConfig::default()
        };
        let mut ctrl = Controller::new(ch.clone(), cfg);
        let mut sim = Sim::new(ch.clone(), q.clone(), scene.clone(), 1_000 * MS);
        sim.idle(&mut ctrl, 200);
        let c = scene.center;
        let target = Target {
            candidates: plan_candidates(
                action,
                &food_pose(c.x, c.y, c.z, 20.0 * k as f64),
                &ActionGeometry::default(),
            )
            .map_err(|e| e.to_string())?,
            item_id: format!("item-{k}"),
            food: "apple".to_string(),
            environment: FoodItem::ISOLATED,
            expected_success: 0.8,
            skewer_force_n: None,
            perception_stamp_ns: sim.now_ns,
        };
        let js = sim.joint_state();
        ctrl.start(target, sim.now_ns, &js)
            .map_err(|e| format!("attempt {k}: {e}"))?;
        // Every other attempt meets a force spike in free space.
        let spike = k % 2 == 1;
        let mut armed = false;
        let out = sim.run(&mut ctrl, 60_000, |c, f, now| {
            if spike && !armed && c.phase() == Phase::MovingAbove {
                armed = true;
                f.faults.spike = Some((now + 150 * MS, now + 200 * MS, 6.0));
            }
            false
        });
        if out.as_ref().is_some_and(|o| o.food_on_fork) {
            on_fork += 1;
        }
        outcomes.push(out.map_or(255, |o| o.status));
        ticks.extend(sim.tick_ns);
        stops.extend(sim.stop_ns);
    }
    ticks.sort_unstable();
    stops.sort_unstable();
    println!(
        "{{\"attempts\": {attempts}, \"statuses\": {outcomes:?}, \"food_on_fork\": {on_fork}, \
         \"ticks\": {}, \
         \"tick_us\": {{\"p50\": {:.1}, \"p99\": {:.1}, \"max\": {:.1}}}, \
         \"wrench_to_hold\": {{\"n\": {}, \"p50_us\": {:.1}, \"p99_us\": {:.1}, \
         \"max_us\": {:.1}, \"target_us\": 10000}}, \"control_period_us\": 10000}}",
        ticks.len(),
        percentile(&ticks, 0.5),
        percentile(&ticks, 0.99),
        percentile(&ticks, 1.0),
        stops.len(),
        percentile(&stops, 0.5),
        percentile(&stops, 0.99),
        percentile(&stops, 1.0),
    );
    Ok(())
}
