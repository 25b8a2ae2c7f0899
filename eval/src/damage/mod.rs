//! Damage filters for torn fragments, in two independent families.
//!
//! - **Classic** (what the methods were developed on): burns (eaten, charred and scorched
//!   edges, burn holes), stains (water tide marks, tea/coffee blotches, foxing) and crumpling
//!   (creases, smooth warps, uneven lighting). One file per filter (`burn`, `stain`,
//!   `crumple`), sharing the working copy of the fragment and the random fields in `work`.
//!   The crumple warp fades to zero at the outline and has zero mean, so the fragment's
//!   ground-truth pose stays valid.
//! - **Archival** (`archival`, written afterwards and separately, for held-out measurement):
//!   large water stains with tide lines, ageing (yellowing, foxing, mould), faded ink, paper
//!   loss, tape, and the camera (defocus, uneven light, noise, JPEG).
//!
//! Every filter works on a BGRA fragment (`CV_8UC4`, alpha 0 outside with colour 0) and only
//! touches pixels with alpha > 0; burns and paper loss may make some of them transparent. No
//! filter moves the paper, so the ground-truth pose is kept.

mod archival;
mod burn;
mod crumple;
mod stain;
#[cfg(test)]
mod tests;
mod work;

use burn::burn;
use crumple::crumple;
use opencv::core::{Mat, CV_8UC4};
use opencv::prelude::*;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use stain::stain;
use std::fmt;
use std::str::FromStr;
use work::Work;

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

/// The one of `all` whose name is `s`, ignoring case and surrounding space.
fn by_name<T: Copy>(
    s: &str,
    all: impl IntoIterator<Item = T>,
    name: fn(&T) -> &'static str,
    what: &'static str,
    expected: &'static str,
) -> Result<T, UnknownNameError> {
    let key = s.trim().to_ascii_lowercase();
    all.into_iter()
        .find(|t| name(t) == key)
        .ok_or_else(|| UnknownNameError {
            what,
            input: s.to_string(),
            expected,
        })
}

/// A name that is not one of the known damage levels, families or variants.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown {what} {input:?} (expected one of: {expected})")]
pub struct UnknownNameError {
    /// What was being parsed ("damage level", "damage family" or "medium variant").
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

/// A family of damage filters: the classic one the methods were developed on, or the
/// archival one, built independently to measure them on damage they were not tuned for.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize, PartialOrd, Ord)]
#[serde(rename_all = "kebab-case")]
pub enum DamageFamily {
    /// Burn, stain, crumple.
    #[default]
    Classic,
    /// Water, ageing, fading, loss, tape, camera.
    Archival,
}

impl DamageFamily {
    /// Both families, classic first.
    pub fn all() -> [DamageFamily; 2] {
        [DamageFamily::Classic, DamageFamily::Archival]
    }

    /// The family's name: "classic" or "archival".
    pub fn name(&self) -> &'static str {
        match self {
            DamageFamily::Classic => "classic",
            DamageFamily::Archival => "archival",
        }
    }

    /// The family's kinds of damage, in the order the medium level deals them to fragments.
    pub fn kinds(&self) -> &'static [MediumVariant] {
        match self {
            DamageFamily::Classic => &[MediumVariant::Burn, MediumVariant::Stain, MediumVariant::Crumple],
            DamageFamily::Archival => &[
                MediumVariant::Water,
                MediumVariant::Ageing,
                MediumVariant::Fading,
                MediumVariant::Loss,
                MediumVariant::Tape,
                MediumVariant::Camera,
            ],
        }
    }
}

impl fmt::Display for DamageFamily {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for DamageFamily {
    type Err = UnknownNameError;

    /// Parses a family's [`name`](DamageFamily::name), ignoring case.
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        by_name(
            s,
            DamageFamily::all(),
            DamageFamily::name,
            "damage family",
            "classic, archival",
        )
    }
}

/// Which single kind of damage the medium level applies (one of its family's kinds).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize, PartialOrd, Ord)]
#[serde(rename_all = "kebab-case")]
pub enum MediumVariant {
    /// Burn only (classic).
    Burn,
    /// Stain only (classic).
    Stain,
    /// Crumple only (classic).
    Crumple,
    /// Water stains and tide lines over large areas (archival).
    Water,
    /// Yellowing, discolouration, foxing and mould (archival).
    Ageing,
    /// Faded and bleached ink (archival).
    Fading,
    /// Paper lost at the edge and insect holes (archival).
    Loss,
    /// A strip of aged tape (archival).
    Tape,
    /// Defocus, uneven light, sensor and JPEG noise (archival).
    Camera,
}

impl MediumVariant {
    /// All variants, the classic family's first.
    pub fn all() -> [MediumVariant; 9] {
        [
            MediumVariant::Burn,
            MediumVariant::Stain,
            MediumVariant::Crumple,
            MediumVariant::Water,
            MediumVariant::Ageing,
            MediumVariant::Fading,
            MediumVariant::Loss,
            MediumVariant::Tape,
            MediumVariant::Camera,
        ]
    }

    /// The variant's name, e.g. "burn" or "water".
    pub fn name(&self) -> &'static str {
        match self {
            MediumVariant::Burn => "burn",
            MediumVariant::Stain => "stain",
            MediumVariant::Crumple => "crumple",
            MediumVariant::Water => "water",
            MediumVariant::Ageing => "ageing",
            MediumVariant::Fading => "fading",
            MediumVariant::Loss => "loss",
            MediumVariant::Tape => "tape",
            MediumVariant::Camera => "camera",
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
        by_name(
            s,
            MediumVariant::all(),
            MediumVariant::name,
            "medium variant",
            "burn, stain, crumple, water, ageing, fading, loss, tape, camera",
        )
    }
}

/// Intensities of every kind of damage, each in [0, 1] (0: none). The first three are the
/// classic family's, the rest the archival family's.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Damage {
    /// Eaten, charred and scorched edges, and burn holes from about 0.6 up.
    pub burn: f64,
    /// Water tide marks, tea/coffee blotches and foxing spots.
    pub stain: f64,
    /// Creases, a smooth warp and uneven lighting.
    pub crumple: f64,
    /// Water stains over large areas with tide lines, and ink that ran.
    #[serde(default)]
    pub water: f64,
    /// Yellowing, patchy discolouration, foxing with halos, mould colonies.
    #[serde(default)]
    pub ageing: f64,
    /// Ink bleached unevenly towards the paper and browned.
    #[serde(default)]
    pub fading: f64,
    /// Paper lost at the edge, insect holes and tracks (up to a third of the fragment).
    #[serde(default)]
    pub loss: f64,
    /// A strip of yellowed tape with glare.
    #[serde(default)]
    pub tape: f64,
    /// Defocus, uneven light, sensor noise and JPEG compression.
    #[serde(default)]
    pub camera: f64,
}

impl Damage {
    /// The intensities of a level in `family`: `None` all 0; `Medium` only the variant's
    /// component, at 0.5; `Strong` all of the family's at 0.7; `VeryStrong` all of the
    /// family's at 1.0. The variant only matters for `Medium`.
    pub fn for_level(family: DamageFamily, level: DamageLevel, variant: MediumVariant) -> Damage {
        let mut damage = Damage::default();
        match level {
            DamageLevel::None => {}
            DamageLevel::Medium => *damage.intensity_mut(variant) = 0.5,
            DamageLevel::Strong | DamageLevel::VeryStrong => {
                let value = if level == DamageLevel::Strong { 0.7 } else { 1.0 };
                for &kind in family.kinds() {
                    *damage.intensity_mut(kind) = value;
                }
            }
        }
        damage
    }

    /// The intensity of one kind.
    pub fn intensity(&self, kind: MediumVariant) -> f64 {
        let mut copy = *self;
        *copy.intensity_mut(kind)
    }

    fn intensity_mut(&mut self, kind: MediumVariant) -> &mut f64 {
        match kind {
            MediumVariant::Burn => &mut self.burn,
            MediumVariant::Stain => &mut self.stain,
            MediumVariant::Crumple => &mut self.crumple,
            MediumVariant::Water => &mut self.water,
            MediumVariant::Ageing => &mut self.ageing,
            MediumVariant::Fading => &mut self.fading,
            MediumVariant::Loss => &mut self.loss,
            MediumVariant::Tape => &mut self.tape,
            MediumVariant::Camera => &mut self.camera,
        }
    }

    /// Whether every intensity is 0.
    pub fn is_none(&self) -> bool {
        MediumVariant::all().iter().all(|&kind| self.intensity(kind) == 0.0)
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
        /// Which intensity ("burn", "water", ...).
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
/// illumination), as the photograph of a damaged sheet would show them; then the archival
/// kinds (see the `archival` module), the camera last. Each kind draws from its own random
/// stream, so e.g. the burn pattern for a seed does not change with the stain intensity.
/// Pixels with alpha 0 stay transparent with colour 0; burns and paper loss turn some
/// fragment pixels transparent but always keep at least half of the fragment. With all
/// intensities 0 the result equals the input.
pub fn apply_damage(fragment_bgra: &Mat, damage: &Damage, seed: u64) -> Result<Mat, DamageError> {
    if fragment_bgra.empty() || fragment_bgra.cols() <= 0 || fragment_bgra.rows() <= 0 {
        return Err(DamageError::EmptyFragment);
    }
    if fragment_bgra.typ() != CV_8UC4 {
        return Err(DamageError::NotBgra(fragment_bgra.typ()));
    }
    for kind in MediumVariant::all() {
        let value = damage.intensity(kind);
        if !(0.0..=1.0).contains(&value) {
            return Err(DamageError::InvalidIntensity {
                name: kind.name(),
                value,
            });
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
    archival::archival(&mut frag, damage, stream)?;
    frag.into_mat()
}
