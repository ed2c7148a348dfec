//! The plan of a run: the task's reference trajectory from the start state
//! (`plan_origin`; the plan itself is the core's `Plan::for_task`), its limit check before motion (`check_plan`), and what a
//! later `contactus replay` needs to rebuild it (`ReplaySetup`, logged as metadata).
//!
//! Positions are in the robot base frame O, metres.

use std::collections::BTreeMap;

use contactus_core::controller::RobotInput;
use contactus_core::geometry::contact_pose;
use contactus_core::plan::{self, Plan};
use contactus_core::types::Vec3;

use crate::cmd::run::Task;
use crate::config::RunConfig;
use crate::error::Error;

/// What `contactus replay` needs besides the per-cycle input records: the controller's
/// parameters and surface, and the plan (task, start state, surface-frame origin), as the
/// `contactus.replay` metadata record (JSON values; f64 round-trip exactly).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ReplaySetup {
    /// Core parameters.
    pub params: contactus_core::Params,
    /// Surface points given to the controller, O, m.
    pub surface: Vec<[f64; 3]>,
    /// The task.
    pub task: Task,
    /// `RobotInput::to_array` of the start state the plan was made from.
    pub start: Vec<f64>,
    /// Origin of the plan's surface frame, O, m.
    pub origin: [f64; 3],
    /// The motion's duration, s (`None`: until stopped).
    pub duration: Option<f64>,
    /// Telemetry decimation.
    pub decimation: u32,
}

impl ReplaySetup {
    /// As metadata entries (one JSON value per key).
    #[must_use]
    pub fn to_metadata(&self) -> BTreeMap<String, String> {
        let mut md = BTreeMap::new();
        if let Ok(serde_json::Value::Object(m)) = serde_json::to_value(self) {
            for (k, v) in m {
                md.insert(k, v.to_string());
            }
        }
        md
    }

    /// From [`ReplaySetup::to_metadata`]'s entries.
    ///
    /// # Errors
    /// A missing key or a value that does not parse, named.
    pub fn from_metadata(md: &BTreeMap<String, String>) -> Result<Self, String> {
        let mut m = serde_json::Map::new();
        for (k, v) in md {
            let value = serde_json::from_str(v).map_err(|e| format!("replay metadata `{k}`: {e}"))?;
            m.insert(k.clone(), value);
        }
        serde_json::from_value(serde_json::Value::Object(m)).map_err(|e| format!("replay metadata: {e}"))
    }
}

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
