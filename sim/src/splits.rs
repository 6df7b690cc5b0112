//! Evaluation splits over generated episodes: unseen-object (per task, new instances in test) and
//! cross-category (train on one task's category, test on another's, as the paper's simulation study).

use crate::task::Task;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// Share of each task's episodes in the unseen-object training split (the paper's 70/30).
pub const TRAIN_FRACTION: f64 = 0.7;

/// The cross-category pairs: (train task, test task).
pub const CROSS_CATEGORY: [(Task, Task); 2] =
    [(Task::OpenMicrowave, Task::OpenCabinet), (Task::PickupMug, Task::PickupKettle)];

#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct TrainTest {
    pub train: Vec<String>,
    pub test: Vec<String>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CrossCategory {
    pub name: String,
    pub train_task: String,
    pub test_task: String,
    #[serde(flatten)]
    pub episodes: TrainTest,
}

/// `splits.json`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Splits {
    /// Per task id. Every episode is a distinct procedural instance, so test objects are unseen in training.
    pub unseen_object: BTreeMap<String, TrainTest>,
    pub cross_category: Vec<CrossCategory>,
}

/// Whether the `i`-th of `n` episodes of a task falls in the unseen-object test split: the first 70 %
/// (by episode order, which follows the seed) train, the rest test, so a split never depends on which
/// other tasks were generated.
pub fn is_test(i: usize, n: usize) -> bool {
    let n_train = ((n as f64) * TRAIN_FRACTION).round() as usize;
    let n_train = n_train.clamp(usize::from(n > 1), n.saturating_sub(1).max(1));
    i >= n_train
}

/// Builds the splits from each task's episode ids (in generation order).
pub fn build(episodes: &BTreeMap<Task, Vec<String>>) -> Splits {
    let mut s = Splits::default();
    for (task, ids) in episodes {
        let mut tt = TrainTest::default();
        for (i, id) in ids.iter().enumerate() {
            if is_test(i, ids.len()) { tt.test.push(id.clone()) } else { tt.train.push(id.clone()) }
        }
        s.unseen_object.insert(task.id().into(), tt);
    }
    for (train, test) in CROSS_CATEGORY {
        if let (Some(a), Some(b)) = (episodes.get(&train), episodes.get(&test)) {
            s.cross_category.push(CrossCategory {
                name: format!("{}_to_{}", train.category(), test.category()),
                train_task: train.id().into(),
                test_task: test.id().into(),
                episodes: TrainTest { train: a.clone(), test: b.clone() },
            });
        }
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn seventy_thirty_and_cross_pairs() {
        let ids = |t: Task, n: usize| (0..n).map(|i| format!("{t}_{i}")).collect::<Vec<_>>();
        let mut m = BTreeMap::new();
        m.insert(Task::OpenMicrowave, ids(Task::OpenMicrowave, 10));
        m.insert(Task::OpenCabinet, ids(Task::OpenCabinet, 3));
        let s = build(&m);
        assert_eq!(s.unseen_object["open_microwave"].train.len(), 7);
        assert_eq!(s.unseen_object["open_microwave"].test.len(), 3);
        assert_eq!(s.unseen_object["open_cabinet"].test.len(), 1);
        assert_eq!(s.cross_category.len(), 1);
        assert_eq!(s.cross_category[0].name, "microwave_to_cabinet");
        assert_eq!(s.cross_category[0].episodes.test.len(), 3);
        // One episode: train only; two: one each.
        assert!(!is_test(0, 1));
        assert!(!is_test(0, 2) && is_test(1, 2));
        let json = serde_json::to_string(&s).unwrap();
        assert_eq!(serde_json::from_str::<Splits>(&json).unwrap(), s);
    }
}
