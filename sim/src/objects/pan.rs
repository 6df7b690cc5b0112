//! A saucepan: a round steel body with a long straight handle; grasped from above on the handle, a third of
//! the way out. Body a 0.8 mm steel shell, handle solid plastic or wood-like (0.3–0.6 kg).

use super::mjcf::{Geoms, Mass, density, free_body};
use super::{Articulation, Grasp, ObjectKind, ObjectModel, random_colour};
use nalgebra::Vector3;
use rand::Rng;
use serde_json::json;

pub fn generate(rng: &mut impl Rng) -> ObjectModel {
    let radius = rng.random_range(0.06..0.09);
    let height = rng.random_range(0.05..0.09);
    let handle_len = rng.random_range(0.10..0.16);
    let handle_r = rng.random_range(0.007..0.011);
    let handle_tilt: f64 = rng.random_range(0.0..0.35);
    let rgb = random_colour(rng, (0.0, 0.5), (0.3, 0.9));
    let handle_rgb = random_colour(rng, (0.0, 0.6), (0.05, 0.45));
    let lift = rng.random_range(0.10..0.15);
    let placement = super::graspable_placement(rng);

    let mut g = Geoms::with_mass("obj_pan_", Mass::shell(density::STEEL, 0.0008));
    g.cylinder(Vector3::zeros(), Vector3::new(0.0, 0.0, height), radius, rgb);
    g.mass = Mass::Solid { density_kg_m3: density::PLASTIC };
    // The handle leaves the rim along local +x, rising by `handle_tilt` rad.
    let h0 = Vector3::new(radius * 0.95, 0.0, height * 0.85);
    let dir = Vector3::new(handle_tilt.cos(), 0.0, handle_tilt.sin());
    let h1 = h0 + dir * handle_len;
    g.capsule(h0, h1, handle_r, handle_rgb);
    let world = free_body("obj_pan", &placement, &g.xml);
    let grasp_local = h0 + dir * (handle_len * 0.45);
    ObjectModel {
        kind: ObjectKind::Pan,
        moving_body: "obj_pan".into(),
        geom_prefix: "obj_".into(),
        assets: String::new(),
        world,
        params: json!({
            "radius_m": radius, "height_m": height, "handle_length_m": handle_len, "handle_radius_m": handle_r,
            "handle_tilt_rad": handle_tilt, "rgb": rgb, "handle_rgb": handle_rgb, "lift_m": lift,
            "placement": placement,
        }),
        articulation: Articulation::Free { joint: "obj_free".into(), lift_m: lift },
        grasp: Grasp {
            point_m: placement.point(grasp_local).into(),
            approach: [0.0, 0.0, -1.0],
            closing: placement.vector(Vector3::y()).into(),
            width_m: 2.0 * handle_r,
        },
        look_at_m: placement.point(Vector3::new(radius * 0.5, 0.0, height / 2.0)).into(),
        extent_m: 2.0 * radius + handle_len,
    }
}
