//! The task filter: which memory tasks a query task may retrieve from.
//!
//! Allowed = tasks with the query's key (`task_key`), plus tasks whose text embedding has cosine ≥ the
//! threshold with the query's, plus every task of a merge group that contains the query's key.

use std::path::Path;

use raap_models::TextEncoder;
use raap_schemas::task_key;
use serde::{Deserialize, Serialize};

use crate::exact::{dot, normalize};
use crate::{Index, IndexError, Result};

/// Default cosine threshold, from all-MiniLM-L6-v2 scores of task keys measured with `raap-models embed-text`:
/// opposite actions on one object score as high as MODELS.md's "related" band 0.76–0.88 ("open drawer" /
/// "close drawer" 0.83, "open microwave" / "close microwave" 0.84, "shut the drawer" / "close drawer" 0.85),
/// while paraphrases of one action score 0.89–0.96 ("open drawer" / "open drawers" 0.90, / "pull drawer open"
/// 0.89, / "open a drawer" 0.96 before key normalisation). 0.87 sits in that gap: similarity only merges
/// paraphrases, never opposite motions; different objects are merged by groups instead.
pub const DEFAULT_THRESHOLD: f32 = 0.87;

/// The merge groups shipped with the crate (`index/merge_groups.toml`).
pub const DEFAULT_GROUPS_TOML: &str = include_str!("../merge_groups.toml");

/// A named set of related task keys.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MergeGroup {
    pub name: String,
    pub tasks: Vec<String>,
}

/// Merge groups from a TOML file of `[[group]] name = "..." tasks = [...]` tables.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct MergeGroups {
    #[serde(default, rename = "group")]
    pub groups: Vec<MergeGroup>,
}

impl MergeGroups {
    /// Parses TOML (`path` names it in errors); task names are normalised with `task_key`.
    pub fn from_toml(text: &str, path: &str) -> Result<Self> {
        let mut g: MergeGroups =
            toml::from_str(text).map_err(|e| IndexError::Config { path: path.into(), reason: e.to_string() })?;
        for group in &mut g.groups {
            for t in &mut group.tasks {
                *t = task_key(t);
            }
            if let Some(bad) = group.tasks.iter().find(|t| t.is_empty()) {
                return Err(IndexError::Config {
                    path: path.into(),
                    reason: format!("group {:?} has an empty task {bad:?}", group.name),
                });
            }
        }
        Ok(g)
    }

    pub fn load(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path).map_err(IndexError::io(path))?;
        Self::from_toml(&text, &path.display().to_string())
    }

    /// The shipped default groups.
    pub fn default_groups() -> Self {
        Self::from_toml(DEFAULT_GROUPS_TOML, "index/merge_groups.toml").expect("the shipped merge groups parse")
    }

    /// Groups containing `key`.
    pub fn groups_of<'a>(&'a self, key: &'a str) -> impl Iterator<Item = &'a MergeGroup> + 'a {
        self.groups.iter().filter(move |g| g.tasks.iter().any(|t| t == key))
    }
}

/// Threshold and groups of the task filter.
#[derive(Debug, Clone, PartialEq)]
pub struct TaskFilterConfig {
    pub threshold: f32,
    pub groups: MergeGroups,
}

impl Default for TaskFilterConfig {
    fn default() -> Self {
        Self { threshold: DEFAULT_THRESHOLD, groups: MergeGroups::default_groups() }
    }
}

/// Why a task is allowed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MatchReason {
    SameKey,
    Similar,
    MergeGroup(String),
    /// Chosen by the caller ([`Index::filter_all`], [`Index::filter_for_keys`]).
    Requested,
}

/// One allowed task.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TaskMatch {
    pub task: String,
    pub label: String,
    pub rows: usize,
    /// Text cosine with the query task (NaN when not computed).
    pub score: f32,
    pub reason: MatchReason,
}

/// The allowed tasks of one query.
#[derive(Debug, Clone, PartialEq)]
pub struct TaskFilter {
    ids: Vec<u32>,
    pub matches: Vec<TaskMatch>,
}

impl TaskFilter {
    /// Sorted, unique task indices of the index.
    pub fn task_ids(&self) -> &[u32] {
        &self.ids
    }

    pub fn allowed_rows(&self) -> usize {
        self.matches.iter().map(|m| m.rows).sum()
    }
}

impl Index {
    fn filter_of(&self, picked: Vec<(u32, f32, MatchReason)>) -> TaskFilter {
        let mut picked = picked;
        picked.sort_by_key(|p| p.0);
        picked.dedup_by_key(|p| p.0);
        let matches = picked
            .iter()
            .map(|(t, score, reason)| {
                let info = &self.tasks[*t as usize];
                TaskMatch {
                    task: info.key.clone(),
                    label: info.label.clone(),
                    rows: info.rows,
                    score: *score,
                    reason: reason.clone(),
                }
            })
            .collect();
        TaskFilter { ids: picked.into_iter().map(|p| p.0).collect(), matches }
    }

    /// Every task.
    pub fn filter_all(&self) -> TaskFilter {
        self.filter_of((0..self.tasks.len() as u32).map(|t| (t, f32::NAN, MatchReason::Requested)).collect())
    }

    /// The tasks with these keys (normalised with `task_key`); an unknown key is an error naming the tasks.
    pub fn filter_for_keys(&self, keys: &[&str]) -> Result<TaskFilter> {
        let mut picked = Vec::new();
        for k in keys {
            let key = task_key(k);
            let t = self.tasks.iter().position(|t| t.key == key).ok_or_else(|| {
                let known: Vec<&str> = self.tasks.iter().map(|t| t.key.as_str()).collect();
                IndexError::invalid(format!("task {k:?}"), format!("not in the index; its tasks: {known:?}"))
            })?;
            picked.push((t as u32, f32::NAN, MatchReason::Requested));
        }
        Ok(self.filter_of(picked))
    }

    /// Allowed tasks for `query_task` whose text embedding (same text model as the index) is given.
    /// Nothing allowed is an error naming the nearest tasks and their scores.
    pub fn allowed_tasks(
        &self,
        query_task: &str,
        query_embedding: &[f32],
        cfg: &TaskFilterConfig,
    ) -> Result<TaskFilter> {
        let Some(text_model) = &self.text_model_id else {
            return Err(IndexError::invalid("task filter", "the index has no task-text embeddings"));
        };
        if query_embedding.len() != self.text_dim {
            return Err(IndexError::Dimension {
                what: format!("query task embedding (index text model {text_model:?})"),
                found: query_embedding.len(),
                expected: self.text_dim,
            });
        }
        let mut q = query_embedding.to_vec();
        normalize(&mut q, "query task embedding")?;
        let key = task_key(query_task);
        let groups: Vec<&crate::tasks::MergeGroup> = cfg.groups.groups_of(&key).collect();
        let mut scores = Vec::with_capacity(self.tasks.len());
        let mut picked = Vec::new();
        for (t, info) in self.tasks.iter().enumerate() {
            let score = dot(&self.task_text[t * self.text_dim..(t + 1) * self.text_dim], &q);
            scores.push((score, t));
            let reason = if info.key == key {
                Some(MatchReason::SameKey)
            } else if score >= cfg.threshold {
                Some(MatchReason::Similar)
            } else {
                groups.iter().find(|g| g.tasks.contains(&info.key)).map(|g| MatchReason::MergeGroup(g.name.clone()))
            };
            if let Some(reason) = reason {
                picked.push((t as u32, score, reason));
            }
        }
        if picked.is_empty() {
            scores.sort_by(|a, b| b.0.total_cmp(&a.0));
            let nearest: Vec<String> =
                scores.iter().take(3).map(|(s, t)| format!("{:?} {s:.2}", self.tasks[*t].key)).collect();
            return Err(IndexError::NoTask {
                query: query_task.to_string(),
                threshold: cfg.threshold,
                nearest: if nearest.is_empty() { "(the index has no tasks)".into() } else { nearest.join(", ") },
            });
        }
        Ok(self.filter_of(picked))
    }

    /// [`Index::allowed_tasks`], embedding `task_key(query_task)` with `encoder` (the index's text model).
    pub fn allowed_tasks_with(
        &self,
        encoder: &dyn TextEncoder,
        query_task: &str,
        cfg: &TaskFilterConfig,
    ) -> Result<TaskFilter> {
        let id = encoder.info().id;
        if self.text_model_id.as_deref() != Some(id.as_str()) {
            return Err(IndexError::invalid(
                "task filter",
                format!("text encoder {id:?} differs from the index's {:?}", self.text_model_id),
            ));
        }
        let emb = encoder.encode(&[task_key(query_task).as_str()])?.pop().expect("one text, one embedding");
        self.allowed_tasks(query_task, &emb, cfg)
    }

    /// Sets every task's text embedding (one per task, in [`Index::tasks`] order) and the text model.
    pub fn set_task_text(&mut self, model_id: &str, embeddings: Vec<Vec<f32>>) -> Result<()> {
        if embeddings.len() != self.tasks.len() {
            return Err(IndexError::invalid(
                "task embeddings",
                format!("{} for {} tasks", embeddings.len(), self.tasks.len()),
            ));
        }
        let dim = embeddings.first().map_or(0, Vec::len);
        let mut flat = Vec::with_capacity(dim * embeddings.len());
        for (mut e, t) in embeddings.into_iter().zip(&self.tasks) {
            if e.len() != dim {
                return Err(IndexError::Dimension {
                    what: format!("embedding of task {:?}", t.key),
                    found: e.len(),
                    expected: dim,
                });
            }
            normalize(&mut e, &format!("embedding of task {:?}", t.key))?;
            flat.extend(e);
        }
        self.text_model_id = Some(model_id.to_string());
        self.text_dim = dim;
        self.task_text = flat;
        Ok(())
    }

    /// Text embedding of task `t` (empty without text embeddings).
    pub fn task_embedding(&self, t: usize) -> &[f32] {
        &self.task_text[t * self.text_dim..(t + 1) * self.text_dim]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_groups_parse_and_normalise() {
        let g = MergeGroups::default_groups();
        assert!(g.groups.len() >= 3);
        let names: Vec<&str> = g.groups_of("open cabinet").map(|g| g.name.as_str()).collect();
        assert_eq!(names, vec!["open articulated"]);
        assert_eq!(g.groups_of("close drawer").count(), 1);
        assert!(g.groups_of("open articulated").next().is_none());
    }

    #[test]
    fn config_errors_name_the_file() {
        let err = MergeGroups::from_toml("[[group]]\nname = 1", "my.toml").unwrap_err().to_string();
        assert!(err.contains("my.toml"), "{err}");
        let err = MergeGroups::from_toml("[[group]]\nname = \"x\"\ntasks = [\"the\"]", "g.toml").unwrap_err();
        assert!(err.to_string().contains("empty task"), "{err}");
        let g = MergeGroups::from_toml("[[group]]\nname = \"x\"\ntasks = [\"Open the Drawer!\"]", "g").unwrap();
        assert_eq!(g.groups[0].tasks, vec!["open drawer"]);
    }
}
