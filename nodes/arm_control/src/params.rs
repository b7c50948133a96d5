//! The node's ROS 2 parameters and the [`ControllerConfig`] they give.

use feeding_node_shell::params::ParamError;
use feeding_node_shell::{ParamDecl, ParamValue, Params};

use crate::controller::{ControllerConfig, WorkspaceBounds};

/// Every parameter of the node.
pub fn decls() -> Vec<ParamDecl> {
    vec![
        ParamDecl::new(
            "urdf_path",
            ParamValue::String("urdf/jaco_forque.urdf".into()),
            "the robot's URDF (relative: to the current directory)",
        ),
        ParamDecl::new(
            "base_frame",
            ParamValue::String("j2n6s200_link_base".into()),
            "robot base frame (targets and workspace bounds)",
        ),
        ParamDecl::new(
            "tip_frame",
            ParamValue::String("forkTip".into()),
            "the fork tip link",
        ),
        ParamDecl::new(
            "control_rate_hz",
            ParamValue::Double(100.0),
            "control loop rate",
        )
        .range(10.0, 1000.0),
        ParamDecl::new(
            "above_height_m",
            ParamValue::Double(0.08),
            "start this far above the food",
        )
        .range(0.02, 0.3),
        ParamDecl::new(
            "wrench_timeout_ms",
            ParamValue::Double(100.0),
            "stop when the wrench is silent this long (ms)",
        )
        .range(5.0, 2000.0),
        ParamDecl::new(
            "free_space_force_n",
            ParamValue::Double(4.0),
            "force limit while moving in free space (N)",
        )
        .range(0.5, 100.0),
        ParamDecl::new(
            "skewer_force_n",
            ParamValue::Double(25.0),
            "force at which a skewer ends and the arm lifts, the same for every food (N)",
        )
        .range(1.0, 60.0),
        ParamDecl::new(
            "skewer_ceiling_n",
            ParamValue::Double(40.0),
            "force while skewering that is a fault (SAFETY_STOP), above skewer_force_n (N)",
        )
        .range(2.0, 80.0),
        ParamDecl::new(
            "food_on_fork_force_n",
            ParamValue::Double(50.0),
            "force limit with food on the fork (N)",
        )
        .range(1.0, 200.0),
        ParamDecl::new(
            "food_weight_threshold_n",
            ParamValue::Double(0.025),
            "weight change that means food on the fork (N)",
        )
        .range(0.001, 5.0),
        ParamDecl::new(
            "check_s",
            ParamValue::Double(5.0),
            "how long the food must stay on the fork after lifting (s)",
        )
        .range(0.0, 60.0),
        ParamDecl::new(
            "return_to_start",
            ParamValue::Bool(true),
            "after the check, move back to where the goal started (the view of the plate)",
        ),
        ParamDecl::new(
            "workspace_min",
            ParamValue::DoubleArray(vec![0.25, -0.2, 0.0]),
            "workspace box around the plate, base frame, min corner (m)",
        ),
        ParamDecl::new(
            "workspace_max",
            ParamValue::DoubleArray(vec![0.65, 0.2, 0.45]),
            "workspace box, max corner (m)",
        ),
        ParamDecl::new(
            "perception_max_age_s",
            ParamValue::Double(1.0),
            "targets from frames older than this are refused (s)",
        )
        .range(0.0, 60.0),
        ParamDecl::new(
            "selector_timeout_s",
            ParamValue::Double(3.0),
            "how long to wait for the action selector's answer (s)",
        )
        .range(0.1, 60.0)
        .dynamic(),
        ParamDecl::new(
            "use_sim_time",
            ParamValue::Bool(false),
            "take the time from /clock (the simulator's) and each sample's stamp as its arrival",
        ),
        ParamDecl::new(
            "trajectory_output",
            ParamValue::String("topic".into()),
            "where commands go: the controller's ~/joint_trajectory topic, or its \
             follow_joint_trajectory action (control_msgs/action/FollowJointTrajectory)",
        )
        .choices(&["topic", "action"]),
        ParamDecl::new(
            "controller_rmw",
            ParamValue::String("rmw_cyclonedds_cpp".into()),
            "the RMW of the controller's action server (its request/reply layout differs)",
        )
        .choices(&["rmw_cyclonedds_cpp", "rmw_fastrtps_cpp"]),
        ParamDecl::new(
            "controller_timeout_s",
            ParamValue::Double(1.0),
            "a follow_joint_trajectory goal not answered this long fails the attempt (s)",
        )
        .range(0.05, 10.0),
        ParamDecl::new(
            "tare_samples",
            ParamValue::Integer(25),
            "wrench samples averaged by the software tare",
        )
        .range(1.0, 10000.0),
    ]
}

/// The controller configuration from resolved parameters.
pub fn config(p: &Params) -> Result<ControllerConfig, ParamError> {
    let mut c = ControllerConfig {
        control_period_ns: (1e9 / p.f64("control_rate_hz")?) as u64,
        ..ControllerConfig::default()
    };
    c.geometry.height_above_m = p.f64("above_height_m")?;
    c.safety.wrench_timeout_ns = (p.f64("wrench_timeout_ms")? * 1e6) as u64;
    c.safety.free_space.force_n = p.f64("free_space_force_n")?;
    c.safety.food_on_fork.force_n = p.f64("food_on_fork_force_n")?;
    c.skewer_force_n = p.f64("skewer_force_n")?;
    c.safety.skewer_ceiling.force_n = p.f64("skewer_ceiling_n")?;
    if c.safety.skewer_ceiling.force_n <= c.skewer_force_n {
        return Err(ParamError::Invalid {
            name: "skewer_ceiling_n".into(),
            why: format!(
                "{} N is not above skewer_force_n {} N (reaching the end of a skewer would be a fault)",
                c.safety.skewer_ceiling.force_n, c.skewer_force_n
            ),
        });
    }
    c.food_weight_threshold_n = p.f64("food_weight_threshold_n")?;
    c.check_s = p.f64("check_s")?;
    c.return_to_start = p.bool("return_to_start")?;
    c.perception_max_age_ns = (p.f64("perception_max_age_s")? * 1e9) as u64;
    let corner = |name: &str| -> Result<[f64; 3], ParamError> {
        let v = p.f64s(name)?;
        match v.as_slice() {
            [x, y, z] if v.iter().all(|a| a.is_finite()) => Ok([*x, *y, *z]),
            _ => Err(ParamError::Invalid {
                name: name.into(),
                why: format!("{v:?} is not three finite numbers"),
            }),
        }
    };
    let (min, max) = (corner("workspace_min")?, corner("workspace_max")?);
    if min.iter().zip(&max).any(|(a, b)| a >= b) {
        return Err(ParamError::Invalid {
            name: "workspace_max".into(),
            why: format!("{max:?} is not above workspace_min {min:?} on every axis"),
        });
    }
    c.workspace = WorkspaceBounds { min, max };
    Ok(c)
}
