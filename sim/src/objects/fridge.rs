//! A mini fridge: a tall white, grey or steel carcass with one thick door (hinge left or right) and a long
//! vertical bar handle along the door's free edge; optionally a freezer strip across its top. The door is
//! the cabinet's hinged-door builder with a fridge's proportions.

use super::door_cabinet::{Door, carcass};
use super::handle::{HandleShape, HandleSpec};
use super::mjcf::{Geoms, body_open};
use super::{ObjectKind, ObjectModel};
use nalgebra::Vector3;
use rand::Rng;
use serde_json::json;

pub fn generate(rng: &mut impl Rng) -> ObjectModel {
    let width = rng.random_range(0.30..0.40);
    let depth = rng.random_range(0.30..0.40);
    let height = rng.random_range(0.40..0.52);
    let hinge_left = rng.random_bool(0.5);
    // White, light grey or brushed steel: a fridge's few finishes, with a little tint.
    let base = [[0.93, 0.93, 0.92], [0.75, 0.76, 0.77], [0.62, 0.63, 0.65]][rng.random_range(0..3)];
    let tint = rng.random_range(-0.04..0.04);
    let body_rgb = base.map(|c: f64| (c + tint).clamp(0.0, 1.0));
    let handle = HandleSpec {
        shape: if rng.random_bool(0.5) { HandleShape::RoundBar } else { HandleShape::SquareBar },
        length_m: rng.random_range(0.14..0.24),
        thickness_m: rng.random_range(0.014..0.022),
        standoff_m: rng.random_range(0.03..0.045),
        rgb: if rng.random_bool(0.5) { [0.2, 0.2, 0.22] } else { [0.8, 0.8, 0.82] },
    };
    let handle_margin = rng.random_range(0.035..0.05);
    let swing = rng.random_range(35f64..55.0).to_radians();
    let handle_z = rng.random_range(-0.1..0.1) * height;
    let freezer = rng.random_bool(0.4);
    let placement = super::articulated_placement(rng, (0.62, 0.72), 0.0);

    let wall = 0.02;
    let mut g = Geoms::new("obj_carcass_");
    carcass(&mut g, width, depth, height, 0.0, wall, body_rgb);
    if freezer {
        // A fixed freezer panel over the top sixth, a darker line below it.
        let zf = height * 11.0 / 12.0;
        g.cuboid(
            Vector3::new(-0.02, 0.0, zf),
            Vector3::new(0.02, width / 2.0 - 0.002, height / 12.0 - 0.002),
            body_rgb,
        );
    }
    let (yh, yf) = if hinge_left { (width / 2.0, -width / 2.0) } else { (-width / 2.0, width / 2.0) };
    let door_h = if freezer { height * 5.0 / 6.0 } else { height };
    let door = Door {
        y_hinge: yh,
        y_free: yf,
        z_center: door_h / 2.0,
        height: door_h,
        thickness: 0.035,
        rgb: body_rgb,
        handle,
        handle_margin,
        handle_z,
    };
    let out = door.build(&placement, swing);
    let world = format!(
        "{}{}{}</body>\n",
        body_open("obj_fridge", Vector3::from(placement.pos_m), placement.yaw_rad),
        g.xml,
        out.xml
    );
    ObjectModel {
        kind: ObjectKind::Fridge,
        moving_body: "obj_door".into(),
        geom_prefix: "obj_".into(),
        assets: String::new(),
        world,
        params: json!({
            "width_m": width, "depth_m": depth, "height_m": height,
            "hinge": if hinge_left { "left" } else { "right" }, "body_rgb": body_rgb, "freezer": freezer,
            "handle": handle, "handle_margin_m": handle_margin, "handle_z_m": handle_z,
            "swing_deg": swing.to_degrees(), "placement": placement,
        }),
        articulation: out.articulation,
        grasp: out.grasp,
        look_at_m: placement.point(Vector3::new(depth * 0.3, 0.0, height * 0.5)).into(),
        extent_m: width.max(height),
    }
}
