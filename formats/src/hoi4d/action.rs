//! `action/color.json`, the action segmentation, in both schemas found in the release:
//! - events: `{"info": {"duration" | "Duration": s}, "events": [{"id", "event", "startTime", "endTime"}]}`
//! - marks:  `{"info": {"Duration": s}, "markResult": {"marks": [{"event", "hdTimeStart", "hdTimeEnd"}]}}`
//!
//! Times are seconds; the video has 300 frames, so fps = frames / duration.

use std::io::Write;
use std::path::Path;

use raap_schemas::write_atomic;
use serde_json::{Value, json};

use crate::EpisodeError;

/// One labelled clip of the video.
#[derive(Debug, Clone, PartialEq)]
pub struct ActionEvent {
    pub event: String,
    pub start_s: f64,
    pub end_s: f64,
}

/// Which of the two layouts a file uses (both occur in the release).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ActionSchema {
    /// `info.duration` + `events[]` with `startTime`/`endTime`.
    #[default]
    Events,
    /// `info.Duration` + `markResult.marks[]` with `hdTimeStart`/`hdTimeEnd`.
    Marks,
}

#[derive(Debug, Clone, PartialEq)]
pub struct ActionAnnotation {
    pub duration_s: f64,
    /// In file order.
    pub events: Vec<ActionEvent>,
    pub schema: ActionSchema,
}

impl ActionAnnotation {
    /// Frames per second for a video of `frames` frames spanning the annotated duration.
    pub fn fps(&self, frames: usize) -> f64 {
        frames as f64 / self.duration_s
    }

    /// The frame showing time `t_s` (`floor(t · fps)`, as the community loaders do), clamped to the video.
    pub fn frame_at(&self, t_s: f64, frames: usize) -> usize {
        // The epsilon keeps 0.5 s · 12 fps from landing on frame 5.999….
        let f = (t_s * self.fps(frames) + 1e-6).floor().max(0.0) as usize;
        f.min(frames.saturating_sub(1))
    }

    /// The last frame of a clip ending at `t_s` (`ceil(t · fps) − 1`), clamped to the video.
    pub fn last_frame_before(&self, t_s: f64, frames: usize) -> usize {
        let f = (t_s * self.fps(frames) - 1e-6).ceil() - 1.0;
        (f.max(0.0) as usize).min(frames.saturating_sub(1))
    }
}

/// Reads and validates `color.json`; errors name the file and the JSON field.
pub fn read_action(path: &Path) -> Result<ActionAnnotation, EpisodeError> {
    let p = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|e| EpisodeError::new(&p, "color.json", e.to_string()))?;
    let v: Value =
        serde_json::from_str(&text).map_err(|e| EpisodeError::new(&p, "color.json", format!("not JSON: {e}")))?;
    parse_action(&v).map_err(|(field, reason)| EpisodeError::new(&p, field, reason))
}

fn parse_action(v: &Value) -> Result<ActionAnnotation, (String, String)> {
    let info = v.get("info").ok_or(("info".to_string(), "missing".to_string()))?;
    let (key, dur) = ["duration", "Duration"]
        .iter()
        .find_map(|k| info.get(*k).map(|d| (*k, d)))
        .ok_or(("info.duration".to_string(), "missing (neither `duration` nor `Duration`)".to_string()))?;
    let duration_s = number(dur, &format!("info.{key}"))?;
    if !(duration_s.is_finite() && duration_s > 0.0) {
        return Err((format!("info.{key}"), format!("must be a positive number of seconds, got {duration_s}")));
    }
    let (schema, list, field, start_key, end_key) = if let Some(events) = v.get("events") {
        (ActionSchema::Events, events, "events", "startTime", "endTime")
    } else if let Some(marks) = v.get("markResult") {
        let marks = marks.get("marks").ok_or(("markResult.marks".to_string(), "missing".to_string()))?;
        (ActionSchema::Marks, marks, "markResult.marks", "hdTimeStart", "hdTimeEnd")
    } else {
        return Err(("events".to_string(), "missing (neither `events` nor `markResult.marks`)".to_string()));
    };
    let list = list.as_array().ok_or((field.to_string(), "not a list".to_string()))?;
    let mut events = Vec::with_capacity(list.len());
    for (i, e) in list.iter().enumerate() {
        let at = |k: &str| format!("{field}[{i}].{k}");
        let name =
            e.get("event").and_then(Value::as_str).ok_or((at("event"), "missing or not a string".to_string()))?;
        let start_s = number(e.get(start_key).ok_or((at(start_key), "missing".to_string()))?, &at(start_key))?;
        let end_s = number(e.get(end_key).ok_or((at(end_key), "missing".to_string()))?, &at(end_key))?;
        if !(start_s.is_finite() && end_s.is_finite() && start_s <= end_s) {
            return Err((at(start_key), format!("bad interval [{start_s}, {end_s}] s")));
        }
        events.push(ActionEvent { event: name.to_string(), start_s, end_s });
    }
    Ok(ActionAnnotation { duration_s, events, schema })
}

/// A JSON number, or a string holding one (some annotation tools write numbers as strings).
fn number(v: &Value, field: &str) -> Result<f64, (String, String)> {
    v.as_f64()
        .or_else(|| v.as_str().and_then(|s| s.trim().parse().ok()))
        .ok_or((field.to_string(), format!("not a number: {v}")))
}

/// Writes `color.json` in the annotation's schema, atomically.
pub fn write_action(path: &Path, a: &ActionAnnotation) -> std::io::Result<()> {
    let v = match a.schema {
        ActionSchema::Events => json!({
            "info": { "duration": a.duration_s },
            "events": a.events.iter().enumerate().map(|(i, e)| json!({
                "id": i, "event": e.event, "startTime": e.start_s, "endTime": e.end_s,
            })).collect::<Vec<_>>(),
        }),
        ActionSchema::Marks => json!({
            "info": { "Duration": a.duration_s },
            "markResult": { "marks": a.events.iter().map(|e| json!({
                "event": e.event, "hdTimeStart": e.start_s, "hdTimeEnd": e.end_s,
            })).collect::<Vec<_>>() },
        }),
    };
    let bytes = serde_json::to_vec_pretty(&v).map_err(std::io::Error::other)?;
    write_atomic(path, |f| f.write_all(&bytes))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(s: &str) -> Result<ActionAnnotation, (String, String)> {
        parse_action(&serde_json::from_str(s).unwrap())
    }

    #[test]
    fn both_schemas_and_both_duration_spellings() {
        let a = parse(
            r#"{"info":{"Duration":20.0},"events":[{"id":0,"event":"reachout","startTime":0,"endTime":2.5},
            {"id":"1","event":"grasp","startTime":"2.5","endTime":4}]}"#,
        )
        .unwrap();
        assert_eq!(a.schema, ActionSchema::Events);
        assert_eq!(a.events[1], ActionEvent { event: "grasp".into(), start_s: 2.5, end_s: 4.0 });
        assert_eq!(a.fps(300), 15.0);
        assert_eq!(a.frame_at(2.5, 300), 37);
        assert_eq!(a.frame_at(0.2, 300), 3);
        assert_eq!(a.last_frame_before(4.0, 300), 59);
        assert_eq!(a.last_frame_before(4.01, 300), 60);
        assert_eq!(a.frame_at(99.0, 300), 299);
        let b = parse(
            r#"{"info":{"Duration":10},"markResult":{"marks":[{"event":"Open","hdTimeStart":1.0,"hdTimeEnd":3.0}]}}"#,
        )
        .unwrap();
        assert_eq!(b.schema, ActionSchema::Marks);
        assert_eq!(b.events, vec![ActionEvent { event: "Open".into(), start_s: 1.0, end_s: 3.0 }]);
    }

    #[test]
    fn missing_keys_are_named() {
        let cases = [
            (r#"{"events":[]}"#, "info"),
            (r#"{"info":{},"events":[]}"#, "info.duration"),
            (r#"{"info":{"duration":0},"events":[]}"#, "info.duration"),
            (r#"{"info":{"duration":20}}"#, "events"),
            (r#"{"info":{"Duration":20},"markResult":{}}"#, "markResult.marks"),
            (r#"{"info":{"duration":20},"events":[{"event":"grasp","startTime":1}]}"#, "events[0].endTime"),
            (
                r#"{"info":{"Duration":20},"markResult":{"marks":[{"hdTimeStart":1,"hdTimeEnd":2}]}}"#,
                "markResult.marks[0].event",
            ),
            (r#"{"info":{"duration":20},"events":[{"event":"x","startTime":3,"endTime":1}]}"#, "events[0].startTime"),
        ];
        for (json, field) in cases {
            let (f, reason) = parse(json).unwrap_err();
            assert_eq!(f, field, "{json}: {reason}");
        }
    }

    #[test]
    fn writes_both_schemas_readably() {
        let dir = tempfile::tempdir().unwrap();
        for schema in [ActionSchema::Events, ActionSchema::Marks] {
            let a = ActionAnnotation {
                duration_s: 2.0,
                events: vec![ActionEvent { event: "pickup".into(), start_s: 0.4, end_s: 1.6 }],
                schema,
            };
            let path = dir.path().join("color.json");
            write_action(&path, &a).unwrap();
            assert_eq!(read_action(&path).unwrap(), a);
        }
        let err = read_action(&dir.path().join("nope.json")).unwrap_err();
        assert!(err.path.ends_with("nope.json"), "{err}");
    }
}
