//! The small pictures the panes show: a fragment's cut-out, the template region it belongs
//! to, and the table as the camera sees it with the boxes, numbers and targets drawn.

use crate::session::view::Picture;
use folio_core::FragmentRecord;
use folio_workcell::pipeline::{Located, Pipeline};
use nalgebra::Point2;
use opencv::core::{Mat, Point, Rect, Scalar, Size, Vec3b, Vec4b};
use opencv::imgproc;
use opencv::prelude::*;

/// The table picture's width, pixels: enough for a large terminal's pane in half-blocks.
const TABLE_WIDTH: i32 = 320;

/// The grey a cut-out's transparent pixels are shown on.
const BACKDROP: [u8; 3] = [40, 40, 40];

/// `image` (8-bit BGR or BGRA) as an RGB picture at most `longest` pixels on its longer side;
/// a BGRA image's transparent pixels become the backdrop.
pub fn picture_of(image: &Mat, longest: i32) -> Result<Picture, String> {
    let small = shrunk(image, longest)?;
    let (width, height) = (small.cols(), small.rows());
    let mut rgb = Vec::with_capacity((width * height * 3).max(0) as usize);
    for y in 0..height {
        for x in 0..width {
            let pixel = match small.channels() {
                4 => {
                    let p = small.at_2d::<Vec4b>(y, x).map_err(|e| e.to_string())?;
                    let alpha = u16::from(p[3]);
                    let mix = |c: u8, b: u8| ((u16::from(c) * alpha + u16::from(b) * (255 - alpha)) / 255) as u8;
                    [mix(p[2], BACKDROP[0]), mix(p[1], BACKDROP[1]), mix(p[0], BACKDROP[2])]
                }
                3 => {
                    let p = small.at_2d::<Vec3b>(y, x).map_err(|e| e.to_string())?;
                    [p[2], p[1], p[0]]
                }
                n => return Err(format!("a picture of {n} channels cannot be shown")),
            };
            rgb.extend_from_slice(&pixel);
        }
    }
    Ok(Picture {
        width: u32::try_from(width).unwrap_or(0),
        height: u32::try_from(height).unwrap_or(0),
        rgb,
    })
}

/// `image` resized to at most `longest` pixels on its longer side (never enlarged).
fn shrunk(image: &Mat, longest: i32) -> Result<Mat, String> {
    let side = image.cols().max(image.rows());
    if side == 0 {
        return Err("an empty picture".into());
    }
    if side <= longest {
        return image.try_clone().map_err(|e| e.to_string());
    }
    let factor = f64::from(longest) / f64::from(side);
    let size = Size::new(
        ((f64::from(image.cols()) * factor).round() as i32).max(1),
        ((f64::from(image.rows()) * factor).round() as i32).max(1),
    );
    let mut out = Mat::default();
    imgproc::resize(image, &mut out, size, 0.0, 0.0, imgproc::INTER_AREA).map_err(|e| e.to_string())?;
    Ok(out)
}

/// The region of the template where `located` belongs (its box mapped by its pose).
pub fn target_region(pipeline: &Pipeline, located: &Located, longest: i32) -> Result<Picture, String> {
    let template = pipeline.template_image();
    let [x, y, w, h] = located.record.bbox;
    let corners = [(x, y), (x + w, y), (x + w, y + h), (x, y + h)].map(|(cx, cy)| {
        located
            .template_t_frame
            .apply(Point2::new(f64::from(cx), f64::from(cy)))
    });
    let min_x = corners
        .iter()
        .map(|p| p.x)
        .fold(f64::INFINITY, f64::min)
        .floor()
        .max(0.0) as i32;
    let min_y = corners
        .iter()
        .map(|p| p.y)
        .fold(f64::INFINITY, f64::min)
        .floor()
        .max(0.0) as i32;
    let max_x = (corners.iter().map(|p| p.x).fold(f64::NEG_INFINITY, f64::max).ceil() as i32).min(template.cols());
    let max_y = (corners.iter().map(|p| p.y).fold(f64::NEG_INFINITY, f64::max).ceil() as i32).min(template.rows());
    if max_x - min_x < 2 || max_y - min_y < 2 {
        return Err("the target lies outside the template".into());
    }
    let region =
        Mat::roi(template, Rect::new(min_x, min_y, max_x - min_x, max_y - min_y)).map_err(|e| e.to_string())?;
    picture_of(&region.try_clone().map_err(|e| e.to_string())?, longest)
}

/// The camera frame, shrunk for the table pane, with each fragment's box and number (green
/// while it waits, grey once placed) and each target (`targets`: fragment and frame pixel).
pub fn table_picture(
    frame: &Mat,
    fragments: &[FragmentRecord],
    targets: &[(usize, Point2<f64>)],
    placed: &[usize],
) -> Result<Picture, String> {
    let factor = f64::from(TABLE_WIDTH) / f64::from(frame.cols().max(1));
    let mut small = shrunk(frame, TABLE_WIDTH.max((f64::from(frame.rows()) * factor) as i32))?;
    let scaled = |v: f64| (v * factor).round() as i32;
    for fragment in fragments {
        let [x, y, w, h] = fragment.bbox;
        let colour = if placed.contains(&fragment.index) {
            Scalar::new(150.0, 150.0, 150.0, 0.0)
        } else {
            Scalar::new(60.0, 220.0, 60.0, 0.0)
        };
        let rect = Rect::new(
            scaled(f64::from(x)),
            scaled(f64::from(y)),
            scaled(f64::from(w)),
            scaled(f64::from(h)),
        );
        imgproc::rectangle(&mut small, rect, colour, 1, imgproc::LINE_8, 0).map_err(|e| e.to_string())?;
        imgproc::put_text(
            &mut small,
            &fragment.index.to_string(),
            Point::new(rect.x + 1, rect.y + 9),
            imgproc::FONT_HERSHEY_PLAIN,
            0.7,
            colour,
            1,
            imgproc::LINE_8,
            false,
        )
        .map_err(|e| e.to_string())?;
    }
    for (_, pixel) in targets {
        let centre = Point::new(scaled(pixel.x), scaled(pixel.y));
        imgproc::circle(
            &mut small,
            centre,
            3,
            Scalar::new(40.0, 180.0, 255.0, 0.0),
            1,
            imgproc::LINE_8,
            0,
        )
        .map_err(|e| e.to_string())?;
    }
    picture_of(&small, TABLE_WIDTH)
}
