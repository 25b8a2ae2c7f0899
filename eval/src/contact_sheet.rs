//! A contact sheet of sample fragments under every damage setting of a family, so that a person
//! can see that each kind of damage looks like what it is named after.

use crate::damage::{apply_damage, Damage, DamageFamily, DamageLevel};
use crate::error::EvalError;
use crate::tear::{cut_fragments, TearParams};
use opencv::core::{self, Mat, Point, Rect, Scalar, Size};
use opencv::prelude::*;
use opencv::{imgcodecs, imgproc};
use std::path::Path;

/// Side of one tile in pixels.
const TILE_PX: i32 = 260;
/// Height of the label band above the tiles and width of the one left of them.
const LABEL_PX: i32 = 36;
const ROW_LABEL_PX: i32 = 170;

/// The damage settings shown for `family`, as (column title, damage): none, each of its kinds
/// at the medium level, then strong and very strong.
pub fn sheet_columns(family: DamageFamily) -> Vec<(String, Damage)> {
    let first = family.kinds()[0];
    let mut columns = vec![("none".to_string(), Damage::default())];
    for &kind in family.kinds() {
        columns.push((
            format!("medium: {}", kind.name()),
            Damage::for_level(family, DamageLevel::Medium, kind),
        ));
    }
    columns.push((
        "strong".to_string(),
        Damage::for_level(family, DamageLevel::Strong, first),
    ));
    columns.push((
        "very strong".to_string(),
        Damage::for_level(family, DamageLevel::VeryStrong, first),
    ));
    columns
}

/// Writes a PNG with one row per `(label, page)`: a fragment torn from the page (the largest of
/// three) under each setting of [`sheet_columns`] for `family`, on a gray table.
pub fn write_contact_sheet(
    family: DamageFamily,
    pages: &[(String, Mat)],
    seed: u64,
    tear: &TearParams,
    path: &Path,
) -> Result<(), EvalError> {
    let columns = sheet_columns(family);
    let width = ROW_LABEL_PX + TILE_PX * columns.len() as i32;
    let height = LABEL_PX + TILE_PX * pages.len() as i32;
    let mut sheet = Mat::new_rows_cols_with_default(height, width, core::CV_8UC3, Scalar::all(96.0))?;
    for (column, (title, _)) in columns.iter().enumerate() {
        label(
            &mut sheet,
            title,
            Point::new(ROW_LABEL_PX + column as i32 * TILE_PX + 8, 24),
        )?;
    }
    for (row, (name, page)) in pages.iter().enumerate() {
        let top = LABEL_PX + row as i32 * TILE_PX;
        label(&mut sheet, name, Point::new(6, top + TILE_PX / 2))?;
        let fragments = cut_fragments(page, 3, seed.wrapping_add(row as u64), tear)?;
        let Some(fragment) = fragments.last() else { continue };
        for (column, (_, damage)) in columns.iter().enumerate() {
            let damaged = apply_damage(
                &fragment.rgba,
                damage,
                seed.wrapping_add(31 * row as u64 + column as u64),
            )?;
            let tile = Rect::new(ROW_LABEL_PX + column as i32 * TILE_PX, top, TILE_PX, TILE_PX);
            paste_on_table(&mut sheet, &damaged, tile)?;
        }
    }
    let written = imgcodecs::imwrite_def(path, &sheet)?;
    if !written {
        return Err(EvalError::Document {
            path: path.to_path_buf(),
            problem: "could not write the contact sheet".into(),
        });
    }
    Ok(())
}

fn label(sheet: &mut Mat, text: &str, origin: Point) -> Result<(), EvalError> {
    imgproc::put_text(
        sheet,
        text,
        origin,
        imgproc::FONT_HERSHEY_SIMPLEX,
        0.6,
        Scalar::all(255.0),
        1,
        imgproc::LINE_AA,
        false,
    )?;
    Ok(())
}

/// Scales a BGRA fragment to fit `tile` (with a margin) and alpha-blends it onto the sheet.
fn paste_on_table(sheet: &mut Mat, bgra: &Mat, tile: Rect) -> Result<(), EvalError> {
    let fit = f64::from(TILE_PX - 16) / f64::from(bgra.cols().max(bgra.rows()));
    let mut scaled = Mat::default();
    imgproc::resize(bgra, &mut scaled, Size::new(0, 0), fit, fit, imgproc::INTER_AREA)?;
    let x0 = tile.x + (tile.width - scaled.cols()) / 2;
    let y0 = tile.y + (tile.height - scaled.rows()) / 2;
    for y in 0..scaled.rows() {
        for x in 0..scaled.cols() {
            let source = *scaled.at_2d::<core::Vec4b>(y, x)?;
            let alpha = f64::from(source[3]) / 255.0;
            if alpha == 0.0 {
                continue;
            }
            let target = sheet.at_2d_mut::<core::Vec3b>(y0 + y, x0 + x)?;
            for channel in 0..3 {
                target[channel] =
                    (alpha * f64::from(source[channel]) + (1.0 - alpha) * f64::from(target[channel])).round() as u8;
            }
        }
    }
    Ok(())
}
