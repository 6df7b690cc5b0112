//! Small MJCF text builders; numbers are printed with fixed precision so a seed gives identical text.

use nalgebra::Vector3;
use std::fmt::Write;

pub fn v3(v: Vector3<f64>) -> String {
    format!("{:.5} {:.5} {:.5}", v.x, v.y, v.z)
}

/// Collision class of object geoms in a scripted demonstration: they touch the table and each other, never
/// the robot (whose grasp attaches kinematically, see `demo`).
pub const OBJECT_CONTACT: &str = "contype=\"2\" conaffinity=\"2\"";
/// The same geoms with robot contacts on (the executor's physical grasping): conaffinity bit 1 also meets the
/// robot's geoms (contype 1). `SceneSpec::mjcf` swaps one for the other.
pub const OBJECT_CONTACT_WITH_ROBOT: &str = "contype=\"2\" conaffinity=\"3\"";

/// Contact parameters of every object geom (see docs/sim.md, "Contacts"). Objects carry `priority="2"`, above the
/// 2F-85 pads (1) and below the table (3), so a pad–object contact uses these and an object–table one the
/// table's:
/// - `condim="4"`: sliding plus torsional friction, so a pinch resists a part twisting about the closing axis
///   as a real pad's contact patch does; rolling friction (6) adds cost and nothing a pinch needs.
/// - `friction="0.9 0.004 0.0001"`: silicone pad on ceramic, glass, lacquered wood or plastic μ ≈ 0.8–1.0;
///   torsion 4 mm ≈ μ × the radius of a pad's patch on a bar; rolling unused at condim 4.
/// - `solref="0.005 1"`: 5 ms time constant = 2.5 steps of 2 ms (MuJoCo's stability floor is 2 steps),
///   critically damped, stiff enough that a squeezed handle sinks < 1 mm into the pads.
/// - `solimp="0.95 0.99 0.001"`: the pads' own impedance (Menagerie), reaching full stiffness within 1 mm.
pub const OBJECT_CONTACT_PARAMS: &str =
    "priority=\"2\" condim=\"4\" friction=\"0.9 0.004 0.0001\" solref=\"0.005 1\" solimp=\"0.95 0.99 0.001\"";

/// How a geom's mass is derived: a solid's volume times a density (kg/m³), or a closed shell's surface
/// area times an areal density (kg/m², MuJoCo's `shellinertia`: mass and inertia of the boundary only, for
/// hollow bodies drawn as solid primitives).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Mass {
    Solid { density_kg_m3: f64 },
    Shell { areal_density_kg_m2: f64 },
}

impl Mass {
    /// A shell of a material `density_kg_m3` with wall `thickness_m`.
    pub fn shell(density_kg_m3: f64, thickness_m: f64) -> Self {
        Mass::Shell { areal_density_kg_m2: density_kg_m3 * thickness_m }
    }

    fn attrs(self) -> String {
        match self {
            Mass::Solid { density_kg_m3 } => format!("density=\"{density_kg_m3:.1}\""),
            Mass::Shell { areal_density_kg_m2 } => {
                format!("shellinertia=\"true\" density=\"{areal_density_kg_m2:.4}\"")
            }
        }
    }
}

/// Densities of the materials the objects are made of (kg/m³).
pub mod density {
    /// Stoneware / porcelain.
    pub const CERAMIC: f64 = 2300.0;
    pub const GLASS: f64 = 2500.0;
    pub const STEEL: f64 = 7900.0;
    /// Polypropylene / ABS handles and caps.
    pub const PLASTIC: f64 = 1100.0;
    /// Particleboard / MDF furniture panels.
    pub const BOARD: f64 = 700.0;
}

/// Accumulates named geoms `<prefix><n>` of one body.
#[derive(Debug, Clone)]
pub struct Geoms {
    prefix: String,
    n: usize,
    /// The mass rule of the geoms added next.
    pub mass: Mass,
    pub xml: String,
}

impl Geoms {
    /// Geoms of solid board (furniture) until `mass` is set otherwise.
    pub fn new(prefix: &str) -> Self {
        Self::with_mass(prefix, Mass::Solid { density_kg_m3: density::BOARD })
    }

    pub fn with_mass(prefix: &str, mass: Mass) -> Self {
        Geoms { prefix: prefix.to_string(), n: 0, mass, xml: String::new() }
    }

    fn head(&mut self, kind: &str, rgb: [f64; 3]) -> String {
        let name = format!("{}{}", self.prefix, self.n);
        self.n += 1;
        format!(
            "<geom name=\"{name}\" type=\"{kind}\" rgba=\"{:.4} {:.4} {:.4} 1\" {OBJECT_CONTACT} {OBJECT_CONTACT_PARAMS} {}",
            rgb[0],
            rgb[1],
            rgb[2],
            self.mass.attrs()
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

    /// A box turned by `yaw_rad` about the body's z axis.
    pub fn cuboid_yawed(&mut self, pos: Vector3<f64>, half: Vector3<f64>, yaw_rad: f64, rgb: [f64; 3]) {
        let h = self.head("box", rgb);
        let _ = writeln!(self.xml, "{h} pos=\"{}\" size=\"{}\" euler=\"0 0 {yaw_rad:.6}\"/>", v3(pos), v3(half));
    }

    pub fn ellipsoid(&mut self, pos: Vector3<f64>, radii: Vector3<f64>, rgb: [f64; 3]) {
        let h = self.head("ellipsoid", rgb);
        let _ = writeln!(self.xml, "{h} pos=\"{}\" size=\"{}\"/>", v3(pos), v3(radii));
    }
}

/// A free-floating graspable: its body (joint `obj_free`) at `placement` holding `geoms`.
pub fn free_body(name: &str, placement: &super::Placement, geoms: &str) -> String {
    format!(
        "{}<freejoint name=\"obj_free\"/>\n{geoms}</body>\n",
        body_open(name, Vector3::from(placement.pos_m), placement.yaw_rad)
    )
}

/// `<body>` with a yaw (rad) about z.
pub fn body_open(name: &str, pos: Vector3<f64>, yaw_rad: f64) -> String {
    format!("<body name=\"{name}\" pos=\"{}\" euler=\"0 0 {yaw_rad:.6}\">\n", v3(pos))
}
