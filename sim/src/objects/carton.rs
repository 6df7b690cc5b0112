//! A carton: a cardboard box (cereal, tea, a parcel) lying on the table, with a printed panel on its faces;
//! grasped from above across its narrower side. 0.5 mm board at 700 kg/m³ (an empty box, 20–60 g).

use super::mjcf::{Geoms, Mass, density, free_body};
use super::{Articulation, Grasp, ObjectKind, ObjectModel, random_colour};
use nalgebra::Vector3;
use rand::Rng;
use serde_json::json;

pub fn generate(rng: &mut impl Rng) -> ObjectModel {
    // Local x is the long side; the gripper closes across y, which the 2F-85's 85 mm stroke spans.
    let long = rng.random_range(0.09..0.16);
    let short = rng.random_range(0.04..0.07);
    let height = rng.random_range(0.05..0.14);
    let rgb = random_colour(rng, (0.1, 0.9), (0.4, 0.95));
    let panel = random_colour(rng, (0.0, 1.0), (0.3, 1.0));
    let lift = rng.random_range(0.10..0.16);
    let placement = super::graspable_placement(rng);

    let mut g = Geoms::with_mass("obj_carton_", Mass::shell(density::BOARD, 0.0005));
    g.cuboid(Vector3::new(0.0, 0.0, height / 2.0), Vector3::new(long / 2.0, short / 2.0, height / 2.0), rgb);
    // A printed panel on both long faces (a label's colour, not a new shape).
    g.mass = Mass::Shell { areal_density_kg_m2: 0.08 };
    for side in [-1.0, 1.0] {
        g.cuboid(
            Vector3::new(0.0, side * (short / 2.0 + 0.0005), height * 0.5),
            Vector3::new(long * 0.35, 0.0005, height * 0.3),
            panel,
        );
    }
    let world = free_body("obj_carton", &placement, &g.xml);
    let grasp_local = Vector3::new(0.0, 0.0, height - 0.015);
    ObjectModel {
        kind: ObjectKind::Carton,
        moving_body: "obj_carton".into(),
        geom_prefix: "obj_".into(),
        assets: String::new(),
        world,
        params: json!({
            "length_m": long, "width_m": short, "height_m": height, "rgb": rgb, "panel_rgb": panel,
            "lift_m": lift, "placement": placement,
        }),
        articulation: Articulation::Free { joint: "obj_free".into(), lift_m: lift },
        grasp: Grasp {
            point_m: placement.point(grasp_local).into(),
            approach: [0.0, 0.0, -1.0],
            closing: placement.vector(Vector3::y()).into(),
            width_m: short,
        },
        look_at_m: placement.point(Vector3::new(0.0, 0.0, height / 2.0)).into(),
        extent_m: long.max(height),
    }
}
