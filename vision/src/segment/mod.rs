//! Finding the fragments lying on the table in a camera image.
//!
//! Each method says where the bare table surely is; the rest is shared, at full resolution:
//! 1. a model of the bare table ([`table_model`]) is fitted there, and every pixel gets a
//!    paper score: its distance from the table's appearance, in units of the table's spread;
//! 2. the table is every table-like pixel (within [`SegmentParams::table_sigma`]) connected to
//!    the sure table, a shadow only near lit table; all else is paper. Print as dark as the
//!    table inside a fragment stays paper, because the fragment's paper encloses it, and the
//!    table seen between fragments is table however a network saw it;
//! 3. a small opening takes specks of table texture off the edges, a band along each edge is
//!    decided again by the fragment's own threshold ([`refine`]), and small holes are filled;
//! 4. touching fragments are split ([`split`]) and each piece becomes a [`SegmentedFragment`]
//!    ([`instances`]); pieces whose median score is too close to the table's (wood grain) are
//!    dropped, and faint ones (a dark photograph on dark felt) are cut out again from the
//!    score smoothed around them ([`faint`]).
//!
//! The frame is median-filtered (3 px) first: the sensor's noise would otherwise make about one
//! bare-table pixel in ten look unlike the table.
//!
//! The methods:
//! - `u2netp-int8`, `u2netp` and `u2net`: REMBG's salient-object networks through ONNX
//!   Runtime ([`u2net`]); `u2netp-int8` is U²-NetP quantized to 8 bits by the set-up.
//!   The sure table is where the network sees no object, away from what it sees. At 320×320
//!   for the whole frame the networks' edges are several pixels off and, on a crowded table,
//!   they call the table between fragments foreground too, so their output is used only to
//!   find the table, never as the mask.
//! - `classical`: no model file needed. The sure table is a ring along the image border (the
//!   detection area must leave some bare table around the fragments); the table model is
//!   fitted there, then again to everything that Otsu's threshold of the first score calls
//!   table.

pub mod faint;
pub mod instances;
pub mod refine;
pub mod split;
pub mod table_model;
pub mod u2net;

use crate::morphology::{grow_square, morph, parts_touching};
use crate::onnx::ModelStore;
use crate::VisionError;
use folio_core::FragmentRecord;
use opencv::core::{self, Mat, Rect, Scalar, Vector, CV_8UC1};
use opencv::imgproc;
use opencv::prelude::*;
use refine::{fill_small_holes, otsu, refine_boundary};
use split::SplitParams;
use table_model::{score_to_u8, LabImage, TableModel};
use u2net::{U2Net, U2NetModel};

/// Paper score (in units of the table's spread) per 8-bit step when the score is thresholded.
const SCORE_GAIN: f64 = 4.0;
/// Saliency above which U²-Net's output counts as paper.
const SALIENCY_THRESHOLD: f32 = 0.5;
/// Saliency below which U²-Net's output is sure to be table.
const SURE_TABLE_SALIENCY: f32 = 0.05;

/// A segmentation method.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SegmentMethod {
    /// U²-Net (176 MB).
    U2Net,
    /// U²-NetP (4.6 MB).
    U2NetP,
    /// U²-NetP quantized to 8 bits by the set-up (2.2× faster, as accurate on the table
    /// scenes), the default when its model is installed.
    U2NetPInt8,
    /// Table model and Otsu's threshold; needs no model file.
    Classical,
}

impl SegmentMethod {
    /// Every method, in the order reports list them.
    pub fn all() -> [SegmentMethod; 4] {
        [Self::U2NetPInt8, Self::U2NetP, Self::U2Net, Self::Classical]
    }

    /// The method's name on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Self::U2Net => "u2net",
            Self::U2NetP => "u2netp",
            Self::U2NetPInt8 => "u2netp-int8",
            Self::Classical => "classical",
        }
    }

    /// The method called `name`.
    pub fn from_name(name: &str) -> Result<Self, VisionError> {
        Self::all()
            .into_iter()
            .find(|method| method.name() == name)
            .ok_or_else(|| VisionError::UnknownMethod {
                name: name.to_string(),
                available: Self::all().map(Self::name).join(", "),
            })
    }

    fn network(self) -> Option<U2NetModel> {
        match self {
            Self::U2Net => Some(U2NetModel::Full),
            Self::U2NetP => Some(U2NetModel::Small),
            Self::U2NetPInt8 => Some(U2NetModel::SmallInt8),
            Self::Classical => None,
        }
    }
}

/// Settings of the shared full-resolution steps.
#[derive(Debug, Clone, PartialEq)]
pub struct SegmentParams {
    /// Pieces smaller than this many pixels are dropped (default 400: 2×2 cm at 10 px/cm).
    pub min_fragment_px: i32,
    /// Holes in a fragment's mask up to this many pixels are filled (default 300).
    pub max_hole_px: i32,
    /// Aperture of the median filter that takes the sensor's noise off the image before the
    /// table is modelled (default 3 px, made odd; 1 turns it off). Without it about one bare-felt pixel
    /// in ten scores as unlike the table.
    pub denoise_px: i32,
    /// A pixel within this many table spreads of the table model is table-like (default 3).
    pub table_sigma: f32,
    /// A piece whose median paper score is below this many table spreads is table texture
    /// (wood grain, a stain on the felt), not a fragment (default 3.5; the faintest fragments
    /// of the benchmark score 4).
    pub paper_sigma: f32,
    /// A fragment whose median paper score is below this many table spreads is faint, and is
    /// cut out again from the score smoothed around it ([`faint`]; default 6).
    pub faint_sigma: f32,
    /// Radius of the opening that takes thin specks of table texture off the fragments' edges
    /// (default 1 px).
    pub open_px: i32,
    /// Half-width of the band along the fragments' edges where each pixel is decided again by
    /// the fragment's own threshold (default 2 px).
    pub band_px: i32,
    /// How far a cast shadow reaches (default 16 px): the table model is fitted at least this
    /// far from paper, and a darkened table-coloured pixel is table only this close to lit
    /// table.
    pub shadow_margin_px: i32,
    /// When a piece of the mask is several touching fragments.
    pub split: SplitParams,
    /// Width of the image-border ring where the classical method models the table
    /// (default 24 px).
    pub border_px: i32,
}

impl SegmentParams {
    /// The highest 8-bit paper score that is still table-like.
    fn table_like_score(&self) -> u8 {
        sigma_to_score(self.table_sigma)
    }
}

/// A distance from the table model, in table spreads, as an 8-bit paper score.
fn sigma_to_score(sigma: f32) -> u8 {
    (f64::from(sigma) * SCORE_GAIN).round().clamp(0.0, 255.0) as u8
}

impl Default for SegmentParams {
    fn default() -> Self {
        Self {
            min_fragment_px: 400,
            max_hole_px: 300,
            denoise_px: 3,
            table_sigma: 3.0,
            paper_sigma: 3.5,
            faint_sigma: 6.0,
            open_px: 1,
            band_px: 2,
            shadow_margin_px: 16,
            split: SplitParams::default(),
            border_px: 24,
        }
    }
}

/// One fragment found in a camera image: the record everyone shares, and the mask that only
/// segmentation and the cut-outs need.
#[derive(Debug, Clone)]
pub struct SegmentedFragment {
    /// Its number (1-based, top to bottom by centroid), outline, centroid, box, area and frame.
    pub record: FragmentRecord,
    /// `CV_8UC1` mask covering the record's `bbox`, 255 on the fragment.
    pub mask: Mat,
}

impl SegmentedFragment {
    /// The fragment cut out of `image` (BGR): BGRA covering `bbox`, alpha = the mask.
    pub fn cutout(&self, image: &Mat) -> Result<Mat, VisionError> {
        let [x, y, w, h] = self.record.bbox;
        let crop = Mat::roi(image, Rect::new(x, y, w, h))?;
        let mut channels = Vector::<Mat>::new();
        core::split(&crop, &mut channels)?;
        channels.push(self.mask.try_clone()?);
        let mut rgba = Mat::default();
        core::merge(&channels, &mut rgba)?;
        Ok(rgba)
    }
}

/// A ready segmenter: the method, its loaded network if it has one, and the settings.
pub struct Segmenter {
    method: SegmentMethod,
    network: Option<U2Net>,
    params: SegmentParams,
}

impl Segmenter {
    /// Prepares `method`, loading its network from `store` to run on `threads` threads.
    /// Errors when the network's model or ONNX Runtime is missing, naming what to install.
    pub fn new(method: SegmentMethod, store: &ModelStore, threads: usize) -> Result<Self, VisionError> {
        let network = method
            .network()
            .map(|model| U2Net::load(model, store, threads))
            .transpose()?;
        Ok(Self {
            method,
            network,
            params: SegmentParams::default(),
        })
    }

    /// The 8-bit U²-NetP when it can be loaded, else U²-NetP, otherwise the classical method
    /// (with a warning that says why).
    pub fn best_available(store: &ModelStore, threads: usize) -> Self {
        let mut problems = Vec::new();
        for method in [SegmentMethod::U2NetPInt8, SegmentMethod::U2NetP] {
            match Self::new(method, store, threads) {
                Ok(segmenter) => return segmenter,
                Err(problem) => problems.push(format!("{}: {problem}", method.name())),
            }
        }
        tracing::warn!(
            "U²-NetP unavailable ({}); segmenting with the classical method",
            problems.join("; ")
        );
        Self {
            method: SegmentMethod::Classical,
            network: None,
            params: SegmentParams::default(),
        }
    }

    /// The same segmenter with other settings.
    pub fn with_params(mut self, params: SegmentParams) -> Self {
        self.params = params;
        self
    }

    /// The method in use.
    pub fn method(&self) -> SegmentMethod {
        self.method
    }

    /// The fragments in `image` (BGR `CV_8UC3`), numbered top to bottom; `source` names the
    /// frame in their records (its file, or the camera frame's label).
    pub fn segment(&mut self, image: &Mat, source: &str) -> Result<Vec<SegmentedFragment>, VisionError> {
        let lab = denoised_lab(image, self.params.denoise_px)?;
        let evidence = match self.network.as_mut() {
            Some(network) => network_evidence(&lab, &network.foreground(image)?, &self.params)?,
            None => classical_evidence(&lab, &self.params)?,
        };
        let paper = paper_off_the_table(&evidence, self.params.table_like_score(), self.params.shadow_margin_px)?;
        let paper = morph(&paper, imgproc::MORPH_OPEN, self.params.open_px)?;
        let paper = refine_boundary(&paper, &evidence.score, self.params.band_px)?;
        let paper = fill_small_holes(&paper, self.params.max_hole_px)?;
        let least_median = sigma_to_score(self.params.paper_sigma);
        let faint_median = sigma_to_score(self.params.faint_sigma);
        let mut fragments = Vec::new();
        let mut faint = Vec::new();
        for fragment in instances::fragments_of(image, &paper, self.params.split, self.params.min_fragment_px)? {
            let median = median_score(&fragment, &evidence.score)?;
            if median >= least_median {
                if median < faint_median {
                    faint.push(fragments.len());
                }
                fragments.push(fragment);
            }
        }
        for k in faint {
            fragments[k] = faint::regrow(&fragments, k, &evidence.score, SCORE_GAIN)?;
        }
        instances::sort_top_to_bottom(&mut fragments);
        for (k, fragment) in fragments.iter_mut().enumerate() {
            fragment.record.index = k + 1;
            fragment.record.source = source.to_string();
        }
        Ok(fragments)
    }
}

/// `image` (BGR `CV_8UC3`, else the conversion's error) in CIELAB after a median filter of
/// aperture `aperture_px` (1: none), which takes the sensor's noise off the table while
/// keeping the fragments' edges and the gaps of a few pixels between them.
fn denoised_lab(image: &Mat, aperture_px: i32) -> Result<LabImage, VisionError> {
    if aperture_px <= 1 || image.typ() != core::CV_8UC3 {
        return LabImage::from_bgr(image);
    }
    let mut filtered = Mat::default();
    imgproc::median_blur(image, &mut filtered, aperture_px | 1)?;
    LabImage::from_bgr(&filtered)
}

/// The median paper score over a fragment's mask.
fn median_score(fragment: &SegmentedFragment, score: &Mat) -> Result<u8, VisionError> {
    let [x0, y0, w, h] = fragment.record.bbox;
    let mut histogram = [0u64; 256];
    let mask = fragment.mask.data_bytes()?;
    let score_px = score.data_bytes()?;
    let width = score.cols() as usize;
    for y in 0..h as usize {
        for x in 0..w as usize {
            if mask[y * w as usize + x] != 0 {
                histogram[score_px[(y0 as usize + y) * width + x0 as usize + x] as usize] += 1;
            }
        }
    }
    let half = fragment.record.area_px.div_ceil(2);
    let mut seen = 0;
    for (value, &count) in histogram.iter().enumerate() {
        seen += count;
        if seen >= half {
            return Ok(value as u8);
        }
    }
    Ok(255)
}

/// What a method knows about the frame before the shared steps.
struct Evidence {
    /// Paper score, `CV_8UC1`.
    score: Mat,
    /// Paper score with darkening counted in full, `CV_8UC1`: high on shadows too.
    lit_score: Mat,
    /// Pixels that are surely bare table, `CV_8UC1` 0/255.
    sure_table: Mat,
}

impl Evidence {
    /// Both scores of `lab` against `model`, and the sure table.
    fn new(model: &TableModel, lab: &LabImage, sure_table: Mat) -> Result<Self, VisionError> {
        let (score, lit_score) = model.paper_and_lit_scores(lab)?;
        Ok(Self {
            score: score_to_u8(&score, SCORE_GAIN)?,
            lit_score: score_to_u8(&lit_score, SCORE_GAIN)?,
            sure_table,
        })
    }
}

/// Paper is what is not table, and table is every table-like pixel (score at most
/// `threshold`) that is connected (4-neighbour) to a pixel of the sure table. Print as dark as
/// the table inside a fragment is paper, since the fragment's paper encloses it; the table seen
/// between fragments, where a network may have called it foreground, is table. A pixel that is
/// table-like only because darkening counts less (a shadow, or dark print of the table's
/// colour) is table only within `shadow_px` of lit table reached from the sure table: shadows
/// are narrow, so a dark band across a fragment does not let the table in beyond its edge.
fn paper_off_the_table(evidence: &Evidence, threshold: u8, shadow_px: i32) -> Result<Mat, VisionError> {
    let (score_px, lit_px) = (evidence.score.data_bytes()?, evidence.lit_score.data_bytes()?);
    let (width, height) = (evidence.score.cols() as usize, evidence.score.rows() as usize);
    let lit_like = mask_where(width, height, |i| lit_px[i] <= threshold)?;
    let lit_table = parts_touching(&lit_like, &evidence.sure_table, 4)?;
    let near_lit = grow_square(&lit_table, shadow_px)?;
    let near_px = near_lit.data_bytes()?;
    let table_like = mask_where(width, height, |i| {
        lit_px[i] <= threshold || (score_px[i] <= threshold && near_px[i] != 0)
    })?;
    let table = parts_touching(&table_like, &evidence.sure_table, 4)?;
    let mut paper = Mat::default();
    core::bitwise_not_def(&table, &mut paper)?;
    Ok(paper)
}

/// A mask from a predicate on pixel indices.
fn mask_where(width: usize, height: usize, paper: impl Fn(usize) -> bool) -> Result<Mat, VisionError> {
    let mut mask = Mat::new_rows_cols_with_default(height as i32, width as i32, CV_8UC1, Scalar::all(0.0))?;
    for (i, pixel) in mask.data_bytes_mut()?.iter_mut().enumerate() {
        *pixel = if paper(i) { 255 } else { 0 };
    }
    Ok(mask)
}

/// A network's evidence: the sure table is where the network is sure there is no paper (and
/// not within the shadow margin of its paper); the table model is fitted there.
fn network_evidence(lab: &LabImage, saliency: &Mat, params: &SegmentParams) -> Result<Evidence, VisionError> {
    let (width, height) = (lab.width(), lab.height());
    let saliency_px = saliency.data_typed::<f32>()?;
    let coarse = mask_where(width, height, |i| saliency_px[i] > SALIENCY_THRESHOLD)?;
    let near_paper = grow_square(&coarse, params.shadow_margin_px)?;
    let near_px = near_paper.data_bytes()?;
    let sure_table = mask_where(width, height, |i| {
        saliency_px[i] < SURE_TABLE_SALIENCY && near_px[i] == 0
    })?;
    let sure_px = sure_table.data_bytes()?;
    let model = TableModel::fit(lab, |x, y| sure_px[y * width + x] != 0)?;
    Evidence::new(&model, lab, sure_table)
}

/// The classical evidence: the table model is fitted to the border ring, then again to all the
/// table that the first fit finds (everything beyond the shadow margin of what Otsu's threshold
/// calls paper); the ring is the sure table.
fn classical_evidence(lab: &LabImage, params: &SegmentParams) -> Result<Evidence, VisionError> {
    let (width, height) = (lab.width(), lab.height());
    let ring = params.border_px.max(1) as usize;
    if width <= 2 * ring || height <= 2 * ring {
        return Err(VisionError::Segment {
            problem: format!("the image ({width}x{height} px) is too small for a {ring} px border of bare table"),
        });
    }
    let in_ring = |x: usize, y: usize| x < ring || y < ring || x >= width - ring || y >= height - ring;
    let first = score_to_u8(&TableModel::fit(lab, in_ring)?.paper_score(lab)?, SCORE_GAIN)?;
    // The ring's lightness surface is extrapolated over the middle of the table, so the first
    // pass only takes what Otsu's threshold calls paper.
    let mut histogram = [0u64; 256];
    for &value in first.data_bytes()? {
        histogram[value as usize] += 1;
    }
    let threshold = otsu(&histogram).map_or(128, |(t, _)| t);
    let first_px = first.data_bytes()?;
    let paper = mask_where(width, height, |i| first_px[i] > threshold)?;
    let near_paper = grow_square(&paper, params.shadow_margin_px)?;
    let near_px = near_paper.data_bytes()?;
    let model = TableModel::fit(lab, |x, y| near_px[y * width + x] == 0)?;
    let sure_table = mask_where(width, height, |i| in_ring(i % width, i / width))?;
    Evidence::new(&model, lab, sure_table)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_network_without_its_model_is_refused_with_the_fetch_command() {
        let dir = tempfile::tempdir().expect("temp dir");
        let store = ModelStore::at(dir.path().to_path_buf());
        let message = Segmenter::new(SegmentMethod::U2Net, &store, 1)
            .err()
            .expect("no model")
            .to_string();
        assert!(
            message.contains("u2net.onnx") && message.contains("scripts/models/fetch.py"),
            "{message}"
        );
        let fallback = Segmenter::best_available(&store, 1);
        assert_eq!(fallback.method(), SegmentMethod::Classical);
        assert!(SegmentMethod::from_name("grabcut").is_err());
    }

    #[test]
    fn the_default_is_the_8_bit_u2netp_and_u2netp_without_it() {
        let installed = ModelStore::in_user_cache_dir();
        let default = Segmenter::best_available(&installed, 1);
        assert_eq!(
            default.method(),
            SegmentMethod::U2NetPInt8,
            "the set-up installs u2netp-int8.onnx"
        );
        let dir = tempfile::tempdir().expect("temp dir");
        let fp32 = installed
            .model_path(U2NetModel::Small.file_name())
            .expect("the set-up installs u2netp.onnx");
        std::fs::copy(fp32, dir.path().join(U2NetModel::Small.file_name())).expect("copy");
        let without_int8 = Segmenter::best_available(&ModelStore::at(dir.path().to_path_buf()), 1);
        assert_eq!(without_int8.method(), SegmentMethod::U2NetP);
    }

    /// Felt (BGR about 60, 70, 50, with noise) holding a light sheet at `SHEET` crossed from
    /// edge to edge by a band of the felt's colour darkened by 15 %, the sheet's shadow (as
    /// dark) falling 3 px to the lower right. Both are table-like only because darkening counts
    /// less.
    fn sheet_crossed_by_a_dark_band() -> Mat {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        let (x0, y0, x1, y1) = SHEET;
        let mut image = Mat::new_rows_cols_with_default(300, 400, core::CV_8UC3, Scalar::all(0.0)).expect("mat");
        for y in 0..300 {
            for x in 0..400 {
                let on_sheet = (x0..x1).contains(&x) && (y0..y1).contains(&y);
                let in_shadow = (x0 + 3..x1 + 3).contains(&x) && (y0 + 3..y1 + 3).contains(&y);
                let felt = [60.0, 70.0, 50.0];
                let in_band = on_sheet && (190..210).contains(&x);
                let base: [f64; 3] = if in_band || (in_shadow && !on_sheet) {
                    felt.map(|c| c * 0.85)
                } else if on_sheet {
                    [200.0, 205.0, 210.0]
                } else {
                    felt
                };
                let pixel = base.map(|c| (c + rng.gen_range(-3.0..3.0)).round().clamp(0.0, 255.0) as u8);
                *image.at_2d_mut::<core::Vec3b>(y, x).expect("pixel") = core::Vec3b::from(pixel);
            }
        }
        image
    }

    /// Where the sheet of [`sheet_crossed_by_a_dark_band`] lies: x from, y from, x to, y to.
    const SHEET: (i32, i32, i32, i32) = (120, 80, 280, 220);

    #[test]
    fn a_dark_band_across_a_fragment_does_not_cut_it_but_its_shadow_stays_table() {
        let mut segmenter =
            Segmenter::new(SegmentMethod::Classical, &ModelStore::at("unused".into()), 1).expect("classical");
        let found = segmenter
            .segment(&sheet_crossed_by_a_dark_band(), "band")
            .expect("segment");
        assert_eq!(
            found.len(),
            1,
            "{:?}",
            found.iter().map(|f| f.record.bbox).collect::<Vec<_>>()
        );
        let (x0, y0, x1, y1) = SHEET;
        let sheet_px = u64::try_from((x1 - x0) * (y1 - y0)).expect("area");
        let [_, _, w, h] = found[0].record.bbox;
        assert!(
            w <= x1 - x0 + 1 && h <= y1 - y0 + 1,
            "the shadow taken for paper: {w}x{h}"
        );
        assert!(
            found[0].record.area_px * 100 >= sheet_px * 94,
            "{} of {sheet_px} px",
            found[0].record.area_px
        );
    }

    #[test]
    fn an_image_without_bare_table_around_it_is_refused() {
        let mut segmenter =
            Segmenter::new(SegmentMethod::Classical, &ModelStore::at("unused".into()), 1).expect("classical");
        let tiny = Mat::new_rows_cols_with_default(30, 30, core::CV_8UC3, Scalar::all(90.0)).expect("mat");
        let message = segmenter.segment(&tiny, "tiny").expect_err("too small").to_string();
        assert!(message.contains("too small"), "{message}");
        let gray = Mat::new_rows_cols_with_default(300, 300, CV_8UC1, Scalar::all(90.0)).expect("mat");
        assert!(segmenter.segment(&gray, "gray").is_err());
    }
}
