//! Stable entry ids and normalised task keys.

use sha2::{Digest, Sha256};

use crate::Source;

/// Stable id of an entry: lowercase hex of the first 16 bytes of
/// SHA-256(`"raap-entry-v1\0{source}\0{episode_id}\0{frame_index}"`).
///
/// Derived only from where the frame came from, so re-ingesting a dataset yields the same ids
/// (and duplicates collide instead of piling up). NUL separators keep fields from running together.
pub fn entry_id(source: Source, episode_id: &str, frame_index: u32) -> String {
    let mut h = Sha256::new();
    h.update(format!("raap-entry-v1\0{source}\0{episode_id}\0{frame_index}"));
    hex::encode(&h.finalize()[..16])
}

/// Words that carry no meaning for matching tasks.
const STOP_WORDS: [&str; 4] = ["the", "a", "an", "please"];

/// Normalised task text used to group and match tasks.
///
/// Lowercases, turns every non-alphanumeric character into a space, drops the words
/// "the", "a", "an" and "please", and joins the remaining words with single spaces.
/// `"Open the drawer."` → `"open drawer"`; `"  Pick up   a Mug!"` → `"pick up mug"`.
pub fn task_key(task: &str) -> String {
    let cleaned: String =
        task.chars().flat_map(char::to_lowercase).map(|c| if c.is_alphanumeric() { c } else { ' ' }).collect();
    cleaned.split_whitespace().filter(|w| !STOP_WORDS.contains(w)).collect::<Vec<_>>().join(" ")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn entry_id_is_stable() {
        // Computed once (and cross-checked with Python hashlib); changing it orphans every stored id.
        assert_eq!(entry_id(Source::DroidRlds, "ep_0001", 42), "cdc2592e571648bdd58a22849e30e102");
    }

    #[test]
    fn entry_id_differs_for_different_inputs() {
        let base = entry_id(Source::DroidRlds, "ep_0001", 42);
        assert_eq!(base.len(), 32);
        assert!(base.chars().all(|c| c.is_ascii_hexdigit() && !c.is_ascii_uppercase()));
        assert_ne!(base, entry_id(Source::DroidRaw, "ep_0001", 42));
        assert_ne!(base, entry_id(Source::DroidRlds, "ep_0002", 42));
        assert_ne!(base, entry_id(Source::DroidRlds, "ep_0001", 43));
        // Separator matters: ("ep_1", 23) must not equal ("ep_12", 3).
        assert_ne!(entry_id(Source::Sim, "ep_1", 23), entry_id(Source::Sim, "ep_12", 3));
    }

    #[test]
    fn task_key_examples() {
        assert_eq!(task_key("Open the drawer."), "open drawer");
        assert_eq!(task_key("  Pick up   a Mug!"), "pick up mug");
        assert_eq!(task_key("Please, close AN oven-door"), "close oven door");
        assert_eq!(task_key("theater anchor"), "theater anchor");
        assert_eq!(task_key("!!!"), "");
    }

    #[test]
    fn task_key_is_idempotent() {
        for t in ["Open the drawer.", "  Pick up   a Mug!", "Push button #2"] {
            assert_eq!(task_key(&task_key(t)), task_key(t));
        }
    }
}
