//! Category names and the two definition tables: `definitions/motion segmentation/label.csv` (mask label
//! index → meaning, per category) and `definitions/task/task_definitions.csv` (task id → name, per category).
//!
//! Both CSVs have a header row, then one row per category: `Category ID` (`C5`), `Category` (`Bottle`),
//! then one column per label index from 1 (label.csv: `Lable 1..6` as the release spells it) or per task
//! from T1 (`T1..T6`). Columns are read by position, not header text; empty cells and `N/A` mean "none".

use std::collections::BTreeMap;
use std::io::Write;
use std::path::Path;

use raap_schemas::write_atomic;

use super::layout::{LABEL_CSV, TASK_CSV};
use crate::FormatError;

/// HOI4D's categories (C10, C15, C16, C19 are not in the release), named as the dataset's own code names them.
pub const CATEGORIES: [(u32, &str); 16] = [
    (1, "ToyCar"),
    (2, "Mug"),
    (3, "Laptop"),
    (4, "StorageFurniture"),
    (5, "Bottle"),
    (6, "Safe"),
    (7, "Bowl"),
    (8, "Bucket"),
    (9, "Scissors"),
    (11, "Pliers"),
    (12, "Kettle"),
    (13, "Knife"),
    (14, "TrashCan"),
    (17, "Lamp"),
    (18, "Stapler"),
    (20, "Chair"),
];

/// `Some("Bottle")` for 5.
pub fn category_name(category: u32) -> Option<&'static str> {
    CATEGORIES.iter().find(|(c, _)| *c == category).map(|(_, n)| *n)
}

/// One category's row of a definitions table: its display name and entries 1.. (index 0 = label/task 1).
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct CategoryRow {
    /// The `Category` column, e.g. `Toy Car` (the CSVs spell names with spaces).
    pub name: String,
    pub entries: Vec<Option<String>>,
}

impl CategoryRow {
    pub fn new(name: &str, entries: &[&str]) -> Self {
        CategoryRow { name: name.to_string(), entries: entries.iter().map(|e| Some(e.to_string())).collect() }
    }

    /// Entry `n` (1-based: label index or task number).
    pub fn get(&self, n: u32) -> Option<&str> {
        self.entries.get((n as usize).checked_sub(1)?)?.as_deref()
    }
}

/// Both tables, keyed by category number.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct Definitions {
    pub labels: BTreeMap<u32, CategoryRow>,
    pub tasks: BTreeMap<u32, CategoryRow>,
}

impl Definitions {
    /// Reads `<dir>/motion segmentation/label.csv` and `<dir>/task/task_definitions.csv`.
    pub fn load(dir: &Path) -> Result<Self, FormatError> {
        Ok(Definitions { labels: read_table(&dir.join(LABEL_CSV))?, tasks: read_table(&dir.join(TASK_CSV))? })
    }

    /// Writes both tables under `dir` (atomically each), creating the folders.
    pub fn write(&self, dir: &Path) -> Result<(), FormatError> {
        write_table(&dir.join(LABEL_CSV), &self.labels, "Lable")?;
        write_table(&dir.join(TASK_CSV), &self.tasks, "T")
    }

    /// Label meanings of a category: index 1.. → name.
    pub fn labels_of(&self, category: u32) -> Option<&CategoryRow> {
        self.labels.get(&category)
    }

    /// The task name of `C{category}` `T{task}`.
    pub fn task_name(&self, category: u32, task: u32) -> Option<&str> {
        self.tasks.get(&category)?.get(task)
    }

    /// Adds or checks one category's rows: a conflicting existing row is an error (the tables are shared by
    /// every sequence of a dataset), a missing one is added, and task entries fill gaps.
    pub fn merge(&mut self, category: u32, labels: &CategoryRow, task: u32, task_name: &str) -> Result<(), String> {
        match self.labels.get(&category) {
            Some(existing) if existing.entries != labels.entries => {
                return Err(format!(
                    "C{category} labels {:?} differ from existing {:?}",
                    labels.entries, existing.entries
                ));
            }
            Some(_) => {}
            None => {
                self.labels.insert(category, labels.clone());
            }
        }
        let row =
            self.tasks.entry(category).or_insert_with(|| CategoryRow { name: labels.name.clone(), entries: vec![] });
        let i = task.checked_sub(1).ok_or("task numbers start at 1")? as usize;
        if row.entries.len() <= i {
            row.entries.resize(i + 1, None);
        }
        match &row.entries[i] {
            Some(existing) if existing != task_name => {
                Err(format!("C{category} T{task} is {existing:?}, not {task_name:?}"))
            }
            _ => {
                row.entries[i] = Some(task_name.to_string());
                Ok(())
            }
        }
    }
}

fn read_table(path: &Path) -> Result<BTreeMap<u32, CategoryRow>, FormatError> {
    let mut reader = csv::ReaderBuilder::new()
        .flexible(true)
        .has_headers(true)
        .from_path(path)
        .map_err(|e| FormatError::layout(path, format!("cannot read CSV: {e}")))?;
    let mut out = BTreeMap::new();
    for (i, record) in reader.records().enumerate() {
        let line = i + 2;
        let record = record.map_err(|e| FormatError::layout(path, format!("line {line}: {e}")))?;
        let id = record.get(0).unwrap_or("").trim();
        if id.is_empty() {
            continue;
        }
        let category = id
            .strip_prefix('C')
            .and_then(|n| n.parse::<u32>().ok())
            .ok_or_else(|| FormatError::layout(path, format!("line {line}: Category ID {id:?} is not C<number>")))?;
        let entries = record
            .iter()
            .skip(2)
            .map(|e| e.trim())
            .map(|e| (!e.is_empty() && !e.eq_ignore_ascii_case("N/A")).then(|| e.to_string()))
            .collect::<Vec<_>>();
        let mut entries = entries;
        while entries.last().is_some_and(Option::is_none) {
            entries.pop();
        }
        let name = record.get(1).unwrap_or("").trim().to_string();
        out.insert(category, CategoryRow { name, entries });
    }
    Ok(out)
}

fn write_table(path: &Path, rows: &BTreeMap<u32, CategoryRow>, column: &str) -> Result<(), FormatError> {
    let width = rows.values().map(|r| r.entries.len()).max().unwrap_or(0).max(6);
    let mut w = csv::WriterBuilder::new().flexible(false).from_writer(Vec::new());
    let csv_err = |e: csv::Error| FormatError::layout(path, format!("CSV: {e}"));
    let mut header = vec!["Category ID".to_string(), "Category".to_string()];
    header.extend((1..=width).map(|i| if column == "T" { format!("T{i}") } else { format!("{column} {i}") }));
    w.write_record(&header).map_err(csv_err)?;
    // The task table marks missing tasks N/A; the label table leaves them empty (as the release does).
    let none = if column == "T" { "N/A" } else { "" };
    for (c, row) in rows {
        let mut rec = vec![format!("C{c}"), row.name.clone()];
        rec.extend((0..width).map(|i| row.entries.get(i).cloned().flatten().unwrap_or_else(|| none.to_string())));
        w.write_record(&rec).map_err(csv_err)?;
    }
    let bytes = w.into_inner().map_err(|e| FormatError::layout(path, format!("CSV: {e}")))?;
    let parent = path.parent().expect("definition paths have a folder");
    std::fs::create_dir_all(parent).map_err(|e| FormatError::io(parent, e))?;
    write_atomic(path, |f| f.write_all(&bytes)).map_err(|e| FormatError::io(path, e))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_the_release_layout() {
        let dir = tempfile::tempdir().unwrap();
        std::fs::create_dir_all(dir.path().join("motion segmentation")).unwrap();
        std::fs::create_dir_all(dir.path().join("task")).unwrap();
        // The release's header (with its spelling) and a row shape, written by hand.
        std::fs::write(
            dir.path().join(LABEL_CSV),
            "Category ID,Category,Lable 1,Lable 2,Lable 3,Lable 4,Lable 5,Lable 6\n\
             C4,Storage Furniture,Door,Right Hand,Body of the Cabinet,Drawer,Bottle,\n\
             C5,Bottle,Bottle,Right Hand,Mug,,,\n",
        )
        .unwrap();
        std::fs::write(
            dir.path().join(TASK_CSV),
            "Category ID,Category,T1,T2,T3,T4,T5,T6\nC3,Laptop,Pick and place,Open and close the display,N/A,N/A,N/A,N/A\n",
        )
        .unwrap();
        let d = Definitions::load(dir.path()).unwrap();
        let bottle = d.labels_of(5).unwrap();
        assert_eq!(
            (bottle.get(1), bottle.get(2), bottle.get(3), bottle.get(4)),
            (Some("Bottle"), Some("Right Hand"), Some("Mug"), None)
        );
        assert_eq!(d.labels_of(4).unwrap().get(4), Some("Drawer"));
        assert_eq!(d.task_name(3, 2), Some("Open and close the display"));
        assert_eq!(d.task_name(3, 3), None);
        assert_eq!(category_name(4), Some("StorageFurniture"));
        assert_eq!(category_name(10), None);
    }

    #[test]
    fn write_merge_and_read_back() {
        let dir = tempfile::tempdir().unwrap();
        let mut d = Definitions::default();
        let labels = CategoryRow::new("Bottle", &["Bottle", "Right Hand"]);
        d.merge(5, &labels, 1, "Pick and place").unwrap();
        d.merge(5, &labels, 3, "Put it in the drawer").unwrap();
        assert!(d.merge(5, &labels, 1, "Something else").is_err());
        assert!(d.merge(5, &CategoryRow::new("Bottle", &["Cap"]), 1, "Pick and place").is_err());
        d.write(dir.path()).unwrap();
        let back = Definitions::load(dir.path()).unwrap();
        assert_eq!(back, d);
        let text = std::fs::read_to_string(dir.path().join(TASK_CSV)).unwrap();
        assert!(
            text.starts_with("Category ID,Category,T1,T2,T3,T4,T5,T6\nC5,Bottle,Pick and place,N/A,Put it"),
            "{text}"
        );
    }

    #[test]
    fn bad_tables_name_the_file() {
        let dir = tempfile::tempdir().unwrap();
        let err = Definitions::load(dir.path()).unwrap_err();
        assert!(err.to_string().contains("label.csv"), "{err}");
        std::fs::create_dir_all(dir.path().join("motion segmentation")).unwrap();
        std::fs::write(dir.path().join(LABEL_CSV), "Category ID,Category,Lable 1\nBottle,Bottle,Bottle\n").unwrap();
        let err = Definitions::load(dir.path()).unwrap_err();
        assert!(err.to_string().contains("line 2") && err.to_string().contains("C<number>"), "{err}");
    }
}
