//! Success-rate tables over many trials, in the paper's layout: one row per method, one column per task,
//! success rate (%) with successes/trials, and the mean over tasks.

use crate::trial::TrialReport;
use serde::Serialize;
use std::collections::BTreeMap;

/// Successes and trials of one method on one task.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct Cell {
    pub successes: usize,
    pub trials: usize,
}

impl Cell {
    pub fn rate(&self) -> f64 {
        if self.trials == 0 { f64::NAN } else { self.successes as f64 / self.trials as f64 }
    }
}

/// method → task → cell, in the order methods were first seen.
#[derive(Debug, Clone, Default, Serialize)]
pub struct SuccessTable {
    pub methods: Vec<String>,
    pub tasks: Vec<String>,
    pub cells: BTreeMap<String, BTreeMap<String, Cell>>,
    /// Why trials failed, per method: reason → count.
    pub failures: BTreeMap<String, BTreeMap<String, usize>>,
}

impl SuccessTable {
    pub fn add(&mut self, r: &TrialReport) {
        if !self.methods.contains(&r.method) {
            self.methods.push(r.method.clone());
        }
        if !self.tasks.contains(&r.task) {
            self.tasks.push(r.task.clone());
        }
        let cell = self.cells.entry(r.method.clone()).or_default().entry(r.task.clone()).or_default();
        cell.trials += 1;
        if r.outcome.success {
            cell.successes += 1;
        } else {
            *self.failures.entry(r.method.clone()).or_default().entry(r.outcome.reason.clone()).or_default() += 1;
        }
    }

    /// Mean of the per-task rates of `method` (tasks without trials left out).
    pub fn mean(&self, method: &str) -> f64 {
        let rates: Vec<f64> = self
            .tasks
            .iter()
            .filter_map(|t| self.cells.get(method)?.get(t))
            .filter(|c| c.trials > 0)
            .map(Cell::rate)
            .collect();
        if rates.is_empty() { f64::NAN } else { rates.iter().sum::<f64>() / rates.len() as f64 }
    }

    pub fn markdown(&self) -> String {
        let mut s = format!("| method | {} | mean |\n|---|", self.tasks.join(" | "));
        s += &"---:|".repeat(self.tasks.len() + 1);
        s.push('\n');
        for m in &self.methods {
            s += &format!("| {m} |");
            for t in &self.tasks {
                let c = self.cells.get(m).and_then(|r| r.get(t)).copied().unwrap_or_default();
                s += &format!(" {:.0} % ({}/{}) |", 100.0 * c.rate(), c.successes, c.trials);
            }
            s += &format!(" {:.1} % |\n", 100.0 * self.mean(m));
        }
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::execute::Outcome;
    use crate::trial::Affordance2d;

    fn report(method: &str, task: &str, success: bool) -> TrialReport {
        TrialReport {
            task: task.into(),
            seed: 0,
            method: method.into(),
            affordance_2d: Affordance2d { contact_px: [0.0; 2], direction_px: [1.0, 0.0] },
            affordance_3d: None,
            grasp: None,
            grasps_sampled: 0,
            grasps_tried: 0,
            outcome: Outcome {
                success,
                grasped: success,
                held_at_end: success,
                ..Outcome::not_run(if success { "success" } else { "grasp_missed" }, 0.1, "m")
            },
        }
    }

    #[test]
    fn rates_means_and_layout() {
        let mut t = SuccessTable::default();
        for (m, task, ok) in [("gt", "a", true), ("gt", "a", false), ("gt", "b", true), ("raap", "a", false)] {
            t.add(&report(m, task, ok));
        }
        assert_eq!(t.cells["gt"]["a"], Cell { successes: 1, trials: 2 });
        assert!((t.mean("gt") - 0.75).abs() < 1e-12);
        assert!((t.mean("raap") - 0.0).abs() < 1e-12, "tasks without trials are left out of the mean");
        let md = t.markdown();
        assert!(md.starts_with("| method | a | b | mean |"), "{md}");
        assert!(md.contains("| gt | 50 % (1/2) | 100 % (1/1) | 75.0 % |"), "{md}");
        assert_eq!(t.failures["raap"]["grasp_missed"], 1);
    }
}
