//! Targets whose reader takes one self-contained file: TFRecord framing, `tf.train.Example` → RLDS episode →
//! candidate, the restricted unpickler → RAM entries, `.npy`, the models config, the daemon's request bodies
//! and envelope files.

use std::io::Cursor;
use std::path::Path;

use raap_formats::droid::rlds::{candidate_from_episode, decode_episode};
use raap_formats::droid::{DroidOptions, ExteriorCamera};
use raap_formats::example::Example;
use raap_formats::tfrecord::TfRecordReader;

use super::{FnHarness, Harness, Target, text};

pub fn targets() -> Vec<Target> {
    vec![
        Target { name: "tfrecord", reads: "TFRecord framing (lengths, CRC32C)", make: tfrecord },
        Target {
            name: "rlds_example", reads: "tf.train.Example → DROID RLDS episode → candidate", make: rlds_example
        },
        Target { name: "pickle", reads: "restricted unpickler → RAM memory entries", make: pickle },
        Target { name: "npy", reads: ".npy (intrinsics, HOI4D arrays)", make: npy },
        Target { name: "models_config", reads: "models config (TOML)", make: models_config },
        Target {
            name: "daemon_body",
            reads: "daemon request bodies (plans incl. base64 PNGs, gripper)",
            make: daemon_body,
        },
        Target { name: "envelope", reads: "safety envelope (TOML)", make: envelope },
    ]
}

fn tfrecord() -> anyhow::Result<Box<dyn Harness>> {
    Ok(Box::new(FnHarness(|input: &[u8]| {
        for r in TfRecordReader::new(Cursor::new(input), Path::new("fuzz.tfrecord")) {
            r.map_err(text)?;
        }
        Ok(())
    })))
}

fn rlds_example() -> anyhow::Result<Box<dyn Harness>> {
    Ok(Box::new(FnHarness(|input: &[u8]| {
        let ex = Example::decode_bytes(input).map_err(text)?;
        let ep = decode_episode(&ex, ExteriorCamera::One).map_err(text)?;
        candidate_from_episode(&ep, &DroidOptions::default(), "fuzz/episode").map_err(text)?;
        Ok(())
    })))
}

fn pickle() -> anyhow::Result<Box<dyn Harness>> {
    Ok(Box::new(FnHarness(|input: &[u8]| {
        let v = raap_formats::pickle::unpickle(input).map_err(text)?;
        let (_, entries) = raap_formats::ram_pkl::entries_from_value(&v, "fuzz.pkl").map_err(text)?;
        for e in entries {
            e.map_err(text)?;
        }
        Ok(())
    })))
}

/// Writes each input to one file in a temp folder and runs `read` on its path.
fn with_file(
    name: &'static str,
    read: impl Fn(&Path) -> Result<(), String> + 'static,
) -> anyhow::Result<Box<dyn Harness>> {
    let dir = tempfile::tempdir()?;
    let path = dir.path().join(name);
    Ok(Box::new(FnHarness(move |input: &[u8]| {
        let _keep = &dir;
        std::fs::write(&path, input).map_err(text)?;
        read(&path)
    })))
}

fn npy() -> anyhow::Result<Box<dyn Harness>> {
    with_file("intrin.npy", |p| {
        let a = raap_formats::npy::read_npy_f64(p).map_err(text)?;
        // intrin.npy's own reader, for the arrays shaped like it.
        if a.shape == [3, 3] {
            raap_formats::npy::read_matrix3(p).map_err(text)?;
        }
        Ok(())
    })
}

fn models_config() -> anyhow::Result<Box<dyn Harness>> {
    with_file("models.toml", |p| raap_models::ModelsConfig::from_file(p).map(|_| ()).map_err(text))
}

fn daemon_body() -> anyhow::Result<Box<dyn Harness>> {
    use raap_executord::plan::PlanRequest;
    Ok(Box::new(FnHarness(|input: &[u8]| {
        // The daemon parses a body as JSON, then as the route's type (parse_body); both steps here.
        let v: serde_json::Value = serde_json::from_slice(input).map_err(text)?;
        if v.get("source").is_some() {
            let req: PlanRequest = serde_json::from_value(v).map_err(text)?;
            if let PlanRequest::Rgbd { rgb_png_base64, depth_png_base64, mask_png_base64, .. } = &req {
                raap_executord::perceive::decode_png_field("rgb_png_base64", rgb_png_base64).map_err(text)?;
                raap_executord::perceive::decode_png_field("depth_png_base64", depth_png_base64).map_err(text)?;
                if let Some(m) = mask_png_base64 {
                    raap_executord::perceive::decode_png_field("mask_png_base64", m).map_err(text)?;
                }
            }
        } else {
            let _: raap_executord::backend::gripper::GripperCommand = serde_json::from_value(v).map_err(text)?;
        }
        Ok(())
    })))
}

fn envelope() -> anyhow::Result<Box<dyn Harness>> {
    Ok(Box::new(FnHarness(|input: &[u8]| {
        let s = std::str::from_utf8(input).map_err(text)?;
        raap_executord::Envelope::from_toml(s).map(|_| ()).map_err(text)
    })))
}
