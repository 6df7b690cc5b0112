//! Invariants every stored entry must satisfy; checked before writing and after reading.

use crate::{MemoryEntry, PNG_SIGNATURE, SchemaError, entry_id, task_key};

/// How far `|direction|` may stray from 1.
pub const DIRECTION_NORM_TOLERANCE: f32 = 1e-3;

impl MemoryEntry {
    /// Checks the entry against schema v1's invariants; the error names the offending field.
    pub fn validate(&self, expected_dim: usize) -> Result<(), SchemaError> {
        let bad = |field: &'static str, reason: String| SchemaError::Invalid {
            entry_id: self.entry_id.clone(),
            field,
            reason,
        };

        let want_id = entry_id(self.source, &self.episode_id, self.frame_index);
        if self.entry_id != want_id {
            return Err(bad("entry_id", format!("expected {want_id} from source/episode/frame")));
        }
        let want_key = task_key(&self.task);
        if self.task_key != want_key {
            return Err(bad("task_key", format!("{:?}, expected {want_key:?}", self.task_key)));
        }
        if !self.crop_png.starts_with(&PNG_SIGNATURE) {
            return Err(bad("crop_png", "does not start with the PNG signature".into()));
        }

        let b = self.crop_box;
        if b.is_empty() {
            return Err(bad("crop_box", format!("empty box {:?}", b.to_array())));
        }
        finite(&self.contact_frame_px).map_err(|r| bad("contact_frame_px", r))?;
        if !b.contains(self.contact_frame_px) {
            return Err(bad(
                "contact_frame_px",
                format!("{:?} outside crop box {:?}", self.contact_frame_px, b.to_array()),
            ));
        }
        finite(&self.contact_crop_px).map_err(|r| bad("contact_crop_px", r))?;
        let [cx, cy] = self.contact_crop_px;
        if !(cx >= 0.0 && cx < b.width() as f32 && cy >= 0.0 && cy < b.height() as f32) {
            return Err(bad(
                "contact_crop_px",
                format!("{:?} outside crop of {}x{}", self.contact_crop_px, b.width(), b.height()),
            ));
        }

        finite(&self.direction).map_err(|r| bad("direction", r))?;
        let norm = self.direction[0].hypot(self.direction[1]);
        if (norm - 1.0).abs() > DIRECTION_NORM_TOLERANCE {
            return Err(bad(
                "direction",
                format!("norm {norm:.2}, expected a unit vector (|norm-1| <= {DIRECTION_NORM_TOLERANCE:.0e})"),
            ));
        }

        if self.trajectory_px.is_empty() {
            return Err(bad("trajectory_px", "empty".into()));
        }
        finite(self.trajectory_px.as_flattened()).map_err(|r| bad("trajectory_px", r))?;

        if self.embedding.len() != expected_dim {
            return Err(bad("embedding", format!("length {}, expected {expected_dim}", self.embedding.len())));
        }
        finite(&self.embedding).map_err(|r| bad("embedding", r))?;

        if let Some(k) = &self.intrinsics
            && !k.is_finite()
        {
            return Err(bad("intrinsics", format!("non-finite value in {k:?}")));
        }
        if let Some(pose) = &self.world_from_camera {
            finite(pose).map_err(|r| bad("world_from_camera", r))?;
        }
        Ok(())
    }
}

/// `Err(reason)` naming the first non-finite value's index.
fn finite<T: Copy + Into<f64>>(values: &[T]) -> Result<(), String> {
    match values.iter().position(|v| !(*v).into().is_finite()) {
        None => Ok(()),
        Some(i) => Err(format!("non-finite value {} at index {i}", values[i].into())),
    }
}

#[cfg(test)]
mod tests {
    use crate::fixtures::sample_entry;
    use crate::{SchemaError, Source, entry_id};

    const DIM: usize = 4;

    /// Asserts validation fails on `field`, and returns the message.
    fn fails_on(e: &crate::MemoryEntry, field: &str) -> String {
        match e.validate(DIM) {
            Err(err @ SchemaError::Invalid { field: f, .. }) if f == field => err.to_string(),
            other => panic!("expected Invalid on {field}, got {other:?}"),
        }
    }

    #[test]
    fn sample_is_valid() {
        sample_entry(0, DIM).validate(DIM).unwrap();
    }

    #[test]
    fn nan_contact() {
        let mut e = sample_entry(0, DIM);
        e.contact_frame_px[1] = f32::NAN;
        fails_on(&e, "contact_frame_px");
        let mut e = sample_entry(0, DIM);
        e.contact_crop_px[0] = f32::NAN;
        fails_on(&e, "contact_crop_px");
    }

    #[test]
    fn non_unit_direction() {
        let mut e = sample_entry(0, DIM);
        e.direction = [0.83, 0.0];
        let msg = fails_on(&e, "direction");
        assert_eq!(
            msg,
            format!("entry {}: field \"direction\": norm 0.83, expected a unit vector (|norm-1| <= 1e-3)", e.entry_id)
        );
        // Within tolerance is fine.
        e.direction = [1.0005, 0.0];
        e.validate(DIM).unwrap();
    }

    #[test]
    fn contact_outside_crop() {
        let mut e = sample_entry(0, DIM);
        e.contact_crop_px = [e.crop_box.width() as f32, 1.0];
        fails_on(&e, "contact_crop_px");
        let mut e = sample_entry(0, DIM);
        e.contact_crop_px = [1.0, -0.5];
        fails_on(&e, "contact_crop_px");
        let mut e = sample_entry(0, DIM);
        e.contact_frame_px = [e.crop_box.x1 as f32, e.crop_box.y0 as f32];
        fails_on(&e, "contact_frame_px");
    }

    #[test]
    fn wrong_embedding_length() {
        let e = sample_entry(0, DIM + 1);
        let msg = fails_on(&e, "embedding");
        assert!(msg.contains("length 5, expected 4"), "{msg}");
    }

    #[test]
    fn non_finite_embedding_trajectory_pose_intrinsics() {
        let mut e = sample_entry(0, DIM);
        e.embedding[2] = f32::INFINITY;
        fails_on(&e, "embedding");
        let mut e = sample_entry(0, DIM);
        e.trajectory_px[1][0] = f32::NAN;
        fails_on(&e, "trajectory_px");
        let mut e = sample_entry(0, DIM);
        e.world_from_camera.as_mut().unwrap()[5] = f64::NAN;
        fails_on(&e, "world_from_camera");
        let mut e = sample_entry(0, DIM);
        e.intrinsics.as_mut().unwrap().fx = f64::NAN;
        fails_on(&e, "intrinsics");
    }

    #[test]
    fn wrong_entry_id() {
        let mut e = sample_entry(0, DIM);
        e.entry_id = entry_id(Source::Sim, &e.episode_id, e.frame_index + 1);
        fails_on(&e, "entry_id");
        // Changing the source without recomputing the id is also caught.
        let mut e = sample_entry(0, DIM);
        e.source = Source::Hoi4d;
        fails_on(&e, "entry_id");
    }

    #[test]
    fn stale_task_key() {
        let mut e = sample_entry(0, DIM);
        e.task = "Close the drawer".into();
        fails_on(&e, "task_key");
    }

    #[test]
    fn empty_trajectory_bad_png_empty_box() {
        let mut e = sample_entry(0, DIM);
        e.trajectory_px.clear();
        fails_on(&e, "trajectory_px");
        let mut e = sample_entry(0, DIM);
        e.crop_png = b"GIF89a".to_vec();
        fails_on(&e, "crop_png");
        let mut e = sample_entry(0, DIM);
        e.crop_box.x1 = e.crop_box.x0;
        fails_on(&e, "crop_box");
    }
}
