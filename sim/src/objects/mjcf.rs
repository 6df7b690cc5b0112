//! Small MJCF text builders; numbers are printed with fixed precision so a seed gives identical text.

use nalgebra::Vector3;
use std::fmt::Write;

pub fn v3(v: Vector3<f64>) -> String {
    format!("{:.5} {:.5} {:.5}", v.x, v.y, v.z)
}

/// Collision class of object geoms: they touch the table and each other, never the robot (whose grasp
/// attaches kinematically, see `demo`).
pub const OBJECT_CONTACT: &str = "contype=\"2\" conaffinity=\"2\"";

/// Accumulates named geoms `<prefix><n>` of one body.
#[derive(Debug, Clone)]
pub struct Geoms {
    prefix: String,
    n: usize,
    pub xml: String,
}

impl Geoms {
    pub fn new(prefix: &str) -> Self {
        Geoms { prefix: prefix.to_string(), n: 0, xml: String::new() }
    }

    fn head(&mut self, kind: &str, rgb: [f64; 3]) -> String {
        let name = format!("{}{}", self.prefix, self.n);
        self.n += 1;
        format!(
            "<geom name=\"{name}\" type=\"{kind}\" rgba=\"{:.4} {:.4} {:.4} 1\" {OBJECT_CONTACT}",
            rgb[0], rgb[1], rgb[2]
        )
    }

    /// Axis-aligned box (local frame of the body), half extents in metres.
    pub fn cuboid(&mut self, pos: Vector3<f64>, half: Vector3<f64>, rgb: [f64; 3]) {
        let h = self.head("box", rgb);
        let _ = writeln!(self.xml, "{h} pos=\"{}\" size=\"{}\"/>", v3(pos), v3(half));
    }

    pub fn cylinder(&mut self, from: Vector3<f64>, to: Vector3<f64>, radius: f64, rgb: [f64; 3]) {
        let h = self.head("cylinder", rgb);
        let _ = writeln!(self.xml, "{h} fromto=\"{} {}\" size=\"{radius:.5}\"/>", v3(from), v3(to));
    }

    pub fn capsule(&mut self, from: Vector3<f64>, to: Vector3<f64>, radius: f64, rgb: [f64; 3]) {
        let h = self.head("capsule", rgb);
        let _ = writeln!(self.xml, "{h} fromto=\"{} {}\" size=\"{radius:.5}\"/>", v3(from), v3(to));
    }

    pub fn ellipsoid(&mut self, pos: Vector3<f64>, radii: Vector3<f64>, rgb: [f64; 3]) {
        let h = self.head("ellipsoid", rgb);
        let _ = writeln!(self.xml, "{h} pos=\"{}\" size=\"{}\"/>", v3(pos), v3(radii));
    }
}

/// `<body>` with a yaw (rad) about z.
pub fn body_open(name: &str, pos: Vector3<f64>, yaw_rad: f64) -> String {
    format!("<body name=\"{name}\" pos=\"{}\" euler=\"0 0 {yaw_rad:.6}\">\n", v3(pos))
}
