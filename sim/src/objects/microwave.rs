//! A microwave: a box on an optional stand, a door hinged on the left (seen from the front) with a vertical
//! handle near its free edge, and a control panel on the right.

use super::door_cabinet::{Door, carcass};
use super::handle::HandleSpec;
use super::mjcf::{Geoms, body_open};
use super::{ObjectKind, ObjectModel, random_colour};
use nalgebra::Vector3;
use rand::Rng;
use serde_json::json;

pub fn generate(rng: &mut impl Rng) -> ObjectModel {
    let width = rng.random_range(0.40..0.52);
    let depth = rng.random_range(0.30..0.38);
    let height = rng.random_range(0.24..0.32);
    let stand = rng.random_range(0.0..0.15);
    let panel_w = rng.random_range(0.08..0.12);
    let dark = rng.random_bool(0.5);
    let body_rgb = if dark {
        let g = rng.random_range(0.08..0.25);
        [g, g, g]
    } else {
        let g = rng.random_range(0.7..0.95);
        [g, g, g * 0.97]
    };
    let door_rgb = random_colour(rng, (0.0, 0.3), (0.05, 0.35));
    let panel_rgb = random_colour(rng, (0.0, 0.2), (0.2, 0.6));
    let stand_rgb = random_colour(rng, (0.1, 0.5), (0.3, 0.8));
    let handle = HandleSpec::random(rng, (0.10, height * 0.75));
    let handle_margin = rng.random_range(0.025..0.045);
    let swing = rng.random_range(35f64..55.0).to_radians();
    let placement = super::articulated_placement(rng, (0.55, 0.66), 0.0);

    let wall = 0.02;
    let z0 = stand;
    let mut g = Geoms::new("obj_carcass_");
    carcass(&mut g, width, depth, height, z0, wall, body_rgb);
    if stand > 0.005 {
        g.cuboid(
            Vector3::new(depth / 2.0, 0.0, stand / 2.0),
            Vector3::new(depth / 2.0, width / 2.0 + 0.02, stand / 2.0),
            stand_rgb,
        );
    }
    // Control panel: the right part of the front (local −y side), with a few buttons.
    let hw = width / 2.0;
    let panel_y = -hw + panel_w / 2.0;
    g.cuboid(
        Vector3::new(-0.009, panel_y, z0 + height / 2.0),
        Vector3::new(0.009, panel_w / 2.0, height / 2.0),
        panel_rgb,
    );
    for k in 0..3 {
        let z = z0 + height * (0.7 - 0.2 * k as f64);
        g.cylinder(Vector3::new(-0.018, panel_y, z), Vector3::new(-0.024, panel_y, z), 0.012, [0.85, 0.85, 0.85]);
    }
    let door = Door {
        y_hinge: hw,
        y_free: -hw + panel_w,
        z_center: z0 + height / 2.0,
        height,
        thickness: 0.018,
        rgb: door_rgb,
        handle,
        handle_margin,
        handle_z: 0.0,
    };
    let out = door.build(&placement, swing);
    let world = format!(
        "{}{}{}</body>\n",
        body_open("obj_microwave", Vector3::from(placement.pos_m), placement.yaw_rad),
        g.xml,
        out.xml
    );
    ObjectModel {
        kind: ObjectKind::Microwave,
        moving_body: "obj_door".into(),
        geom_prefix: "obj_".into(),
        assets: String::new(),
        world,
        params: json!({
            "width_m": width, "depth_m": depth, "height_m": height, "stand_m": stand, "panel_width_m": panel_w,
            "body_rgb": body_rgb, "door_rgb": door_rgb, "panel_rgb": panel_rgb, "handle": handle,
            "handle_margin_m": handle_margin, "swing_deg": swing.to_degrees(), "placement": placement,
        }),
        articulation: out.articulation,
        grasp: out.grasp,
        look_at_m: placement.point(Vector3::new(depth * 0.3, 0.0, z0 + height * 0.5)).into(),
        extent_m: width.max(height + stand),
    }
}
