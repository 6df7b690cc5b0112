//! Procedural objects as MJCF, one file per kind. Every generator draws all of its randomness from the
//! caller's seeded RNG in a fixed order, so an instance is a pure function of the seed.
//!
//! Local frames: articulated objects (drawer cabinet, door cabinet, microwave) have their front face at
//! local x = 0 facing local −x, width along y, bottom at z = 0. Graspables have their origin at the centre of
//! their footprint on the table. `Placement` puts the local frame in the world.

mod bottle;
mod bowl;
mod can;
mod carton;
mod door_cabinet;
mod drawer;
mod fridge;
mod handle;
mod kettle;
mod microwave;
pub mod mjcf;
pub mod mug;
mod pan;
mod plate;

pub use handle::{HandleShape, HandleSpec};
pub use mjcf::Geoms;

use nalgebra::{Rotation3, Vector3};
use rand::Rng;
use serde::{Deserialize, Serialize};

/// The object kinds the benchmark generates.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ObjectKind {
    DrawerCabinet,
    DoorCabinet,
    Microwave,
    Mug,
    Bowl,
    Bottle,
    Kettle,
    Plate,
    Fridge,
    Can,
    Carton,
    Pan,
}

impl ObjectKind {
    /// Every kind, in the order they were added.
    pub const ALL: [ObjectKind; 12] = [
        ObjectKind::DrawerCabinet,
        ObjectKind::DoorCabinet,
        ObjectKind::Microwave,
        ObjectKind::Mug,
        ObjectKind::Bowl,
        ObjectKind::Bottle,
        ObjectKind::Kettle,
        ObjectKind::Plate,
        ObjectKind::Fridge,
        ObjectKind::Can,
        ObjectKind::Carton,
        ObjectKind::Pan,
    ];

    pub fn name(self) -> &'static str {
        match self {
            ObjectKind::DrawerCabinet => "drawer_cabinet",
            ObjectKind::DoorCabinet => "cabinet",
            ObjectKind::Microwave => "microwave",
            ObjectKind::Mug => "mug",
            ObjectKind::Bowl => "bowl",
            ObjectKind::Bottle => "bottle",
            ObjectKind::Kettle => "kettle",
            ObjectKind::Plate => "plate",
            ObjectKind::Fridge => "fridge",
            ObjectKind::Can => "can",
            ObjectKind::Carton => "carton",
            ObjectKind::Pan => "pan",
        }
    }

    pub fn is_graspable(self) -> bool {
        !matches!(
            self,
            ObjectKind::DrawerCabinet | ObjectKind::DoorCabinet | ObjectKind::Microwave | ObjectKind::Fridge
        )
    }
}

/// Pose of an object's local frame in the world: translation (m) and yaw about world z (rad).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Placement {
    pub pos_m: [f64; 3],
    pub yaw_rad: f64,
}

impl Placement {
    pub fn rot(&self) -> Rotation3<f64> {
        Rotation3::from_axis_angle(&Vector3::z_axis(), self.yaw_rad)
    }
    pub fn point(&self, local: Vector3<f64>) -> Vector3<f64> {
        self.rot() * local + Vector3::from(self.pos_m)
    }
    pub fn vector(&self, local: Vector3<f64>) -> Vector3<f64> {
        self.rot() * local
    }
}

/// How the object moves in the demonstration (world frame).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case")]
pub enum Articulation {
    /// A drawer on a slide joint, pulled along `axis` (unit) by `travel_m`.
    Slide { joint: String, axis: [f64; 3], travel_m: f64 },
    /// A door on a hinge through `anchor_m` along `axis` (unit; a positive angle opens), swung by `swing_rad`.
    Hinge { joint: String, anchor_m: [f64; 3], axis: [f64; 3], swing_rad: f64 },
    /// A free body lifted by `lift_m` along world +z.
    Free { joint: String, lift_m: f64 },
}

/// Where and how the gripper takes hold (world frame, object at rest).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Grasp {
    /// The contact point: where the gripper's pinch point goes (m).
    pub point_m: [f64; 3],
    /// Gripper approach axis (unit; from the hand towards the fingertips).
    pub approach: [f64; 3],
    /// Finger closing axis (unit, orthogonal to `approach`).
    pub closing: [f64; 3],
    /// Width of what is held between the fingers (m).
    pub width_m: f64,
}

/// One generated object instance.
#[derive(Debug, Clone)]
pub struct ObjectModel {
    pub kind: ObjectKind,
    /// The body that moves (drawer, door or the free object).
    pub moving_body: String,
    /// The object's geoms carry this name prefix (for ray casts and masks).
    pub geom_prefix: String,
    /// MJCF for `<asset>` and for `<worldbody>`.
    pub assets: String,
    pub world: String,
    /// Every randomised dimension, colour and shape, for the ground-truth file.
    pub params: serde_json::Value,
    pub articulation: Articulation,
    pub grasp: Grasp,
    /// A point to aim the camera at (m).
    pub look_at_m: [f64; 3],
    /// Rough object size (m), to frame the camera.
    pub extent_m: f64,
}

/// Generates one instance of `kind`, placed in front of the robot.
pub fn generate(kind: ObjectKind, rng: &mut impl Rng) -> ObjectModel {
    match kind {
        ObjectKind::DrawerCabinet => drawer::generate(rng),
        ObjectKind::DoorCabinet => door_cabinet::generate(rng),
        ObjectKind::Microwave => microwave::generate(rng),
        ObjectKind::Mug => mug::generate(rng),
        ObjectKind::Bowl => bowl::generate(rng),
        ObjectKind::Bottle => bottle::generate(rng),
        ObjectKind::Kettle => kettle::generate(rng),
        ObjectKind::Plate => plate::generate(rng),
        ObjectKind::Fridge => fridge::generate(rng),
        ObjectKind::Can => can::generate(rng),
        ObjectKind::Carton => carton::generate(rng),
        ObjectKind::Pan => pan::generate(rng),
    }
}

/// A random saturated-ish colour (rgb in 0–1).
pub fn random_colour(rng: &mut impl Rng, sat: (f64, f64), val: (f64, f64)) -> [f64; 3] {
    let h = rng.random_range(0.0..6.0);
    let s = rng.random_range(sat.0..sat.1);
    let v = rng.random_range(val.0..val.1);
    let c = v * s;
    let x = c * (1.0 - ((h % 2.0) - 1.0f64).abs());
    let (r, g, b) = match h as u32 {
        0 => (c, x, 0.0),
        1 => (x, c, 0.0),
        2 => (0.0, c, x),
        3 => (0.0, x, c),
        4 => (x, 0.0, c),
        _ => (c, 0.0, x),
    };
    let m = v - c;
    [r + m, g + m, b + m]
}

/// Footprint placement for a table-top graspable: in front of the robot, random yaw.
pub fn graspable_placement(rng: &mut impl Rng) -> Placement {
    let r = rng.random_range(0.42..0.58);
    let a = rng.random_range(-0.35..0.35);
    let yaw = rng.random_range(-std::f64::consts::PI..std::f64::consts::PI);
    Placement { pos_m: [r * f64::cos(a), r * f64::sin(a), 0.0], yaw_rad: yaw }
}

/// Placement of an articulated object: front face `dist` in front of the robot, facing it (±yaw).
pub fn articulated_placement(rng: &mut impl Rng, dist: (f64, f64), z_m: f64) -> Placement {
    let r = rng.random_range(dist.0..dist.1);
    let a = rng.random_range(-0.2..0.2);
    let yaw = a + rng.random_range(-0.25..0.25);
    Placement { pos_m: [r * f64::cos(a), r * f64::sin(a), z_m], yaw_rad: yaw }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn every_kind_is_deterministic_and_grasp_axes_are_orthonormal() {
        for kind in ObjectKind::ALL {
            let make = |seed| {
                let mut rng = ChaCha8Rng::seed_from_u64(seed);
                generate(kind, &mut rng)
            };
            let (a, b, c) = (make(1), make(1), make(2));
            assert_eq!(a.world, b.world, "{kind:?}");
            assert_ne!(a.world, c.world, "{kind:?}");
            let ap = Vector3::from(a.grasp.approach);
            let cl = Vector3::from(a.grasp.closing);
            assert!((ap.norm() - 1.0).abs() < 1e-9 && (cl.norm() - 1.0).abs() < 1e-9, "{kind:?}");
            assert!(ap.dot(&cl).abs() < 1e-9, "{kind:?}");
        }
    }
}
