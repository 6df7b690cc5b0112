//! The paper's result tables from per-split errors: Table 1 (RAM / K=0 / K=3 per task), Table 2 (ablations),
//! and the K sweep, as JSON-ready structs and Markdown.

use std::collections::BTreeMap;
use std::fmt::Write;

use serde::Serialize;

use crate::experiment::mean;

/// Row names, in the order the tables print them.
pub const RAM: &str = "RAM (single-reference transfer)";
pub const K0: &str = "RAAP K=0";
pub const K3: &str = "RAAP K=3";
pub const ABLATIONS: [&str; 4] = ["full", "w/o gating", "w/o similarity", "uniform weights"];

/// Test errors (degrees) per method, task and split.
#[derive(Debug, Default, Clone, Serialize)]
pub struct Errors {
    /// method → task → split → errors.
    pub by_method: BTreeMap<String, BTreeMap<String, Vec<Vec<f32>>>>,
}

impl Errors {
    pub fn push(&mut self, method: &str, task: &str, errors: Vec<f32>) {
        self.by_method.entry(method.into()).or_default().entry(task.into()).or_default().push(errors);
    }

    /// MAE of `method` on `task`: mean over splits of each split's mean error.
    pub fn task_mae(&self, method: &str, task: &str) -> f32 {
        let splits = self.by_method.get(method).and_then(|t| t.get(task));
        splits.map_or(f32::NAN, |s| mean(&s.iter().map(|e| mean(e)).collect::<Vec<_>>()))
    }

    /// MAE over all tasks' test samples, per split, averaged over splits.
    pub fn overall_mae(&self, method: &str) -> f32 {
        let Some(tasks) = self.by_method.get(method) else { return f32::NAN };
        let n_splits = tasks.values().map(Vec::len).max().unwrap_or(0);
        let per_split: Vec<f32> = (0..n_splits)
            .map(|s| mean(&tasks.values().filter_map(|v| v.get(s)).flatten().copied().collect::<Vec<_>>()))
            .collect();
        mean(&per_split)
    }
}

#[derive(Debug, Clone, Serialize)]
pub struct Tables {
    pub tasks: Vec<String>,
    pub splits: usize,
    /// method → task (and "overall") → MAE°.
    pub table1: BTreeMap<String, BTreeMap<String, f32>>,
    pub table2: BTreeMap<String, BTreeMap<String, f32>>,
    /// Overall MAE° for K = 0, 1, ...
    pub k_sweep: Vec<f32>,
}

pub fn tables(errors: &Errors, tasks: &[String], splits: usize, k_max: usize) -> Tables {
    let row = |method: &str| -> BTreeMap<String, f32> {
        let mut r: BTreeMap<String, f32> = tasks.iter().map(|t| (t.clone(), errors.task_mae(method, t))).collect();
        r.insert("overall".into(), errors.overall_mae(method));
        r
    };
    Tables {
        tasks: tasks.to_vec(),
        splits,
        table1: [RAM, K0, K3].iter().map(|m| (m.to_string(), row(m))).collect(),
        table2: ABLATIONS.iter().map(|m| (m.to_string(), row(&ablation_key(m)))).collect(),
        k_sweep: (0..=k_max).map(|k| errors.overall_mae(&format!("RAAP K={k}"))).collect(),
    }
}

/// The error-table key of an ablation row (the full model is the K=3 row).
pub fn ablation_key(name: &str) -> String {
    if name == "full" { K3.to_string() } else { format!("K=3 {name}") }
}

pub fn markdown(t: &Tables) -> String {
    let mut s = String::new();
    let cols: Vec<String> = t.tasks.iter().cloned().chain(["overall".to_string()]).collect();
    let header = |s: &mut String, first: &str| {
        let _ = writeln!(s, "| {first} | {} |", cols.join(" | "));
        let _ = writeln!(s, "|---|{}", "---:|".repeat(cols.len()));
    };
    let body = |s: &mut String, rows: &BTreeMap<String, BTreeMap<String, f32>>, order: &[&str]| {
        for name in order {
            let r = &rows[*name];
            let cells: Vec<String> = cols.iter().map(|c| format!("{:.2}", r[c])).collect();
            let _ = writeln!(s, "| {name} | {} |", cells.join(" | "));
        }
    };
    let _ = writeln!(s, "**Table 1.** MAE° (lower is better), mean over {} random 70/30 splits.\n", t.splits);
    header(&mut s, "method");
    body(&mut s, &t.table1, &[RAM, K0, K3]);
    let _ = writeln!(s, "\n**Table 2.** Ablations of the dual weights (K = 3), MAE°.\n");
    header(&mut s, "variant");
    body(&mut s, &t.table2, &ABLATIONS);
    let _ = writeln!(s, "\n**K sweep.** Overall MAE° by number of references (plot: `k_sweep.png`).\n");
    let _ = writeln!(s, "| K | {} |", (0..t.k_sweep.len()).map(|k| k.to_string()).collect::<Vec<_>>().join(" | "));
    let _ = writeln!(s, "|---|{}", "---:|".repeat(t.k_sweep.len()));
    let _ = writeln!(s, "| MAE° | {} |", t.k_sweep.iter().map(|v| format!("{v:.2}")).collect::<Vec<_>>().join(" | "));
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn overall_pools_samples_and_averages_splits() {
        let mut e = Errors::default();
        e.push(K3, "a", vec![10.0, 20.0]);
        e.push(K3, "b", vec![30.0]);
        e.push(K3, "a", vec![0.0]);
        e.push(K3, "b", vec![0.0]);
        assert_eq!(e.task_mae(K3, "a"), 7.5); // (15 + 0) / 2
        assert_eq!(e.overall_mae(K3), 10.0); // split 0: 20, split 1: 0
        let t = tables(&e, &["a".into(), "b".into()], 2, 4);
        assert_eq!(t.table1[K3]["overall"], 10.0);
        assert!(t.table1[RAM]["a"].is_nan());
        assert!(markdown(&t).contains("| RAAP K=3 | 7.50 | 15.00 | 10.00 |"));
    }
}
