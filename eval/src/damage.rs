//! Damage filters for torn fragments: burns (eaten, charred and scorched edges, burn holes),
//! stains (water tide marks, tea/coffee blotches, foxing) and crumpling (creases, smooth warps,
//! uneven lighting), at the benchmark's four damage levels.
//!
//! Every filter works on a BGRA fragment (`CV_8UC4`, alpha 0 outside with colour 0) and only
//! touches pixels with alpha > 0; burns may make some of them transparent. The crumple warp
//! fades to zero at the outline and has zero mean, so the fragment's ground-truth pose stays
//! valid.

use crate::noise::fractal_noise;
use opencv::core::{self, Mat, Scalar, Size, CV_32FC1, CV_8UC4};
use opencv::imgproc;
use opencv::prelude::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::fmt;
use std::str::FromStr;

/// The benchmark's damage levels, from untouched to very strong.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize, PartialOrd, Ord)]
#[serde(rename_all = "kebab-case")]
pub enum DamageLevel {
    /// No damage.
    None,
    /// One kind of damage at moderate intensity (see [`MediumVariant`]).
    Medium,
    /// Burn, stain and crumple together at 0.7.
    Strong,
    /// Burn, stain and crumple together at full intensity.
    VeryStrong,
}

impl DamageLevel {
    /// All levels, mildest first.
    pub fn all() -> [DamageLevel; 4] {
        [
            DamageLevel::None,
            DamageLevel::Medium,
            DamageLevel::Strong,
            DamageLevel::VeryStrong,
        ]
    }

    /// The level's name: "none", "medium", "strong" or "very-strong".
    pub fn name(&self) -> &'static str {
        match self {
            DamageLevel::None => "none",
            DamageLevel::Medium => "medium",
            DamageLevel::Strong => "strong",
            DamageLevel::VeryStrong => "very-strong",
        }
    }
}

impl fmt::Display for DamageLevel {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// A name that is not one of the known damage levels or variants.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown {what} {input:?} (expected one of: {expected})")]
pub struct UnknownNameError {
    /// What was being parsed ("damage level" or "medium variant").
    pub what: &'static str,
    /// The text that was given.
    pub input: String,
    /// The accepted names, comma-separated.
    pub expected: &'static str,
}

impl FromStr for DamageLevel {
    type Err = UnknownNameError;

    /// Parses a level's [`name`](DamageLevel::name), ignoring case; `_` may stand for `-`.
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let key = s.trim().to_ascii_lowercase().replace('_', "-");
        DamageLevel::all()
            .into_iter()
            .find(|l| l.name() == key || (key == "verystrong" && *l == DamageLevel::VeryStrong))
            .ok_or_else(|| UnknownNameError {
                what: "damage level",
                input: s.to_string(),
                expected: "none, medium, strong, very-strong",
            })
    }
}

/// Which single kind of damage the medium level applies.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize, PartialOrd, Ord)]
#[serde(rename_all = "kebab-case")]
pub enum MediumVariant {
    /// Burn only.
    Burn,
    /// Stain only.
    Stain,
    /// Crumple only.
    Crumple,
}

impl MediumVariant {
    /// All variants.
    pub fn all() -> [MediumVariant; 3] {
        [MediumVariant::Burn, MediumVariant::Stain, MediumVariant::Crumple]
    }

    /// The variant's name: "burn", "stain" or "crumple".
    pub fn name(&self) -> &'static str {
        match self {
            MediumVariant::Burn => "burn",
            MediumVariant::Stain => "stain",
            MediumVariant::Crumple => "crumple",
        }
    }
}

impl fmt::Display for MediumVariant {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for MediumVariant {
    type Err = UnknownNameError;

    /// Parses a variant's [`name`](MediumVariant::name), ignoring case.
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let key = s.trim().to_ascii_lowercase();
        MediumVariant::all()
            .into_iter()
            .find(|v| v.name() == key)
            .ok_or_else(|| UnknownNameError {
                what: "medium variant",
                input: s.to_string(),
                expected: "burn, stain, crumple",
            })
    }
}

/// Intensities of the three kinds of damage, each in [0, 1] (0: none).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Damage {
    /// Eaten, charred and scorched edges, and burn holes from about 0.6 up.
    pub burn: f64,
    /// Water tide marks, tea/coffee blotches and foxing spots.
    pub stain: f64,
    /// Creases, a smooth warp and uneven lighting.
    pub crumple: f64,
}

impl Damage {
    /// The intensities of a level: `None` all 0; `Medium` only the variant's component, at 0.5;
    /// `Strong` all three at 0.7; `VeryStrong` all three at 1.0. The variant only matters for
    /// `Medium`.
    pub fn for_level(level: DamageLevel, variant: MediumVariant) -> Damage {
        match level {
            DamageLevel::None => Damage::default(),
            DamageLevel::Medium => {
                let mut d = Damage::default();
                match variant {
                    MediumVariant::Burn => d.burn = 0.5,
                    MediumVariant::Stain => d.stain = 0.5,
                    MediumVariant::Crumple => d.crumple = 0.5,
                }
                d
            }
            DamageLevel::Strong => Damage {
                burn: 0.7,
                stain: 0.7,
                crumple: 0.7,
            },
            DamageLevel::VeryStrong => Damage {
                burn: 1.0,
                stain: 1.0,
                crumple: 1.0,
            },
        }
    }

    /// Whether every intensity is 0.
    pub fn is_none(&self) -> bool {
        self.burn == 0.0 && self.stain == 0.0 && self.crumple == 0.0
    }
}

/// Why damage could not be applied.
#[derive(Debug, thiserror::Error)]
pub enum DamageError {
    /// The fragment has no pixels.
    #[error("the fragment image is empty")]
    EmptyFragment,
    /// The fragment is not 8-bit BGRA.
    #[error("the fragment must be 8-bit BGRA (CV_8UC4), got OpenCV type {0}")]
    NotBgra(i32),
    /// An intensity is not a number in [0, 1].
    #[error("{name} intensity {value} is not in [0, 1]")]
    InvalidIntensity {
        /// Which intensity ("burn", "stain" or "crumple").
        name: &'static str,
        /// The value given.
        value: f64,
    },
    /// OpenCV failed.
    #[error("OpenCV: {0}")]
    OpenCv(#[from] opencv::Error),
}

/// Applies `damage` to a BGRA fragment, deterministically from `seed`, and returns a new BGRA
/// image of the same size.
///
/// Order: crumple warp, stains, burn, then the crumple's lighting (creases and uneven
/// illumination), as the photograph of a damaged sheet would show them. Each kind draws from
/// its own random stream, so e.g. the burn pattern for a seed does not change with the stain
/// intensity. Pixels with alpha 0 stay transparent with colour 0; burns turn some fragment
/// pixels transparent but always keep at least half of the fragment. With all intensities 0
/// the result equals the input.
pub fn apply_damage(fragment_bgra: &Mat, damage: &Damage, seed: u64) -> Result<Mat, DamageError> {
    if fragment_bgra.empty() || fragment_bgra.cols() <= 0 || fragment_bgra.rows() <= 0 {
        return Err(DamageError::EmptyFragment);
    }
    if fragment_bgra.typ() != CV_8UC4 {
        return Err(DamageError::NotBgra(fragment_bgra.typ()));
    }
    for (name, value) in [
        ("burn", damage.burn),
        ("stain", damage.stain),
        ("crumple", damage.crumple),
    ] {
        if !(0.0..=1.0).contains(&value) {
            return Err(DamageError::InvalidIntensity { name, value });
        }
    }
    let source = fragment_bgra.try_clone()?;
    if damage.is_none() {
        return Ok(source);
    }
    let mut frag = Work::new(&source, damage.burn > 0.0 || damage.crumple > 0.0)?;
    if frag.area == 0 {
        return Ok(source);
    }
    let stream = |k: u64| {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        rng.set_stream(k);
        rng
    };
    let shading = if damage.crumple > 0.0 {
        Some(crumple(&mut frag, &source, damage.crumple, &mut stream(1))?)
    } else {
        None
    };
    if damage.stain > 0.0 {
        stain(&mut frag, damage.stain, &mut stream(2))?;
    }
    if damage.burn > 0.0 {
        burn(&mut frag, damage.burn, &mut stream(3))?;
    }
    if let Some(shade) = shading {
        for (i, s) in shade.iter().enumerate() {
            if frag.alpha[i] != 0 {
                for c in 0..3 {
                    frag.colour[i * 3 + c] *= s;
                }
            }
        }
    }
    frag.into_mat()
}

/// A fragment being damaged: float colour, alpha and its geometry.
struct Work {
    width: i32,
    height: i32,
    /// BGR, 0..255, three per pixel.
    colour: Vec<f32>,
    alpha: Vec<u8>,
    /// Distance of each paper pixel to the nearest transparent pixel, in pixels (empty when
    /// not needed).
    depth: Vec<f32>,
    /// Number of pixels with alpha > 0.
    area: usize,
    /// The largest `depth`: the radius of the largest inscribed circle.
    inradius: f32,
    /// `sqrt(area)`: the fragment's linear size.
    size: f32,
    /// Centroid of the paper pixels.
    centroid: (f32, f32),
}

impl Work {
    fn new(src: &Mat, with_depth: bool) -> Result<Self, DamageError> {
        let (width, height) = (src.cols(), src.rows());
        let px = src.data_bytes()?;
        let n = (width * height) as usize;
        let mut colour = vec![0.0f32; n * 3];
        let mut alpha = vec![0u8; n];
        let mut mask = vec![0u8; n];
        let (mut sx, mut sy, mut area) = (0.0f64, 0.0f64, 0usize);
        for i in 0..n {
            let p = &px[i * 4..i * 4 + 4];
            if p[3] != 0 {
                for c in 0..3 {
                    colour[i * 3 + c] = f32::from(p[c]);
                }
                alpha[i] = p[3];
                mask[i] = 255;
                area += 1;
                sx += (i % width as usize) as f64;
                sy += (i / width as usize) as f64;
            }
        }
        let depth = if with_depth {
            distance(&mask, width, height)?
        } else {
            Vec::new()
        };
        let inradius = depth.iter().fold(0.0f32, |a, &d| a.max(d));
        let centroid = if area > 0 {
            ((sx / area as f64) as f32, (sy / area as f64) as f32)
        } else {
            (0.0, 0.0)
        };
        Ok(Self {
            width,
            height,
            colour,
            alpha,
            depth,
            area,
            inradius,
            size: (area as f32).sqrt(),
            centroid,
        })
    }

    fn len(&self) -> usize {
        self.alpha.len()
    }

    fn into_mat(self) -> Result<Mat, DamageError> {
        let mut out = Mat::new_rows_cols_with_default(self.height, self.width, CV_8UC4, Scalar::all(0.0))?;
        let dst = out.data_bytes_mut()?;
        for (i, &a) in self.alpha.iter().enumerate() {
            if a != 0 {
                for c in 0..3 {
                    dst[i * 4 + c] = (self.colour[i * 3 + c].clamp(0.0, 255.0) + 0.5) as u8;
                }
                dst[i * 4 + 3] = a;
            }
        }
        Ok(out)
    }

    /// A random paper pixel at least `min_depth` from the edge (or the deepest one tried);
    /// `min_depth` is ignored when the depth was not computed.
    fn random_inner_point(&self, min_depth: f32, rng: &mut ChaCha8Rng) -> (f32, f32) {
        let w = self.width as usize;
        let mut best = (self.centroid, -1.0f32);
        for _ in 0..200 {
            let i = rng.gen_range(0..self.len());
            if self.alpha[i] == 0 {
                continue;
            }
            let d = self.depth.get(i).copied().unwrap_or(f32::MAX);
            let p = ((i % w) as f32, (i / w) as f32);
            if d >= min_depth {
                return p;
            }
            if d > best.1 {
                best = (p, d);
            }
        }
        best.0
    }
}

/// Euclidean distance to the nearest zero pixel of a `width`×`height` 8-bit mask.
fn distance(mask: &[u8], width: i32, height: i32) -> opencv::Result<Vec<f32>> {
    let m = Mat::new_rows_cols_with_data(height, width, mask)?;
    let mut dist = Mat::default();
    imgproc::distance_transform(&m, &mut dist, imgproc::DIST_L2, imgproc::DIST_MASK_3, CV_32FC1)?;
    Ok(dist.data_typed::<f32>()?.to_vec())
}

/// [`fractal_noise`] of `width`×`height`; a coarse field (finest cell of 16 px or more) is made
/// at a lower resolution and enlarged linearly, which looks the same and costs less.
fn smooth_field(width: i32, height: i32, cell: f32, octaves: u32, rng: &mut ChaCha8Rng) -> opencv::Result<Mat> {
    let cell = f64::from(cell.max(1.0));
    let finest = cell / f64::from(1u32 << octaves.clamp(1, 16).saturating_sub(1));
    let factor = (finest / 8.0).floor().max(1.0);
    if factor < 2.0 {
        return fractal_noise(width, height, cell, octaves, rng);
    }
    let small_w = (f64::from(width) / factor).ceil() as i32 + 1;
    let small_h = (f64::from(height) / factor).ceil() as i32 + 1;
    let small = fractal_noise(small_w, small_h, cell / factor, octaves, rng)?;
    let mut out = Mat::default();
    imgproc::resize(
        &small,
        &mut out,
        Size::new(width, height),
        0.0,
        0.0,
        imgproc::INTER_LINEAR,
    )?;
    Ok(out)
}

/// A noise field as a vector, scaled so that its largest magnitude is 1.
fn unit_peak_noise(width: i32, height: i32, cell: f32, octaves: u32, rng: &mut ChaCha8Rng) -> opencv::Result<Vec<f32>> {
    let field = smooth_field(width, height, cell, octaves, rng)?;
    let mut v = field.data_typed::<f32>()?.to_vec();
    let peak = v.iter().fold(0.0f32, |a, x| a.max(x.abs()));
    if peak > 1e-6 {
        v.iter_mut().for_each(|x| *x /= peak);
    }
    Ok(v)
}

/// A noise field as a vector with zero mean and unit standard deviation.
fn unit_std_noise(width: i32, height: i32, cell: f32, octaves: u32, rng: &mut ChaCha8Rng) -> opencv::Result<Vec<f32>> {
    let field = smooth_field(width, height, cell, octaves, rng)?;
    let mut mean = Scalar::default();
    let mut std = Scalar::default();
    core::mean_std_dev(&field, &mut mean, &mut std, &core::no_array())?;
    let (m, s) = (mean[0] as f32, std[0] as f32);
    let k = if s > 1e-6 { 1.0 / s } else { 0.0 };
    Ok(field.data_typed::<f32>()?.iter().map(|x| (x - m) * k).collect())
}

fn smoothstep(edge0: f32, edge1: f32, x: f32) -> f32 {
    let t = ((x - edge0) / (edge1 - edge0)).clamp(0.0, 1.0);
    t * t * (3.0 - 2.0 * t)
}

// ---------------------------------------------------------------------------------------------
// Crumpling

/// One crease: a line segment with a roof-shaped shading profile and a tiny step displacement.
struct Crease {
    point: (f32, f32),
    /// Unit direction along the crease.
    dir: (f32, f32),
    half_length: f32,
    /// Width of the shading profile, in pixels.
    width: f32,
    /// Shading amplitude (fraction of brightness).
    strength: f32,
    /// Displacement across the crease, in pixels (total step).
    step: f32,
}

/// The crumple's sampling maps (`dst(x, y) = src(map_x, map_y)`) and its multiplicative
/// shading, per pixel.
struct CrumpleMaps {
    map_x: Vec<f32>,
    map_y: Vec<f32>,
    shade: Vec<f32>,
}

/// Warps `frag` (colour only; the outline stays) and returns the multiplicative shading to
/// apply at the end.
fn crumple(frag: &mut Work, source: &Mat, intensity: f64, rng: &mut ChaCha8Rng) -> Result<Vec<f32>, DamageError> {
    let maps = crumple_maps(frag, intensity, rng)?;
    let (width, height) = (frag.width, frag.height);
    let n = frag.len();
    // Remap colour together with a paper mask, so that colour can be normalised by how much
    // paper each sample saw (no dark fringe from the transparent black outside).
    let mut bgrm = source.try_clone()?;
    {
        let px = bgrm.data_bytes_mut()?;
        for i in 0..n {
            px[i * 4 + 3] = if frag.alpha[i] != 0 { 255 } else { 0 };
        }
    }
    let map_x = Mat::new_rows_cols_with_data(height, width, &maps.map_x)?;
    let map_y = Mat::new_rows_cols_with_data(height, width, &maps.map_y)?;
    let mut warped = Mat::default();
    imgproc::remap(
        &bgrm,
        &mut warped,
        &map_x,
        &map_y,
        imgproc::INTER_LINEAR,
        core::BORDER_CONSTANT,
        Scalar::all(0.0),
    )?;
    let px = warped.data_bytes()?;
    for i in 0..n {
        if frag.alpha[i] == 0 {
            continue;
        }
        let m = f32::from(px[i * 4 + 3]);
        if m > 8.0 {
            for c in 0..3 {
                frag.colour[i * 3 + c] = f32::from(px[i * 4 + c]) * 255.0 / m;
            }
        }
    }
    Ok(maps.shade)
}

/// The sampling maps and shading of a crumple of `intensity` on `frag`.
fn crumple_maps(frag: &Work, intensity: f64, rng: &mut ChaCha8Rng) -> Result<CrumpleMaps, DamageError> {
    let c = intensity as f32;
    let (width, height) = (frag.width, frag.height);
    let w = width as usize;
    let n = frag.len();
    let size = frag.size.max(8.0);

    let crease_count = ((2.0 + 9.0 * c) * rng.gen_range(0.7..1.3)).round().max(1.0) as usize;
    let creases: Vec<Crease> = (0..crease_count)
        .map(|_| {
            let point = frag.random_inner_point(0.0, rng);
            let angle: f32 = rng.gen_range(0.0..std::f32::consts::PI);
            let half_length = if rng.gen_bool(0.35) {
                2.0 * size
            } else {
                size * rng.gen_range(0.25..0.8)
            };
            Crease {
                point,
                dir: (angle.cos(), angle.sin()),
                half_length,
                width: rng.gen_range(0.6..1.6) * (2.0 + size / 100.0),
                strength: c * rng.gen_range(0.08..0.22),
                step: c * rng.gen_range(0.3..1.0) * if rng.gen_bool(0.5) { 1.0 } else { -1.0 },
            }
        })
        .collect();

    // Smooth warp: two noise fields, zero mean over the paper, largest value 1.5 % of the
    // fragment's size at full intensity, fading to nothing at the outline.
    let amplitude = 0.015 * size * c;
    let cell = size / 2.5;
    let mut dx = unit_peak_noise(width, height, cell, 2, rng)?;
    let mut dy = unit_peak_noise(width, height, cell, 2, rng)?;
    let shade_noise = unit_peak_noise(width, height, size / 1.5, 2, rng)?;
    let mut shade = vec![1.0f32; n];
    for i in 0..n {
        if frag.alpha[i] == 0 {
            dx[i] = 0.0;
            dy[i] = 0.0;
            continue;
        }
        dx[i] *= amplitude;
        dy[i] *= amplitude;
        shade[i] = 1.0 + 0.15 * c * shade_noise[i];
    }
    for k in &creases {
        apply_crease(k, frag, &mut shade, &mut dx, &mut dy);
    }
    // Fade the warp out towards the outline, then remove its best-fitting affine part over the
    // paper (mean shift, rotation, scale, shear): what is left moves content only locally, so
    // any pose fitted to the whole fragment is unchanged.
    let taper_px = 3.0 * (amplitude + c) + 4.0;
    for i in 0..n {
        let t = if frag.alpha[i] == 0 {
            0.0
        } else {
            smoothstep(0.0, taper_px, frag.depth[i])
        };
        dx[i] *= t;
        dy[i] *= t;
    }
    let fit_x = affine_fit(frag, &dx);
    let fit_y = affine_fit(frag, &dy);
    let (cx, cy) = frag.centroid;
    let mut map_x = vec![0.0f32; n];
    let mut map_y = vec![0.0f32; n];
    for i in 0..n {
        let (x, y) = ((i % w) as f32, (i / w) as f32);
        if frag.alpha[i] == 0 {
            map_x[i] = x;
            map_y[i] = y;
            continue;
        }
        let (u, v) = (x - cx, y - cy);
        map_x[i] = x + dx[i] - (fit_x[0] + fit_x[1] * u + fit_x[2] * v);
        map_y[i] = y + dy[i] - (fit_y[0] + fit_y[1] * u + fit_y[2] * v);
    }

    Ok(CrumpleMaps { map_x, map_y, shade })
}

/// Least-squares `[a, b, c]` with `field ≈ a + b·(x − cx) + c·(y − cy)` over the paper pixels,
/// `(cx, cy)` being the centroid.
fn affine_fit(frag: &Work, field: &[f32]) -> [f32; 3] {
    let w = frag.width as usize;
    let (cx, cy) = frag.centroid;
    let (mut suu, mut suv, mut svv, mut sf, mut suf, mut svf, mut n) = (0.0f64, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
    for (i, &f) in field.iter().enumerate() {
        if frag.alpha[i] == 0 {
            continue;
        }
        let u = f64::from((i % w) as f32 - cx);
        let v = f64::from((i / w) as f32 - cy);
        let f = f64::from(f);
        suu += u * u;
        suv += u * v;
        svv += v * v;
        sf += f;
        suf += u * f;
        svf += v * f;
        n += 1.0;
    }
    if n == 0.0 {
        return [0.0; 3];
    }
    // About the centroid the constant term separates from the linear ones.
    let a = sf / n;
    let det = suu * svv - suv * suv;
    let (b, c) = if det.abs() > 1e-9 {
        ((suf * svv - svf * suv) / det, (svf * suu - suf * suv) / det)
    } else {
        (0.0, 0.0)
    };
    [a as f32, b as f32, c as f32]
}

/// Adds one crease's shading (multiplied into `shade`) and kink (added to `dx`, `dy`).
///
/// Only the band of pixels near the crease is visited: on each row the band is an interval
/// of x, since the distances along and across the crease are linear in x.
fn apply_crease(k: &Crease, frag: &Work, shade: &mut [f32], dx: &mut [f32], dy: &mut [f32]) {
    let w = frag.width as usize;
    let (d0, d1) = k.dir;
    // Shading reaches 6 profile widths; the kink fades out over a few pixels more.
    let band = (6.0 * k.width).max(10.0);
    for y in 0..frag.height {
        let ry = y as f32 - k.point.1;
        // across(x) = a + b·x, along(x) = c + d·x.
        let (a, b) = (k.point.0 * d1 + ry * d0, -d1);
        let (c, d) = (-k.point.0 * d0 + ry * d1, d0);
        let Some((lo, hi)) =
            interval(a, b, band, frag.width).and_then(|r| intersect(r, interval(c, d, k.half_length, frag.width)))
        else {
            continue;
        };
        for x in lo..hi {
            let i = y as usize * w + x as usize;
            if frag.alpha[i] == 0 {
                continue;
            }
            let xf = x as f32;
            let across = a + b * xf;
            let along = c + d * xf;
            let fade = smoothstep(0.0, 0.3 * k.half_length, k.half_length - along.abs());
            let u = across / k.width;
            if u.abs() < 6.0 {
                // Roof: lit on one side, shadowed on the other, a thin dark fold line between.
                let roof = u.signum() * (-u.abs()).exp() * (4.0 * u.abs()).min(1.0);
                let fold = if across.abs() < 3.0 {
                    -0.6 * (-(across / 0.8).powi(2)).exp()
                } else {
                    0.0
                };
                shade[i] *= 1.0 + k.strength * fade * (roof + fold);
            }
            // Kink: the two sides shift apart by `step`, back to nothing away from the line.
            let side = if across.abs() < 7.0 {
                (across / 1.5).tanh()
            } else {
                across.signum()
            };
            let window = 1.0 - smoothstep(0.5 * band, band, across.abs());
            let push = 0.5 * k.step * fade * side * window;
            dx[i] -= d1 * push;
            dy[i] += d0 * push;
        }
    }
}

/// The x in `[0, width)` with `|a + b·x| < reach`, as a half-open range.
fn interval(a: f32, b: f32, reach: f32, width: i32) -> Option<(i32, i32)> {
    let (lo, hi) = if b.abs() < 1e-6 {
        if a.abs() < reach {
            (0.0, width as f32)
        } else {
            return None;
        }
    } else {
        let (x1, x2) = ((-reach - a) / b, (reach - a) / b);
        (x1.min(x2), x1.max(x2))
    };
    let lo = lo.floor().max(0.0) as i32;
    let hi = (hi.ceil() + 1.0).min(width as f32) as i32;
    (lo < hi).then_some((lo, hi))
}

fn intersect(a: (i32, i32), b: Option<(i32, i32)>) -> Option<(i32, i32)> {
    let b = b?;
    let (lo, hi) = (a.0.max(b.0), a.1.min(b.1));
    (lo < hi).then_some((lo, hi))
}

// ---------------------------------------------------------------------------------------------
// Stains

/// Multiplies pixel `i` by `1 - opacity·(1 - tint)` per channel.
fn tint_pixel(colour: &mut [f32], i: usize, tint: [f32; 3], opacity: f32) {
    let o = opacity.clamp(0.0, 1.0);
    for c in 0..3 {
        colour[i * 3 + c] *= 1.0 - o * (1.0 - tint[c]);
    }
}

/// The kinds of large stain.
#[derive(Clone, Copy)]
enum Blot {
    Water,
    Coffee,
    Tea,
}

fn stain(frag: &mut Work, intensity: f64, rng: &mut ChaCha8Rng) -> Result<(), DamageError> {
    let s = intensity as f32;
    let w = frag.width as usize;
    let size = frag.size.max(8.0);

    // Overall ageing: a faint, uneven yellowing.
    let age = unit_peak_noise(frag.width, frag.height, size / 2.0, 2, rng)?;
    for (i, a) in age.iter().enumerate() {
        if frag.alpha[i] != 0 {
            let o = 0.12 * s * (0.6 + 0.4 * a);
            tint_pixel(&mut frag.colour, i, [0.78, 0.92, 0.98], o);
        }
    }

    // Large stains: water tide marks and tea/coffee blotches.
    let blots = (1.0 + 2.0 * s * rng.gen_range(0.7..1.3)).round() as usize;
    for k in 0..blots {
        // One blotch and one tide mark first, then any mix.
        let kind = match (k, rng.gen_range(0..4)) {
            (0, 0 | 1) | (2.., 0) => Blot::Coffee,
            (0, _) | (2.., 1) => Blot::Tea,
            _ => Blot::Water,
        };
        let centre = frag.random_inner_point(0.0, rng);
        let radius = match kind {
            Blot::Water => size * rng.gen_range(0.15..0.35),
            _ => size * rng.gen_range(0.1..0.25),
        };
        let opacity = (0.3 + 0.7 * s) * rng.gen_range(0.6..1.0);
        blot(frag, kind, centre, radius, opacity, rng)?;
        if !matches!(kind, Blot::Water) {
            // Splashes: a few droplets near the blotch.
            for _ in 0..rng.gen_range(0..4) {
                let a: f32 = rng.gen_range(0.0..std::f32::consts::TAU);
                let r = radius * rng.gen_range(1.1..1.8);
                let c = (centre.0 + r * a.cos(), centre.1 + r * a.sin());
                let rr = radius * rng.gen_range(0.06..0.2);
                blot(frag, kind, c, rr.max(1.5), opacity * 0.9, rng)?;
            }
        }
    }

    // Foxing: many small reddish-brown spots, loosely clustered.
    let spots = (s * frag.area as f32 / 2500.0 * rng.gen_range(0.7..1.3)).round() as usize;
    let clusters: Vec<(f32, f32)> = (0..3).map(|_| frag.random_inner_point(0.0, rng)).collect();
    for _ in 0..spots {
        let centre = if rng.gen_bool(0.6) {
            let c = clusters[rng.gen_range(0..clusters.len())];
            let r = size * 0.2 * rng.gen_range(0.0f32..1.0).sqrt();
            let a: f32 = rng.gen_range(0.0..std::f32::consts::TAU);
            (c.0 + r * a.cos(), c.1 + r * a.sin())
        } else {
            frag.random_inner_point(0.0, rng)
        };
        let radius = rng.gen_range(0.7f32..3.0) * (1.0 + size / 500.0);
        let opacity = (0.3 + 0.5 * s) * rng.gen_range(0.4..1.0);
        let tint = [0.42, 0.60, 0.84];
        let reach = (radius * 2.5).ceil() as i32;
        let (cx, cy) = (centre.0.round() as i32, centre.1.round() as i32);
        for y in (cy - reach).max(0)..(cy + reach + 1).min(frag.height) {
            for x in (cx - reach).max(0)..(cx + reach + 1).min(frag.width) {
                let i = y as usize * w + x as usize;
                if frag.alpha[i] == 0 {
                    continue;
                }
                let d2 = ((x as f32 - centre.0).powi(2) + (y as f32 - centre.1).powi(2)) / (radius * radius);
                let o = opacity * (-d2 * 1.5).exp();
                if o > 0.003 {
                    tint_pixel(&mut frag.colour, i, tint, o);
                }
            }
        }
    }
    Ok(())
}

/// One irregular stain of `kind` around `centre`.
fn blot(
    frag: &mut Work,
    kind: Blot,
    centre: (f32, f32),
    radius: f32,
    opacity: f32,
    rng: &mut ChaCha8Rng,
) -> Result<(), DamageError> {
    let reach = (radius * 1.5).ceil() as i32 + 2;
    let x0 = (centre.0.round() as i32 - reach).max(0);
    let y0 = (centre.1.round() as i32 - reach).max(0);
    let x1 = (centre.0.round() as i32 + reach + 1).min(frag.width);
    let y1 = (centre.1.round() as i32 + reach + 1).min(frag.height);
    if x1 <= x0 || y1 <= y0 {
        return Ok(());
    }
    let (bw, bh) = (x1 - x0, y1 - y0);
    let outline = unit_peak_noise(bw, bh, (radius / 1.5).max(2.0), 3, rng)?;
    let density = unit_peak_noise(bw, bh, (radius / 3.0).max(2.0), 2, rng)?;
    let w = frag.width as usize;
    let ring_px = (radius * 0.035).max(1.2);
    let (tint, interior, ring) = match kind {
        Blot::Water => ([0.58, 0.70, 0.82], 0.12, 1.0),
        Blot::Coffee => ([0.30, 0.47, 0.70], 0.65, 0.5),
        Blot::Tea => ([0.48, 0.66, 0.85], 0.6, 0.4),
    };
    let second_ring = matches!(kind, Blot::Water) && rng.gen_bool(0.5);
    for y in y0..y1 {
        for x in x0..x1 {
            let i = y as usize * w + x as usize;
            if frag.alpha[i] == 0 {
                continue;
            }
            let j = ((y - y0) * bw + (x - x0)) as usize;
            let (ddx, ddy) = (x as f32 - centre.0, y as f32 - centre.1);
            let r = (ddx * ddx + ddy * ddy).sqrt() / radius;
            // Radial coordinate with an irregular outline; < 1 inside the stain.
            let rho = r + 0.22 * outline[j];
            if rho >= 1.0 + 0.5 / radius {
                continue;
            }
            let edge_px = (1.0 - rho) * radius;
            let soft = smoothstep(-0.5, 0.7, edge_px);
            let mut o = interior * (0.7 + 0.3 * density[j]);
            o += ring * (-edge_px.max(0.0) / ring_px).exp();
            if second_ring {
                let inner = ((1.0 - rho) - 0.3).abs() * radius;
                o += 0.4 * ring * (-inner / ring_px).exp();
            }
            tint_pixel(&mut frag.colour, i, tint, opacity * o * soft);
        }
    }
    Ok(())
}

// ---------------------------------------------------------------------------------------------
// Burns

fn burn(frag: &mut Work, intensity: f64, rng: &mut ChaCha8Rng) -> Result<(), DamageError> {
    let b = intensity as f32;
    let (width, height) = (frag.width, frag.height);
    let w = width as usize;
    let n = frag.len();
    let size = frag.size.max(8.0);
    let inr = frag.inradius.max(2.0);

    // Band widths on fully affected stretches of the edge.
    let eat = 0.11 * inr * b;
    let char_w = 0.07 * inr * b + 1.5;
    let scorch_w = 0.14 * inr * b + 3.0;

    // Which parts of the edge burn: mostly one side (a random direction), broken up by noise.
    let angle: f32 = rng.gen_range(0.0..std::f32::consts::TAU);
    let (ux, uy) = (angle.cos(), angle.sin());
    let side_noise = unit_std_noise(width, height, size / 2.5, 2, rng)?;
    let fine = unit_std_noise(width, height, 4.0 + size / 60.0, 3, rng)?;
    let spread = frag.size.max(1.0) * 0.5;
    let bias = -0.45 + 0.7 * b;
    let mut strength = vec![0.0f32; n];
    for i in 0..n {
        if frag.alpha[i] == 0 {
            continue;
        }
        let (x, y) = ((i % w) as f32, (i / w) as f32);
        let proj = ((x - frag.centroid.0) * ux + (y - frag.centroid.1) * uy) / spread;
        strength[i] = smoothstep(-0.25, 0.45, 0.8 * proj + 0.45 * side_noise[i] + bias);
    }

    // Burn holes at higher intensity.
    let hole_count = ((b - 0.45).max(0.0) * 4.5 * rng.gen_range(0.6..1.4)).floor() as usize;
    struct Hole {
        centre: (f32, f32),
        radius: f32,
    }
    let holes: Vec<Hole> = (0..hole_count)
        .map(|_| {
            let radius = inr * rng.gen_range(0.07..0.15) * b + 2.0;
            let centre = frag.random_inner_point(radius * 2.0 + char_w + scorch_w, rng);
            Hole { centre, radius }
        })
        .collect();
    let hole_noise = if holes.is_empty() {
        Vec::new()
    } else {
        unit_std_noise(width, height, (inr * 0.05).max(3.0), 2, rng)?
    };

    // Eaten pixels; shrink the burn until at least ~55 % of the paper is left.
    let original = frag.area as f32;
    let mut eaten = vec![false; n];
    let mut scale = 1.0f32;
    for _ in 0..8 {
        let mut left = 0usize;
        for i in 0..n {
            if frag.alpha[i] == 0 {
                eaten[i] = false;
                continue;
            }
            let reach = (strength[i] * eat * scale * (1.0 + 0.45 * fine[i])).max(0.0);
            let mut gone = frag.depth[i] < reach;
            if !gone && !holes.is_empty() {
                let (x, y) = ((i % w) as f32, (i / w) as f32);
                for h in &holes {
                    let (ddx, ddy) = (x - h.centre.0, y - h.centre.1);
                    let r = (ddx * ddx + ddy * ddy).sqrt() / (h.radius * scale);
                    if r + 0.35 * hole_noise[i] < 1.0 {
                        gone = true;
                        break;
                    }
                }
            }
            eaten[i] = gone;
            if !gone {
                left += 1;
            }
        }
        if left as f32 >= 0.55 * original {
            break;
        }
        scale *= 0.7;
        if scale < 0.06 {
            eaten.iter_mut().for_each(|e| *e = false);
            break;
        }
    }

    // Near holes the char and scorch bands apply all round.
    if !holes.is_empty() {
        for (i, st) in strength.iter_mut().enumerate() {
            if frag.alpha[i] == 0 {
                continue;
            }
            let (x, y) = ((i % w) as f32, (i / w) as f32);
            for h in &holes {
                let (ddx, ddy) = (x - h.centre.0, y - h.centre.1);
                let d = (ddx * ddx + ddy * ddy).sqrt() - h.radius * scale;
                let m = 1.0 - smoothstep(0.0, 1.5 * (char_w + scorch_w), d);
                *st = st.max(m);
            }
        }
    }

    // Crumbs of paper cut off by the burn fall away.
    let mut remaining: Vec<u8> = (0..n)
        .map(|i| if frag.alpha[i] != 0 && !eaten[i] { 255 } else { 0 })
        .collect();
    drop_crumbs(&mut remaining, &mut eaten, width, height, (original * 0.002).max(24.0))?;
    // Distance of what is left to the nearest eaten or transparent pixel.
    let t_dist = distance(&remaining, width, height)?;
    for i in 0..n {
        if frag.alpha[i] == 0 {
            continue;
        }
        if eaten[i] {
            frag.alpha[i] = 0;
            for c in 0..3 {
                frag.colour[i * 3 + c] = 0.0;
            }
            continue;
        }
        let m = strength[i];
        if m < 0.02 {
            continue;
        }
        let t = t_dist[i] + 0.8 * fine[i];
        let cw = m * char_w;
        let sw = m * scorch_w;
        if t < cw + sw {
            // Scorch: yellow-brown far out, dark brown, then black at the char band.
            let q = if t < cw {
                1.0
            } else {
                (1.0 - (t - cw) / sw).clamp(0.0, 1.0).powf(1.6)
            };
            let q = q * m.sqrt();
            let factors = [1.0 - q.powf(0.6), 1.0 - q.powf(1.0), 1.0 - q.powf(1.8) * 0.97];
            for (v, f) in frag.colour[i * 3..i * 3 + 3].iter_mut().zip(factors) {
                *v *= f.max(0.0);
            }
            if t < cw {
                // Char: near black with a little texture and a grey ash fringe at the very edge.
                let grain = 0.5 + 0.5 * fine[(i + 7) % n].clamp(-1.0, 1.0);
                let mut base = [14.0 + 10.0 * grain, 15.0 + 11.0 * grain, 18.0 + 14.0 * grain];
                if t_dist[i] < 1.6 && fine[(i + 13) % n] > 0.6 {
                    base = [62.0, 64.0, 66.0];
                }
                let k = smoothstep(cw, cw * 0.5, t) * m.sqrt();
                for (v, b) in frag.colour[i * 3..i * 3 + 3].iter_mut().zip(base) {
                    *v += (b - *v) * k;
                }
            }
        }
    }
    frag.area = frag.alpha.iter().filter(|&&a| a != 0).count();
    Ok(())
}

/// Clears the pieces of `mask` smaller than `min_px` pixels, other than the largest, marking
/// them in `eaten`.
fn drop_crumbs(mask: &mut [u8], eaten: &mut [bool], width: i32, height: i32, min_px: f32) -> opencv::Result<()> {
    let m = Mat::new_rows_cols_with_data(height, width, &*mask)?;
    let mut labels = Mat::default();
    let mut stats = Mat::default();
    let mut centroids = Mat::default();
    let count = imgproc::connected_components_with_stats(&m, &mut labels, &mut stats, &mut centroids, 8, core::CV_32S)?;
    if count <= 2 {
        return Ok(());
    }
    let areas: Vec<i32> = (0..count)
        .map(|l| stats.at_2d::<i32>(l, imgproc::CC_STAT_AREA).copied())
        .collect::<opencv::Result<_>>()?;
    let largest = (1..count as usize).max_by_key(|&l| areas[l]).unwrap_or(1);
    let drop: Vec<bool> = (0..count as usize)
        .map(|l| l != 0 && l != largest && (areas[l] as f32) < min_px)
        .collect();
    if !drop.iter().any(|&d| d) {
        return Ok(());
    }
    for (i, &l) in labels.data_typed::<i32>()?.iter().enumerate() {
        if drop[l as usize] {
            mask[i] = 0;
            eaten[i] = true;
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tear::{cut_fragments, TearParams};
    use opencv::core::{Point, Vector, CV_8UC1};

    /// A paper-coloured torn-ish blob with dark text strokes, `size`×`size` px.
    fn synthetic_fragment(size: i32, seed: u64) -> Mat {
        let mut rgba = Mat::new_rows_cols_with_default(size, size, CV_8UC4, Scalar::all(0.0)).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let c = size as f32 / 2.0;
        let pts: Vector<Point> = (0..40)
            .map(|k| {
                let a = k as f32 / 40.0 * std::f32::consts::TAU;
                let r = c * rng.gen_range(0.75..0.92);
                Point::new((c + r * a.cos()) as i32, (c + r * a.sin()) as i32)
            })
            .collect();
        let mut polys = Vector::<Vector<Point>>::new();
        polys.push(pts);
        imgproc::fill_poly(
            &mut rgba,
            &polys,
            Scalar::new(215.0, 230.0, 238.0, 255.0),
            imgproc::LINE_8,
            0,
            Point::new(0, 0),
        )
        .unwrap();
        let mut mask = Mat::new_rows_cols_with_default(size, size, CV_8UC1, Scalar::all(0.0)).unwrap();
        imgproc::fill_poly(
            &mut mask,
            &polys,
            Scalar::all(255.0),
            imgproc::LINE_8,
            0,
            Point::new(0, 0),
        )
        .unwrap();
        // Text lines, drawn only on the paper.
        let mut text = rgba.try_clone().unwrap();
        for row in (size / 8..size - size / 8).step_by(18) {
            let mut x = size / 8;
            while x < size - size / 8 {
                let len = rng.gen_range(4..14);
                imgproc::line(
                    &mut text,
                    Point::new(x, row),
                    Point::new(x + len, row + rng.gen_range(-3..4)),
                    Scalar::new(30.0, 25.0, 20.0, 255.0),
                    2,
                    imgproc::LINE_8,
                    0,
                )
                .unwrap();
                x += len + rng.gen_range(3..8);
            }
        }
        text.copy_to_masked(&mut rgba, &mask).unwrap();
        rgba
    }

    fn pixels(m: &Mat) -> Vec<[u8; 4]> {
        m.data_bytes()
            .unwrap()
            .chunks_exact(4)
            .map(|p| [p[0], p[1], p[2], p[3]])
            .collect()
    }

    fn area(m: &Mat) -> usize {
        pixels(m).iter().filter(|p| p[3] > 0).count()
    }

    fn mean_gray_inside(m: &Mat) -> f64 {
        let px = pixels(m);
        let inside: Vec<_> = px.iter().filter(|p| p[3] > 0).collect();
        inside
            .iter()
            .map(|p| (f64::from(p[0]) + f64::from(p[1]) + f64::from(p[2])) / 3.0)
            .sum::<f64>()
            / inside.len() as f64
    }

    /// Pixels transparent in `before` stay transparent and black in `after`.
    fn assert_outside_untouched(before: &Mat, after: &Mat) {
        for (i, (a, b)) in pixels(before).iter().zip(pixels(after)).enumerate() {
            if a[3] == 0 {
                assert_eq!(b, [0, 0, 0, 0], "pixel {i} outside the fragment changed");
            }
        }
    }

    #[test]
    fn levels_names_and_intensities() {
        for level in DamageLevel::all() {
            assert_eq!(level.name().parse::<DamageLevel>().unwrap(), level);
            assert_eq!(level.to_string(), level.name());
        }
        assert_eq!("Very_Strong".parse::<DamageLevel>().unwrap(), DamageLevel::VeryStrong);
        assert!("severe".parse::<DamageLevel>().is_err());
        for v in MediumVariant::all() {
            assert_eq!(v.name().parse::<MediumVariant>().unwrap(), v);
        }
        assert!(DamageLevel::None < DamageLevel::VeryStrong);
        assert!(Damage::for_level(DamageLevel::None, MediumVariant::Burn).is_none());
        let m = Damage::for_level(DamageLevel::Medium, MediumVariant::Stain);
        assert_eq!((m.burn, m.stain, m.crumple), (0.0, 0.5, 0.0));
        let s = Damage::for_level(DamageLevel::Strong, MediumVariant::Burn);
        assert_eq!((s.burn, s.stain, s.crumple), (0.7, 0.7, 0.7));
        let v = Damage::for_level(DamageLevel::VeryStrong, MediumVariant::Crumple);
        assert_eq!((v.burn, v.stain, v.crumple), (1.0, 1.0, 1.0));
        let json = serde_json::to_string(&DamageLevel::VeryStrong).unwrap();
        assert_eq!(
            serde_json::from_str::<DamageLevel>(&json).unwrap(),
            DamageLevel::VeryStrong
        );
        let d: Damage = serde_json::from_str(&serde_json::to_string(&v).unwrap()).unwrap();
        assert_eq!(d, v);
    }

    #[test]
    fn none_leaves_the_image_unchanged() {
        let f = synthetic_fragment(200, 1);
        let out = apply_damage(&f, &Damage::default(), 5).unwrap();
        assert_eq!(out.data_bytes().unwrap(), f.data_bytes().unwrap());
    }

    #[test]
    fn rejects_bad_input() {
        let f = synthetic_fragment(50, 1);
        let bad = Damage {
            burn: 1.5,
            ..Damage::default()
        };
        assert!(matches!(
            apply_damage(&f, &bad, 0),
            Err(DamageError::InvalidIntensity { .. })
        ));
        let nan = Damage {
            stain: f64::NAN,
            ..Damage::default()
        };
        assert!(matches!(
            apply_damage(&f, &nan, 0),
            Err(DamageError::InvalidIntensity { .. })
        ));
        assert!(matches!(
            apply_damage(&Mat::default(), &Damage::default(), 0),
            Err(DamageError::EmptyFragment)
        ));
        let bgr = Mat::new_rows_cols_with_default(10, 10, core::CV_8UC3, Scalar::all(0.0)).unwrap();
        assert!(matches!(
            apply_damage(&bgr, &Damage::default(), 0),
            Err(DamageError::NotBgra(_))
        ));
        let empty = Mat::new_rows_cols_with_default(10, 10, CV_8UC4, Scalar::all(0.0)).unwrap();
        let out = apply_damage(
            &empty,
            &Damage {
                burn: 1.0,
                stain: 1.0,
                crumple: 1.0,
            },
            0,
        )
        .unwrap();
        assert_eq!(area(&out), 0);
    }

    #[test]
    fn tiny_and_borderless_fragments_do_not_panic() {
        let all = Damage {
            burn: 1.0,
            stain: 1.0,
            crumple: 1.0,
        };
        for (w, h) in [(1, 1), (3, 2), (2, 40), (64, 64)] {
            let opaque =
                Mat::new_rows_cols_with_default(h, w, CV_8UC4, Scalar::new(200.0, 210.0, 220.0, 255.0)).unwrap();
            let out = apply_damage(&opaque, &all, 1).unwrap();
            assert_eq!((out.cols(), out.rows()), (w, h));
            assert!(area(&out) * 2 >= area(&opaque));
        }
    }

    #[test]
    fn burn_eats_the_edge_but_keeps_half() {
        let f = synthetic_fragment(300, 2);
        let before = area(&f);
        for (intensity, min_loss) in [(0.5, 0.01), (1.0, 0.04)] {
            for seed in 0..4 {
                let out = apply_damage(
                    &f,
                    &Damage {
                        burn: intensity,
                        ..Damage::default()
                    },
                    seed,
                )
                .unwrap();
                assert_outside_untouched(&f, &out);
                let after = area(&out);
                assert!(after < before, "burn {intensity} did not eat anything");
                let kept = after as f64 / before as f64;
                assert!(kept >= 0.5, "burn {intensity} kept only {kept:.2}");
                assert!(kept <= 1.0 - min_loss, "burn {intensity} kept {kept:.3}");
                // Char: some remaining pixels are near black although the paper had none
                // that dark apart from the thin text.
                let dark = pixels(&out)
                    .iter()
                    .filter(|p| p[3] > 0 && p[0] < 40 && p[1] < 40 && p[2] < 45)
                    .count();
                let dark_before = pixels(&f)
                    .iter()
                    .filter(|p| p[3] > 0 && p[0] < 40 && p[1] < 40 && p[2] < 45)
                    .count();
                assert!(dark > dark_before, "no char band");
            }
        }
    }

    #[test]
    fn stain_darkens_but_keeps_the_area() {
        let f = synthetic_fragment(300, 3);
        for seed in 0..3 {
            let out = apply_damage(
                &f,
                &Damage {
                    stain: 0.7,
                    ..Damage::default()
                },
                seed,
            )
            .unwrap();
            assert_outside_untouched(&f, &out);
            assert_eq!(area(&out), area(&f));
            assert_eq!(
                pixels(&out).iter().map(|p| p[3]).collect::<Vec<_>>(),
                pixels(&f).iter().map(|p| p[3]).collect::<Vec<_>>()
            );
            let (g0, g1) = (mean_gray_inside(&f), mean_gray_inside(&out));
            assert!(g1 < g0 - 1.0, "mean gray {g0:.1} -> {g1:.1}");
            assert!(g1 > 0.6 * g0, "stain too dark: {g0:.1} -> {g1:.1}");
        }
    }

    #[test]
    fn crumple_keeps_the_outline_and_shades() {
        let f = synthetic_fragment(300, 4);
        let out = apply_damage(
            &f,
            &Damage {
                crumple: 1.0,
                ..Damage::default()
            },
            9,
        )
        .unwrap();
        assert_outside_untouched(&f, &out);
        let (a0, a1) = (area(&f) as f64, area(&out) as f64);
        assert!((a1 / a0 - 1.0).abs() < 0.03, "area {a0} -> {a1}");
        // Shading and warp change many pixels, but mildly on average.
        let (p0, p1) = (pixels(&f), pixels(&out));
        let mut changed = 0usize;
        let mut total_diff = 0.0f64;
        let mut inside = 0usize;
        for (a, b) in p0.iter().zip(&p1) {
            if a[3] > 0 {
                inside += 1;
                let d: i32 = (0..3).map(|c| (i32::from(a[c]) - i32::from(b[c])).abs()).sum();
                if d > 6 {
                    changed += 1;
                }
                total_diff += f64::from(d) / 3.0;
            }
        }
        assert!(
            changed as f64 > 0.3 * inside as f64,
            "only {changed} of {inside} changed"
        );
        let mean_diff = total_diff / inside as f64;
        assert!(mean_diff < 40.0, "mean change {mean_diff:.1} is not mild");
        let (g0, g1) = (mean_gray_inside(&f), mean_gray_inside(&out));
        assert!((g0 - g1).abs() < 0.1 * g0, "shading moved the mean {g0:.1} -> {g1:.1}");
    }

    #[test]
    fn crumple_warp_has_no_mean_shift_rotation_or_scale() {
        // So the ground-truth pose stays valid: the warp only moves content locally.
        let f = synthetic_fragment(300, 6);
        let frag = Work::new(&f, true).unwrap();
        let w = frag.width as usize;
        for seed in 0..4 {
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            let maps = crumple_maps(&frag, 1.0, &mut rng).unwrap();
            let dx: Vec<f32> = maps.map_x.iter().enumerate().map(|(i, m)| m - (i % w) as f32).collect();
            let dy: Vec<f32> = maps.map_y.iter().enumerate().map(|(i, m)| m - (i / w) as f32).collect();
            let (fx, fy) = (affine_fit(&frag, &dx), affine_fit(&frag, &dy));
            for v in fx.iter().chain(&fy) {
                assert!(v.abs() < 1e-3, "seed {seed}: affine part {fx:?} {fy:?}");
            }
            // But it does move content, by at most a little more than 1.5 % of the size.
            let peak = dx.iter().chain(&dy).fold(0.0f32, |a, v| a.max(v.abs()));
            assert!(peak > 0.5 && peak < 0.015 * frag.size + 3.0, "peak displacement {peak}");
            // Outside the paper nothing moves, and the shading stays within ±15 % plus creases.
            for i in 0..frag.len() {
                if frag.alpha[i] == 0 {
                    assert_eq!((dx[i], dy[i]), (0.0, 0.0));
                } else {
                    assert!((0.5..1.5).contains(&maps.shade[i]), "shade {}", maps.shade[i]);
                }
            }
        }
    }

    #[test]
    fn deterministic_per_seed() {
        let f = synthetic_fragment(160, 5);
        let d = Damage::for_level(DamageLevel::VeryStrong, MediumVariant::Burn);
        let a = apply_damage(&f, &d, 3).unwrap();
        let b = apply_damage(&f, &d, 3).unwrap();
        let c = apply_damage(&f, &d, 4).unwrap();
        assert_eq!(a.data_bytes().unwrap(), b.data_bytes().unwrap());
        assert_ne!(a.data_bytes().unwrap(), c.data_bytes().unwrap());
        assert_eq!((a.cols(), a.rows()), (f.cols(), f.rows()));
        assert_eq!(a.typ(), CV_8UC4);
    }

    #[test]
    fn very_strong_on_a_torn_fragment_keeps_half_and_stays_inside() {
        let path = concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../data/references/typewritten/letter-1972.png"
        );
        let page = opencv::imgcodecs::imread(path, opencv::imgcodecs::IMREAD_COLOR).unwrap();
        assert!(!page.empty(), "could not read {path}");
        let fragments = cut_fragments(&page, 3, 8, &TearParams::default()).unwrap();
        for (k, f) in fragments.iter().enumerate() {
            let d = Damage::for_level(DamageLevel::VeryStrong, MediumVariant::Burn);
            let out = apply_damage(&f.rgba, &d, k as u64).unwrap();
            assert_outside_untouched(&f.rgba, &out);
            let kept = area(&out) as f64 / area(&f.rgba) as f64;
            assert!((0.5..0.99).contains(&kept), "fragment {k} kept {kept:.2}");
        }
    }
}
