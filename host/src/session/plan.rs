//! The plan of a run: the task's reference trajectory from the start state
//! (`plan_origin`; the plan itself is the core's `Plan::for_task`) and its limit check before
//! motion (`check_plan`). What a later `contactus replay` needs to rebuild it is
//! `contactus_log::replay::ReplaySetup`, logged as metadata by `session/mod.rs`.
//!
//! Positions are in the robot base frame O, metres.

use contactus_core::controller::RobotInput;
use contactus_core::geometry::contact_pose;
use contactus_core::plan::{self, Plan};
use contactus_core::types::Vec3;

use crate::config::RunConfig;
use crate::error::Error;

/// The plan of a task. The surface frame is `task.surface_origin`; unset, the simulator's
/// phantom surface under the start's lowest point (`--robot sim`), or the surface 5 mm (the
/// protocols' hover height) below the probe's arc point at `theta_C = 0` on a robot; aligned
/// with the start pose.
pub(crate) fn plan_origin(
    p: &contactus_core::Params,
    cfg: &RunConfig,
    start: &RobotInput,
    sim_surface: Option<Vec3>,
) -> Vec3 {
    let (o_p_c, _) = contact_pose(&p.probe, &start.o_p_e, &start.o_r_e, 0.0);
    cfg.task
        .surface_origin
        .map(Vec3::from)
        .or(sim_surface)
        .unwrap_or_else(|| o_p_c - Vec3::z() * plan::HOVER_HEIGHT)
}

/// The core's limit check before motion ([`contactus_core::plan::check_plan`]), with the box
/// and the speed limit in the message.
pub(crate) fn check_plan(
    cfg: &RunConfig,
    start: &RobotInput,
    plan: &Plan,
    horizon: f64,
) -> Result<(), Error> {
    let l = &cfg.limits;
    plan::check_plan(l, start, plan, horizon).map_err(|e| {
        let fmt = |p: &[f64; 3]| format!("[{:.3}, {:.3}, {:.3}]", p[0], p[1], p[2]);
        let why = match e {
            plan::PlanError::TooFast { .. } => format!("{e} ({} m/s)", l.max_speed),
            _ => format!("{e} {} .. {} m", fmt(&l.workspace_min), fmt(&l.workspace_max)),
        };
        Error::failed(why).context("limits")
    })
}
