//! Every name of DROID's LeRobot v3 port in one place: meta files, episode-table columns, frame features.

/// `meta/info.json`.
pub const INFO_JSON: &str = "meta/info.json";
pub const STATS_JSON: &str = "meta/stats.json";
pub const TASKS_PARQUET: &str = "meta/tasks.parquet";
/// Folder of the episode tables `chunk-XXX/file-XXX.parquet`.
pub const EPISODES_DIR: &str = "meta/episodes";

/// Columns of `meta/tasks.parquet`: the task text is pandas' index, stored as a column named after it
/// (`task`), or `__index_level_0__` when the index had no name.
pub mod tasks {
    pub const TASK_INDEX: &str = "task_index";
    pub const TASK: &str = "task";
    pub const PANDAS_INDEX: &str = "__index_level_0__";
}

/// Columns of `meta/episodes/chunk-XXX/file-XXX.parquet`, one row per episode.
pub mod episodes {
    pub const EPISODE_INDEX: &str = "episode_index";
    pub const LENGTH: &str = "length";
    pub const TASKS: &str = "tasks";
    pub const DATA_CHUNK_INDEX: &str = "data/chunk_index";
    pub const DATA_FILE_INDEX: &str = "data/file_index";
    pub const DATASET_FROM_INDEX: &str = "dataset_from_index";
    pub const DATASET_TO_INDEX: &str = "dataset_to_index";

    /// `videos/<key>/<field>`: `chunk_index`, `file_index`, `from_timestamp`, `to_timestamp`.
    pub fn video(key: &str, field: &str) -> String {
        format!("videos/{key}/{field}")
    }
}

/// Frame columns of `data/chunk-XXX/file-XXX.parquet` (LeRobot's own and DROID's features).
pub mod frames {
    pub const INDEX: &str = "index";
    pub const EPISODE_INDEX: &str = "episode_index";
    pub const FRAME_INDEX: &str = "frame_index";
    pub const TIMESTAMP: &str = "timestamp";
    pub const TASK_INDEX: &str = "task_index";
    pub const CARTESIAN_POSITION: &str = "observation.state.cartesian_position";
    pub const GRIPPER_POSITION: &str = "observation.state.gripper_position";
    pub const JOINT_POSITION: &str = "observation.state.joint_position";
    pub const STATE: &str = "observation.state";
    pub const ACTION: &str = "action";
    pub const ACTION_CARTESIAN_POSITION: &str = "action.cartesian_position";
    pub const ACTION_GRIPPER_POSITION: &str = "action.gripper_position";
    pub const ACTION_JOINT_POSITION: &str = "action.joint_position";
    pub const ACTION_JOINT_VELOCITY: &str = "action.joint_velocity";
    pub const EXTRINSICS_WRIST_LEFT: &str = "camera_extrinsics.wrist_left";
    pub const EXTRINSICS_EXTERIOR_1_LEFT: &str = "camera_extrinsics.exterior_1_left";
    pub const EXTRINSICS_EXTERIOR_2_LEFT: &str = "camera_extrinsics.exterior_2_left";
    pub const LANGUAGE_INSTRUCTION: &str = "language_instruction";
    pub const LANGUAGE_INSTRUCTION_2: &str = "language_instruction_2";
    pub const LANGUAGE_INSTRUCTION_3: &str = "language_instruction_3";
    pub const LANGUAGE_INSTRUCTIONS: [&str; 3] = [LANGUAGE_INSTRUCTION, LANGUAGE_INSTRUCTION_2, LANGUAGE_INSTRUCTION_3];
    pub const IS_FIRST: &str = "is_first";
    pub const IS_LAST: &str = "is_last";
    pub const IS_TERMINAL: &str = "is_terminal";
    pub const IS_EPISODE_SUCCESSFUL: &str = "is_episode_successful";
}

/// Video features (`dtype: "video"` in `info.json`), 180×320 in DROID's port.
pub mod images {
    pub const WRIST_LEFT: &str = "observation.images.wrist_left";
    pub const EXTERIOR_1_LEFT: &str = "observation.images.exterior_1_left";
    pub const EXTERIOR_2_LEFT: &str = "observation.images.exterior_2_left";
}
