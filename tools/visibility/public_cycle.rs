//! Must compile against a core built without `internals`: the loop body is the public way to
//! torques. The control case of tools/visibility/check.sh (the private cases fail for the
//! reason named, not because the harness cannot compile anything).
#![no_std]

use contactus_core::controller::{Controller, MeasurementQueue, Reference, RobotInput};
use contactus_core::types::{Mat3, Vec3};
use contactus_core::{ArmState, LoopBody, Plan};

pub fn cycle_through_the_loop_body(c: Controller, input: RobotInput) -> [f64; 7] {
    let plan = Plan::Hold(Reference::hold(Vec3::new(0.4, 0.0, 0.2), Mat3::identity()));
    let mut body = LoopBody::new(c, plan, Some(1.0), 10);
    let mut queue = MeasurementQueue::new();
    let (_, mut from_frames) = queue.split();
    body.cycle(&ArmState { input, success_rate: 1.0 }, &mut from_frames, false).tau
}
