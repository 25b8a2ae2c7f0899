//! `folio-calib homography`: a robust homography `dst ~ H · src` (contract in DESIGN.md); with
//! `--calibration` the camera → projector part of the cell's calibration.

use anyhow::Context;
use folio_calib::homography::HomographyParams;
use folio_calib::parts::projector::{homography_rows, projector_part, solve_projector};
use folio_calib::parts::update_calibration_file;
use folio_calib::pattern::PointPairs;
use folio_calib::provenance::provenance_now;
use folio_core::calibration::CameraPixels;
use serde::Serialize;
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

/// The widest or tallest projector resolution taken (twice 8K).
const MAX_PROJECTOR_SIDE_PX: u32 = 16_384;

/// Parses `1920x1080`.
fn parse_size(text: &str) -> Result<[u32; 2], String> {
    let (w, h) = text
        .split_once('x')
        .ok_or_else(|| format!("'{text}' is not WIDTHxHEIGHT"))?;
    let parse = |v: &str| match v.trim().parse::<u32>() {
        Ok(side) if (1..=MAX_PROJECTOR_SIDE_PX).contains(&side) => Ok(side),
        Ok(_) => Err(format!("'{text}': sides are 1 to {MAX_PROJECTOR_SIDE_PX} px")),
        Err(e) => Err(format!("'{text}': {e}")),
    };
    Ok([parse(w)?, parse(h)?])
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
    let pairs: PointPairs = super::read_json(&args.input)?;
    let params = HomographyParams {
        threshold_px: args.threshold_px,
        ..HomographyParams::default()
    };
    let estimate =
        solve_projector(&pairs, &params).with_context(|| format!("homography from {}", args.input.display()))?;
    let inliers = estimate.inliers.iter().filter(|&&keep| keep).count();
    tracing::info!(
        "{inliers} of {} correspondences are inliers; RMS {:.3} px",
        estimate.inliers.len(),
        estimate.rms_px
    );
    super::write_json(
        &args.output,
        &OutputFile {
            h: homography_rows(&estimate),
            inliers: estimate.inliers.clone(),
            rms_px: estimate.rms_px,
        },
    )?;
    if let (Some(path), Some(projector_size)) = (&args.calibration, args.projector_size) {
        let part = projector_part(
            &estimate,
            projector_size,
            CameraPixels::Raw,
            provenance_now(&[&args.input]),
        )?;
        update_calibration_file(path, |file| file.projector = Some(part))?;
    }
    Ok(())
}
