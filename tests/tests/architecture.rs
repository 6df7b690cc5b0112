//! The crate graph cannot drift from ARCHITECTURE.md: every workspace package has a row, every row a
//! package, and each package's raap dependencies are exactly the ones its row allows.

use std::path::Path;

use raap_e2e::{architecture_table, cargo_graph};

#[test]
fn crate_graph_matches_architecture_md() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap();
    let table = architecture_table(&std::fs::read_to_string(root.join("ARCHITECTURE.md")).unwrap()).unwrap();
    let graph = cargo_graph(root).unwrap();
    let mut problems = Vec::new();
    for name in graph.keys().filter(|n| !table.contains_key(*n)) {
        problems.push(format!("{name} is a workspace package without a row in ARCHITECTURE.md"));
    }
    for name in table.keys().filter(|n| !graph.contains_key(*n)) {
        problems.push(format!("ARCHITECTURE.md has a row for {name}, which is no workspace package"));
    }
    for (name, deps) in &graph {
        let Some(allowed) = table.get(name) else { continue };
        if deps != allowed {
            problems.push(format!(
                "{name}: Cargo.toml depends on {:?} (dev only: {:?}), ARCHITECTURE.md says {:?} (dev only: {:?})",
                deps.normal, deps.dev_only, allowed.normal, allowed.dev_only
            ));
        }
    }
    assert!(problems.is_empty(), "the crate graph drifted from ARCHITECTURE.md:\n{}", problems.join("\n"));
}
