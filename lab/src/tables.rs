//! The paper's result tables from per-split errors: Table 1 (RAM / K=0 / K=3 per task), Table 2 (ablations),
//! and the K sweep, as JSON-ready structs and Markdown.

use std::collections::BTreeMap;
use std::fmt::Write;

use serde::Serialize;

use crate::bootstrap::{Interval, interval};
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

    /// Whether any method has test errors of `task`.
    pub fn has_task(&self, task: &str) -> bool {
        self.by_method.values().any(|t| t.contains_key(task))
    }

    /// MAE of `method` on `task`: mean over splits of each split's mean error.
    pub fn task_mae(&self, method: &str, task: &str) -> f32 {
        let splits = self.by_method.get(method).and_then(|t| t.get(task));
        splits.map_or(f32::NAN, |s| mean(&s.iter().map(|e| mean(e)).collect::<Vec<_>>()))
    }

    /// MAE over all tasks' test samples, per split, averaged over splits.
    pub fn overall_mae(&self, method: &str) -> f32 {
        mean_of_means(&self.pooled(method))
    }

    /// Each split's test errors of `method`, pooled over tasks (in task order).
    fn pooled(&self, method: &str) -> Vec<Vec<f32>> {
        let Some(tasks) = self.by_method.get(method) else { return Vec::new() };
        let n_splits = tasks.values().map(Vec::len).max().unwrap_or(0);
        (0..n_splits).map(|s| tasks.values().filter_map(|v| v.get(s)).flatten().copied().collect()).collect()
    }

    fn of_task(&self, method: &str, task: &str) -> Vec<Vec<f32>> {
        self.by_method.get(method).and_then(|t| t.get(task)).cloned().unwrap_or_default()
    }

    /// `task_mae` with its bootstrap 95 % interval (samples resampled within each split).
    pub fn task_ci(&self, method: &str, task: &str) -> Interval {
        interval(&self.of_task(method, task), mean_of_means)
    }

    /// `overall_mae` with its bootstrap 95 % interval.
    pub fn overall_ci(&self, method: &str) -> Interval {
        interval(&self.pooled(method), mean_of_means)
    }

    /// Overall MAE of `a` minus that of `b`, with the paired bootstrap interval of the difference (sample i of
    /// a split is the same test query for every method). NaN when their samples do not line up.
    pub fn difference_ci(&self, a: &str, b: &str) -> Interval {
        let (pa, pb) = (self.pooled(a), self.pooled(b));
        if pa.len() != pb.len() || pa.iter().zip(&pb).any(|(x, y)| x.len() != y.len()) {
            return Interval::nan();
        }
        let diffs: Vec<Vec<f32>> =
            pa.iter().zip(&pb).map(|(x, y)| x.iter().zip(y).map(|(u, v)| u - v).collect()).collect();
        interval(&diffs, mean_of_means)
    }
}

/// The mean over splits of each split's mean.
fn mean_of_means(splits: &[Vec<f32>]) -> f32 {
    mean(&splits.iter().map(|e| mean(e)).collect::<Vec<_>>())
}

/// A difference between two methods' overall MAE, with its paired interval.
#[derive(Debug, Clone, Serialize)]
pub struct Difference {
    pub a: String,
    pub b: String,
    /// MAE(a) − MAE(b), degrees (negative: a is better).
    pub mae_diff: Interval,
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
    /// The same cells with their bootstrap 95 % intervals.
    pub table1_ci: BTreeMap<String, BTreeMap<String, Interval>>,
    pub table2_ci: BTreeMap<String, BTreeMap<String, Interval>>,
    pub k_sweep_ci: Vec<Interval>,
    /// RAAP K=3 against K=0 and against the RAM-style baseline, paired.
    pub differences: Vec<Difference>,
    /// Test samples per split, pooled over tasks.
    pub test_samples_per_split: Vec<usize>,
}

pub fn tables(errors: &Errors, tasks: &[String], splits: usize, k_max: usize) -> Tables {
    let row = |method: &str| -> BTreeMap<String, f32> {
        let mut r: BTreeMap<String, f32> = tasks.iter().map(|t| (t.clone(), errors.task_mae(method, t))).collect();
        r.insert("overall".into(), errors.overall_mae(method));
        r
    };
    let row_ci = |method: &str| -> BTreeMap<String, Interval> {
        let mut r: BTreeMap<String, Interval> = tasks.iter().map(|t| (t.clone(), errors.task_ci(method, t))).collect();
        r.insert("overall".into(), errors.overall_ci(method));
        r
    };
    let diff = |a: &str, b: &str| Difference { a: a.into(), b: b.into(), mae_diff: errors.difference_ci(a, b) };
    Tables {
        tasks: tasks.to_vec(),
        splits,
        table1: [RAM, K0, K3].iter().map(|m| (m.to_string(), row(m))).collect(),
        table2: ABLATIONS.iter().map(|m| (m.to_string(), row(&ablation_key(m)))).collect(),
        k_sweep: (0..=k_max).map(|k| errors.overall_mae(&format!("RAAP K={k}"))).collect(),
        table1_ci: [RAM, K0, K3].iter().map(|m| (m.to_string(), row_ci(m))).collect(),
        table2_ci: ABLATIONS.iter().map(|m| (m.to_string(), row_ci(&ablation_key(m)))).collect(),
        k_sweep_ci: (0..=k_max).map(|k| errors.overall_ci(&format!("RAAP K={k}"))).collect(),
        differences: vec![diff(K3, K0), diff(K3, RAM)],
        test_samples_per_split: errors.pooled(K3).iter().map(Vec::len).collect(),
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
    let body = |s: &mut String, rows: &BTreeMap<String, BTreeMap<String, Interval>>, order: &[&str]| {
        for name in order {
            let r = &rows[*name];
            let cells: Vec<String> = cols.iter().map(|c| cell(&r[c])).collect();
            let _ = writeln!(s, "| {name} | {} |", cells.join(" | "));
        }
    };
    let samples = t.test_samples_per_split.iter().map(|n| n.to_string()).collect::<Vec<_>>().join(", ");
    let _ = writeln!(
        s,
        "**Table 1.** MAE° (lower is better), mean over {} split{} ({samples} test samples per split), with bootstrap 95 % intervals.\n",
        t.splits,
        if t.splits == 1 { "" } else { "s" }
    );
    header(&mut s, "method");
    body(&mut s, &t.table1_ci, &[RAM, K0, K3]);
    for d in &t.differences {
        let i = &d.mae_diff;
        let verdict = if i.hi < 0.0 {
            "lower, the interval excludes 0"
        } else if i.lo > 0.0 {
            "higher, the interval excludes 0"
        } else {
            "the interval includes 0"
        };
        let _ = writeln!(s, "\n{} − {}: {:+.2}° ({:+.2} to {:+.2}; paired): {verdict}.", d.a, d.b, i.value, i.lo, i.hi);
    }
    let _ = writeln!(s, "\n**Table 2.** Ablations of the dual weights (K = 3), MAE° with bootstrap 95 % intervals.\n");
    header(&mut s, "variant");
    body(&mut s, &t.table2_ci, &ABLATIONS);
    let _ = writeln!(s, "\n**K sweep.** Overall MAE° by number of references (plot: `k_sweep.png`).\n");
    let _ = writeln!(s, "| K | {} |", (0..t.k_sweep.len()).map(|k| k.to_string()).collect::<Vec<_>>().join(" | "));
    let _ = writeln!(s, "|---|{}", "---:|".repeat(t.k_sweep.len()));
    let _ = writeln!(s, "| MAE° | {} |", t.k_sweep_ci.iter().map(cell).collect::<Vec<_>>().join(" | "));
    s
}

/// `value (lo–hi)`.
fn cell(i: &Interval) -> String {
    format!("{:.2} ({:.1}–{:.1})", i.value, i.lo, i.hi)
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
        let md = markdown(&t);
        assert!(md.contains("| RAAP K=3 | 7.50 ("), "{md}");
        assert_eq!(t.test_samples_per_split, vec![3, 2]);
        // K=0 has no samples here: its difference with K=3 is NaN, not a number made up.
        assert!(t.differences[0].mae_diff.value.is_nan());
    }

    #[test]
    fn a_clearly_better_method_has_a_difference_interval_below_zero() {
        let mut e = Errors::default();
        for split in 0..3 {
            let base: Vec<f32> = (0..60).map(|i| ((i * 37 + split * 11) % 50) as f32).collect();
            e.push(K0, "a", base.clone());
            e.push(K3, "a", base.iter().map(|x| (x - 3.0).max(0.0)).collect());
        }
        let d = e.difference_ci(K3, K0);
        assert!(d.hi < 0.0 && d.value < -2.0, "{d:?}");
        // The marginal intervals overlap although the paired difference is clear.
        assert!(!e.overall_ci(K3).disjoint(&e.overall_ci(K0)));
    }
}
