//! The `raap-sim tasks` listing that scripts (scripts/benchmark.sh) read: every task, its instruction and its
//! category, without the robot models.

use std::process::Command;

use raap_sim::Task;

#[test]
fn tasks_lists_every_task_with_instruction_and_category() {
    let run = |args: &[&str]| {
        let o = Command::new(env!("CARGO_BIN_EXE_raap-sim"))
            .args(args)
            .env("RAAP_SIM_ROBOTS", "/nonexistent")
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        String::from_utf8(o.stdout).unwrap()
    };
    let ids: Vec<String> = run(&["tasks"]).lines().map(str::to_string).collect();
    assert_eq!(ids, Task::ALL.map(|t| t.id().to_string()));
    assert_eq!(ids.len(), 12);
    let rows: Vec<serde_json::Value> = serde_json::from_str(&run(&["--json", "tasks"])).unwrap();
    let mut categories: Vec<&str> = rows.iter().map(|r| r["category"].as_str().unwrap()).collect();
    categories.sort();
    categories.dedup();
    assert_eq!(categories.len(), 12, "one category per task: {rows:?}");
    let line = run(&["tasks", "--instructions"]).lines().find(|l| l.starts_with("pickup_carton")).unwrap().to_string();
    assert_eq!(line, "pickup_carton\tpick up the box\tcarton");
}
