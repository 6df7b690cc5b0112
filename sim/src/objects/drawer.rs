//! A cabinet with one to three stacked drawers; the demonstration pulls one of them along its slide.

use super::handle::HandleSpec;
use super::mjcf::{Geoms, body_open};
use super::{Articulation, Grasp, ObjectKind, ObjectModel, random_colour};
use nalgebra::Vector3;
use rand::Rng;
use serde_json::json;

/// Drawer runners (docs/sim.md, "Masses and joints"): viscous damping (N·s/m) and Coulomb friction (N) of a
/// ball-bearing slide — a 2–4 kg drawer needs a pull of a few newtons to start and ~1 N more at 15 cm/s.
pub const SLIDE_DAMPING_N_S_M: f64 = 8.0;
pub const SLIDE_FRICTION_N: f64 = 3.0;

pub fn generate(rng: &mut impl Rng) -> ObjectModel {
    let width = rng.random_range(0.36..0.50);
    let depth = rng.random_range(0.30..0.40);
    let n_drawers = rng.random_range(1..=3usize);
    let drawer_h = rng.random_range(0.10..0.15);
    let plinth = rng.random_range(0.02..0.10);
    let wall = 0.015;
    let height = plinth + n_drawers as f64 * drawer_h + 2.0 * wall;
    let target = rng.random_range(0..n_drawers);
    let body_rgb = random_colour(rng, (0.05, 0.5), (0.35, 0.95));
    let front_rgb = if rng.random_bool(0.5) { body_rgb } else { random_colour(rng, (0.05, 0.6), (0.3, 0.95)) };
    let handle = HandleSpec::random(rng, (0.08, (width * 0.55f64).min(0.20)));
    let travel = rng.random_range(0.12..0.18f64).min(depth * 0.6);
    // Front face of the cabinet `dist` from the robot; the placement is drawn after the sizes so that
    // taller cabinets stand as far as short ones.
    let placement = super::articulated_placement(rng, (0.62, 0.72), 0.0);

    let (hw, hd) = (width / 2.0, depth / 2.0);
    let mut carcass = Geoms::new("obj_carcass_");
    // Side, top, bottom and back panels; the front is open behind the drawer fronts.
    carcass.cuboid(
        Vector3::new(hd, hw - wall / 2.0, height / 2.0),
        Vector3::new(hd, wall / 2.0, height / 2.0),
        body_rgb,
    );
    carcass.cuboid(
        Vector3::new(hd, -hw + wall / 2.0, height / 2.0),
        Vector3::new(hd, wall / 2.0, height / 2.0),
        body_rgb,
    );
    carcass.cuboid(Vector3::new(hd, 0.0, height - wall / 2.0), Vector3::new(hd, hw, wall / 2.0), body_rgb);
    carcass.cuboid(
        Vector3::new(hd, 0.0, plinth / 2.0 + wall / 2.0),
        Vector3::new(hd, hw, plinth / 2.0 + wall / 2.0),
        body_rgb,
    );
    carcass.cuboid(
        Vector3::new(depth - wall / 2.0, 0.0, height / 2.0),
        Vector3::new(wall / 2.0, hw, height / 2.0),
        body_rgb,
    );

    let mut drawers = String::new();
    let mut handle_local = Vector3::zeros();
    for i in 0..n_drawers {
        let z0 = plinth + wall + i as f64 * drawer_h;
        let zc = z0 + drawer_h / 2.0;
        let name = if i == target { "obj_drawer".to_string() } else { format!("obj_drawer_static{i}") };
        let mut g = Geoms::new(&format!("{name}_"));
        let inner_w = hw - wall - 0.003;
        let gap = 0.003;
        // Front panel flush with the cabinet front (local x in [-0.018, 0]), box behind it.
        g.cuboid(Vector3::new(-0.009, 0.0, 0.0), Vector3::new(0.009, hw - gap, drawer_h / 2.0 - gap), front_rgb);
        g.cuboid(
            Vector3::new(hd - 0.01, 0.0, -drawer_h / 2.0 + 0.01),
            Vector3::new(hd - 0.02, inner_w, 0.005),
            body_rgb,
        );
        g.cuboid(
            Vector3::new(hd - 0.01, inner_w - 0.005, -0.01),
            Vector3::new(hd - 0.02, 0.005, drawer_h / 2.0 - 0.03),
            body_rgb,
        );
        g.cuboid(
            Vector3::new(hd - 0.01, -inner_w + 0.005, -0.01),
            Vector3::new(hd - 0.02, 0.005, drawer_h / 2.0 - 0.03),
            body_rgb,
        );
        g.cuboid(Vector3::new(depth - 0.04, 0.0, -0.01), Vector3::new(0.005, inner_w, drawer_h / 2.0 - 0.03), body_rgb);
        let hc = Vector3::new(-0.018 - handle.standoff_m, 0.0, 0.0);
        handle.geoms(&mut g, hc, Vector3::y(), -Vector3::x());
        let joint = if i == target {
            format!(
                "<joint name=\"obj_slide\" type=\"slide\" axis=\"-1 0 0\" range=\"0 {:.4}\" damping=\"{SLIDE_DAMPING_N_S_M}\" frictionloss=\"{SLIDE_FRICTION_N}\"/>\n",
                depth * 0.8
            )
        } else {
            String::new()
        };
        drawers.push_str(&format!("{}{joint}{}</body>\n", body_open(&name, Vector3::new(0.0, 0.0, zc), 0.0), g.xml));
        if i == target {
            handle_local = Vector3::new(hc.x, 0.0, zc);
        }
    }

    let pos = Vector3::from(placement.pos_m);
    let world = format!("{}{}{}</body>\n", body_open("obj_cabinet", pos, placement.yaw_rad), carcass.xml, drawers);
    let axis = placement.vector(-Vector3::x());
    let grasp = Grasp {
        point_m: placement.point(handle_local).into(),
        approach: placement.vector(Vector3::x()).into(),
        closing: Vector3::z().into(),
        width_m: handle.thickness_m,
    };
    ObjectModel {
        kind: ObjectKind::DrawerCabinet,
        moving_body: "obj_drawer".into(),
        geom_prefix: "obj_".into(),
        assets: String::new(),
        world,
        params: json!({
            "width_m": width, "depth_m": depth, "height_m": height, "plinth_m": plinth,
            "n_drawers": n_drawers, "target_drawer": target, "drawer_height_m": drawer_h,
            "body_rgb": body_rgb, "front_rgb": front_rgb, "handle": handle, "travel_m": travel,
            "placement": placement,
        }),
        articulation: Articulation::Slide { joint: "obj_slide".into(), axis: axis.into(), travel_m: travel },
        grasp,
        look_at_m: placement.point(Vector3::new(hd * 0.5, 0.0, height * 0.5)).into(),
        extent_m: width.max(height),
    }
}
