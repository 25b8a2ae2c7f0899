//! The two experiments of the robustness study: the fragment photographed at 10 rotations
//! (0° to 324° in 36° steps) and at 10 down-scalings (100 % to 10 %). Each condition is a
//! geometric transform of the (damaged) fragment image whose effect on the ground-truth pose
//! is known exactly.

use folio_core::Similarity2;
use folio_vision::warp::warp_by_pose;
use opencv::core::{self, Mat, Size};
use opencv::imgproc;
use opencv::prelude::*;
use serde::{Deserialize, Serialize};
use std::str::FromStr;

/// Which experiment.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Experiment {
    /// Rotations of 0°, 36°, ..., 324°.
    Rotation,
    /// Down-scalings to 100 %, 90 %, ..., 10 %.
    Scale,
}

impl Experiment {
    /// Both experiments, in report order.
    pub fn all() -> [Experiment; 2] {
        [Experiment::Rotation, Experiment::Scale]
    }

    /// The name used on the command line and in reports.
    pub fn name(self) -> &'static str {
        match self {
            Experiment::Rotation => "rotation",
            Experiment::Scale => "scale",
        }
    }

    /// The ten conditions: angles in degrees, or scale factors.
    pub fn values(self) -> Vec<f64> {
        match self {
            Experiment::Rotation => (0..10).map(|i| f64::from(i) * 36.0).collect(),
            Experiment::Scale => (0..10).map(|i| f64::from(10 - i) / 10.0).collect(),
        }
    }

    /// A condition as text: "36°" or "40 %".
    pub fn label(self, value: f64) -> String {
        match self {
            Experiment::Rotation => format!("{value:.0}°"),
            Experiment::Scale => format!("{:.0} %", value * 100.0),
        }
    }

    /// Applies a condition to a BGRA fragment (colour 0 outside the fragment). Returns the new
    /// image and `new_T_old`. Interpolation is done on premultiplied colour, so the edge keeps
    /// the paper's colour; down-scaling averages areas, as a camera's pixels do.
    pub fn apply(self, bgra: &Mat, value: f64) -> opencv::Result<(Mat, Similarity2)> {
        let mut alpha = Mat::default();
        core::extract_channel(bgra, &mut alpha, 3)?;
        let mut alpha_4 = Mat::default();
        core::merge(
            &core::Vector::<Mat>::from_iter([alpha.clone(), alpha.clone(), alpha.clone(), alpha]),
            &mut alpha_4,
        )?;
        let mut premultiplied = Mat::default();
        core::multiply(bgra, &alpha_4, &mut premultiplied, 1.0 / 255.0, -1)?;
        let mut out = Mat::default();
        let new_t_old = match self {
            Experiment::Scale => {
                imgproc::resize(
                    &premultiplied,
                    &mut out,
                    Size::new(0, 0),
                    value,
                    value,
                    imgproc::INTER_AREA,
                )?;
                Similarity2::resize_map((bgra.cols(), bgra.rows()), (out.cols(), out.rows()))
            }
            Experiment::Rotation => {
                let (new_t_old, (width, height)) =
                    Similarity2::rotation_to_fit(value.to_radians(), bgra.cols(), bgra.rows());
                out = warp_by_pose(
                    &premultiplied,
                    &new_t_old,
                    Size::new(width, height),
                    imgproc::INTER_LINEAR,
                    core::BORDER_CONSTANT,
                )?;
                new_t_old
            }
        };
        unpremultiply(&mut out)?;
        Ok((out, new_t_old))
    }
}

/// Divides colour by alpha where alpha is partial, undoing the premultiplication.
fn unpremultiply(bgra: &mut Mat) -> opencv::Result<()> {
    for pixel in bgra.data_bytes_mut()?.chunks_exact_mut(4) {
        let alpha = u32::from(pixel[3]);
        if alpha == 0 {
            pixel[..3].fill(0);
        } else if alpha < 255 {
            for channel in &mut pixel[..3] {
                *channel = ((u32::from(*channel) * 255 + alpha / 2) / alpha).min(255) as u8;
            }
        }
    }
    Ok(())
}

impl FromStr for Experiment {
    type Err = String;

    fn from_str(text: &str) -> Result<Self, String> {
        Experiment::all()
            .into_iter()
            .find(|e| e.name() == text)
            .ok_or_else(|| format!("unknown experiment '{text}' (rotation or scale)"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Point2;
    use opencv::core::Scalar;

    fn square_fragment() -> Mat {
        let mut image = Mat::new_rows_cols_with_default(60, 80, core::CV_8UC4, Scalar::all(0.0)).expect("mat");
        imgproc::rectangle(
            &mut image,
            core::Rect::new(10, 10, 50, 30),
            Scalar::new(200.0, 180.0, 160.0, 255.0),
            -1,
            imgproc::LINE_8,
            0,
        )
        .expect("draw");
        image
    }

    #[test]
    fn the_conditions_are_the_studys() {
        assert_eq!(
            Experiment::Rotation.values(),
            vec![0.0, 36.0, 72.0, 108.0, 144.0, 180.0, 216.0, 252.0, 288.0, 324.0]
        );
        let scales = Experiment::Scale.values();
        assert_eq!(scales.len(), 10);
        assert!((scales[0] - 1.0).abs() < 1e-12 && (scales[9] - 0.1).abs() < 1e-12);
    }

    #[test]
    fn rotation_moves_a_corner_where_the_transform_says() {
        let image = square_fragment();
        let (rotated, new_t_old) = Experiment::Rotation.apply(&image, 108.0).expect("rotate");
        // The rotated canvas holds all of the fragment's area (alpha above half is fragment).
        let mut alpha = Mat::default();
        core::extract_channel(&rotated, &mut alpha, 3).expect("alpha");
        let mut mask = Mat::default();
        imgproc::threshold(&alpha, &mut mask, 127.0, 255.0, imgproc::THRESH_BINARY).expect("threshold");
        let area = core::count_non_zero(&mask).expect("count");
        assert!((area - 1500).abs() < 60, "area {area}");
        // The fragment's centre pixel maps onto a fragment pixel of the new image.
        let p = new_t_old.apply(Point2::new(35.0, 25.0));
        let value = *alpha
            .at_2d::<u8>(p.y.round() as i32, p.x.round() as i32)
            .expect("pixel");
        assert_eq!(value, 255);
        // Colour at the edge is not darkened by the transparent background.
        let edge = rotated
            .at_2d::<core::Vec4b>(p.y.round() as i32, p.x.round() as i32)
            .expect("pixel");
        assert!(edge[0] >= 198);
    }

    #[test]
    fn scaling_shrinks_the_area_by_the_square() {
        let image = square_fragment();
        let (small, new_t_old) = Experiment::Scale.apply(&image, 0.5).expect("scale");
        assert_eq!((small.cols(), small.rows()), (40, 30));
        assert!((new_t_old.scale() - 0.5).abs() < 1e-9);
        let mut alpha = Mat::default();
        core::extract_channel(&small, &mut alpha, 3).expect("alpha");
        let area = core::count_non_zero(&alpha).expect("count");
        assert!((area - 375).abs() < 40, "area {area}");
    }
}
