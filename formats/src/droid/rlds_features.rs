//! `features.json` and `dataset_info.json` as TFDS writes them for the `droid` builder (1.0.1): the
//! FeaturesDict proto in JSON form and the DatasetInfo with split shard lengths.

use serde_json::{Value, json};

use super::keys::rlds as k;

enum Leaf {
    Image { height: u32, width: u32 },
    Tensor { dims: &'static [u32], dtype: &'static str },
    Scalar(&'static str),
    Text,
}

fn leaf_json(leaf: &Leaf, description: &str) -> Value {
    let dims = |d: &[u32]| json!({ "dimensions": d.iter().map(|v| v.to_string()).collect::<Vec<_>>() });
    let mut v = match leaf {
        Leaf::Image { height, width } => json!({
            "pythonClassName": "tensorflow_datasets.core.features.image_feature.Image",
            "image": { "shape": dims(&[*height, *width, 3]), "dtype": "uint8", "encodingFormat": "jpeg" }
        }),
        Leaf::Tensor { dims: d, dtype } => json!({
            "pythonClassName": "tensorflow_datasets.core.features.tensor_feature.Tensor",
            "tensor": { "shape": dims(d), "dtype": dtype, "encoding": "none" }
        }),
        Leaf::Scalar(dtype) => json!({
            "pythonClassName": "tensorflow_datasets.core.features.scalar.Scalar",
            "tensor": { "shape": {}, "dtype": dtype, "encoding": "none" }
        }),
        Leaf::Text => json!({ "pythonClassName": "tensorflow_datasets.core.features.text_feature.Text", "text": {} }),
    };
    if !description.is_empty() {
        v["description"] = json!(description);
    }
    v
}

fn features_dict(entries: Vec<(&str, Value)>) -> Value {
    let mut features = serde_json::Map::new();
    for (name, value) in entries {
        features.insert(name.to_string(), value);
    }
    json!({
        "pythonClassName": "tensorflow_datasets.core.features.features_dict.FeaturesDict",
        "featuresDict": { "features": features }
    })
}

fn leaf_name(key: &str) -> &str {
    key.rsplit('/').next().expect("non-empty")
}

/// The FeaturesDict of the builder, images at `height × width` (DROID: 180 × 320).
pub fn features_json(height: u32, width: u32) -> Value {
    let image = || Leaf::Image { height, width };
    let t = |dims: &'static [u32]| Leaf::Tensor { dims, dtype: "float64" };
    let observation = features_dict(vec![
        (leaf_name(k::GRIPPER_POSITION), leaf_json(&t(&[1]), "Gripper position state")),
        (leaf_name(k::CARTESIAN_POSITION), leaf_json(&t(&[6]), "Robot Cartesian state")),
        (leaf_name(k::JOINT_POSITION), leaf_json(&t(&[7]), "Joint position state")),
        (leaf_name(k::WRIST_IMAGE_LEFT), leaf_json(&image(), "Wrist camera RGB left viewpoint")),
        (leaf_name(k::EXTERIOR_IMAGE_1_LEFT), leaf_json(&image(), "Exterior camera 1 left viewpoint")),
        (leaf_name(k::EXTERIOR_IMAGE_2_LEFT), leaf_json(&image(), "Exterior camera 2 left viewpoint")),
    ]);
    let action_dict = features_dict(vec![
        (leaf_name(k::ACTION_GRIPPER_POSITION), leaf_json(&t(&[1]), "Commanded gripper position")),
        (leaf_name(k::ACTION_GRIPPER_VELOCITY), leaf_json(&t(&[1]), "Commanded gripper velocity")),
        (leaf_name(k::ACTION_CARTESIAN_POSITION), leaf_json(&t(&[6]), "Commanded Cartesian position")),
        (leaf_name(k::ACTION_CARTESIAN_VELOCITY), leaf_json(&t(&[6]), "Commanded Cartesian velocity")),
        (leaf_name(k::ACTION_JOINT_POSITION), leaf_json(&t(&[7]), "Commanded joint position")),
        (leaf_name(k::ACTION_JOINT_VELOCITY), leaf_json(&t(&[7]), "Commanded joint velocity")),
    ]);
    let step = features_dict(vec![
        ("observation", observation),
        ("action_dict", action_dict),
        ("action", leaf_json(&t(&[7]), "Robot action, consists of [6x joint velocities, 1x gripper position].")),
        ("discount", leaf_json(&Leaf::Scalar("float32"), "Discount if provided, default to 1.")),
        ("reward", leaf_json(&Leaf::Scalar("float32"), "Reward if provided, 1 on final step for demos.")),
        ("is_first", leaf_json(&Leaf::Scalar("bool"), "True on first step of the episode.")),
        ("is_last", leaf_json(&Leaf::Scalar("bool"), "True on last step of the episode.")),
        (
            "is_terminal",
            leaf_json(
                &Leaf::Scalar("bool"),
                "True on last step of the episode if it is a terminal step, True for demos.",
            ),
        ),
        (leaf_name(k::LANGUAGE_INSTRUCTION), leaf_json(&Leaf::Text, "Language Instruction.")),
        (leaf_name(k::LANGUAGE_INSTRUCTION_2), leaf_json(&Leaf::Text, "Alternative Language Instruction.")),
        (leaf_name(k::LANGUAGE_INSTRUCTION_3), leaf_json(&Leaf::Text, "Alternative Language Instruction.")),
    ]);
    let text = |d: &str| leaf_json(&Leaf::Text, d);
    let metadata = features_dict(vec![
        (leaf_name(k::FILE_PATH), text("Path to the original data file.")),
        (leaf_name(k::RECORDING_FOLDERPATH), text("Path to the folder of recordings.")),
        (leaf_name(k::BUILDING), text("Building name.")),
        (leaf_name(k::COLLECTOR_ID), text("Collector ID.")),
        (leaf_name(k::DATE), text("Date of collection.")),
        (leaf_name(k::EXTRINSICS_WRIST_CAM), leaf_json(&t(&[6]), "Wrist camera extrinsics.")),
        (leaf_name(k::EXTRINSICS_EXTERIOR_CAM_1), leaf_json(&t(&[6]), "Exterior camera 1 extrinsics.")),
        (leaf_name(k::EXTRINSICS_EXTERIOR_CAM_2), leaf_json(&t(&[6]), "Exterior camera 2 extrinsics.")),
    ]);
    features_dict(vec![
        (
            "steps",
            json!({
                "pythonClassName": "tensorflow_datasets.core.features.dataset_feature.Dataset",
                "sequence": { "feature": step, "length": "-1" }
            }),
        ),
        ("episode_metadata", metadata),
    ])
}

/// DatasetInfo with one `train` split of the given shard lengths (episodes) and total bytes.
pub fn dataset_info_json(shard_lengths: &[u64], num_bytes: u64) -> Value {
    json!({
        "name": k::BUILDER_NAME,
        "version": k::VERSION,
        "moduleName": "droid.droid",
        "fileFormat": "tfrecord",
        "description": "DROID: A Large-Scale In-the-Wild Robot Manipulation Dataset",
        "citation": "@article{khazatsky2024droid, title={DROID: A Large-Scale In-The-Wild Robot Manipulation Dataset}}",
        "location": { "urls": ["https://droid-dataset.github.io/"] },
        "releaseNotes": { "1.0.0": "Initial release.", "1.0.1": "Episode metadata with camera extrinsics." },
        "splits": [{
            "name": "train",
            "numBytes": num_bytes.to_string(),
            "shardLengths": shard_lengths.iter().map(|n| n.to_string()).collect::<Vec<_>>(),
            "filepathTemplate": "droid_101-{SPLIT}.{FILEFORMAT}-{SHARD_X_OF_Y}"
        }]
    })
}
