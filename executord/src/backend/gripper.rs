//! The hand as its own command (`POST /v1/gripper`): homing, a move to a width, a grasp with a force, stop.
//! The Franka Hand takes them over libfranka's gripper protocol; the MuJoCo backend's 2F-85 closes only as
//! part of a plan's grasp.

use serde::{Deserialize, Serialize};

/// The Franka Hand's stroke (m), continuous grasp force (N) and finger speed (m/s): limits a command must
/// stay within.
pub const MAX_WIDTH_M: f64 = 0.08;
pub const MAX_FORCE_N: f64 = 70.0;
pub const MAX_SPEED_M_S: f64 = 0.1;

fn default_speed() -> f64 {
    0.05
}

fn default_epsilon() -> f64 {
    0.005
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "action", rename_all = "snake_case", deny_unknown_fields)]
pub enum GripperCommand {
    /// Finds the fingers' range (after changing fingers; estimates `max_width_m`).
    Homing,
    /// Moves the fingers to `width_m` (m) at `speed_m_s`.
    Move {
        width_m: f64,
        #[serde(default = "default_speed")]
        speed_m_s: f64,
    },
    /// Closes on an object of `width_m` with `force_n`; grasped when the fingers stop within
    /// `width_m - epsilon_inner_m` .. `width_m + epsilon_outer_m`.
    Grasp {
        width_m: f64,
        force_n: f64,
        #[serde(default = "default_speed")]
        speed_m_s: f64,
        #[serde(default = "default_epsilon")]
        epsilon_inner_m: f64,
        #[serde(default = "default_epsilon")]
        epsilon_outer_m: f64,
    },
    /// Stops a running move or grasp.
    Stop,
}

impl GripperCommand {
    /// The first value outside the hand's limits, named.
    pub fn check(&self) -> Result<(), String> {
        let within = |what: &str, v: f64, lo: f64, hi: f64, unit: &str| {
            if v.is_finite() && v >= lo && v <= hi {
                Ok(())
            } else {
                Err(format!("{what} {v}: expected {lo}..{hi} {unit}"))
            }
        };
        match *self {
            GripperCommand::Homing | GripperCommand::Stop => Ok(()),
            GripperCommand::Move { width_m, speed_m_s } => {
                within("width_m", width_m, 0.0, MAX_WIDTH_M, "m")?;
                within("speed_m_s", speed_m_s, 1e-4, MAX_SPEED_M_S, "m/s")
            }
            GripperCommand::Grasp { width_m, force_n, speed_m_s, epsilon_inner_m, epsilon_outer_m } => {
                within("width_m", width_m, 0.0, MAX_WIDTH_M, "m")?;
                within("force_n", force_n, 1.0, MAX_FORCE_N, "N")?;
                within("speed_m_s", speed_m_s, 1e-4, MAX_SPEED_M_S, "m/s")?;
                within("epsilon_inner_m", epsilon_inner_m, 0.0, MAX_WIDTH_M, "m")?;
                within("epsilon_outer_m", epsilon_outer_m, 0.0, MAX_WIDTH_M, "m")
            }
        }
    }
}

/// What the hand reports after a command.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct GripperView {
    /// The command's own result (a grasp that closed on nothing, or outside the epsilons: `false`).
    pub succeeded: bool,
    pub width_m: f64,
    pub max_width_m: f64,
    pub is_grasped: bool,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn commands_parse_and_out_of_range_values_are_named() {
        let g: GripperCommand = serde_json::from_str(r#"{"action": "grasp", "width_m": 0.03, "force_n": 20}"#).unwrap();
        assert_eq!(
            g,
            GripperCommand::Grasp {
                width_m: 0.03,
                force_n: 20.0,
                speed_m_s: 0.05,
                epsilon_inner_m: 0.005,
                epsilon_outer_m: 0.005
            }
        );
        assert!(g.check().is_ok());
        let strong = GripperCommand::Grasp {
            width_m: 0.03,
            force_n: 200.0,
            speed_m_s: 0.05,
            epsilon_inner_m: 0.005,
            epsilon_outer_m: 0.005,
        };
        let e = strong.check().unwrap_err();
        assert!(e.contains("force_n 200"), "{e}");
        let e = GripperCommand::Move { width_m: 0.2, speed_m_s: 0.05 }.check().unwrap_err();
        assert!(e.contains("width_m"), "{e}");
        assert!(serde_json::from_str::<GripperCommand>(r#"{"action": "squeeze"}"#).is_err());
    }
}
