//! Helpers of the end-to-end tests in `tests/tests/`: the crate graph that ARCHITECTURE.md promises, read
//! from its table, and the one `cargo metadata` reports.

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

/// A crate's raap dependencies: `normal` (also build) and `dev_only`.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Deps {
    pub normal: BTreeSet<String>,
    pub dev_only: BTreeSet<String>,
}

/// ARCHITECTURE.md's table: package name → the raap crates it may depend on. A row's last cell lists short
/// names (`schemas, cli`, `—` for none); a name followed by `(dev only)` is a dev-dependency.
pub fn architecture_table(markdown: &str) -> Result<BTreeMap<String, Deps>, String> {
    let mut out = BTreeMap::new();
    for line in markdown.lines().filter(|l| l.starts_with("| `raap-")) {
        let cells: Vec<&str> = line.trim_matches('|').split('|').map(str::trim).collect();
        let [first, _owns, deps] = cells.as_slice() else {
            return Err(format!("a table row has {} cells, expected 3: {line}", cells.len()));
        };
        let name = first.split('`').nth(1).ok_or_else(|| format!("no `crate` name in {first:?}"))?.to_string();
        let mut d = Deps::default();
        for item in deps.split(',').map(str::trim).filter(|s| !s.is_empty() && *s != "—") {
            let (short, dev) = match item.strip_suffix("(dev only)") {
                Some(s) => (s.trim(), true),
                None => (item, false),
            };
            let full = format!("raap-{short}");
            if dev {
                d.dev_only.insert(full)
            } else {
                d.normal.insert(full)
            };
        }
        out.insert(name, d);
    }
    Ok(out)
}

/// The workspace's packages and their raap dependencies, from `cargo metadata` run in `root`.
pub fn cargo_graph(root: &Path) -> Result<BTreeMap<String, Deps>, String> {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let out = std::process::Command::new(cargo)
        .args(["metadata", "--format-version", "1", "--no-deps", "--offline"])
        .current_dir(root)
        .output()
        .map_err(|e| format!("cargo metadata: {e}"))?;
    if !out.status.success() {
        return Err(format!("cargo metadata: {}", String::from_utf8_lossy(&out.stderr)));
    }
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).map_err(|e| format!("cargo metadata JSON: {e}"))?;
    let mut graph = BTreeMap::new();
    for p in v["packages"].as_array().ok_or("cargo metadata: no packages")? {
        let mut d = Deps::default();
        let mut dev = BTreeSet::new();
        for dep in p["dependencies"].as_array().into_iter().flatten() {
            let name = dep["name"].as_str().unwrap_or_default();
            if !name.starts_with("raap-") {
                continue;
            }
            if dep["kind"].as_str() == Some("dev") {
                dev.insert(name.to_string());
            } else {
                d.normal.insert(name.to_string());
            }
        }
        d.dev_only = dev.difference(&d.normal).cloned().collect();
        graph.insert(p["name"].as_str().unwrap_or_default().to_string(), d);
    }
    Ok(graph)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_rows_with_none_and_dev_only() {
        let md = "| crate | owns | may depend on |\n|---|---|---|\n| `raap-a` (`a/`) | x | — |\n\
                  | `raap-b` (`b/`) | y, with a comma | a, c (dev only) |\n";
        let t = architecture_table(md).unwrap();
        assert!(t["raap-a"].normal.is_empty());
        assert_eq!(t["raap-b"].normal, BTreeSet::from(["raap-a".to_string()]));
        assert_eq!(t["raap-b"].dev_only, BTreeSet::from(["raap-c".to_string()]));
    }
}
