//! The placement check by camera: after a fragment is put down, the frames before and after
//! differ where it now lies; that region, cut out of the frame after, is located in the
//! template again, and the table point under its centroid is compared with where the
//! template says that point belongs. Placed pieces touch (they tile the page), so the
//! difference, not segmentation, tells the new one from its neighbours.

use crate::cell_map::CellMap;
use crate::WorkcellError;
use folio_core::placement::PlacementError;
use folio_core::reconstruction::ReconstructionArea;
use folio_core::Similarity2;
use folio_vision::segment::instances::fragment_from_mask;
use folio_vision::segment::SegmentedFragment;
use nalgebra::{Point2, Vector2};
use opencv::core::{self, Mat, Point, Rect, Scalar, Size, CV_32SC1, CV_8UC1};
use opencv::imgproc;
use opencv::prelude::*;

/// Gray levels a pixel must change by to count as the placed fragment.
const CHANGE_LEVELS: f64 = 18.0;

/// Frame pixels along the template's x axis between the two points that give the angle.
const ANGLE_BASELINE_PX: f64 = 60.0;

/// The region of `after` that differs from `before` inside `region` (frame pixels): the
/// largest changed part, holes filled. `None` when nothing changed.
pub fn changed_fragment(before: &Mat, after: &Mat, region: Rect) -> Result<Option<SegmentedFragment>, WorkcellError> {
    let gray = |image: &Mat| -> Result<Mat, WorkcellError> {
        let mut gray = Mat::default();
        imgproc::cvt_color(&Mat::roi(image, region)?, &mut gray, imgproc::COLOR_BGR2GRAY, 0)?;
        Ok(gray)
    };
    let mut difference = Mat::default();
    core::absdiff(&gray(before)?, &gray(after)?, &mut difference)?;
    let mut smooth = Mat::default();
    imgproc::gaussian_blur_def(&difference, &mut smooth, Size::new(0, 0), 1.0)?;
    let mut changed = Mat::default();
    imgproc::threshold(&smooth, &mut changed, CHANGE_LEVELS, 255.0, imgproc::THRESH_BINARY)?;
    let kernel = imgproc::get_structuring_element(imgproc::MORPH_ELLIPSE, Size::new(5, 5), Point::new(-1, -1))?;
    let mut closed = Mat::default();
    imgproc::morphology_ex(
        &changed,
        &mut closed,
        imgproc::MORPH_CLOSE,
        &kernel,
        Point::new(-1, -1),
        2,
        core::BORDER_CONSTANT,
        Scalar::all(0.0),
    )?;
    let mut labels = Mat::default();
    let mut stats = Mat::default();
    let mut centroids = Mat::default();
    let parts =
        imgproc::connected_components_with_stats(&closed, &mut labels, &mut stats, &mut centroids, 8, CV_32SC1)?;
    let Some(largest) = (1..parts).max_by_key(|&k| stats.at_2d::<i32>(k, imgproc::CC_STAT_AREA).copied().unwrap_or(0))
    else {
        return Ok(None);
    };
    let stat = |what| stats.at_2d::<i32>(largest, what).copied();
    let bbox = Rect::new(
        stat(imgproc::CC_STAT_LEFT)?,
        stat(imgproc::CC_STAT_TOP)?,
        stat(imgproc::CC_STAT_WIDTH)?,
        stat(imgproc::CC_STAT_HEIGHT)?,
    );
    let mut mask = Mat::new_rows_cols_with_default(bbox.height, bbox.width, CV_8UC1, Scalar::all(0.0))?;
    for y in 0..bbox.height {
        for x in 0..bbox.width {
            if *labels.at_2d::<i32>(bbox.y + y, bbox.x + x)? == largest {
                *mask.at_2d_mut::<u8>(y, x)? = 255;
            }
        }
    }
    let filled = fill_holes(&mask)?;
    let in_frame = Rect::new(region.x + bbox.x, region.y + bbox.y, bbox.width, bbox.height);
    Ok(Some(fragment_from_mask(filled, in_frame)?))
}

/// `mask` with every hole (background not connected to its border) filled.
fn fill_holes(mask: &Mat) -> Result<Mat, WorkcellError> {
    let size = mask.size()?;
    let mut padded = Mat::default();
    core::copy_make_border(mask, &mut padded, 1, 1, 1, 1, core::BORDER_CONSTANT, Scalar::all(0.0))?;
    let mut flooded = padded.try_clone()?;
    imgproc::flood_fill(
        &mut flooded,
        Point::new(0, 0),
        Scalar::all(255.0),
        None,
        Scalar::all(0.0),
        Scalar::all(0.0),
        4,
    )?;
    let mut holes = Mat::default();
    core::bitwise_not(&flooded, &mut holes, &core::no_array())?;
    let mut filled = Mat::default();
    core::bitwise_or(&padded, &holes, &mut filled, &core::no_array())?;
    Ok(Mat::roi(&filled, Rect::new(1, 1, size.width, size.height))?.try_clone()?)
}

/// The error of a fragment located at `template_t_frame` (frame pixels to template pixels)
/// whose centroid the frame shows at `centroid`: where the table under it is against where
/// `area` puts that content, and how its template x axis lies against the area's.
pub fn placement_error(
    map: &CellMap,
    area: &ReconstructionArea,
    template_t_frame: &Similarity2,
    centroid: Point2<f64>,
) -> Result<PlacementError, WorkcellError> {
    let along = template_t_frame.inverse().apply_vector(Vector2::x()).normalize();
    let second = centroid + along * ANGLE_BASELINE_PX;
    let lies = (map.table_of_pixel(centroid)?, map.table_of_pixel(second)?);
    let belongs = |pixel: Point2<f64>| area.table_t_template.apply(template_t_frame.apply(pixel));
    let should = (belongs(centroid), belongs(second));
    let direction = |(a, b): (Point2<f64>, Point2<f64>)| (b - a).y.atan2((b - a).x);
    let turn = direction(lies) - direction(should);
    Ok(PlacementError {
        distance_mm: (lies.0 - should.0).norm() * 1e3,
        angle_deg: turn.sin().atan2(turn.cos()).to_degrees(),
    })
}
