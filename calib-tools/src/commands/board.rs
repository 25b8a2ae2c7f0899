//! `folio-calib board`: a printable ChArUco board image, and the config file that matches it.

use anyhow::{bail, Context};
use folio_calib::board::{save_image, BoardSpec};
use opencv::prelude::*;
use std::path::{Path, PathBuf};

/// Print resolution the default pixel size is chosen for.
const DEFAULT_DPI: f64 = 300.0;

/// Millimetres per inch.
const MM_PER_INCH: f64 = 25.4;

/// Writes a printable ChArUco board image.
///
/// Without --config the default board (7x5 squares of 30 mm, 22 mm markers, DICT_5X5_100) is
/// drawn and its config is written next to the image (same name, .toml), for `intrinsics
/// --board`. Print the image at 100 % scale and measure a square: if it is not the configured
/// length, correct square_length_m and marker_length_m in the config.
#[derive(clap::Args)]
pub struct Args {
    /// Where to write the board image (PNG).
    #[arg(long)]
    out: PathBuf,
    /// Board config (TOML, see calib-tools/boards/charuco-7x5.toml); default: the 7x5 board.
    #[arg(long)]
    config: Option<PathBuf>,
    /// Pixels per chessboard square [default: the square's length at 300 dpi].
    #[arg(long)]
    px_per_square: Option<u32>,
    /// White margin around the board, pixels [default: half a square].
    #[arg(long)]
    margin_px: Option<u32>,
}

/// Draws the board and writes the image (and, for the default board, its config).
pub fn run(args: Args) -> anyhow::Result<()> {
    let spec = match &args.config {
        Some(path) => BoardSpec::load(path)?,
        None => BoardSpec::default(),
    };
    let square_mm = spec.square_length_m * 1000.0;
    let px_per_square = args
        .px_per_square
        .unwrap_or_else(|| (square_mm / MM_PER_INCH * DEFAULT_DPI).round() as u32);
    let margin_px = args.margin_px.unwrap_or(px_per_square / 2);
    let image = spec.render(px_per_square, margin_px)?;
    let config = match args.config {
        Some(_) => None,
        None => Some(default_config(&spec, &args.out)?),
    };
    save_image(&args.out, &image)?;
    if let Some((path, text)) = config {
        std::fs::write(&path, text).with_context(|| format!("cannot write {}", path.display()))?;
        eprintln!(
            "no --config given: drew the default board and wrote its config to {} (use it with `intrinsics --board`)",
            path.display()
        );
    }
    let dpi = f64::from(px_per_square) / square_mm * MM_PER_INCH;
    eprintln!(
        "wrote {} ({}x{} px): {}x{} squares; print at {dpi:.0} dpi (100 % scale) so a square measures {square_mm} mm",
        args.out.display(),
        image.cols(),
        image.rows(),
        spec.squares_x,
        spec.squares_y,
    );
    Ok(())
}

/// Where the default board's config goes (next to the image, `.toml`) and its text; refuses
/// to replace a different file there.
fn default_config(spec: &BoardSpec, image: &Path) -> anyhow::Result<(PathBuf, String)> {
    let path = image.with_extension("toml");
    let text = spec.to_toml()?;
    if let Ok(existing) = std::fs::read_to_string(&path) {
        if existing != text {
            bail!(
                "{} exists and is not the default board's config; pass it with --config or remove it",
                path.display()
            );
        }
    }
    Ok((path, text))
}
