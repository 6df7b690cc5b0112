//! Handles for drawers and doors: a grip bar on two posts, in three shapes.

use super::mjcf::Geoms;
use nalgebra::Vector3;
use rand::Rng;
use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum HandleShape {
    /// Cylinder bar on cylinder posts.
    RoundBar,
    /// Square-section bar on square posts.
    SquareBar,
    /// Capsule bar whose posts lean inwards (a bow handle).
    Bow,
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct HandleSpec {
    pub shape: HandleShape,
    pub length_m: f64,
    pub thickness_m: f64,
    /// Distance from the mounting surface to the bar's axis (m).
    pub standoff_m: f64,
    pub rgb: [f64; 3],
}

impl HandleSpec {
    pub fn random(rng: &mut impl Rng, length_m: (f64, f64)) -> Self {
        let shape = match rng.random_range(0..3) {
            0 => HandleShape::RoundBar,
            1 => HandleShape::SquareBar,
            _ => HandleShape::Bow,
        };
        let metallic = rng.random_bool(0.5);
        let rgb = if metallic {
            let g = rng.random_range(0.55..0.85);
            [g, g, g * rng.random_range(0.95..1.05)]
        } else {
            let g = rng.random_range(0.05..0.25);
            [g, g, g]
        };
        HandleSpec {
            shape,
            length_m: rng.random_range(length_m.0..length_m.1),
            thickness_m: rng.random_range(0.010..0.016),
            standoff_m: rng.random_range(0.028..0.042),
            rgb,
        }
    }

    /// Geoms of a handle whose bar is centred at `center` along `along`, standing off the surface along
    /// `out` (unit vectors, axis-aligned in the body frame).
    pub fn geoms(&self, g: &mut Geoms, center: Vector3<f64>, along: Vector3<f64>, out: Vector3<f64>) {
        let half = along * (self.length_m / 2.0);
        let r = self.thickness_m / 2.0;
        let post_at = 0.85;
        let ends = [center - half * post_at, center + half * post_at];
        match self.shape {
            HandleShape::RoundBar => {
                g.cylinder(center - half, center + half, r, self.rgb);
                for e in ends {
                    g.cylinder(e, e - out * self.standoff_m, r * 0.8, self.rgb);
                }
            }
            HandleShape::SquareBar => {
                let side = along.cross(&out).abs();
                let bar = along.abs() * (self.length_m / 2.0) + (out.abs() + side) * r;
                g.cuboid(center, bar, self.rgb);
                for e in ends {
                    let post = out.abs() * (self.standoff_m / 2.0) + (along.abs() + side) * (r * 0.8);
                    g.cuboid(e - out * (self.standoff_m / 2.0), post, self.rgb);
                }
            }
            HandleShape::Bow => {
                g.capsule(center - half * post_at, center + half * post_at, r, self.rgb);
                for (e, s) in ends.into_iter().zip([1.0, -1.0]) {
                    let foot = e - out * self.standoff_m + half * (s * 0.25);
                    g.capsule(e, foot, r * 0.8, self.rgb);
                }
            }
        }
    }
}
