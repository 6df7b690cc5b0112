//! A kettle: a round body with a lid and knob, a spout, and either an arched top handle or a side handle;
//! grasped from above on the handle's top bar. Body, lid and spout are steel shells (0.6 mm), knob and handle
//! solid plastic: an empty kettle of 0.5–0.9 kg, not the 2–3 kg of a solid one.

use super::mjcf::{Geoms, Mass, density, free_body};
use super::{Articulation, Grasp, ObjectKind, ObjectModel, random_colour};
use nalgebra::Vector3;
use rand::Rng;
use serde_json::json;

pub fn generate(rng: &mut impl Rng) -> ObjectModel {
    let radius = rng.random_range(0.06..0.08);
    let height = rng.random_range(0.11..0.15);
    let rgb = random_colour(rng, (0.0, 0.8), (0.3, 0.95));
    let handle_rgb = random_colour(rng, (0.0, 0.3), (0.05, 0.3));
    let top_handle = rng.random_bool(0.5);
    let handle_r = rng.random_range(0.007..0.01);
    let handle_rise = rng.random_range(0.05..0.07);
    let spout_len = rng.random_range(0.06..0.09);
    let lift = rng.random_range(0.10..0.15);
    let placement = super::graspable_placement(rng);

    let mut g = Geoms::with_mass("obj_kettle_", Mass::shell(density::STEEL, 0.0006));
    g.cylinder(Vector3::zeros(), Vector3::new(0.0, 0.0, height * 0.85), radius, rgb);
    g.ellipsoid(Vector3::new(0.0, 0.0, height * 0.85), Vector3::new(radius, radius, height * 0.15), rgb);
    // Spout on local −x, rising outwards.
    let s0 = Vector3::new(-radius * 0.8, 0.0, height * 0.35);
    let s1 = Vector3::new(-radius - spout_len * 0.7, 0.0, height * 0.35 + spout_len * 0.7);
    g.capsule(s0, s1, 0.011, rgb);
    g.mass = Mass::Solid { density_kg_m3: density::PLASTIC };
    g.cylinder(Vector3::new(0.0, 0.0, height * 0.98), Vector3::new(0.0, 0.0, height * 1.02), radius * 0.5, handle_rgb);
    g.ellipsoid(Vector3::new(0.0, 0.0, height * 1.04), Vector3::new(0.012, 0.012, 0.01), handle_rgb);
    let (grasp_local, closing_local) = if top_handle {
        // Arch over the lid along local x.
        let zt = height + handle_rise;
        let a = Vector3::new(-radius * 0.55, 0.0, height * 0.9);
        let b = Vector3::new(radius * 0.55, 0.0, height * 0.9);
        let at = Vector3::new(-radius * 0.45, 0.0, zt);
        let bt = Vector3::new(radius * 0.45, 0.0, zt);
        g.capsule(a, at, handle_r, handle_rgb);
        g.capsule(at, bt, handle_r, handle_rgb);
        g.capsule(bt, b, handle_r, handle_rgb);
        (Vector3::new(0.0, 0.0, zt), Vector3::y())
    } else {
        // C handle on local +x.
        let zt = height * 0.85;
        let zb = height * 0.3;
        let xo = radius + 0.035;
        g.capsule(Vector3::new(radius * 0.9, 0.0, zt), Vector3::new(xo, 0.0, zt), handle_r, handle_rgb);
        g.capsule(Vector3::new(xo, 0.0, zt), Vector3::new(xo, 0.0, zb), handle_r, handle_rgb);
        g.capsule(Vector3::new(xo, 0.0, zb), Vector3::new(radius * 0.9, 0.0, zb), handle_r, handle_rgb);
        (Vector3::new(radius + 0.018, 0.0, zt), Vector3::y())
    };
    let world = free_body("obj_kettle", &placement, &g.xml);
    ObjectModel {
        kind: ObjectKind::Kettle,
        moving_body: "obj_kettle".into(),
        geom_prefix: "obj_".into(),
        assets: String::new(),
        world,
        params: json!({
            "radius_m": radius, "height_m": height, "rgb": rgb, "handle_rgb": handle_rgb,
            "handle": if top_handle { "top" } else { "side" }, "handle_radius_m": handle_r,
            "handle_rise_m": handle_rise, "spout_length_m": spout_len, "lift_m": lift, "placement": placement,
        }),
        articulation: Articulation::Free { joint: "obj_free".into(), lift_m: lift },
        grasp: Grasp {
            point_m: placement.point(grasp_local).into(),
            approach: [0.0, 0.0, -1.0],
            closing: placement.vector(closing_local).into(),
            width_m: 2.0 * handle_r,
        },
        look_at_m: placement.point(Vector3::new(0.0, 0.0, height / 2.0)).into(),
        extent_m: 2.0 * radius + spout_len,
    }
}
