//! Bearer tokens: a token file holds only SHA-256 hashes with a scope each (`read`, or `command` which also
//! reads); `token add` makes a random token, stores its hash and shows the token once.

use rand::RngCore;
use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};
use std::path::Path;

#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum Scope {
    Read,
    Command,
}

impl std::fmt::Display for Scope {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Scope::Read => "read",
            Scope::Command => "command",
        })
    }
}

/// One stored token: never the token itself.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TokenEntry {
    /// Public name of the token (the first 12 hex digits of its hash): logs and lease holders show it.
    pub id: String,
    pub scope: Scope,
    pub sha256: String,
    #[serde(default)]
    pub label: String,
}

#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct TokenFile {
    pub tokens: Vec<TokenEntry>,
}

#[derive(Debug, thiserror::Error)]
pub enum AuthError {
    #[error("{path}: {what}")]
    File { path: String, what: String },
}

fn file_err(path: &Path, what: impl ToString) -> AuthError {
    AuthError::File { path: path.display().to_string(), what: what.to_string() }
}

pub fn hash_token(token: &str) -> String {
    hex::encode(Sha256::digest(token.as_bytes()))
}

/// Equal-time comparison of two hex digests (no early exit on the first differing byte).
fn same(a: &str, b: &str) -> bool {
    a.len() == b.len() && a.bytes().zip(b.bytes()).fold(0u8, |acc, (x, y)| acc | (x ^ y)) == 0
}

impl TokenFile {
    /// Reads `path`; a missing file is an empty one (the first `token add` creates it).
    pub fn load(path: &Path) -> Result<Self, AuthError> {
        match std::fs::read_to_string(path) {
            Ok(text) => serde_json::from_str(&text).map_err(|e| file_err(path, format!("not a token file: {e}"))),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(Self::default()),
            Err(e) => Err(file_err(path, e)),
        }
    }

    /// Writes atomically (temporary file, then rename), readable by the owner only.
    pub fn save(&self, path: &Path) -> Result<(), AuthError> {
        let tmp = path.with_extension("tmp");
        let text = serde_json::to_string_pretty(self).map_err(|e| file_err(path, e))?;
        std::fs::write(&tmp, text).map_err(|e| file_err(&tmp, e))?;
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt;
            std::fs::set_permissions(&tmp, std::fs::Permissions::from_mode(0o600)).map_err(|e| file_err(&tmp, e))?;
        }
        std::fs::rename(&tmp, path).map_err(|e| file_err(path, e))
    }

    /// A new random token (256 bits): stored hashed, returned once.
    pub fn add(&mut self, scope: Scope, label: &str) -> (String, TokenEntry) {
        let mut bytes = [0u8; 32];
        rand::rng().fill_bytes(&mut bytes);
        let token = format!("raap_{}", hex::encode(bytes));
        let sha256 = hash_token(&token);
        let entry = TokenEntry { id: sha256[..12].to_string(), scope, sha256, label: label.into() };
        self.tokens.push(entry.clone());
        (token, entry)
    }

    /// The entry of a presented token.
    pub fn verify(&self, token: &str) -> Option<&TokenEntry> {
        let h = hash_token(token);
        let mut found = None;
        for e in &self.tokens {
            if same(&e.sha256, &h) {
                found = Some(e);
            }
        }
        found
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tokens_are_stored_hashed_and_verify_by_scope() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("tokens.json");
        let mut f = TokenFile::load(&path).unwrap();
        let (read, _) = f.add(Scope::Read, "viewer");
        let (cmd, e) = f.add(Scope::Command, "planner");
        f.save(&path).unwrap();
        let text = std::fs::read_to_string(&path).unwrap();
        assert!(!text.contains(&read) && !text.contains(&cmd), "the file holds no token");
        let f = TokenFile::load(&path).unwrap();
        assert_eq!(f.verify(&read).unwrap().scope, Scope::Read);
        assert_eq!(f.verify(&cmd).unwrap(), &e);
        assert!(f.verify("raap_00").is_none());
        assert!(f.verify(&cmd[..cmd.len() - 1]).is_none());
        assert!(Scope::Command > Scope::Read);
    }
}
