//! A mug: a hollow ceramic body (a wall of thin boxes around a disc bottom, dark inside), a C-shaped handle;
//! grasped from above on the handle's top bar. The wall is real geometry, so the mass is the ceramic's
//! (0.2–0.4 kg, like a real mug) and a pad can pinch the rim with one finger inside.

use super::mjcf::{Geoms, Mass, density, free_body};
use super::{Articulation, Grasp, ObjectKind, ObjectModel, random_colour};
use nalgebra::Vector3;
use rand::Rng;
use serde_json::json;

/// Ceramic wall and bottom thickness (m) and the wall's segments (a 24-gon is within 0.4 mm of the circle).
pub const WALL_M: f64 = 0.004;
pub const BOTTOM_M: f64 = 0.006;
pub const WALL_SEGMENTS: usize = 24;

pub fn generate(rng: &mut impl Rng) -> ObjectModel {
    let radius = rng.random_range(0.035..0.048);
    let height = rng.random_range(0.08..0.11);
    let rgb = random_colour(rng, (0.2, 0.9), (0.4, 1.0));
    let inner = [rgb[0] * 0.35, rgb[1] * 0.35, rgb[2] * 0.35];
    let handle_reach = rng.random_range(0.025..0.035);
    let handle_h = rng.random_range(0.5..0.75) * height;
    let handle_r = rng.random_range(0.005..0.008);
    let lift = rng.random_range(0.10..0.16);
    let placement = super::graspable_placement(rng);

    let mut g = Geoms::with_mass("obj_mug_", Mass::Solid { density_kg_m3: density::CERAMIC });
    g.cylinder(Vector3::new(0.0, 0.0, 0.0), Vector3::new(0.0, 0.0, BOTTOM_M), radius, rgb);
    g.cylinder(Vector3::new(0.0, 0.0, BOTTOM_M), Vector3::new(0.0, 0.0, BOTTOM_M + 0.0005), radius - WALL_M, inner);
    for k in 0..WALL_SEGMENTS {
        let a = k as f64 * std::f64::consts::TAU / WALL_SEGMENTS as f64;
        let rc = radius - WALL_M / 2.0;
        // Segments overlap slightly at the seams so the ring is closed to a pad.
        let half_chord = radius * (std::f64::consts::PI / WALL_SEGMENTS as f64).tan() + 0.0005;
        g.cuboid_yawed(
            Vector3::new(rc * a.cos(), rc * a.sin(), height / 2.0),
            Vector3::new(WALL_M / 2.0, half_chord, height / 2.0),
            a,
            rgb,
        );
    }
    // Handle in the local +x half-plane: top bar, outer upright, bottom bar.
    let zt = height / 2.0 + handle_h / 2.0;
    let zb = height / 2.0 - handle_h / 2.0;
    let xo = radius + handle_reach;
    g.capsule(Vector3::new(radius * 0.9, 0.0, zt), Vector3::new(xo, 0.0, zt), handle_r, rgb);
    g.capsule(Vector3::new(xo, 0.0, zt), Vector3::new(xo, 0.0, zb), handle_r, rgb);
    g.capsule(Vector3::new(xo, 0.0, zb), Vector3::new(radius * 0.9, 0.0, zb), handle_r, rgb);
    let world = free_body("obj_mug", &placement, &g.xml);
    let grasp_local = Vector3::new(radius + handle_reach * 0.5, 0.0, zt);
    ObjectModel {
        kind: ObjectKind::Mug,
        moving_body: "obj_mug".into(),
        geom_prefix: "obj_".into(),
        assets: String::new(),
        world,
        params: json!({
            "radius_m": radius, "height_m": height, "rgb": rgb, "handle_reach_m": handle_reach,
            "handle_height_m": handle_h, "handle_radius_m": handle_r, "lift_m": lift, "placement": placement,
            "wall_m": WALL_M, "bottom_m": BOTTOM_M,
        }),
        articulation: Articulation::Free { joint: "obj_free".into(), lift_m: lift },
        grasp: Grasp {
            point_m: placement.point(grasp_local).into(),
            approach: [0.0, 0.0, -1.0],
            closing: placement.vector(Vector3::y()).into(),
            width_m: 2.0 * handle_r,
        },
        look_at_m: placement.point(Vector3::new(0.0, 0.0, height / 2.0)).into(),
        extent_m: 2.0 * radius + handle_reach,
    }
}
