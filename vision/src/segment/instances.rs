//! From a foreground mask to separate fragments: pieces that touch are split, and each
//! piece becomes a [`SegmentedFragment`] with its mask, contours, centroid and bounding box.
//!
//! Touching fragments meet at a narrow neck (torn paper is roughly convex, so two pieces
//! pushed together touch over a few pixels). [`super::split`] finds each fragment's core in a
//! piece of the mask; where a piece holds several, OpenCV's watershed grows the cores back over
//! the piece along the image's edges, so the cut between two fragments follows the line where
//! their paper differs.

use super::split::{fragment_cores, SplitParams};
use super::SegmentedFragment;
use crate::VisionError;
use folio_core::fragment::{FragmentRecord, Outline};
use opencv::core::{self, Mat, Point, Rect, Scalar, Vector, CV_32SC1, CV_8UC1};
use opencv::imgproc;
use opencv::prelude::*;

/// Label of the table in the watershed markers.
const TABLE: i32 = 1;

/// Splits `mask` (`CV_8UC1`, 0/255) of `image` (BGR) into fragments of at least
/// `min_fragment_px` pixels, ordered top to bottom by centroid (numbered later, by
/// [`super::Segmenter::segment`], once the pieces that are table texture are dropped).
pub fn fragments_of(
    image: &Mat,
    mask: &Mat,
    split: SplitParams,
    min_fragment_px: i32,
) -> Result<Vec<SegmentedFragment>, VisionError> {
    let labels = split_touching(image, mask, split)?;
    let mut fragments = Vec::new();
    let label_px = labels.data_typed::<i32>()?;
    let width = mask.cols() as usize;
    let highest = label_px.iter().copied().max().unwrap_or(TABLE);
    let mut boxes = vec![None::<(i32, i32, i32, i32, i64)>; (highest + 1).max(0) as usize];
    for (i, &label) in label_px.iter().enumerate() {
        if label <= TABLE {
            continue;
        }
        let (x, y) = ((i % width) as i32, (i / width) as i32);
        let entry = boxes[label as usize].get_or_insert((x, y, x, y, 0));
        *entry = (
            entry.0.min(x),
            entry.1.min(y),
            entry.2.max(x),
            entry.3.max(y),
            entry.4 + 1,
        );
    }
    for (label, entry) in boxes.iter().enumerate() {
        let Some((x0, y0, x1, y1, area)) = *entry else {
            continue;
        };
        if area < i64::from(min_fragment_px) {
            continue;
        }
        let bbox = Rect::new(x0, y0, x1 - x0 + 1, y1 - y0 + 1);
        fragments.push(fragment_from_label(&labels, label as i32, bbox)?);
    }
    sort_top_to_bottom(&mut fragments);
    Ok(fragments)
}

/// Orders `fragments` top to bottom by centroid, left to right where level.
pub(super) fn sort_top_to_bottom(fragments: &mut [SegmentedFragment]) {
    fragments.sort_by(|a, b| {
        a.record.centroid[1]
            .total_cmp(&b.record.centroid[1])
            .then(a.record.centroid[0].total_cmp(&b.record.centroid[0]))
    });
}

/// A label map (`CV_32SC1`): [`TABLE`] on the table, 2, 3, … on the separate fragments.
fn split_touching(image: &Mat, mask: &Mat, params: SplitParams) -> Result<Mat, VisionError> {
    let mut distance = Mat::default();
    imgproc::distance_transform_def(mask, &mut distance, imgproc::DIST_L2, imgproc::DIST_MASK_5)?;
    let mut pieces = Mat::default();
    let mut stats = Mat::default();
    let mut centroids = Mat::default();
    let piece_count =
        imgproc::connected_components_with_stats(mask, &mut pieces, &mut stats, &mut centroids, 8, core::CV_32S)?;
    let width = mask.cols() as usize;
    let mut labels =
        Mat::new_rows_cols_with_default(mask.rows(), mask.cols(), CV_32SC1, Scalar::all(f64::from(TABLE)))?;
    let distance_px = distance.data_typed::<f32>()?;
    let piece_px = pieces.data_typed::<i32>()?;
    let mut next_label = TABLE + 1;
    for piece in 1..piece_count {
        let stat = |field| stats.at_2d::<i32>(piece, field).map(|v| *v as usize);
        let (x0, y0) = (stat(imgproc::CC_STAT_LEFT)?, stat(imgproc::CC_STAT_TOP)?);
        let (w, h) = (stat(imgproc::CC_STAT_WIDTH)?, stat(imgproc::CC_STAT_HEIGHT)?);
        let mut local_distance = vec![0.0f32; w * h];
        let mut pixels = Vec::new();
        for y in 0..h {
            for x in 0..w {
                let i = (y0 + y) * width + x0 + x;
                if piece_px[i] == piece {
                    local_distance[y * w + x] = distance_px[i];
                    pixels.push((y * w + x) as u32);
                }
            }
        }
        let cores = fragment_cores(&local_distance, w, h, pixels.clone(), params);
        let roi = Rect::new(x0 as i32, y0 as i32, w as i32, h as i32);
        let local_labels = if cores.len() <= 1 {
            let mut local = vec![0i32; w * h];
            for &p in &pixels {
                local[p as usize] = next_label;
            }
            next_label += 1;
            local
        } else {
            let local = flood_from_cores(image, roi, &pixels, &cores, next_label)?;
            next_label += cores.len() as i32;
            local
        };
        let label_px = labels.data_typed_mut::<i32>()?;
        for &p in &pixels {
            let (x, y) = (p as usize % w, p as usize / w);
            label_px[(y0 + y) * width + x0 + x] = local_labels[p as usize];
        }
    }
    Ok(labels)
}

/// Labels of the piece's pixels inside `roi` when it holds several fragments: OpenCV's
/// watershed grows the cores (labelled `first_label`, `first_label + 1`, …) over the piece
/// along the image's edges.
fn flood_from_cores(
    image: &Mat,
    roi: Rect,
    pixels: &[u32],
    cores: &[Vec<u32>],
    first_label: i32,
) -> Result<Vec<i32>, VisionError> {
    let crop = Mat::roi(image, roi)?.try_clone()?;
    let mut markers = Mat::new_rows_cols_with_default(roi.height, roi.width, CV_32SC1, Scalar::all(f64::from(TABLE)))?;
    let mut in_piece = vec![0u8; (roi.width * roi.height) as usize];
    {
        let marker_px = markers.data_typed_mut::<i32>()?;
        for &p in pixels {
            marker_px[p as usize] = 0;
            in_piece[p as usize] = 255;
        }
        for (k, core) in cores.iter().enumerate() {
            for &p in core {
                marker_px[p as usize] = first_label + k as i32;
            }
        }
    }
    imgproc::watershed(&crop, &mut markers)?;
    assign_watershed_lines(&mut markers, &in_piece)?;
    Ok(markers.data_typed::<i32>()?.to_vec())
}

/// Watershed marks the lines between regions with -1; a line pixel on the paper goes to a
/// neighbouring fragment, one on the table to the table.
fn assign_watershed_lines(markers: &mut Mat, mask_px: &[u8]) -> Result<(), VisionError> {
    let (width, height) = (markers.cols() as usize, markers.rows() as usize);
    let marker_px = markers.data_typed_mut::<i32>()?;
    for i in 0..marker_px.len() {
        if marker_px[i] >= 0 {
            continue;
        }
        if mask_px[i] == 0 {
            marker_px[i] = TABLE;
            continue;
        }
        let (x, y) = (i % width, i / width);
        let mut neighbour = TABLE;
        for (dx, dy) in [
            (-1i64, 0i64),
            (1, 0),
            (0, -1),
            (0, 1),
            (-1, -1),
            (1, 1),
            (-1, 1),
            (1, -1),
        ] {
            let (nx, ny) = (x as i64 + dx, y as i64 + dy);
            if nx < 0 || ny < 0 || nx >= width as i64 || ny >= height as i64 {
                continue;
            }
            let label = marker_px[ny as usize * width + nx as usize];
            if label > TABLE {
                neighbour = label;
                break;
            }
        }
        marker_px[i] = neighbour;
    }
    Ok(())
}

fn fragment_from_label(labels: &Mat, label: i32, bbox: Rect) -> Result<SegmentedFragment, VisionError> {
    let label_px = labels.data_typed::<i32>()?;
    let width = labels.cols() as usize;
    let mut mask = Mat::new_rows_cols_with_default(bbox.height, bbox.width, CV_8UC1, Scalar::all(0.0))?;
    {
        let mask_px = mask.data_bytes_mut()?;
        let (x0, y0, w) = (bbox.x as usize, bbox.y as usize, bbox.width as usize);
        for y in 0..bbox.height as usize {
            let row = &label_px[(y0 + y) * width + x0..(y0 + y) * width + x0 + w];
            for (x, &value) in row.iter().enumerate() {
                if value == label {
                    mask_px[y * w + x] = 255;
                }
            }
        }
    }
    fragment_from_mask(mask, bbox)
}

/// The fragment whose mask is `mask` (`CV_8UC1`, 255 on the fragment), which covers `bbox` of
/// the image: its area, centroid and contours (numbered 0, of no frame, until the caller
/// says).
pub fn fragment_from_mask(mask: Mat, bbox: Rect) -> Result<SegmentedFragment, VisionError> {
    let mut area = 0u64;
    let (mut sum_x, mut sum_y) = (0.0f64, 0.0f64);
    let w = bbox.width as usize;
    for (i, _) in mask.data_bytes()?.iter().enumerate().filter(|(_, &value)| value != 0) {
        area += 1;
        sum_x += (i % w) as f64;
        sum_y += (i / w) as f64;
    }
    let mut contours = Vector::<Vector<Point>>::new();
    let mut hierarchy = Mat::default();
    imgproc::find_contours_with_hierarchy(
        &mask,
        &mut contours,
        &mut hierarchy,
        imgproc::RETR_CCOMP,
        imgproc::CHAIN_APPROX_NONE,
        Point::new(bbox.x, bbox.y),
    )?;
    let mut outer: Vec<[i32; 2]> = Vec::new();
    let mut inner = Vec::new();
    for (k, contour) in contours.iter().enumerate() {
        let points: Vec<[i32; 2]> = contour.iter().map(|p| [p.x, p.y]).collect();
        let parent = hierarchy.at_2d::<core::Vec4i>(0, k as i32)?[3];
        if parent >= 0 {
            inner.push(points);
        } else if points.len() > outer.len() {
            outer = points;
        }
    }
    let area_f = area.max(1) as f64;
    Ok(SegmentedFragment {
        // The number and the frame are given once every fragment of the frame is known.
        record: FragmentRecord {
            index: 0,
            outline: Outline { outer, holes: inner },
            centroid: [f64::from(bbox.x) + sum_x / area_f, f64::from(bbox.y) + sum_y / area_f],
            bbox: [bbox.x, bbox.y, bbox.width, bbox.height],
            area_px: area,
            source: String::new(),
        },
        mask,
    })
}
