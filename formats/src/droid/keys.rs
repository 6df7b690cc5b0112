//! Every DROID key raap reads or writes, in one place, spelled exactly as the datasets spell them
//! (FORMATS.md). RLDS keys are TFDS's flattened `tf.train.Example` feature names: per-step values of an
//! episode are concatenated into one list under `steps/...`.

/// RLDS (TFDS builder `droid`, version 1.0.1), flattened `tf.train.Example` keys.
pub mod rlds {
    pub const BUILDER_NAME: &str = "droid";
    pub const VERSION: &str = "1.0.1";
    /// Shard file names: `droid_101-train.tfrecord-00000-of-02048`.
    pub const SHARD_PREFIX: &str = "droid_101-train.tfrecord";
    pub const FEATURES_JSON: &str = "features.json";
    pub const DATASET_INFO_JSON: &str = "dataset_info.json";

    pub const IS_FIRST: &str = "steps/is_first";
    pub const IS_LAST: &str = "steps/is_last";
    pub const IS_TERMINAL: &str = "steps/is_terminal";
    pub const LANGUAGE_INSTRUCTION: &str = "steps/language_instruction";
    pub const LANGUAGE_INSTRUCTION_2: &str = "steps/language_instruction_2";
    pub const LANGUAGE_INSTRUCTION_3: &str = "steps/language_instruction_3";
    pub const EXTERIOR_IMAGE_1_LEFT: &str = "steps/observation/exterior_image_1_left";
    pub const EXTERIOR_IMAGE_2_LEFT: &str = "steps/observation/exterior_image_2_left";
    pub const WRIST_IMAGE_LEFT: &str = "steps/observation/wrist_image_left";
    /// 6 per step: xyz (m) + Euler xyz (rad) of the end effector in the robot base frame.
    pub const CARTESIAN_POSITION: &str = "steps/observation/cartesian_position";
    /// 1 per step: 0 = open, 1 = fully closed.
    pub const GRIPPER_POSITION: &str = "steps/observation/gripper_position";
    pub const JOINT_POSITION: &str = "steps/observation/joint_position";
    pub const ACTION_CARTESIAN_POSITION: &str = "steps/action_dict/cartesian_position";
    pub const ACTION_CARTESIAN_VELOCITY: &str = "steps/action_dict/cartesian_velocity";
    pub const ACTION_GRIPPER_POSITION: &str = "steps/action_dict/gripper_position";
    pub const ACTION_GRIPPER_VELOCITY: &str = "steps/action_dict/gripper_velocity";
    pub const ACTION_JOINT_POSITION: &str = "steps/action_dict/joint_position";
    pub const ACTION_JOINT_VELOCITY: &str = "steps/action_dict/joint_velocity";
    /// 7 per step: action_dict cartesian_position (6) + gripper_position (1), as the builder concatenates.
    pub const ACTION: &str = "steps/action";
    pub const DISCOUNT: &str = "steps/discount";
    pub const REWARD: &str = "steps/reward";

    pub const FILE_PATH: &str = "episode_metadata/file_path";
    pub const RECORDING_FOLDERPATH: &str = "episode_metadata/recording_folderpath";
    pub const BUILDING: &str = "episode_metadata/building";
    pub const COLLECTOR_ID: &str = "episode_metadata/collector_id";
    pub const DATE: &str = "episode_metadata/date";
    pub const EXTRINSICS_WRIST_CAM: &str = "episode_metadata/extrinsics_wrist_cam";
    pub const EXTRINSICS_EXTERIOR_CAM_1: &str = "episode_metadata/extrinsics_exterior_cam_1";
    pub const EXTRINSICS_EXTERIOR_CAM_2: &str = "episode_metadata/extrinsics_exterior_cam_2";

    /// RLDS images: JPEG, 180 rows × 320 columns × 3.
    pub const IMAGE_HEIGHT: u32 = 180;
    pub const IMAGE_WIDTH: u32 = 320;
}

/// The raw release's `metadata_<id>.json` keys.
pub mod metadata {
    pub const UUID: &str = "uuid";
    pub const LAB: &str = "lab";
    pub const USER: &str = "user";
    pub const USER_ID: &str = "user_id";
    pub const DATE: &str = "date";
    pub const TIMESTAMP: &str = "timestamp";
    pub const HDF5_PATH: &str = "hdf5_path";
    pub const BUILDING: &str = "building";
    pub const SCENE_ID: &str = "scene_id";
    pub const SUCCESS: &str = "success";
    pub const ROBOT_SERIAL: &str = "robot_serial";
    pub const DROID_VERSION: &str = "droid_version";
    pub const CURRENT_TASK: &str = "current_task";
    pub const TRAJECTORY_LENGTH: &str = "trajectory_length";
    pub const WRIST_CAM_SERIAL: &str = "wrist_cam_serial";
    pub const EXT1_CAM_SERIAL: &str = "ext1_cam_serial";
    pub const EXT2_CAM_SERIAL: &str = "ext2_cam_serial";
    pub const WRIST_CAM_EXTRINSICS: &str = "wrist_cam_extrinsics";
    pub const EXT1_CAM_EXTRINSICS: &str = "ext1_cam_extrinsics";
    pub const EXT2_CAM_EXTRINSICS: &str = "ext2_cam_extrinsics";
    pub const WRIST_MP4_PATH: &str = "wrist_mp4_path";
    pub const EXT1_MP4_PATH: &str = "ext1_mp4_path";
    pub const EXT2_MP4_PATH: &str = "ext2_mp4_path";
    pub const WRIST_SVO_PATH: &str = "wrist_svo_path";
    pub const EXT1_SVO_PATH: &str = "ext1_svo_path";
    pub const EXT2_SVO_PATH: &str = "ext2_svo_path";
}

/// Dataset paths inside the raw release's `trajectory.h5` (T rows each).
pub mod h5 {
    pub const TRAJECTORY_FILE: &str = "trajectory.h5";
    pub const CARTESIAN_POSITION: &str = "observation/robot_state/cartesian_position";
    pub const GRIPPER_POSITION: &str = "observation/robot_state/gripper_position";
    pub const JOINT_POSITIONS: &str = "observation/robot_state/joint_positions";
    pub const JOINT_VELOCITIES: &str = "observation/robot_state/joint_velocities";
    pub const CAMERA_EXTRINSICS_GROUP: &str = "observation/camera_extrinsics";
    pub const CAMERA_TIMESTAMPS_GROUP: &str = "observation/timestamp/cameras";
    pub const ROBOT_TIMESTAMP_SECONDS: &str = "observation/timestamp/robot_state/robot_timestamp_seconds";
    pub const ROBOT_TIMESTAMP_NANOS: &str = "observation/timestamp/robot_state/robot_timestamp_nanos";
    pub const ACTION_CARTESIAN_POSITION: &str = "action/cartesian_position";
    pub const ACTION_CARTESIAN_VELOCITY: &str = "action/cartesian_velocity";
    pub const ACTION_GRIPPER_POSITION: &str = "action/gripper_position";
    pub const ACTION_GRIPPER_VELOCITY: &str = "action/gripper_velocity";
    pub const ACTION_JOINT_VELOCITY: &str = "action/joint_velocity";
    pub const ACTION_TARGET_CARTESIAN_POSITION: &str = "action/target_cartesian_position";
    pub const ACTION_TARGET_GRIPPER_POSITION: &str = "action/target_gripper_position";

    /// `observation/camera_extrinsics/<serial>_left` (6 per step: xyz + rotation of the left eye).
    pub fn camera_extrinsics_left(serial: &str) -> String {
        format!("{CAMERA_EXTRINSICS_GROUP}/{serial}_left")
    }

    pub fn camera_extrinsics_right(serial: &str) -> String {
        format!("{CAMERA_EXTRINSICS_GROUP}/{serial}_right")
    }

    /// `observation/timestamp/cameras/<serial>_estimated_capture`.
    pub fn camera_estimated_capture(serial: &str) -> String {
        format!("{CAMERA_TIMESTAMPS_GROUP}/{serial}_estimated_capture")
    }

    /// `recordings/MP4/<serial>.mp4` relative to the episode folder (left eye only).
    pub fn mp4_path(serial: &str) -> String {
        format!("recordings/MP4/{serial}.mp4")
    }
}
