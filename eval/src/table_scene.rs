//! Synthetic camera views of fragments lying on a table, with the truth of which pixel belongs
//! to which fragment, for measuring segmentation.
//!
//! A scene is what the camera over the detection area sees: a textured table (wood, felt or
//! linoleum) under uneven light, with 5 to 20 fragments torn from the reference pages (the
//! fragment generator of [`crate::tear`], at the camera's scale), each turned to a random angle.
//! Some fragments are pushed against another until they touch (adjacent pixels), some until a
//! gap of 2–6 px is left, the rest lie apart. Each casts a soft shadow away from the light.
//! The view is then blurred a little (optics) and gets sensor noise.

use crate::documents::{discover_documents, load_page};
use crate::noise::fractal_noise;
use crate::tear::{cut_fragments, TearParams};
use crate::EvalError;
use opencv::core::{self, Mat, Point2f, Scalar, Size, CV_32FC1, CV_32FC3, CV_32SC1, CV_8UC1, CV_8UC3};
use opencv::imgproc;
use opencv::prelude::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use std::path::Path;

/// Settings of the scene generator.
#[derive(Debug, Clone, PartialEq)]
pub struct SceneParams {
    /// Image width in pixels (default 1920).
    pub width: i32,
    /// Image height in pixels (default 1080).
    pub height: i32,
    /// Camera resolution on the table, pixels per cm (default 30: a 64 × 36 cm field).
    pub px_per_cm: f64,
    /// Fewest fragments in a scene (default 5).
    pub min_fragments: usize,
    /// Most fragments in a scene (default 20).
    pub max_fragments: usize,
    /// Chance that a fragment is pushed against another until they touch (default 0.3).
    pub touching_chance: f64,
    /// Chance that it is pushed to within 2–6 px of another (default 0.3).
    pub nearly_touching_chance: f64,
    /// Bare table left along the image border, pixels (default 60).
    pub margin_px: i32,
    /// Smallest gap between fragments that lie apart, pixels (default 15).
    pub apart_px: f64,
    /// Standard deviation of the sensor noise, 8-bit units (default 2.5).
    pub noise_sigma: f64,
}

impl Default for SceneParams {
    fn default() -> Self {
        Self {
            width: 1920,
            height: 1080,
            px_per_cm: 30.0,
            min_fragments: 5,
            max_fragments: 20,
            touching_chance: 0.3,
            nearly_touching_chance: 0.3,
            margin_px: 60,
            apart_px: 15.0,
            noise_sigma: 2.5,
        }
    }
}

/// A rendered scene and its truth.
pub struct TableScene {
    /// The camera image, BGR `CV_8UC3`.
    pub image: Mat,
    /// `CV_32SC1`: 0 on the table, k on fragment k (1-based). A pixel is paper where the
    /// fragment's alpha is at least one half.
    pub labels: Mat,
    /// Number of fragments.
    pub fragment_count: usize,
    /// Fragments placed touching another.
    pub touching: usize,
    /// Fragments placed within 2–6 px of another.
    pub nearly_touching: usize,
}

/// The pages a scene's fragments are torn from, loaded at the camera's scale.
pub struct ScenePages {
    pages: Vec<Mat>,
}

impl ScenePages {
    /// Every reference page under `dir` (see [`crate::documents`]), its longer side made 29.7 cm
    /// (A4) at the camera's `px_per_cm`.
    pub fn from_references(dir: &Path, px_per_cm: f64) -> Result<Self, EvalError> {
        let page_px = (29.7 * px_per_cm).round() as i32;
        let pages = discover_documents(dir)?
            .iter()
            .map(|document| load_page(document, page_px))
            .collect::<Result<Vec<_>, _>>()?;
        Self::new(pages)
    }

    /// The given BGR pages, already at the camera's scale.
    pub fn new(pages: Vec<Mat>) -> Result<Self, EvalError> {
        if pages.is_empty() {
            return Err(EvalError::Config("a table scene needs at least one page".into()));
        }
        Ok(Self { pages })
    }
}

#[derive(Clone, Copy)]
enum Placement {
    Apart,
    Touching,
    NearlyTouching(f64),
}

/// One fragment ready to lay down: colour, alpha in [0, 1], and its pixels with alpha > 0.
struct Piece {
    bgr: Mat,
    alpha: Mat,
    occupied: Vec<(i32, i32)>,
    width: i32,
    height: i32,
}

/// Renders scene number `seed`.
pub fn render_scene(pages: &ScenePages, seed: u64, params: &SceneParams) -> Result<TableScene, EvalError> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let count = rng.gen_range(params.min_fragments..=params.max_fragments.max(params.min_fragments));
    let (width, height) = (params.width, params.height);
    let mut occupancy = Mat::new_rows_cols_with_default(height, width, CV_8UC1, Scalar::all(0.0))?;
    let mut placed: Vec<(Piece, i32, i32)> = Vec::new();
    let (mut touching, mut nearly_touching) = (0, 0);
    for k in 0..count {
        let piece = tear_piece(pages, &mut rng, seed * 1000 + k as u64, params)?;
        let wanted = if placed.is_empty() {
            Placement::Apart
        } else {
            let draw: f64 = rng.gen();
            if draw < params.touching_chance {
                Placement::Touching
            } else if draw < params.touching_chance + params.nearly_touching_chance {
                Placement::NearlyTouching(rng.gen_range(2.0..=6.0))
            } else {
                Placement::Apart
            }
        };
        let gaps = gap_map(&occupancy)?;
        let spot = match wanted {
            Placement::Apart => None,
            Placement::Touching => push_against(&piece, &placed, &gaps, 1.0, params, &mut rng)?,
            Placement::NearlyTouching(gap) => push_against(&piece, &placed, &gaps, gap + 1.0, params, &mut rng)?,
        };
        let spot = match spot {
            Some(spot) => {
                match wanted {
                    Placement::Touching => touching += 1,
                    Placement::NearlyTouching(_) => nearly_touching += 1,
                    Placement::Apart => {}
                }
                Some(spot)
            }
            None => place_apart(&piece, &gaps, params, &mut rng)?,
        };
        let Some((x, y)) = spot else {
            continue; // The table is full.
        };
        for &(px, py) in &piece.occupied {
            *occupancy.at_2d_mut::<u8>(y + py, x + px)? = 255;
        }
        placed.push((piece, x, y));
    }
    let image = compose(&placed, &mut rng, params)?;
    let mut labels = Mat::new_rows_cols_with_default(height, width, CV_32SC1, Scalar::all(0.0))?;
    for (k, (piece, x, y)) in placed.iter().enumerate() {
        for &(px, py) in &piece.occupied {
            if *piece.alpha.at_2d::<f32>(py, px)? >= 0.5 {
                *labels.at_2d_mut::<i32>(y + py, x + px)? = k as i32 + 1;
            }
        }
    }
    Ok(TableScene {
        image,
        labels,
        fragment_count: placed.len(),
        touching,
        nearly_touching,
    })
}

fn tear_piece(pages: &ScenePages, rng: &mut ChaCha8Rng, seed: u64, params: &SceneParams) -> Result<Piece, EvalError> {
    let page = &pages.pages[rng.gen_range(0..pages.pages.len())];
    let tear = TearParams {
        page_area_cm2: f64::from(page.cols()) * f64::from(page.rows()) / params.px_per_cm.powi(2),
        ..TearParams::default()
    };
    let fragment = cut_fragments(page, 1, seed, &tear)?
        .pop()
        .ok_or_else(|| EvalError::Config("the fragment generator returned nothing".into()))?;
    // Turn the fragment to a random angle on a canvas big enough for any angle.
    let (w, h) = (fragment.rgba.cols(), fragment.rgba.rows());
    let side = f64::from(w).hypot(f64::from(h)).ceil() as i32 + 2;
    let angle: f64 = rng.gen_range(0.0..360.0);
    let mut turn = imgproc::get_rotation_matrix_2d(Point2f::new(w as f32 / 2.0, h as f32 / 2.0), angle, 1.0)?;
    *turn.at_2d_mut::<f64>(0, 2)? += f64::from(side - w) / 2.0;
    *turn.at_2d_mut::<f64>(1, 2)? += f64::from(side - h) / 2.0;
    let mut turned = Mat::default();
    imgproc::warp_affine(
        &fragment.rgba,
        &mut turned,
        &turn,
        Size::new(side, side),
        imgproc::INTER_LINEAR,
        core::BORDER_CONSTANT,
        Scalar::all(0.0),
    )?;
    let mut channels = core::Vector::<Mat>::new();
    core::split(&turned, &mut channels)?;
    let mut alpha = Mat::default();
    channels.get(3)?.convert_to(&mut alpha, CV_32FC1, 1.0 / 255.0, 0.0)?;
    let mut bgr = Mat::default();
    imgproc::cvt_color_def(&turned, &mut bgr, imgproc::COLOR_BGRA2BGR)?;
    let mut occupied = Vec::new();
    for y in 0..side {
        for x in 0..side {
            if *alpha.at_2d::<f32>(y, x)? > 0.0 {
                occupied.push((x, y));
            }
        }
    }
    Ok(Piece {
        bgr,
        alpha,
        occupied,
        width: side,
        height: side,
    })
}

/// Distance of every pixel from the nearest occupied one (1 next to it), `CV_32FC1`.
fn gap_map(occupancy: &Mat) -> Result<Mat, EvalError> {
    let mut free = Mat::default();
    core::bitwise_not_def(occupancy, &mut free)?;
    let mut distance = Mat::default();
    imgproc::distance_transform_def(&free, &mut distance, imgproc::DIST_L2, imgproc::DIST_MASK_PRECISE)?;
    Ok(distance)
}

/// The smallest distance to occupied pixels over the piece placed at (x, y); `None` when the
/// piece would leave the area inside the margin.
fn clearance(piece: &Piece, gaps: &Mat, x: i32, y: i32, params: &SceneParams) -> Result<Option<f32>, EvalError> {
    let m = params.margin_px;
    if x < m || y < m || x + piece.width > params.width - m || y + piece.height > params.height - m {
        return Ok(None);
    }
    let mut least = f32::INFINITY;
    for &(px, py) in &piece.occupied {
        least = least.min(*gaps.at_2d::<f32>(y + py, x + px)?);
    }
    Ok(Some(least))
}

fn place_apart(
    piece: &Piece,
    gaps: &Mat,
    params: &SceneParams,
    rng: &mut ChaCha8Rng,
) -> Result<Option<(i32, i32)>, EvalError> {
    let m = params.margin_px;
    if params.width - 2 * m <= piece.width || params.height - 2 * m <= piece.height {
        return Ok(None);
    }
    for _ in 0..300 {
        let x = rng.gen_range(m..params.width - m - piece.width);
        let y = rng.gen_range(m..params.height - m - piece.height);
        if clearance(piece, gaps, x, y, params)?.is_some_and(|c| f64::from(c) > params.apart_px) {
            return Ok(Some((x, y)));
        }
    }
    Ok(None)
}

/// Moves the piece towards an already placed one, one pixel at a time, until its clearance
/// first falls to `target` (1 = touching) or below; accepted when it lands within half a
/// pixel of `target` without overlapping anything.
fn push_against(
    piece: &Piece,
    placed: &[(Piece, i32, i32)],
    gaps: &Mat,
    target: f64,
    params: &SceneParams,
    rng: &mut ChaCha8Rng,
) -> Result<Option<(i32, i32)>, EvalError> {
    for _ in 0..20 {
        let (other, ox, oy) = &placed[rng.gen_range(0..placed.len())];
        let centre = (
            f64::from(*ox) + f64::from(other.width) / 2.0,
            f64::from(*oy) + f64::from(other.height) / 2.0,
        );
        let direction: f64 = rng.gen_range(0.0..std::f64::consts::TAU);
        let start = f64::from(other.width.max(piece.width)) + 20.0;
        let mut distance = start;
        let mut previous: Option<(i32, i32)> = None;
        while distance > 0.0 {
            let x = (centre.0 + distance * direction.cos() - f64::from(piece.width) / 2.0).round() as i32;
            let y = (centre.1 + distance * direction.sin() - f64::from(piece.height) / 2.0).round() as i32;
            distance -= 1.0;
            let Some(least) = clearance(piece, gaps, x, y, params)? else {
                break;
            };
            let least = f64::from(least);
            if least < 1.0 {
                // Overlap: the previous step was the closest free spot.
                let Some((px, py)) = previous else {
                    break;
                };
                let last = clearance(piece, gaps, px, py, params)?.map_or(0.0, f64::from);
                if (last - target).abs() <= 0.5 {
                    return Ok(Some((px, py)));
                }
                break;
            }
            if least <= target + 0.5 {
                if (least - target).abs() <= 0.5 {
                    return Ok(Some((x, y)));
                }
                break;
            }
            previous = Some((x, y));
        }
    }
    Ok(None)
}

/// The table, the shadows and the fragments, through the camera.
fn compose(placed: &[(Piece, i32, i32)], rng: &mut ChaCha8Rng, params: &SceneParams) -> Result<Mat, EvalError> {
    let (width, height) = (params.width, params.height);
    let table = table_texture(width, height, rng)?;
    // Light from the upper left: shadows fall 2–4 px to the lower right.
    let shadow_offset = (rng.gen_range(2..=4), rng.gen_range(2..=4));
    let shadow_strength: f32 = rng.gen_range(0.25..0.45);
    let mut shadow = Mat::new_rows_cols_with_default(height, width, CV_32FC1, Scalar::all(0.0))?;
    for (piece, x, y) in placed {
        for &(px, py) in &piece.occupied {
            let (sx, sy) = (x + px + shadow_offset.0, y + py + shadow_offset.1);
            if sx < width && sy < height {
                let value = shadow.at_2d_mut::<f32>(sy, sx)?;
                *value = value.max(*piece.alpha.at_2d::<f32>(py, px)?);
            }
        }
    }
    let mut soft = Mat::default();
    imgproc::gaussian_blur_def(&shadow, &mut soft, Size::new(0, 0), 2.0)?;
    let mut image = Mat::new_rows_cols_with_default(height, width, CV_32FC3, Scalar::all(0.0))?;
    for y in 0..height {
        for x in 0..width {
            let dark = 1.0 - shadow_strength * *soft.at_2d::<f32>(y, x)?;
            let t = table.at_2d::<core::Vec3f>(y, x)?;
            *image.at_2d_mut::<core::Vec3f>(y, x)? = core::Vec3f::from([t[0] * dark, t[1] * dark, t[2] * dark]);
        }
    }
    for (piece, x, y) in placed {
        for &(px, py) in &piece.occupied {
            let a = *piece.alpha.at_2d::<f32>(py, px)?;
            let paper = piece.bgr.at_2d::<core::Vec3b>(py, px)?;
            let under = image.at_2d_mut::<core::Vec3f>(y + py, x + px)?;
            for c in 0..3 {
                under[c] = a * f32::from(paper[c]) + (1.0 - a) * under[c];
            }
        }
    }
    let light = lighting(width, height, rng)?;
    let mut lit = Mat::default();
    core::multiply_def(&image, &light, &mut lit)?;
    let mut blurred = Mat::default();
    imgproc::gaussian_blur_def(&lit, &mut blurred, Size::new(0, 0), 0.7)?;
    let sensor = Normal::new(0.0f32, params.noise_sigma as f32)
        .map_err(|e| EvalError::Config(format!("sensor noise {}: {e}", params.noise_sigma)))?;
    let mut out = Mat::new_rows_cols_with_default(height, width, CV_8UC3, Scalar::all(0.0))?;
    for y in 0..height {
        for x in 0..width {
            let value = blurred.at_2d::<core::Vec3f>(y, x)?;
            let pixel = out.at_2d_mut::<core::Vec3b>(y, x)?;
            for c in 0..3 {
                pixel[c] = (value[c] + sensor.sample(rng)).round().clamp(0.0, 255.0) as u8;
            }
        }
    }
    Ok(out)
}

/// Lamps and vignetting: a smooth gain between about 0.85 and 1.05, as `CV_32FC3`.
fn lighting(width: i32, height: i32, rng: &mut ChaCha8Rng) -> Result<Mat, EvalError> {
    let (cx, cy) = (
        rng.gen_range(0.3..0.7) * f64::from(width),
        rng.gen_range(0.3..0.7) * f64::from(height),
    );
    let reach = f64::from(width).hypot(f64::from(height));
    let mut light = Mat::new_rows_cols_with_default(height, width, CV_32FC3, Scalar::all(0.0))?;
    for y in 0..height {
        for x in 0..width {
            let r = (f64::from(x) - cx).hypot(f64::from(y) - cy) / reach;
            let gain = (1.05 - 0.8 * r * r) as f32;
            *light.at_2d_mut::<core::Vec3f>(y, x)? = core::Vec3f::from([gain; 3]);
        }
    }
    Ok(light)
}

/// A table top, `CV_32FC3` BGR: stretched noise for wood grain, fine noise for felt, blotches
/// for linoleum.
fn table_texture(width: i32, height: i32, rng: &mut ChaCha8Rng) -> Result<Mat, EvalError> {
    let kind = rng.gen_range(0..3);
    let (base, amplitude, grain): ([f32; 3], f32, Mat) = match kind {
        0 => {
            // Wood: grain along x, from noise drawn narrow and stretched.
            let narrow = fractal_noise((width / 12).max(1), height, 6.0, 4, rng)?;
            let mut stretched = Mat::default();
            imgproc::resize(
                &narrow,
                &mut stretched,
                Size::new(width, height),
                0.0,
                0.0,
                imgproc::INTER_CUBIC,
            )?;
            ([38.0, 62.0, 96.0], 22.0, stretched)
        }
        1 => ([52.0, 56.0, 50.0], 10.0, fractal_noise(width, height, 3.0, 3, rng)?),
        _ => ([70.0, 58.0, 44.0], 16.0, fractal_noise(width, height, 40.0, 5, rng)?),
    };
    let fine = fractal_noise(width, height, 2.0, 2, rng)?;
    let mut table = Mat::new_rows_cols_with_default(height, width, CV_32FC3, Scalar::all(0.0))?;
    for y in 0..height {
        for x in 0..width {
            let variation = amplitude * *grain.at_2d::<f32>(y, x)? + 4.0 * *fine.at_2d::<f32>(y, x)?;
            *table.at_2d_mut::<core::Vec3f>(y, x)? =
                core::Vec3f::from([base[0] + variation, base[1] + variation, base[2] + variation]);
        }
    }
    Ok(table)
}
