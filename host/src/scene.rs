//! The run as a 3D scene for Foxglove, without plugins: `foxglove.FrameTransform` messages for
//! E and C in O (`/contactus/tf`) and a `foxglove.SceneUpdate` (`/contactus/scene`) with the
//! probe arc (in E), the contact point, the desired point and the tared force as an arrow at the
//! contact point (in O). Built by the log writer from the cycle records and the latest robot
//! pose, at most [`SCENE_HZ`] per second of robot time; JSON messages with the schemas below.

use contactus_core::config::ProbeParams;
use contactus_core::types::{Mat3, Vec3};
use serde_json::{Value, json};

/// Scene and transforms per second of robot time, at most.
pub const SCENE_HZ: f64 = 30.0;
/// Topic of the transforms.
pub const TOPIC_TF: &str = "/contactus/tf";
/// Topic of the scene.
pub const TOPIC_SCENE: &str = "/contactus/scene";
/// Arrow length per newton of tared force, m/N.
pub const FORCE_SCALE: f64 = 0.004;

const TIME: &str = r#"{"type":"object","properties":{"sec":{"type":"integer","minimum":0},"nsec":{"type":"integer","minimum":0,"maximum":999999999}}}"#;
const VEC: &str =
    r#"{"type":"object","properties":{"x":{"type":"number"},"y":{"type":"number"},"z":{"type":"number"}}}"#;
const QUAT: &str = r#"{"type":"object","properties":{"x":{"type":"number"},"y":{"type":"number"},"z":{"type":"number"},"w":{"type":"number"}}}"#;
const COLOR: &str = r#"{"type":"object","properties":{"r":{"type":"number"},"g":{"type":"number"},"b":{"type":"number"},"a":{"type":"number"}}}"#;

/// JSON schema of `foxglove.FrameTransform`.
#[must_use]
pub fn frame_transform_schema() -> String {
    format!(
        r#"{{"title":"foxglove.FrameTransform","type":"object","properties":{{"timestamp":{TIME},"parent_frame_id":{{"type":"string"}},"child_frame_id":{{"type":"string"}},"translation":{VEC},"rotation":{QUAT}}}}}"#
    )
}

/// JSON schema of `foxglove.SceneUpdate` (the primitives used here).
#[must_use]
pub fn scene_update_schema() -> String {
    let pose = format!(r#"{{"type":"object","properties":{{"position":{VEC},"orientation":{QUAT}}}}}"#);
    let arrow = format!(
        r#"{{"type":"object","properties":{{"pose":{pose},"shaft_length":{{"type":"number"}},"shaft_diameter":{{"type":"number"}},"head_length":{{"type":"number"}},"head_diameter":{{"type":"number"}},"color":{COLOR}}}}}"#
    );
    let sphere =
        format!(r#"{{"type":"object","properties":{{"pose":{pose},"size":{VEC},"color":{COLOR}}}}}"#);
    let line = format!(
        r#"{{"type":"object","properties":{{"type":{{"type":"integer"}},"pose":{pose},"thickness":{{"type":"number"}},"scale_invariant":{{"type":"boolean"}},"points":{{"type":"array","items":{VEC}}},"color":{COLOR},"colors":{{"type":"array"}},"indices":{{"type":"array"}}}}}}"#
    );
    let list = |item: &str| format!(r#"{{"type":"array","items":{item}}}"#);
    let entity = format!(
        r#"{{"type":"object","properties":{{"timestamp":{TIME},"frame_id":{{"type":"string"}},"id":{{"type":"string"}},"lifetime":{TIME},"frame_locked":{{"type":"boolean"}},"metadata":{{"type":"array"}},"arrows":{},"cubes":{{"type":"array"}},"spheres":{},"cylinders":{{"type":"array"}},"lines":{},"triangles":{{"type":"array"}},"texts":{{"type":"array"}},"models":{{"type":"array"}}}}}}"#,
        list(&arrow),
        list(&sphere),
        list(&line)
    );
    format!(
        r#"{{"title":"foxglove.SceneUpdate","type":"object","properties":{{"deletions":{{"type":"array"}},"entities":{}}}}}"#,
        list(&entity)
    )
}

fn time(wall_ns: u64) -> Value {
    json!({"sec": wall_ns / 1_000_000_000, "nsec": wall_ns % 1_000_000_000})
}

fn v3(v: &Vec3) -> Value {
    json!({"x": v.x, "y": v.y, "z": v.z})
}

/// `(x, y, z, w)` of a rotation matrix.
fn quat(r: &Mat3) -> Value {
    let q = nalgebra::UnitQuaternion::from_matrix(r);
    json!({"x": q.i, "y": q.j, "z": q.k, "w": q.w})
}

fn color(r: f64, g: f64, b: f64) -> Value {
    json!({"r": r, "g": g, "b": b, "a": 1.0})
}

/// One transform, `child` in `parent`.
#[must_use]
pub fn frame_transform(wall_ns: u64, parent: &str, child: &str, p: &Vec3, r: &Mat3) -> Value {
    json!({
        "timestamp": time(wall_ns),
        "parent_frame_id": parent,
        "child_frame_id": child,
        "translation": v3(p),
        "rotation": quat(r),
    })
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
    wall_ns: u64,
    probe: &ProbeParams,
    o_p_c: &Vec3,
    o_p_d: &Vec3,
    force: &Vec3,
    contact: bool,
) -> Value {
    let identity = json!({"position": {"x": 0.0, "y": 0.0, "z": 0.0}, "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}});
    let at = |p: &Vec3| json!({"position": v3(p), "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}});
    let sphere =
        |p: &Vec3, d: f64, c: Value| json!({"pose": at(p), "size": {"x": d, "y": d, "z": d}, "color": c});
    let entity = |frame: &str, id: &str| {
        json!({
            "timestamp": time(wall_ns), "frame_id": frame, "id": id, "lifetime": {"sec": 0, "nsec": 0},
            "frame_locked": frame != "O", "metadata": [], "arrows": [], "cubes": [], "spheres": [],
            "cylinders": [], "lines": [], "triangles": [], "texts": [], "models": [],
        })
    };
    let mut arc = entity("E", "probe_arc");
    arc["lines"] = json!([{
        "type": 0, "pose": identity, "thickness": 0.002, "scale_invariant": false,
        "points": arc_points(probe, 25).iter().map(v3).collect::<Vec<_>>(),
        "color": color(0.8, 0.8, 0.8), "colors": [], "indices": [],
    }]);
    let mut points = entity("O", "contact");
    points["spheres"] = json!([
        sphere(o_p_c, 0.006, if contact { color(0.1, 0.8, 0.2) } else { color(0.5, 0.5, 0.5) }),
        sphere(o_p_d, 0.005, color(0.2, 0.4, 1.0)),
    ]);
    let n = force.norm();
    if n > 1e-6 && n.is_finite() {
        // The arrow points along +x of its pose: the rotation taking +x to the force.
        let rot = nalgebra::UnitQuaternion::rotation_between(&Vec3::x(), force).unwrap_or_else(|| {
            nalgebra::UnitQuaternion::from_axis_angle(&Vec3::z_axis(), core::f64::consts::PI)
        });
        let len = n * FORCE_SCALE;
        points["arrows"] = json!([{
            "pose": {"position": v3(o_p_c), "orientation": {"x": rot.i, "y": rot.j, "z": rot.k, "w": rot.w}},
            "shaft_length": len * 0.8, "shaft_diameter": 0.002, "head_length": len * 0.2, "head_diameter": 0.005,
            "color": color(1.0, 0.55, 0.0),
        }]);
    }
    json!({"deletions": [], "entities": [arc, points]})
}
