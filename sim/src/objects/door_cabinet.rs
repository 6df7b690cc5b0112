//! A cabinet with one hinged door (hinge left or right), and the hinged-door builder the microwave shares.

use super::handle::HandleSpec;
use super::mjcf::{Geoms, body_open};
use super::{Articulation, Grasp, ObjectKind, ObjectModel, Placement, random_colour};
use nalgebra::Vector3;
use rand::Rng;
use serde_json::json;

/// A door in the cabinet's front plane covering `y_hinge..y_free` and `z_center ± height/2`.
pub struct Door {
    pub y_hinge: f64,
    pub y_free: f64,
    pub z_center: f64,
    pub height: f64,
    pub thickness: f64,
    pub rgb: [f64; 3],
    pub handle: HandleSpec,
    /// Handle distance from the door's free edge (m).
    pub handle_margin: f64,
    /// Handle height above the door's centre (m).
    pub handle_z: f64,
}

pub struct DoorOut {
    pub xml: String,
    pub articulation: Articulation,
    pub grasp: Grasp,
}

/// Door hinges (docs/sim.md, "Masses and joints"): viscous damping (N·m·s/rad) and Coulomb friction (N·m) of
/// a cabinet's cup hinge — a few newtons at the handle, 0.3–0.4 m from the hinge, to swing a 2–4 kg door.
pub const HINGE_DAMPING_NMS_RAD: f64 = 0.5;
pub const HINGE_FRICTION_NM: f64 = 0.4;

impl Door {
    /// The door body (hinge joint `obj_hinge`) in the parent's local frame, and its ground truth in world.
    pub fn build(&self, placement: &Placement, swing_rad: f64) -> DoorOut {
        let span = self.y_free - self.y_hinge;
        let s = span.signum();
        let td = self.thickness;
        let origin = Vector3::new(-td, self.y_hinge, self.z_center);
        let mut g = Geoms::new("obj_door_");
        g.cuboid(
            Vector3::new(td / 2.0, span / 2.0, 0.0),
            Vector3::new(td / 2.0, span.abs() / 2.0 - 0.002, self.height / 2.0 - 0.002),
            self.rgb,
        );
        let handle_rel = Vector3::new(-self.handle.standoff_m, span - s * self.handle_margin, self.handle_z);
        self.handle.geoms(&mut g, handle_rel, Vector3::z(), -Vector3::x());
        let xml = format!(
            "{}<joint name=\"obj_hinge\" type=\"hinge\" axis=\"0 0 {s}\" range=\"0 2.0\" damping=\"{HINGE_DAMPING_NMS_RAD}\" frictionloss=\"{HINGE_FRICTION_NM}\"/>\n{}</body>\n",
            body_open("obj_door", origin, 0.0),
            g.xml
        );
        DoorOut {
            xml,
            articulation: Articulation::Hinge {
                joint: "obj_hinge".into(),
                anchor_m: placement.point(origin).into(),
                axis: placement.vector(Vector3::new(0.0, 0.0, s)).into(),
                swing_rad,
            },
            grasp: Grasp {
                point_m: placement.point(origin + handle_rel).into(),
                approach: placement.vector(Vector3::x()).into(),
                closing: placement.vector(Vector3::y()).into(),
                width_m: self.handle.thickness_m,
            },
        }
    }
}

/// Hollow box carcass, open at the front (local x = 0).
pub fn carcass(g: &mut Geoms, width: f64, depth: f64, height: f64, z0: f64, wall: f64, rgb: [f64; 3]) {
    let (hw, hd) = (width / 2.0, depth / 2.0);
    let zc = z0 + height / 2.0;
    g.cuboid(Vector3::new(hd, hw - wall / 2.0, zc), Vector3::new(hd, wall / 2.0, height / 2.0), rgb);
    g.cuboid(Vector3::new(hd, -hw + wall / 2.0, zc), Vector3::new(hd, wall / 2.0, height / 2.0), rgb);
    g.cuboid(Vector3::new(hd, 0.0, z0 + height - wall / 2.0), Vector3::new(hd, hw, wall / 2.0), rgb);
    g.cuboid(Vector3::new(hd, 0.0, z0 + wall / 2.0), Vector3::new(hd, hw, wall / 2.0), rgb);
    g.cuboid(Vector3::new(depth - wall / 2.0, 0.0, zc), Vector3::new(wall / 2.0, hw, height / 2.0), rgb);
}

pub fn generate(rng: &mut impl Rng) -> ObjectModel {
    let width = rng.random_range(0.28..0.40);
    let depth = rng.random_range(0.28..0.38);
    let height = rng.random_range(0.30..0.45);
    let plinth = rng.random_range(0.02..0.12);
    let hinge_left = rng.random_bool(0.5);
    let body_rgb = random_colour(rng, (0.05, 0.5), (0.35, 0.95));
    let door_rgb = if rng.random_bool(0.5) { body_rgb } else { random_colour(rng, (0.05, 0.6), (0.3, 0.95)) };
    let handle = HandleSpec::random(rng, (0.08, 0.16));
    let handle_margin = rng.random_range(0.035..0.06);
    let swing = rng.random_range(35f64..55.0).to_radians();
    let handle_z = rng.random_range(-0.25..0.25) * height;
    let placement = super::articulated_placement(rng, (0.60, 0.70), 0.0);

    let wall = 0.015;
    let mut g = Geoms::new("obj_carcass_");
    carcass(&mut g, width, depth, height, plinth, wall, body_rgb);
    g.cuboid(
        Vector3::new(depth / 2.0, 0.0, plinth / 2.0),
        Vector3::new(depth / 2.0 - 0.01, width / 2.0 - 0.01, plinth / 2.0),
        body_rgb,
    );
    let (yh, yf) = if hinge_left { (width / 2.0, -width / 2.0) } else { (-width / 2.0, width / 2.0) };
    let door = Door {
        y_hinge: yh,
        y_free: yf,
        z_center: plinth + height / 2.0,
        height,
        thickness: 0.018,
        rgb: door_rgb,
        handle,
        handle_margin,
        handle_z,
    };
    let out = door.build(&placement, swing);
    let world = format!(
        "{}{}{}</body>\n",
        body_open("obj_cabinet", Vector3::from(placement.pos_m), placement.yaw_rad),
        g.xml,
        out.xml
    );
    ObjectModel {
        kind: ObjectKind::DoorCabinet,
        moving_body: "obj_door".into(),
        geom_prefix: "obj_".into(),
        assets: String::new(),
        world,
        params: json!({
            "width_m": width, "depth_m": depth, "height_m": height, "plinth_m": plinth,
            "hinge": if hinge_left { "left" } else { "right" }, "body_rgb": body_rgb, "door_rgb": door_rgb,
            "handle": handle, "handle_margin_m": handle_margin, "handle_z_m": handle_z,
            "swing_deg": swing.to_degrees(), "placement": placement,
        }),
        articulation: out.articulation,
        grasp: out.grasp,
        look_at_m: placement.point(Vector3::new(depth * 0.3, 0.0, plinth + height * 0.5)).into(),
        extent_m: width.max(height + plinth),
    }
}
