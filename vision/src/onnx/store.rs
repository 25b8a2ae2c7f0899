//! The model store: a folder of model files with a `manifest.json` that records, per file, its
//! size, SHA-256, licence and the registry package it came from (written by
//! `scripts/models/fetch.py`). A file the manifest lists must have the listed size, so a
//! half-written or replaced file is caught before ONNX Runtime sees it.

use super::FETCH_COMMAND;
use crate::VisionError;
use serde::Deserialize;
use std::path::{Path, PathBuf};

/// One file of the store, as the manifest records it.
#[derive(Debug, Clone, PartialEq, Eq, Deserialize)]
pub struct ModelFile {
    /// File name inside the store.
    pub file: String,
    /// Size in bytes.
    pub bytes: u64,
    /// SHA-256 of the contents, lower-case hex.
    pub sha256: String,
    /// The licence the file is distributed under.
    pub licence: String,
    /// Where it came from (registry, package, version, path inside the package).
    pub source: String,
}

#[derive(Debug, Deserialize)]
struct Manifest {
    files: Vec<ModelFile>,
}

/// A folder of model files.
#[derive(Debug, Clone)]
pub struct ModelStore {
    dir: PathBuf,
}

impl ModelStore {
    /// `$FOLIO_MODELS_DIR`, or `folio/models` under the user's cache directory.
    pub fn in_user_cache_dir() -> Self {
        let dir = std::env::var_os("FOLIO_MODELS_DIR")
            .map(PathBuf::from)
            .or_else(|| dirs::cache_dir().map(|cache| cache.join("folio").join("models")))
            .unwrap_or_else(|| PathBuf::from("folio-models"));
        Self { dir }
    }

    /// A store in `dir`.
    pub fn at(dir: PathBuf) -> Self {
        Self { dir }
    }

    /// The store's folder.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// What the manifest records; empty when there is no manifest yet.
    pub fn manifest(&self) -> Result<Vec<ModelFile>, VisionError> {
        let path = self.dir.join("manifest.json");
        let text = match std::fs::read_to_string(&path) {
            Ok(text) => text,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Vec::new()),
            Err(source) => return Err(VisionError::Read { path, source }),
        };
        serde_json::from_str::<Manifest>(&text)
            .map(|manifest| manifest.files)
            .map_err(|e| VisionError::Model {
                path,
                problem: format!("unreadable manifest ({e}); run {FETCH_COMMAND} to rebuild it"),
            })
    }

    /// The path of model `file`, once it is known to be there whole. Errors name the file and
    /// the command that installs it.
    pub fn model_path(&self, file: &str) -> Result<PathBuf, VisionError> {
        let path = self.dir.join(file);
        let metadata = std::fs::metadata(&path).map_err(|_| VisionError::ModelMissing {
            path: path.clone(),
            fetch: FETCH_COMMAND,
        })?;
        if let Some(entry) = self.manifest()?.into_iter().find(|entry| entry.file == file) {
            if metadata.len() != entry.bytes {
                return Err(VisionError::Model {
                    path,
                    problem: format!(
                        "{} bytes where the manifest says {}; run {FETCH_COMMAND} to fetch it again",
                        metadata.len(),
                        entry.bytes
                    ),
                });
            }
        }
        Ok(path)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_missing_model_names_the_file_and_the_fetch_command() {
        let dir = tempfile::tempdir().expect("temp dir");
        let store = ModelStore::at(dir.path().to_path_buf());
        let message = store.model_path("u2netp.onnx").expect_err("missing").to_string();
        assert!(message.contains("u2netp.onnx"), "{message}");
        assert!(message.contains(FETCH_COMMAND), "{message}");
    }

    #[test]
    fn a_file_of_the_wrong_size_is_refused() {
        let dir = tempfile::tempdir().expect("temp dir");
        std::fs::write(dir.path().join("m.onnx"), b"half").expect("write");
        std::fs::write(
            dir.path().join("manifest.json"),
            r#"{"files": [{"file": "m.onnx", "bytes": 10, "sha256": "00", "licence": "MIT", "source": "test"}]}"#,
        )
        .expect("write");
        let store = ModelStore::at(dir.path().to_path_buf());
        let message = store.model_path("m.onnx").expect_err("wrong size").to_string();
        assert!(message.contains("4 bytes where the manifest says 10"), "{message}");
        std::fs::write(dir.path().join("m.onnx"), b"0123456789").expect("write");
        assert_eq!(store.model_path("m.onnx").expect("whole"), dir.path().join("m.onnx"));
    }
}
