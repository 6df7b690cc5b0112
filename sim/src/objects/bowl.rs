//! A bowl: a foot and two stacked flaring bands with a lighter inside; grasped from above at the rim.

use super::mjcf::{Geoms, Mass, density, free_body};
use super::{Articulation, Grasp, ObjectKind, ObjectModel, random_colour};
use nalgebra::Vector3;
use rand::Rng;
use serde_json::json;

pub fn generate(rng: &mut impl Rng) -> ObjectModel {
    let radius = rng.random_range(0.06..0.085);
    let height = rng.random_range(0.04..0.06);
    let rgb = random_colour(rng, (0.1, 0.8), (0.5, 1.0));
    let inner = [(rgb[0] + 1.0) / 2.0, (rgb[1] + 1.0) / 2.0, (rgb[2] + 1.0) / 2.0];
    let rim_angle = rng.random_range(0.0..std::f64::consts::TAU);
    let lift = rng.random_range(0.10..0.16);
    let placement = super::graspable_placement(rng);

    // Ceramic 5 mm shells; the glaze disc inside is a thin solid.
    let mut g = Geoms::with_mass("obj_bowl_", Mass::shell(density::CERAMIC, 0.005));
    g.cylinder(Vector3::zeros(), Vector3::new(0.0, 0.0, 0.008), radius * 0.45, rgb);
    g.cylinder(Vector3::new(0.0, 0.0, 0.008), Vector3::new(0.0, 0.0, height * 0.5), radius * 0.78, rgb);
    g.cylinder(Vector3::new(0.0, 0.0, height * 0.5), Vector3::new(0.0, 0.0, height), radius, rgb);
    g.mass = Mass::Solid { density_kg_m3: density::CERAMIC };
    g.cylinder(Vector3::new(0.0, 0.0, height - 0.001), Vector3::new(0.0, 0.0, height + 0.0005), radius * 0.9, inner);
    let world = free_body("obj_bowl", &placement, &g.xml);
    let radial = Vector3::new(rim_angle.cos(), rim_angle.sin(), 0.0);
    let grasp_local = radial * (radius * 0.95) + Vector3::new(0.0, 0.0, height - 0.012);
    ObjectModel {
        kind: ObjectKind::Bowl,
        moving_body: "obj_bowl".into(),
        geom_prefix: "obj_".into(),
        assets: String::new(),
        world,
        params: json!({
            "radius_m": radius, "height_m": height, "rgb": rgb, "rim_grasp_angle_rad": rim_angle,
            "lift_m": lift, "placement": placement,
        }),
        articulation: Articulation::Free { joint: "obj_free".into(), lift_m: lift },
        grasp: Grasp {
            point_m: placement.point(grasp_local).into(),
            approach: [0.0, 0.0, -1.0],
            closing: placement.vector(radial).into(),
            width_m: 0.008,
        },
        look_at_m: placement.point(Vector3::new(0.0, 0.0, height / 2.0)).into(),
        extent_m: 2.0 * radius,
    }
}
