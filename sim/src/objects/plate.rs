//! A plate: a thin disc with a raised rim band; grasped from above at the rim.

use super::mjcf::{Geoms, Mass, density, free_body};
use super::{Articulation, Grasp, ObjectKind, ObjectModel, random_colour};
use nalgebra::Vector3;
use rand::Rng;
use serde_json::json;

pub fn generate(rng: &mut impl Rng) -> ObjectModel {
    let radius = rng.random_range(0.08..0.11);
    let thick = rng.random_range(0.012..0.02);
    let rgb = random_colour(rng, (0.0, 0.6), (0.6, 1.0));
    let centre_rgb = if rng.random_bool(0.5) { rgb } else { random_colour(rng, (0.0, 0.5), (0.5, 1.0)) };
    let rim_angle = rng.random_range(0.0..std::f64::consts::TAU);
    let lift = rng.random_range(0.10..0.15);
    let placement = super::graspable_placement(rng);

    // Ceramic 3 mm shells; the centre disc is a thin solid.
    let mut g = Geoms::with_mass("obj_plate_", Mass::shell(density::CERAMIC, 0.003));
    g.cylinder(Vector3::zeros(), Vector3::new(0.0, 0.0, thick * 0.6), radius * 0.65, rgb);
    g.cylinder(Vector3::new(0.0, 0.0, thick * 0.3), Vector3::new(0.0, 0.0, thick), radius, rgb);
    g.mass = Mass::Solid { density_kg_m3: density::CERAMIC };
    g.cylinder(Vector3::new(0.0, 0.0, thick), Vector3::new(0.0, 0.0, thick + 0.0008), radius * 0.7, centre_rgb);
    let world = free_body("obj_plate", &placement, &g.xml);
    let radial = Vector3::new(rim_angle.cos(), rim_angle.sin(), 0.0);
    let grasp_local = radial * (radius * 0.93) + Vector3::new(0.0, 0.0, thick * 0.65);
    ObjectModel {
        kind: ObjectKind::Plate,
        moving_body: "obj_plate".into(),
        geom_prefix: "obj_".into(),
        assets: String::new(),
        world,
        params: json!({
            "radius_m": radius, "thickness_m": thick, "rgb": rgb, "centre_rgb": centre_rgb,
            "rim_grasp_angle_rad": rim_angle, "lift_m": lift, "placement": placement,
        }),
        articulation: Articulation::Free { joint: "obj_free".into(), lift_m: lift },
        grasp: Grasp {
            point_m: placement.point(grasp_local).into(),
            approach: [0.0, 0.0, -1.0],
            closing: placement.vector(radial).into(),
            width_m: thick,
        },
        look_at_m: placement.point(Vector3::new(0.0, 0.0, thick)).into(),
        extent_m: 2.0 * radius,
    }
}
