//! The node's ROS 2 parameters and the [`CoreConfig`] they give.

use std::path::PathBuf;

use feeding_acquisition::selector::{LinUcbParams, ThompsonParams};
use feeding_acquisition::{Policy, SelectorParams};
use feeding_node_shell::params::ParamError;
use feeding_node_shell::{ParamDecl, ParamValue, Params};

use crate::CoreConfig;

/// Every parameter of the node.
pub fn decls() -> Vec<ParamDecl> {
    vec![
        ParamDecl::new(
            "policy",
            ParamValue::String("greedy".into()),
            "greedy (the paper), epsilon_greedy, linucb, thompson (top-two Thompson sampling on \
             SPANet's rates, for exploration), random_action (the greedy item, a random action) \
             or oracle (simulation only: greedy over the true rates, see oracle_table)",
        ),
        ParamDecl::new(
            "oracle_table",
            ParamValue::String("config/food_success_rates.yaml".into()),
            "oracle: the success table the simulator draws from (with /sim/ground_truth)",
        ),
        ParamDecl::new(
            "epsilon",
            ParamValue::Double(0.1),
            "epsilon_greedy: chance of a random (item, action)",
        )
        .range(0.0, 1.0)
        .dynamic(),
        ParamDecl::new(
            "thompson_trials",
            ParamValue::Double(10.0),
            "thompson: trials SPANet's rate is worth (each rate drawn from Beta(k p, k (1 - p))); \
             smaller explores more",
        )
        .range(0.01, 1e6),
        ParamDecl::new(
            "thompson_leader",
            ParamValue::Double(0.5),
            "thompson: chance of the leading action; otherwise the item's challenger (1: plain \
             Thompson sampling)",
        )
        .range(0.0, 1.0),
        ParamDecl::new(
            "linucb_alpha",
            ParamValue::Double(0.01),
            "linucb: exploration weight",
        )
        .range(0.0, 100.0),
        ParamDecl::new(
            "linucb_lambda",
            ParamValue::Double(1000.0),
            "linucb: L2 regularisation toward SPANet's rates",
        )
        .range(1e-6, 1e9),
        ParamDecl::new(
            "seed",
            ParamValue::Integer(1),
            "seed of the exploration generator",
        )
        .range(0.0, 1e15),
        ParamDecl::new(
            "max_age_s",
            ParamValue::Double(1.0),
            "items whose rates are older than this are never chosen (s)",
        )
        .range(0.001, 3600.0)
        .dynamic(),
        ParamDecl::new(
            "leave_labels",
            ParamValue::StringArray(vec!["lettuce".into()]),
            "labels of foods the person leaves on the plate (never chosen; the paper's lettuce base)",
        ),
        ParamDecl::new(
            "urdf_path",
            ParamValue::String("urdf/jaco_forque.urdf".into()),
            "the robot's URDF (relative: to the current directory)",
        ),
        ParamDecl::new(
            "base_frame",
            ParamValue::String("j2n6s200_link_base".into()),
            "robot base frame: the target's frame",
        ),
        ParamDecl::new(
            "camera_frame",
            ParamValue::String("camera_color_optical_frame".into()),
            "the scored items' frame",
        ),
        ParamDecl::new(
            "joint_history",
            ParamValue::Integer(200),
            "joint states kept to look up the arm at a frame's stamp",
        )
        .range(2.0, 100000.0),
        ParamDecl::new(
            "joint_tolerance_s",
            ParamValue::Double(0.1),
            "how far past the newest joint state a frame's stamp may be (s)",
        )
        .range(0.0, 10.0),
        ParamDecl::new(
            "state_file",
            ParamValue::String(String::new()),
            "what the policy learnt, kept across restarts (one file per user; written after every \
             trial, read at start); empty: not kept",
        ),
        ParamDecl::new(
            "state_reset",
            ParamValue::Bool(false),
            "start fresh (and overwrite the state file) when it is refused, instead of not starting",
        ),
        ParamDecl::new(
            "use_sim_time",
            ParamValue::Bool(false),
            "take the time from /clock (the simulator's) instead of the system clock",
        ),
    ]
}

/// The configuration from resolved parameters.
pub fn config(p: &Params) -> Result<CoreConfig, ParamError> {
    let linucb = LinUcbParams {
        alpha: p.f64("linucb_alpha")?,
        lambda: p.f64("linucb_lambda")?,
        ..LinUcbParams::default()
    };
    let name = p.string("policy")?;
    let oracle = name.trim().eq_ignore_ascii_case("oracle");
    let policy_name = if oracle { "greedy" } else { name.as_str() };
    let thompson = ThompsonParams {
        prior_trials: p.f64("thompson_trials")?,
        leader: p.f64("thompson_leader")?,
    };
    let policy =
        Policy::from_name(policy_name, p.f64("epsilon")?, linucb, thompson).map_err(|e| {
            ParamError::Invalid {
                name: "policy".into(),
                why: e.to_string(),
            }
        })?;
    Ok(CoreConfig {
        selector: SelectorParams {
            max_age_s: p.f64("max_age_s")?,
            policy,
            seed: p.i64("seed")?.max(0) as u64,
            leave_labels: p.strings("leave_labels")?,
            ..SelectorParams::default()
        },
        urdf: PathBuf::from(p.string("urdf_path")?),
        base_frame: p.string("base_frame")?,
        camera_frame: p.string("camera_frame")?,
        joint_history: p.i64("joint_history")?.max(2) as usize,
        joint_tolerance_s: p.f64("joint_tolerance_s")?,
        oracle_table: oracle.then(|| PathBuf::from(p.string("oracle_table").unwrap_or_default())),
        state_file: Some(p.string("state_file")?)
            .filter(|s| !s.trim().is_empty())
            .map(PathBuf::from),
        state_reset: p.bool("state_reset")?,
    })
}
