//! Must not compile against a core built without `internals`: `Controller::step_draining` is
//! private outside the crate (error E0624). Checked by tools/visibility/check.sh.
#![no_std]

use contactus_core::controller::{Controller, MeasurementQueue, Reference, RobotInput};
use contactus_core::types::{Mat3, Vec3, Vec7};

pub fn step_draining_directly(c: &mut Controller, input: &RobotInput) -> Vec7 {
    let reference = Reference::hold(Vec3::new(0.4, 0.0, 0.2), Mat3::identity());
    let mut queue = MeasurementQueue::new();
    let (_, mut from_frames) = queue.split();
    c.step_draining(&mut from_frames, input, &reference).tau
}
