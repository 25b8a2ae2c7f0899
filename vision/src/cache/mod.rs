//! On-disk cache of template features, so that a template's features are computed once and
//! reused by later calls. An entry is keyed by the template's content hash and the method's
//! settings; a changed page or a changed setting is a different entry. A cache that cannot be
//! read or written is reported in the log and otherwise ignored: it never fails a locate.
//!
//! Two kinds of entry are stored, each behind its own magic: SIFT features
//! ([`sift_entry`]) and a learned network's pooled template keypoints ([`keypoints_entry`]).

mod keypoints_entry;
mod sift_entry;

use crate::learned::keypoints::PooledKeypoints;
use crate::sift::features::Features;
use crate::{Template, VisionError};
use sha2::{Digest, Sha256};
use std::io::Write;
use std::path::{Path, PathBuf};

/// Where cached template features live; `None` turns caching off.
#[derive(Debug, Clone)]
pub struct FeatureCache {
    dir: Option<PathBuf>,
}

impl FeatureCache {
    /// `$FOLIO_CACHE_DIR`, or `folio/features` under the user's cache directory
    /// (`~/.cache` on Linux); off when neither exists.
    pub fn in_user_cache_dir() -> Self {
        let dir = std::env::var_os("FOLIO_CACHE_DIR")
            .map(PathBuf::from)
            .or_else(|| dirs::cache_dir().map(|d| d.join("folio").join("features")));
        Self { dir }
    }

    /// A cache in `dir`.
    pub fn at(dir: PathBuf) -> Self {
        Self { dir: Some(dir) }
    }

    /// No caching: features are computed every time.
    pub fn disabled() -> Self {
        Self { dir: None }
    }

    /// The cached SIFT features of `template` for a method with the given settings, or, when
    /// there are none yet, the result of `compute`, which is then stored.
    pub fn features(
        &self,
        template: &Template,
        method_settings: &str,
        compute: impl FnOnce() -> Result<Features, VisionError>,
    ) -> Result<Features, VisionError> {
        self.entry(template, method_settings, compute)
    }

    /// The cached keypoints a learned network pooled from `template` for a method with the
    /// given settings, or, when there are none yet, the result of `compute`, which is then
    /// stored.
    pub fn keypoints(
        &self,
        template: &Template,
        method_settings: &str,
        compute: impl FnOnce() -> Result<PooledKeypoints, VisionError>,
    ) -> Result<PooledKeypoints, VisionError> {
        self.entry(template, method_settings, compute)
    }

    fn entry<T: CacheEntry>(
        &self,
        template: &Template,
        method_settings: &str,
        compute: impl FnOnce() -> Result<T, VisionError>,
    ) -> Result<T, VisionError> {
        let Some(dir) = &self.dir else {
            return compute();
        };
        let key: String = Sha256::digest(format!("{}\n{}", template.content_key, method_settings).as_bytes())
            .iter()
            .map(|b| format!("{b:02x}"))
            .collect();
        let path = dir.join(format!("{key}.{}", T::EXTENSION));
        if path.exists() {
            match read_entry(&path) {
                Ok(value) => return Ok(value),
                Err(error) => tracing::warn!("{error}; recomputing"),
            }
        }
        let value = compute()?;
        if let Err(error) = write_entry(&path, &value) {
            tracing::warn!("{error}; continuing without caching");
        }
        Ok(value)
    }
}

/// A value the cache stores: its bytes follow an 8-byte magic naming the kind and format.
trait CacheEntry: Sized {
    /// The first bytes of the file; a new format gets a new magic.
    const MAGIC: &'static [u8; 8];
    /// The file name's extension.
    const EXTENSION: &'static str;
    /// The bytes after the magic.
    fn encode(&self) -> Result<Vec<u8>, VisionError>;
    /// The value from the bytes after the magic; `None` when they are not one.
    fn decode(bytes: &[u8]) -> Option<Self>;
}

fn cache_error(path: &Path, problem: impl std::fmt::Display) -> VisionError {
    VisionError::Cache {
        path: path.to_path_buf(),
        problem: problem.to_string(),
    }
}

fn write_entry<T: CacheEntry>(path: &Path, value: &T) -> Result<(), VisionError> {
    let mut bytes = T::MAGIC.to_vec();
    bytes.extend(value.encode()?);
    let dir = path.parent().ok_or_else(|| cache_error(path, "has no parent folder"))?;
    std::fs::create_dir_all(dir).map_err(|e| cache_error(path, e))?;
    // Write to a temporary file first so that a reader never sees half an entry.
    let mut file = tempfile::NamedTempFile::new_in(dir).map_err(|e| cache_error(path, e))?;
    file.write_all(&bytes).map_err(|e| cache_error(path, e))?;
    file.persist(path).map_err(|e| cache_error(path, e))?;
    Ok(())
}

fn read_entry<T: CacheEntry>(path: &Path) -> Result<T, VisionError> {
    let bytes = std::fs::read(path).map_err(|e| cache_error(path, e))?;
    bytes
        .strip_prefix(T::MAGIC.as_slice())
        .and_then(T::decode)
        .ok_or_else(|| cache_error(path, "is truncated or not a Folio feature cache"))
}

/// Appends `value` as 8 little-endian bytes.
fn push_u64(bytes: &mut Vec<u8>, value: usize) {
    bytes.extend_from_slice(&(value as u64).to_le_bytes());
}

/// Appends each value as 4 little-endian bytes.
fn push_f32s(bytes: &mut Vec<u8>, values: impl IntoIterator<Item = f32>) {
    for value in values {
        bytes.extend_from_slice(&value.to_le_bytes());
    }
}

/// The `index`-th 8-byte little-endian count of `bytes`.
fn u64_at(bytes: &[u8], index: usize) -> Option<usize> {
    let field: [u8; 8] = bytes.get(index * 8..index * 8 + 8)?.try_into().ok()?;
    usize::try_from(u64::from_le_bytes(field)).ok()
}

/// `bytes` as little-endian floats; `None` unless exactly `count` of them.
fn f32s(bytes: &[u8], count: usize) -> Option<Vec<f32>> {
    if Some(bytes.len()) != count.checked_mul(4) {
        return None;
    }
    Some(
        bytes
            .chunks_exact(4)
            .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
            .collect(),
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sift::features::{extract_sift, SiftParams};
    use opencv::core::{self, Mat};
    use std::cell::Cell;

    fn template() -> Template {
        let path = Path::new(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../data/references/typewritten/form.png"
        ));
        Template::load(path).expect("template")
    }

    #[test]
    fn second_call_reads_the_cache_and_gets_the_same_features() {
        let dir = tempfile::tempdir().expect("tempdir");
        let cache = FeatureCache::at(dir.path().to_path_buf());
        let template = template();
        let computed = Cell::new(0);
        let compute = || {
            computed.set(computed.get() + 1);
            extract_sift(
                &template.gray,
                &Mat::default(),
                &SiftParams {
                    max_features: 500,
                    ..SiftParams::default()
                },
            )
        };
        let first = cache.features(&template, "sift v1", compute).expect("first");
        let second = cache.features(&template, "sift v1", compute).expect("second");
        assert_eq!(computed.get(), 1, "the second call must come from the cache");
        assert_eq!(first.keypoints, second.keypoints);
        let difference = core::norm2_def(&first.descriptors, &second.descriptors).expect("norm");
        assert_eq!(difference, 0.0);
        cache.features(&template, "sift v2", compute).expect("other settings");
        assert_eq!(computed.get(), 2, "other settings are another entry");
    }

    #[test]
    fn a_corrupt_entry_is_recomputed() {
        let dir = tempfile::tempdir().expect("tempdir");
        let cache = FeatureCache::at(dir.path().to_path_buf());
        let template = template();
        let params = SiftParams {
            max_features: 100,
            ..SiftParams::default()
        };
        cache
            .features(&template, "s", || {
                extract_sift(&template.gray, &Mat::default(), &params)
            })
            .expect("fill");
        for entry in std::fs::read_dir(dir.path()).expect("list") {
            std::fs::write(entry.expect("entry").path(), b"FOLIOFC1garbage").expect("corrupt");
        }
        let again = cache
            .features(&template, "s", || {
                extract_sift(&template.gray, &Mat::default(), &params)
            })
            .expect("again");
        assert!(again.len() >= 90);
    }
}
