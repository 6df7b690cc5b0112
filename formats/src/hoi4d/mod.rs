//! HOI4D: egocentric RGB-D videos of hand–object interaction with per-frame masks and action labels.
//!
//! Layout (every path as the release has it; see `docs/formats.md`):
//! ```text
//! <root>/ZY2021080000{1-4}/H*/C*/N*/S*/s*/T*/
//!     align_rgb/image.mp4            1920×1080, 300 frames
//!     align_depth/depth_video.avi    16-bit depth, mm
//!     2Dseg/<mask|shift_mask|…>/<frame:05d>.png   VOC-coloured label masks
//!     objpose/<frame>.json           `0.json` or `00000.json`
//!     action/color.json              two schemas (see [`action`])
//! <root>/camera_params/ZY2021080000X/intrin.npy   3×3 camera matrix
//! <root>/definitions/motion segmentation/label.csv, definitions/task/task_definitions.csv
//! <root>/Hand_pose/handpose_{left,right}_hand/<sequence id>/<frame>.pickle   (optional, `kps2D` 21×2)
//! ```
//! [`read_candidates`] turns each sequence into one [`crate::Candidate`] (the reading rules are in
//! [`reader`]); [`Hoi4dSequence::write`] writes a sequence in the same layout.

pub mod action;
pub mod contact;
pub mod defs;
pub mod handpose;
pub mod layout;
pub mod objpose;
pub mod reader;
pub mod seg;
pub mod writer;

pub use action::{ActionAnnotation, ActionEvent, ActionSchema, read_action, write_action};
pub use defs::{CATEGORIES, CategoryRow, Definitions, category_name};
pub use layout::{SequenceDir, SequenceId, find_sequences};
pub use objpose::{ObjPose, ObjPoseStyle, read_objpose, write_objpose};
pub use reader::{Hoi4dOptions, read_candidates, read_candidates_where, read_sequence};
pub use writer::Hoi4dSequence;
