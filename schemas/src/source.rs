//! Where a memory entry came from.

use std::fmt;
use std::str::FromStr;

use serde::{Deserialize, Serialize};

use crate::SchemaError;

/// The dataset (or simulator) an entry was ingested from. String forms are part of schema v1.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Source {
    DroidRlds,
    DroidRaw,
    Hoi4d,
    RamPkl,
    Sim,
    /// DROID's LeRobot (v3) port: Parquet tables and shared MP4 chunks.
    DroidLerobot,
}

impl Source {
    pub const ALL: [Source; 6] =
        [Source::DroidRlds, Source::DroidRaw, Source::Hoi4d, Source::RamPkl, Source::Sim, Source::DroidLerobot];

    pub fn as_str(self) -> &'static str {
        match self {
            Source::DroidRlds => "droid_rlds",
            Source::DroidRaw => "droid_raw",
            Source::Hoi4d => "hoi4d",
            Source::RamPkl => "ram_pkl",
            Source::Sim => "sim",
            Source::DroidLerobot => "droid_lerobot",
        }
    }
}

impl fmt::Display for Source {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

impl FromStr for Source {
    type Err = SchemaError;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Source::ALL.into_iter().find(|src| src.as_str() == s).ok_or_else(|| SchemaError::UnknownSource {
            value: s.to_string(),
            allowed: Source::ALL.map(Source::as_str).join(", "),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn string_forms_round_trip() {
        for src in Source::ALL {
            assert_eq!(src.to_string().parse::<Source>().unwrap(), src);
            // serde must agree with Display, since both end up in files.
            let json = serde_json::to_string(&src).unwrap();
            assert_eq!(json, format!("\"{src}\""));
        }
        assert_eq!("hoi4d".parse::<Source>().unwrap(), Source::Hoi4d);
    }

    #[test]
    fn unknown_source_names_value_and_allowed() {
        let err = "droid".parse::<Source>().unwrap_err();
        let msg = err.to_string();
        assert!(msg.contains("\"droid\""), "{msg}");
        assert!(msg.contains("droid_rlds, droid_raw, hoi4d, ram_pkl, sim, droid_lerobot"), "{msg}");
    }
}
