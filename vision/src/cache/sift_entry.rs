//! SIFT features as a cache entry: the count and descriptor length, then x, y, size and angle
//! of every keypoint, then the descriptor rows.

use super::{f32s, push_f32s, push_u64, u64_at, CacheEntry};
use crate::sift::features::{Features, Keypoint};
use crate::VisionError;
use opencv::core::{self, Mat};
use opencv::prelude::*;

/// Values stored per keypoint: x, y, size, angle.
const KEYPOINT_FIELDS: usize = 4;

impl CacheEntry for Features {
    const MAGIC: &'static [u8; 8] = b"FOLIOFC1";
    const EXTENSION: &'static str = "features";

    fn encode(&self) -> Result<Vec<u8>, VisionError> {
        let columns = if self.is_empty() {
            0
        } else {
            self.descriptors.cols() as usize
        };
        let mut bytes = Vec::with_capacity(16 + self.len() * (KEYPOINT_FIELDS + columns) * 4);
        push_u64(&mut bytes, self.len());
        push_u64(&mut bytes, columns);
        push_f32s(
            &mut bytes,
            self.keypoints.iter().flat_map(|k| [k.x, k.y, k.size, k.angle]),
        );
        if !self.is_empty() {
            push_f32s(&mut bytes, self.descriptors.data_typed::<f32>()?.iter().copied());
        }
        Ok(bytes)
    }

    fn decode(bytes: &[u8]) -> Option<Self> {
        let (count, columns) = (u64_at(bytes, 0)?, u64_at(bytes, 1)?);
        let floats = f32s(
            bytes.get(16..)?,
            count.checked_mul(KEYPOINT_FIELDS.checked_add(columns)?)?,
        )?;
        let (keypoint_values, descriptor_values) = floats.split_at(count * KEYPOINT_FIELDS);
        let keypoints = keypoint_values
            .chunks_exact(KEYPOINT_FIELDS)
            .map(|k| Keypoint {
                x: k[0],
                y: k[1],
                size: k[2],
                angle: k[3],
            })
            .collect();
        let descriptors = if count == 0 {
            Mat::default()
        } else {
            let rows = i32::try_from(count).ok()?;
            let cols = i32::try_from(columns).ok()?;
            Mat::new_rows_cols_with_data(rows, cols, descriptor_values)
                .ok()?
                .try_clone()
                .ok()?
        };
        debug_assert!(descriptors.empty() || descriptors.typ() == core::CV_32F);
        Some(Features { keypoints, descriptors })
    }
}
