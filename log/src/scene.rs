//! The run as a 3D scene for Foxglove, without plugins: `foxglove.FrameTransform` messages for
//! E and C in O (`/contactus/tf`) and a `foxglove.SceneUpdate` (`/contactus/scene`) with the
//! probe arc (in E), the contact point, the desired point and the tared force as an arrow at the
//! contact point (in O). Built by the log writer from the cycle records and the latest robot
//! pose, at most [`SCENE_HZ`] per second of robot time; the Foxglove SDK's schema types
//! (protobuf). Positions in m, stamps in ns of the log's clock.

use contactus_core::config::ProbeParams;
use contactus_core::types::{Mat3, Vec3};
use foxglove::messages::{
    ArrowPrimitive, Color, FrameTransform, LinePrimitive, Point3, Pose, Quaternion, SceneEntity, SceneUpdate,
    SpherePrimitive, Vector3,
};

use crate::schema::timestamp;

/// Scene and transforms per second of robot time, at most.
pub const SCENE_HZ: f64 = 30.0;
/// Arrow length per newton of tared force, m/N.
pub const FORCE_SCALE: f64 = 0.004;

fn v3(v: &Vec3) -> Vector3 {
    Vector3 { x: v.x, y: v.y, z: v.z }
}

fn p3(v: &Vec3) -> Point3 {
    Point3 { x: v.x, y: v.y, z: v.z }
}

/// The unit quaternion of a rotation matrix.
fn quat(r: &Mat3) -> Quaternion {
    let q = nalgebra::UnitQuaternion::from_matrix(r);
    Quaternion { x: q.i, y: q.j, z: q.k, w: q.w }
}

fn color(r: f64, g: f64, b: f64) -> Color {
    Color { r, g, b, a: 1.0 }
}

/// One transform, `child` in `parent`, stamped `ns`.
#[must_use]
pub fn frame_transform(ns: u64, parent: &str, child: &str, p: &Vec3, r: &Mat3) -> FrameTransform {
    FrameTransform {
        timestamp: Some(timestamp(ns)),
        parent_frame_id: parent.into(),
        child_frame_id: child.into(),
        translation: Some(v3(p)),
        rotation: Some(quat(r)),
    }
}

/// The pose of the contact frame C in O (G1–G2) at `theta`: the core's own geometry.
#[must_use]
pub fn contact_frame(probe: &ProbeParams, o_p_e: &Vec3, o_r_e: &Mat3, theta: f64) -> (Vec3, Mat3) {
    contactus_core::geometry::contact_pose(probe, o_p_e, o_r_e, theta)
}

/// The points of the probe arc in E, from `-span/2` to `+span/2`.
#[must_use]
pub fn arc_points(probe: &ProbeParams, n: usize) -> Vec<Vec3> {
    let n = n.max(2);
    (0..n)
        .map(|i| {
            let t = -probe.span / 2.0 + probe.span * i as f64 / (n - 1) as f64;
            contactus_core::geometry::arc_point_e(probe, t)
        })
        .collect()
}

/// The scene of one cycle: the arc in E; the contact point (green in image contact, grey
/// otherwise), the desired point (blue) and the tared force at the contact point (orange
/// arrow, [`FORCE_SCALE`] m per N) in O.
#[must_use]
pub fn scene_update(
    ns: u64,
    probe: &ProbeParams,
    o_p_c: &Vec3,
    o_p_d: &Vec3,
    force: &Vec3,
    contact: bool,
) -> SceneUpdate {
    let unrotated = Quaternion { x: 0.0, y: 0.0, z: 0.0, w: 1.0 };
    let at = |p: &Vec3| Pose { position: Some(v3(p)), orientation: Some(unrotated) };
    let sphere = |p: &Vec3, d: f64, c: Color| SpherePrimitive {
        pose: Some(at(p)),
        size: Some(Vector3 { x: d, y: d, z: d }),
        color: Some(c),
    };
    let entity = |frame: &str, id: &str| SceneEntity {
        timestamp: Some(timestamp(ns)),
        frame_id: frame.into(),
        id: id.into(),
        lifetime: Some(foxglove::messages::Duration::default()),
        frame_locked: frame != "O",
        ..SceneEntity::default()
    };
    let mut arc = entity("E", "probe_arc");
    arc.lines = vec![LinePrimitive {
        r#type: foxglove::messages::line_primitive::Type::LineStrip as i32,
        pose: Some(at(&Vec3::zeros())),
        thickness: 0.002,
        scale_invariant: false,
        points: arc_points(probe, 25).iter().map(p3).collect(),
        color: Some(color(0.8, 0.8, 0.8)),
        colors: Vec::new(),
        indices: Vec::new(),
    }];
    let mut points = entity("O", "contact");
    points.spheres = vec![
        sphere(o_p_c, 0.006, if contact { color(0.1, 0.8, 0.2) } else { color(0.5, 0.5, 0.5) }),
        sphere(o_p_d, 0.005, color(0.2, 0.4, 1.0)),
    ];
    let n = force.norm();
    if n > 1e-6 && n.is_finite() {
        // The arrow points along +x of its pose: the rotation taking +x to the force.
        let rot = nalgebra::UnitQuaternion::rotation_between(&Vec3::x(), force).unwrap_or_else(|| {
            nalgebra::UnitQuaternion::from_axis_angle(&Vec3::z_axis(), core::f64::consts::PI)
        });
        let len = n * FORCE_SCALE;
        points.arrows = vec![ArrowPrimitive {
            pose: Some(Pose {
                position: Some(v3(o_p_c)),
                orientation: Some(Quaternion { x: rot.i, y: rot.j, z: rot.k, w: rot.w }),
            }),
            shaft_length: len * 0.8,
            shaft_diameter: 0.002,
            head_length: len * 0.2,
            head_diameter: 0.005,
            color: Some(color(1.0, 0.55, 0.0)),
        }];
    }
    SceneUpdate { deletions: Vec::new(), entities: vec![arc, points] }
}
