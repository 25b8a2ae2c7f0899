//! A learned network's pooled template keypoints as a cache entry: the counts (points,
//! descriptor length, groups), each group's end, then x, y and score of every point, then the
//! descriptors.

use super::{f32s, push_f32s, push_u64, u64_at, CacheEntry};
use crate::learned::keypoints::{Keypoints, PooledKeypoints};
use crate::VisionError;
use opencv::core::Point2f;

/// Values stored per point: x, y, score.
const POINT_FIELDS: usize = 3;

impl CacheEntry for PooledKeypoints {
    const MAGIC: &'static [u8; 8] = b"FOLIOKP1";
    const EXTENSION: &'static str = "keypoints";

    fn encode(&self) -> Result<Vec<u8>, VisionError> {
        let Keypoints {
            points,
            scores,
            descriptors,
        } = &self.keypoints;
        let dim = descriptors.len().checked_div(points.len()).unwrap_or(0);
        let mut bytes =
            Vec::with_capacity(24 + 8 * self.groups.len() + 4 * (points.len() * POINT_FIELDS + descriptors.len()));
        push_u64(&mut bytes, points.len());
        push_u64(&mut bytes, dim);
        push_u64(&mut bytes, self.groups.len());
        for group in &self.groups {
            push_u64(&mut bytes, group.end);
        }
        push_f32s(&mut bytes, points.iter().zip(scores).flat_map(|(p, &s)| [p.x, p.y, s]));
        push_f32s(&mut bytes, descriptors.iter().copied());
        Ok(bytes)
    }

    fn decode(bytes: &[u8]) -> Option<Self> {
        let (count, dim, group_count) = (u64_at(bytes, 0)?, u64_at(bytes, 1)?, u64_at(bytes, 2)?);
        let ends = (0..group_count)
            .map(|g| u64_at(bytes, 3 + g))
            .collect::<Option<Vec<_>>>()?;
        let mut groups = Vec::with_capacity(ends.len());
        let mut start = 0;
        for end in ends {
            if end < start || end > count {
                return None;
            }
            groups.push(start..end);
            start = end;
        }
        if start != count {
            return None;
        }
        let values = count.checked_mul(POINT_FIELDS.checked_add(dim)?)?;
        let floats = f32s(bytes.get(8 * (3 + group_count)..)?, values)?;
        let (point_values, descriptors) = floats.split_at(count * POINT_FIELDS);
        let points = point_values
            .chunks_exact(POINT_FIELDS)
            .map(|p| Point2f::new(p[0], p[1]))
            .collect();
        let scores = point_values.chunks_exact(POINT_FIELDS).map(|p| p[2]).collect();
        Some(PooledKeypoints {
            keypoints: Keypoints {
                points,
                scores,
                descriptors: descriptors.to_vec(),
            },
            groups,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pooled() -> PooledKeypoints {
        PooledKeypoints {
            keypoints: Keypoints {
                points: vec![Point2f::new(1.5, 2.0), Point2f::new(30.0, 4.25), Point2f::new(7.0, 8.0)],
                scores: vec![0.9, 0.5, 0.25],
                descriptors: vec![0.6, 0.8, 1.0, 0.0, 0.0, -1.0],
            },
            groups: vec![0..2, 2..3],
        }
    }

    #[test]
    fn pooled_keypoints_come_back_as_they_were_written() {
        let written = pooled();
        let read = PooledKeypoints::decode(&written.encode().expect("encode")).expect("decode");
        assert_eq!(read.keypoints.points, written.keypoints.points);
        assert_eq!(read.keypoints.scores, written.keypoints.scores);
        assert_eq!(read.keypoints.descriptors, written.keypoints.descriptors);
        assert_eq!(read.groups, written.groups);
    }

    #[test]
    fn truncated_or_inconsistent_bytes_are_not_an_entry() {
        let bytes = pooled().encode().expect("encode");
        assert!(PooledKeypoints::decode(&bytes[..bytes.len() - 1]).is_none());
        assert!(PooledKeypoints::decode(&bytes[..20]).is_none());
        let mut groups_past_the_points = bytes.clone();
        groups_past_the_points[32..40].copy_from_slice(&9u64.to_le_bytes());
        assert!(PooledKeypoints::decode(&groups_past_the_points).is_none());
        let mut huge_group_count = bytes.clone();
        huge_group_count[16..24].copy_from_slice(&u64::MAX.to_le_bytes());
        assert!(PooledKeypoints::decode(&huge_group_count).is_none());
        let mut huge_count = bytes;
        huge_count[..8].copy_from_slice(&u64::MAX.to_le_bytes());
        assert!(PooledKeypoints::decode(&huge_count).is_none());
    }
}
