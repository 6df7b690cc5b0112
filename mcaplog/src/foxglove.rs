//! Foxglove's well-known message schemas in JSON-schema encoding (Foxglove recognises them by name; bytes are
//! base64 strings), written here from the fields raap uses, and the message builders that fill them.

use serde_json::{Value, json};

fn num() -> Value {
    json!({"type": "number"})
}

fn time(title: &str) -> Value {
    json!({"type": "object", "title": title, "properties": {
        "sec": {"type": "integer", "minimum": 0},
        "nsec": {"type": "integer", "minimum": 0, "maximum": 999_999_999}
    }})
}

fn vec3() -> Value {
    json!({"type": "object", "title": "foxglove.Vector3", "properties": {"x": num(), "y": num(), "z": num()}})
}

fn quat() -> Value {
    json!({"type": "object", "title": "foxglove.Quaternion",
           "properties": {"x": num(), "y": num(), "z": num(), "w": num()}})
}

fn pose() -> Value {
    json!({"type": "object", "title": "foxglove.Pose", "properties": {"position": vec3(), "orientation": quat()}})
}

fn color() -> Value {
    json!({"type": "object", "title": "foxglove.Color", "properties": {"r": num(), "g": num(), "b": num(), "a": num()}})
}

fn array(items: Value) -> Value {
    json!({"type": "array", "items": items})
}

fn string() -> Value {
    json!({"type": "string"})
}

/// (name, JSON schema) of every schema a raap episode log uses.
pub fn schemas() -> Vec<(&'static str, Value)> {
    let object = json!({"type": "object"});
    let cube = json!({"type": "object", "title": "foxglove.CubePrimitive",
                      "properties": {"pose": pose(), "size": vec3(), "color": color()}});
    let line = json!({"type": "object", "title": "foxglove.LinePrimitive", "properties": {
        "type": {"type": "integer", "description": "0 LINE_STRIP, 1 LINE_LOOP, 2 LINE_LIST"},
        "pose": pose(), "thickness": num(), "scale_invariant": {"type": "boolean"},
        "points": array(vec3()), "color": color(), "colors": array(color()), "indices": array(json!({"type": "integer"}))
    }});
    let arrow = json!({"type": "object", "title": "foxglove.ArrowPrimitive", "properties": {
        "pose": pose(), "shaft_length": num(), "shaft_diameter": num(), "head_length": num(),
        "head_diameter": num(), "color": color()
    }});
    let entity = json!({"type": "object", "title": "foxglove.SceneEntity", "properties": {
        "timestamp": time("time"), "frame_id": string(), "id": string(), "lifetime": time("duration"),
        "frame_locked": {"type": "boolean"},
        "metadata": array(json!({"type": "object", "title": "foxglove.KeyValuePair",
                                 "properties": {"key": string(), "value": string()}})),
        "arrows": array(arrow), "cubes": array(cube), "spheres": array(object.clone()),
        "cylinders": array(object.clone()), "lines": array(line), "triangles": array(object.clone()),
        "texts": array(object.clone()), "models": array(object.clone())
    }});
    vec![
        (
            "foxglove.CompressedImage",
            json!({"title": "foxglove.CompressedImage", "type": "object", "properties": {
                "timestamp": time("time"), "frame_id": string(),
                "data": {"type": "string", "contentEncoding": "base64"}, "format": string()
            }}),
        ),
        (
            "foxglove.FrameTransform",
            json!({"title": "foxglove.FrameTransform", "type": "object", "properties": {
                "timestamp": time("time"), "parent_frame_id": string(), "child_frame_id": string(),
                "translation": vec3(), "rotation": quat()
            }}),
        ),
        (
            "foxglove.PoseInFrame",
            json!({"title": "foxglove.PoseInFrame", "type": "object",
                   "properties": {"timestamp": time("time"), "frame_id": string(), "pose": pose()}}),
        ),
        (
            "foxglove.SceneUpdate",
            json!({"title": "foxglove.SceneUpdate", "type": "object", "properties": {
                "deletions": array(json!({"type": "object", "title": "foxglove.SceneEntityDeletion", "properties": {
                    "timestamp": time("time"), "type": {"type": "integer"}, "id": string()
                }})),
                "entities": array(entity)
            }}),
        ),
        (
            "raap.JointState",
            json!({"title": "raap.JointState", "type": "object", "description":
                "Arm joints, as ROS sensor_msgs/JointState plus the command (rad, rad/s)", "properties": {
                "timestamp": time("time"), "name": array(string()), "position": array(num()),
                "velocity": array(num()), "effort": array(num()), "commanded_position": array(num())
            }}),
        ),
        ("raap.Command", json!({"title": "raap.Command", "type": "object", "description": "An API command"})),
        (
            "raap.EnvelopeCheck",
            json!({"title": "raap.EnvelopeCheck", "type": "object", "description": "A dry-run or a stopping violation"}),
        ),
        ("raap.Event", json!({"title": "raap.Event", "type": "object", "description": "A state change"})),
    ]
}

pub fn stamp(t_ns: u64) -> Value {
    json!({"sec": t_ns / 1_000_000_000, "nsec": t_ns % 1_000_000_000})
}

pub fn v3(p: [f64; 3]) -> Value {
    json!({"x": p[0], "y": p[1], "z": p[2]})
}

/// Quaternion (x, y, z, w).
pub fn q4(q_xyzw: [f64; 4]) -> Value {
    json!({"x": q_xyzw[0], "y": q_xyzw[1], "z": q_xyzw[2], "w": q_xyzw[3]})
}

pub fn pose_value(p: [f64; 3], q_xyzw: [f64; 4]) -> Value {
    json!({"position": v3(p), "orientation": q4(q_xyzw)})
}

const IDENTITY: [f64; 4] = [0.0, 0.0, 0.0, 1.0];

fn rgba(c: [f64; 4]) -> Value {
    json!({"r": c[0], "g": c[1], "b": c[2], "a": c[3]})
}

/// A scene entity with every primitive list present (Foxglove's JSON reader expects them).
fn entity(t_ns: u64, frame_id: &str, id: &str) -> serde_json::Map<String, Value> {
    let v = json!({"timestamp": stamp(t_ns), "frame_id": frame_id, "id": id, "lifetime": {"sec": 0, "nsec": 0},
                   "frame_locked": false, "metadata": [], "arrows": [], "cubes": [], "spheres": [], "cylinders": [],
                   "lines": [], "triangles": [], "texts": [], "models": []});
    match v {
        Value::Object(m) => m,
        _ => unreachable!("a literal object"),
    }
}

/// The envelope's workspace box (translucent), the planned path (a line strip) and the direction (an arrow).
pub fn scene_update(
    t_ns: u64,
    frame_id: &str,
    box_min_m: [f64; 3],
    box_max_m: [f64; 3],
    path_m: &[[f64; 3]],
    arrow: Option<([f64; 3], [f64; 4], f64)>,
) -> Value {
    let centre: [f64; 3] = std::array::from_fn(|a| (box_min_m[a] + box_max_m[a]) / 2.0);
    let size: [f64; 3] = std::array::from_fn(|a| box_max_m[a] - box_min_m[a]);
    let mut env = entity(t_ns, frame_id, "envelope");
    env.insert(
        "cubes".into(),
        json!([{"pose": pose_value(centre, IDENTITY), "size": v3(size), "color": rgba([0.2, 0.6, 1.0, 0.12])}]),
    );
    let mut path = entity(t_ns, frame_id, "planned_path");
    let points: Vec<Value> = path_m.iter().map(|p| v3(*p)).collect();
    path.insert(
        "lines".into(),
        json!([{"type": 0, "pose": pose_value([0.0; 3], IDENTITY), "thickness": 0.006, "scale_invariant": false,
                "points": points, "color": rgba([1.0, 0.5, 0.0, 1.0]), "colors": [], "indices": []}]),
    );
    if let Some((tail, q, len)) = arrow {
        path.insert(
            "arrows".into(),
            json!([{"pose": pose_value(tail, q), "shaft_length": len * 0.8, "shaft_diameter": 0.01,
                    "head_length": len * 0.2, "head_diameter": 0.025, "color": rgba([0.1, 0.9, 0.2, 1.0])}]),
        );
    }
    json!({"deletions": [], "entities": [Value::Object(env), Value::Object(path)]})
}

/// The rotation taking +x to `d` (Foxglove draws arrows and poses along +x), as x, y, z, w.
pub fn arrow_rotation(d: [f64; 3]) -> [f64; 4] {
    let d = nalgebra::Vector3::from(d);
    let q = nalgebra::UnitQuaternion::rotation_between(&nalgebra::Vector3::x(), &d).unwrap_or_else(|| {
        nalgebra::UnitQuaternion::from_axis_angle(&nalgebra::Vector3::z_axis(), std::f64::consts::PI)
    });
    [q.i, q.j, q.k, q.w]
}

/// A row-major 4×4 rigid transform as (translation m, rotation x, y, z, w).
pub fn transform_parts(m: &[[f64; 4]; 4]) -> ([f64; 3], [f64; 4]) {
    let rot = nalgebra::Rotation3::from_matrix_unchecked(nalgebra::Matrix3::new(
        m[0][0], m[0][1], m[0][2], m[1][0], m[1][1], m[1][2], m[2][0], m[2][1], m[2][2],
    ));
    let q = nalgebra::UnitQuaternion::from_rotation_matrix(&rot);
    ([m[0][3], m[1][3], m[2][3]], [q.i, q.j, q.k, q.w])
}
