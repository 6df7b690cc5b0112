//! The safety envelope: an end-effector workspace box, joint limits minus a margin, joint- and Cartesian-speed
//! caps, a force threshold and a deviation guard (commanded vs measured). One definition of every limit serves
//! both the dry-run (every planned sample) and the control cycle (every measured sample); a violation names the
//! limit, by how much it was exceeded, and where.

use serde::{Deserialize, Serialize};
use std::path::Path;

/// UR5e defaults for raap's MuJoCo scene (`envelopes/ur5e.toml`).
pub const UR5E_TOML: &str = include_str!("../envelopes/ur5e.toml");
/// FR3 defaults (`envelopes/fr3.toml`).
pub const FR3_TOML: &str = include_str!("../envelopes/fr3.toml");

#[derive(Debug, thiserror::Error)]
pub enum EnvelopeError {
    #[error("{path}: {what}")]
    File { path: String, what: String },
    #[error("envelope: {0}")]
    Invalid(String),
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Workspace {
    pub min_m: [f64; 3],
    pub max_m: [f64; 3],
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Joints {
    pub names: Vec<String>,
    pub lower_rad: Vec<f64>,
    pub upper_rad: Vec<f64>,
    pub margin_rad: f64,
    pub max_speed_rad_s: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Cartesian {
    pub max_speed_m_s: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Force {
    pub max_n: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Deviation {
    pub max_rad: f64,
}

/// The envelope as its TOML file has it (see `envelopes/*.toml` and docs/daemon.md).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Envelope {
    pub robot: String,
    pub workspace: Workspace,
    pub joints: Joints,
    pub cartesian: Cartesian,
    pub force: Force,
    pub deviation: Deviation,
}

/// One sample to check: planned (dry-run) or measured (control cycle). Absent quantities are not checked.
#[derive(Debug, Clone, Copy, Default)]
pub struct Sample<'a> {
    pub q_rad: &'a [f64],
    pub qd_rad_s: Option<&'a [f64]>,
    pub ee_m: [f64; 3],
    pub ee_speed_m_s: Option<f64>,
    pub force_n: Option<f64>,
    /// The position command of the cycle (deviation guard).
    pub q_cmd_rad: Option<&'a [f64]>,
}

/// A limit exceeded: which, the value, the limit, by how much (value − limit, in the limit's unit), where.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Violation {
    /// `workspace.min_m[z]`, `joints.upper_rad[elbow_joint]`, `joints.max_speed_rad_s[wrist_1_joint]`,
    /// `cartesian.max_speed_m_s`, `force.max_n`, `deviation.max_rad[shoulder_lift_joint]`.
    pub limit: String,
    pub value: f64,
    pub bound: f64,
    pub excess: f64,
    pub unit: String,
    /// Where: `reach waypoint 7`, `motion t=2.340 s`, ...
    pub at: String,
    /// The end effector there (world, m).
    pub ee_m: [f64; 3],
}

impl Envelope {
    pub fn from_toml(text: &str) -> Result<Self, EnvelopeError> {
        let e: Envelope = toml::from_str(text).map_err(|e| EnvelopeError::Invalid(e.to_string()))?;
        e.validate()?;
        Ok(e)
    }

    pub fn load(path: &Path) -> Result<Self, EnvelopeError> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| EnvelopeError::File { path: path.display().to_string(), what: e.to_string() })?;
        Self::from_toml(&text)
            .map_err(|e| EnvelopeError::File { path: path.display().to_string(), what: e.to_string() })
    }

    /// The shipped default of a robot (`ur5e`, `fr3`).
    pub fn default_for(robot: &str) -> Result<Self, EnvelopeError> {
        match robot {
            "ur5e" => Self::from_toml(UR5E_TOML),
            "fr3" => Self::from_toml(FR3_TOML),
            other => Err(EnvelopeError::Invalid(format!("no default envelope for robot {other:?} (ur5e, fr3)"))),
        }
    }

    fn validate(&self) -> Result<(), EnvelopeError> {
        let j = &self.joints;
        let n = j.names.len();
        if n == 0 || j.lower_rad.len() != n || j.upper_rad.len() != n {
            return Err(EnvelopeError::Invalid(format!(
                "joints: {} names, {} lower_rad, {} upper_rad (must be equal and > 0)",
                n,
                j.lower_rad.len(),
                j.upper_rad.len()
            )));
        }
        for i in 0..n {
            if j.lower_rad[i] + j.margin_rad >= j.upper_rad[i] - j.margin_rad {
                return Err(EnvelopeError::Invalid(format!(
                    "joints: {} has no range left inside the margin",
                    j.names[i]
                )));
            }
        }
        for a in 0..3 {
            if self.workspace.min_m[a] >= self.workspace.max_m[a] {
                return Err(EnvelopeError::Invalid(format!("workspace: min_m[{a}] >= max_m[{a}]")));
            }
        }
        let positive = [
            ("joints.max_speed_rad_s", j.max_speed_rad_s),
            ("cartesian.max_speed_m_s", self.cartesian.max_speed_m_s),
            ("force.max_n", self.force.max_n),
            ("deviation.max_rad", self.deviation.max_rad),
        ];
        if let Some((name, v)) = positive.iter().find(|(_, v)| v.is_nan() || *v <= 0.0) {
            return Err(EnvelopeError::Invalid(format!("{name} = {v}: must be > 0")));
        }
        if j.margin_rad.is_nan() || j.margin_rad < 0.0 {
            return Err(EnvelopeError::Invalid("joints.margin_rad must be >= 0".into()));
        }
        Ok(())
    }

    /// Every limit `s` exceeds, pushed onto `out` (no allocation when none is: the control cycle's case).
    pub fn check_into(&self, s: &Sample, at: &dyn Fn() -> String, out: &mut Vec<Violation>) {
        let mut push = |limit: String, value: f64, bound: f64, excess: f64, unit: &str| {
            out.push(Violation { limit, value, bound, excess, unit: unit.into(), at: at(), ee_m: s.ee_m });
        };
        const AXES: [&str; 3] = ["x", "y", "z"];
        let w = &self.workspace;
        for (a, axis) in AXES.iter().enumerate() {
            let p = s.ee_m[a];
            if p < w.min_m[a] {
                push(format!("workspace.min_m[{axis}]"), p, w.min_m[a], w.min_m[a] - p, "m");
            } else if p > w.max_m[a] {
                push(format!("workspace.max_m[{axis}]"), p, w.max_m[a], p - w.max_m[a], "m");
            }
        }
        let j = &self.joints;
        for (i, &q) in s.q_rad.iter().enumerate().take(j.names.len()) {
            let (lo, hi) = (j.lower_rad[i] + j.margin_rad, j.upper_rad[i] - j.margin_rad);
            if q < lo {
                push(format!("joints.lower_rad[{}]", j.names[i]), q, lo, lo - q, "rad");
            } else if q > hi {
                push(format!("joints.upper_rad[{}]", j.names[i]), q, hi, q - hi, "rad");
            }
        }
        if let Some(qd) = s.qd_rad_s {
            for (i, &v) in qd.iter().enumerate().take(j.names.len()) {
                if v.abs() > j.max_speed_rad_s {
                    let name = format!("joints.max_speed_rad_s[{}]", j.names[i]);
                    push(name, v.abs(), j.max_speed_rad_s, v.abs() - j.max_speed_rad_s, "rad/s");
                }
            }
        }
        if let Some(v) = s.ee_speed_m_s
            && v > self.cartesian.max_speed_m_s
        {
            let cap = self.cartesian.max_speed_m_s;
            push("cartesian.max_speed_m_s".into(), v, cap, v - cap, "m/s");
        }
        if let Some(f) = s.force_n
            && f > self.force.max_n
        {
            push("force.max_n".into(), f, self.force.max_n, f - self.force.max_n, "N");
        }
        if let Some(cmd) = s.q_cmd_rad {
            for (i, (c, q)) in cmd.iter().zip(s.q_rad).enumerate().take(j.names.len()) {
                let d = (c - q).abs();
                if d > self.deviation.max_rad {
                    let name = format!("deviation.max_rad[{}]", j.names[i]);
                    push(name, d, self.deviation.max_rad, d - self.deviation.max_rad, "rad");
                }
            }
        }
    }

    /// The control cycle's check: the first violation, if any (the motion stops on it).
    pub fn check_cycle(&self, s: &Sample, t_s: f64, phase: &str) -> Option<Violation> {
        let mut out = Vec::new();
        self.check_into(s, &|| format!("{phase} t={t_s:.3} s"), &mut out);
        out.into_iter().next()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ur5e() -> Envelope {
        Envelope::default_for("ur5e").unwrap()
    }

    fn all(e: &Envelope, s: &Sample) -> Vec<Violation> {
        let mut out = Vec::new();
        e.check_into(s, &|| "here".into(), &mut out);
        out
    }

    const Q: [f64; 6] = [0.0, -1.0, 1.0, -1.0, -1.5, 0.0];

    #[test]
    fn shipped_defaults_parse() {
        assert_eq!(ur5e().joints.names.len(), 6);
        assert_eq!(Envelope::default_for("fr3").unwrap().joints.names.len(), 7);
        assert!(Envelope::default_for("kuka").is_err());
    }

    #[test]
    fn inside_passes_and_each_limit_is_named_with_its_excess() {
        let e = ur5e();
        let ok = Sample { q_rad: &Q, ee_m: [0.5, 0.0, 0.3], ..Default::default() };
        assert!(all(&e, &ok).is_empty());
        let high = Sample { ee_m: [0.5, 0.0, 1.3], ..ok };
        let v = all(&e, &high);
        assert_eq!(v.len(), 1);
        assert_eq!(v[0].limit, "workspace.max_m[z]");
        assert!((v[0].excess - 0.2).abs() < 1e-9 && v[0].at == "here");
        let mut q = Q;
        q[2] = 3.12; // elbow: limit 3.1416 − margin 0.05
        let v = all(&e, &Sample { q_rad: &q, ..ok });
        assert_eq!(v[0].limit, "joints.upper_rad[elbow_joint]");
        assert!((v[0].excess - (3.12 - 3.0916)).abs() < 1e-9, "{v:?}");
        let qd = [0.0, 0.0, 0.0, 1.6, 0.0, 0.0];
        let v = all(&e, &Sample { qd_rad_s: Some(&qd), ..ok });
        assert_eq!(v[0].limit, "joints.max_speed_rad_s[wrist_1_joint]");
        let v = all(&e, &Sample { ee_speed_m_s: Some(0.7), force_n: Some(200.0), ..ok });
        let names: Vec<_> = v.iter().map(|v| v.limit.as_str()).collect();
        assert_eq!(names, ["cartesian.max_speed_m_s", "force.max_n"]);
        let cmd = [0.0, -0.5, 1.0, -1.0, -1.5, 0.0];
        let v = all(&e, &Sample { q_cmd_rad: Some(&cmd), ..ok });
        assert_eq!(v[0].limit, "deviation.max_rad[shoulder_lift_joint]");
        assert!(
            e.check_cycle(&Sample { q_cmd_rad: Some(&cmd), ..ok }, 1.5, "motion").unwrap().at == "motion t=1.500 s"
        );
    }

    #[test]
    fn inconsistent_files_are_refused() {
        let bad = UR5E_TOML.replace("margin_rad = 0.05", "margin_rad = 4.0");
        assert!(Envelope::from_toml(&bad).unwrap_err().to_string().contains("no range left"));
        let bad = UR5E_TOML.replace("max_n = 150.0", "max_n = 0.0");
        assert!(Envelope::from_toml(&bad).unwrap_err().to_string().contains("force.max_n"));
        let bad = UR5E_TOML.replace("[force]", "[force]\nmax_nm = 3.0");
        assert!(Envelope::from_toml(&bad).is_err());
    }
}
