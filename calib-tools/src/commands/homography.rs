//! `folio-calib homography`: a robust homography `dst ~ H · src` (contract in DESIGN.md); with
//! `--calibration` the camera → projector part of the cell's calibration.

use anyhow::Context;
use folio_calib::homography::{estimate_homography, HomographyParams};
use folio_calib::provenance::provenance_now;
use folio_core::calibration::ProjectorCalibration;
use nalgebra::Point2;
use serde::{Deserialize, Serialize};
use std::path::PathBuf;

/// Arguments of `folio-calib homography`.
#[derive(clap::Args)]
pub struct Args {
    /// `{"src": [[x, y], ...], "dst": [[u, v], ...]}` in pixels (for the projector: camera
    /// pixels in `src`, projector pixels in `dst`, as `folio-calib pattern detect` writes).
    #[arg(long)]
    input: PathBuf,
    /// Where to write `{"H": 3x3, "inliers": [bool, ...], "rms_px": e}`.
    #[arg(long)]
    output: PathBuf,
    /// Inlier threshold on the transfer error, in `dst` pixels.
    #[arg(long, default_value_t = HomographyParams::default().threshold_px)]
    threshold_px: f64,
    /// Also store the result as the camera → projector homography in this calibration file.
    #[arg(long, requires = "projector_size")]
    calibration: Option<PathBuf>,
    /// Projector resolution the pattern was drawn at, `WIDTHxHEIGHT` (with `--calibration`).
    #[arg(long, value_parser = parse_size)]
    projector_size: Option<[u32; 2]>,
}

/// Parses `1920x1080`.
fn parse_size(text: &str) -> Result<[u32; 2], String> {
    let (w, h) = text
        .split_once('x')
        .ok_or_else(|| format!("'{text}' is not WIDTHxHEIGHT"))?;
    let parse = |v: &str| v.trim().parse::<u32>().map_err(|e| format!("'{text}': {e}"));
    Ok([parse(w)?, parse(h)?])
}

#[derive(Deserialize)]
struct InputFile {
    src: Vec<[f64; 2]>,
    dst: Vec<[f64; 2]>,
}

#[derive(Serialize)]
struct OutputFile {
    #[serde(rename = "H")]
    h: [[f64; 3]; 3],
    inliers: Vec<bool>,
    rms_px: f64,
}

/// Estimates and writes the result.
pub fn run(args: Args) -> anyhow::Result<()> {
    let input: InputFile = super::read_json(&args.input)?;
    let to_points = |v: &[[f64; 2]]| v.iter().map(|&[x, y]| Point2::new(x, y)).collect::<Vec<_>>();
    let (src, dst) = (to_points(&input.src), to_points(&input.dst));
    let params = HomographyParams {
        threshold_px: args.threshold_px,
        ..HomographyParams::default()
    };
    let estimate = estimate_homography(&src, &dst, &params)
        .with_context(|| format!("homography from {}", args.input.display()))?;
    let inliers = estimate.inliers.iter().filter(|&&keep| keep).count();
    tracing::info!(
        "{inliers} of {} correspondences are inliers; RMS {:.3} px",
        src.len(),
        estimate.rms_px
    );
    let rows: [[f64; 3]; 3] = std::array::from_fn(|r| std::array::from_fn(|c| estimate.h[(r, c)]));
    super::write_json(
        &args.output,
        &OutputFile {
            h: rows,
            inliers: estimate.inliers.clone(),
            rms_px: estimate.rms_px,
        },
    )?;
    if let (Some(path), Some(projector_size)) = (&args.calibration, args.projector_size) {
        super::update_calibration_file(path, |file| {
            file.projector = Some(ProjectorCalibration {
                projector_h_camera: rows,
                projector_size,
                rms_px: estimate.rms_px,
                correspondences: src.len(),
                inliers,
                provenance: provenance_now(&[&args.input]),
            });
        })?;
    }
    Ok(())
}
