//! A drink or food can: an aluminium or tinplate cylinder with a rim, a lid and a paper or printed band;
//! grasped from above across its top. 0.3 mm metal shell plus its contents' weight is not modelled (an
//! empty can, 15–60 g), as the benchmark's other vessels are empty.

use super::mjcf::{Geoms, Mass, density, free_body};
use super::{Articulation, Grasp, ObjectKind, ObjectModel, random_colour};
use nalgebra::Vector3;
use rand::Rng;
use serde_json::json;

pub fn generate(rng: &mut impl Rng) -> ObjectModel {
    let radius = rng.random_range(0.026..0.04);
    let height = rng.random_range(0.09..0.14);
    let rgb = random_colour(rng, (0.4, 1.0), (0.35, 0.95));
    let band = rng.random_bool(0.6).then(|| random_colour(rng, (0.0, 0.9), (0.5, 1.0)));
    let metal = [0.75, 0.76, 0.78];
    let closing_angle = rng.random_range(0.0..std::f64::consts::PI);
    let lift = rng.random_range(0.10..0.16);
    let placement = super::graspable_placement(rng);

    let mut g = Geoms::with_mass("obj_can_", Mass::shell(density::STEEL, 0.0003));
    g.cylinder(Vector3::zeros(), Vector3::new(0.0, 0.0, height), radius, rgb);
    if let Some(b) = band {
        g.cylinder(Vector3::new(0.0, 0.0, height * 0.25), Vector3::new(0.0, 0.0, height * 0.7), radius + 0.0008, b);
    }
    // The rolled rim and the lid, a little narrower than the body.
    g.cylinder(Vector3::new(0.0, 0.0, height), Vector3::new(0.0, 0.0, height + 0.004), radius * 0.92, metal);
    let world = free_body("obj_can", &placement, &g.xml);
    let grasp_local = Vector3::new(0.0, 0.0, height - 0.012);
    ObjectModel {
        kind: ObjectKind::Can,
        moving_body: "obj_can".into(),
        geom_prefix: "obj_".into(),
        assets: String::new(),
        world,
        params: json!({
            "radius_m": radius, "height_m": height, "rgb": rgb, "band_rgb": band, "lift_m": lift,
            "placement": placement,
        }),
        articulation: Articulation::Free { joint: "obj_free".into(), lift_m: lift },
        grasp: Grasp {
            point_m: placement.point(grasp_local).into(),
            approach: [0.0, 0.0, -1.0],
            closing: placement.vector(Vector3::new(closing_angle.cos(), closing_angle.sin(), 0.0)).into(),
            width_m: 2.0 * radius,
        },
        look_at_m: placement.point(Vector3::new(0.0, 0.0, height / 2.0)).into(),
        extent_m: height.max(2.0 * radius),
    }
}
