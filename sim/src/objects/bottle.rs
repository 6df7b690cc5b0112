//! A bottle: body, shoulder, neck and cap; grasped from above around the neck. An empty glass bottle: the
//! glass is a 3 mm shell (0.2–0.45 kg), the cap solid plastic.

use super::mjcf::{Geoms, Mass, density, free_body};
use super::{Articulation, Grasp, ObjectKind, ObjectModel, random_colour};
use nalgebra::Vector3;
use rand::Rng;
use serde_json::json;

pub fn generate(rng: &mut impl Rng) -> ObjectModel {
    let radius = rng.random_range(0.028..0.04);
    let body_h = rng.random_range(0.11..0.16);
    let shoulder_h = rng.random_range(0.02..0.04);
    let neck_r = rng.random_range(0.011..0.016);
    let neck_h = rng.random_range(0.035..0.055);
    let rgb = random_colour(rng, (0.3, 1.0), (0.3, 0.95));
    let cap_rgb = random_colour(rng, (0.2, 1.0), (0.3, 1.0));
    let label = rng.random_bool(0.5).then(|| random_colour(rng, (0.0, 0.4), (0.7, 1.0)));
    let closing_angle = rng.random_range(0.0..std::f64::consts::PI);
    let lift = rng.random_range(0.10..0.16);
    let placement = super::graspable_placement(rng);

    let mut g = Geoms::with_mass("obj_bottle_", Mass::shell(density::GLASS, 0.003));
    g.cylinder(Vector3::zeros(), Vector3::new(0.0, 0.0, body_h), radius, rgb);
    if let Some(l) = label {
        // Paper, 80 g/m².
        g.mass = Mass::Shell { areal_density_kg_m2: 0.08 };
        g.cylinder(Vector3::new(0.0, 0.0, body_h * 0.3), Vector3::new(0.0, 0.0, body_h * 0.7), radius + 0.001, l);
    }
    g.mass = Mass::shell(density::GLASS, 0.003);
    g.ellipsoid(Vector3::new(0.0, 0.0, body_h), Vector3::new(radius, radius, shoulder_h), rgb);
    let neck0 = body_h + shoulder_h * 0.8;
    g.cylinder(Vector3::new(0.0, 0.0, neck0), Vector3::new(0.0, 0.0, neck0 + neck_h), neck_r, rgb);
    g.mass = Mass::Solid { density_kg_m3: density::PLASTIC };
    g.cylinder(
        Vector3::new(0.0, 0.0, neck0 + neck_h),
        Vector3::new(0.0, 0.0, neck0 + neck_h + 0.015),
        neck_r * 1.15,
        cap_rgb,
    );
    let world = free_body("obj_bottle", &placement, &g.xml);
    let grasp_local = Vector3::new(0.0, 0.0, neck0 + neck_h * 0.5);
    ObjectModel {
        kind: ObjectKind::Bottle,
        moving_body: "obj_bottle".into(),
        geom_prefix: "obj_".into(),
        assets: String::new(),
        world,
        params: json!({
            "radius_m": radius, "body_height_m": body_h, "shoulder_height_m": shoulder_h, "neck_radius_m": neck_r,
            "neck_height_m": neck_h, "rgb": rgb, "cap_rgb": cap_rgb, "label_rgb": label, "lift_m": lift,
            "placement": placement,
        }),
        articulation: Articulation::Free { joint: "obj_free".into(), lift_m: lift },
        grasp: Grasp {
            point_m: placement.point(grasp_local).into(),
            approach: [0.0, 0.0, -1.0],
            closing: placement.vector(Vector3::new(closing_angle.cos(), closing_angle.sin(), 0.0)).into(),
            width_m: 2.0 * neck_r,
        },
        look_at_m: placement.point(Vector3::new(0.0, 0.0, (neck0 + neck_h) / 2.0)).into(),
        extent_m: neck0 + neck_h,
    }
}
