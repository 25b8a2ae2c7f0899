//! The benchmark runner: for every document, cut fragments, damage them at every level, put
//! them through every experiment's conditions, and locate each with every method against the
//! page's template, recording the pose errors. Documents run in parallel; each thread owns
//! its documents' template indexes.

use crate::damage::{apply_damage, Damage, DamageFamily, DamageLevel, MediumVariant};
use crate::documents::{load_page, template_of, Document};
use crate::error::EvalError;
use crate::experiment::Experiment;
use crate::metrics::{corner_mae, footprint_iou, Grade};
use crate::tear::{cut_fragments, TearParams};
use folio_core::job::{CancelToken, Progress};
use folio_core::Similarity2;
use folio_vision::cache::FeatureCache;
use folio_vision::{method_by_name, FragmentImage, Matcher, StageRun, TemplateIndex, VisionError};
use opencv::core::{self, Mat};
use opencv::imgproc;
use opencv::prelude::*;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::time::Instant;

/// What a benchmark run covers.
#[derive(Debug, Clone, Serialize)]
pub struct BenchConfig {
    /// The pages.
    #[serde(serialize_with = "serialize_documents")]
    pub documents: Vec<Document>,
    /// Method names, as `folio locate --method` takes them.
    pub methods: Vec<String>,
    /// The family of damage filters.
    pub family: DamageFamily,
    /// Damage levels.
    pub levels: Vec<DamageLevel>,
    /// Experiments.
    pub experiments: Vec<Experiment>,
    /// Fragments cut from each page.
    pub fragments_per_document: usize,
    /// Seed of every random choice.
    pub seed: u64,
    /// Longer side of each template in pixels.
    pub template_px: i32,
    /// Fragment shape and size.
    pub tear: TearParams,
}

fn serialize_documents<S: serde::Serializer>(documents: &[Document], serializer: S) -> Result<S::Ok, S::Error> {
    serializer.collect_seq(documents.iter().map(|d| format!("{}/{}", d.document_type, d.name)))
}

/// One localisation of one fragment under one condition by one method.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Trial {
    /// Document name.
    pub document: String,
    /// Document type.
    pub document_type: String,
    /// Fragment number within the document.
    pub fragment: usize,
    /// The fragment's area on an A4 page, cm².
    pub fragment_area_cm2: f64,
    /// The family of the damage.
    #[serde(default)]
    pub family: DamageFamily,
    /// Damage level.
    pub level: DamageLevel,
    /// Which medium variant (medium level only).
    pub variant: Option<MediumVariant>,
    /// Experiment.
    pub experiment: Experiment,
    /// Condition: angle in degrees or scale factor.
    pub value: f64,
    /// Method name.
    pub method: String,
    /// Whether the method reported a pose.
    pub found: bool,
    /// Corner MAE in template pixels, when found.
    pub corner_mae_px: Option<f64>,
    /// Footprint IoU, when found.
    pub iou: Option<f64>,
    /// Good, Moderate or Failed.
    pub grade: Grade,
    /// Inlier correspondences of the pose.
    pub inliers: usize,
    /// The method's verification score, when it has one.
    pub verification: Option<f64>,
    /// Time to locate, milliseconds.
    pub ms: f64,
    /// The stages of a staged method as they ran, with their times.
    #[serde(default)]
    pub stages: Vec<StageRun>,
    /// Error text when the locate call failed.
    pub error: Option<String>,
}

/// Methods as they ran: name, summary and settings.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct MethodInfo {
    /// Name.
    pub name: String,
    /// One line on what it does.
    pub summary: String,
    /// Every setting.
    pub settings: serde_json::Value,
}

/// Everything a run produced.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct BenchRun {
    /// The methods that ran.
    pub methods: Vec<MethodInfo>,
    /// Methods that were asked for but cannot run here, and why (a model that is not
    /// installed, say).
    #[serde(default)]
    pub missing: Vec<(String, String)>,
    /// Every trial.
    pub trials: Vec<Trial>,
    /// Wall-clock seconds of the whole run.
    pub seconds: f64,
    /// Whether the run was cancelled before every trial ran.
    #[serde(default)]
    pub cancelled: bool,
}

impl BenchConfig {
    /// Number of trials the run will record.
    pub fn trial_count(&self) -> usize {
        self.trials_per_method() * self.methods.len()
    }

    /// Number of trials of each method.
    pub fn trials_per_method(&self) -> usize {
        let conditions: usize = self.experiments.iter().map(|e| e.values().len()).sum();
        self.documents.len() * self.fragments_per_document * self.levels.len() * conditions
    }
}

/// The damage variant of fragment `index` at medium level: the family's kinds in turn. A bench
/// counts its fragments over all documents, so that every kind appears even when a document has
/// fewer fragments than the family has kinds.
pub fn medium_variant(family: DamageFamily, index: usize) -> MediumVariant {
    let kinds = family.kinds();
    kinds[index % kinds.len()]
}

/// The seed of a document's fragments in a run seeded with `seed`: the run's seed mixed with a
/// stable hash (FNV-1a) of the document's `type/name`.
pub fn document_seed(seed: u64, document: &Document) -> u64 {
    let name = format!("{}/{}", document.document_type, document.name);
    seed ^ name.bytes().fold(0xcbf2_9ce4_8422_2325, |h, b| {
        (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3)
    })
}

/// The seed of the damage of fragment `index` at `level`. It depends on the level itself, not
/// on its place in the run's list, so that a run of one level damages each fragment exactly as
/// the full run does.
pub fn damage_seed(document_seed: u64, index: usize, level: DamageLevel) -> u64 {
    document_seed.wrapping_add((index * 16 + level as usize) as u64 + 1)
}

/// Runs the benchmark with the methods named in `config`, one progress step per trial (from
/// worker threads); a cancelled run returns the trials done, each document stopping before
/// its next trial. A method that cannot run here (see [`Matcher::missing`]) is left out of
/// the run and listed in [`BenchRun::missing`] with the reason; the report says so.
pub fn run_bench(
    config: &BenchConfig,
    cache: &FeatureCache,
    progress: &Progress,
    cancel: &CancelToken,
) -> Result<BenchRun, EvalError> {
    let mut matchers: Vec<Box<dyn Matcher>> = Vec::new();
    let mut missing = Vec::new();
    for name in &config.methods {
        let matcher = method_by_name(name)?;
        match matcher.missing() {
            Some(reason) => {
                tracing::warn!("{name} is missing: {reason}");
                missing.push((name.clone(), reason));
            }
            None => matchers.push(matcher),
        }
    }
    let runnable = BenchConfig {
        methods: matchers.iter().map(|m| m.name().to_string()).collect(),
        ..config.clone()
    };
    let mut run = run_bench_with(&runnable, &matchers, cache, progress, cancel)?;
    run.missing = missing;
    Ok(run)
}

/// Runs the benchmark with the given method objects (for settings that have no name yet);
/// `config.methods` is ignored.
pub fn run_bench_with(
    config: &BenchConfig,
    matchers: &[Box<dyn Matcher>],
    cache: &FeatureCache,
    progress: &Progress,
    cancel: &CancelToken,
) -> Result<BenchRun, EvalError> {
    let started = Instant::now();
    let trial_count = config.trials_per_method() * matchers.len();
    progress.set_total(trial_count as u64, "indexing the templates");
    let methods = matchers
        .iter()
        .map(|m| MethodInfo {
            name: m.name().to_string(),
            summary: m.summary().to_string(),
            settings: m.settings(),
        })
        .collect();
    let per_document: Vec<Vec<Trial>> = config
        .documents
        .par_iter()
        .enumerate()
        .map(|(position, document)| run_document(config, position, document, matchers, cache, progress, cancel))
        .collect::<Result<_, _>>()?;
    Ok(BenchRun {
        methods,
        missing: Vec::new(),
        trials: per_document.into_iter().flatten().collect(),
        seconds: started.elapsed().as_secs_f64(),
        cancelled: cancel.is_cancelled(),
    })
}

fn run_document(
    config: &BenchConfig,
    position: usize,
    document: &Document,
    matchers: &[Box<dyn Matcher>],
    cache: &FeatureCache,
    progress: &Progress,
    cancel: &CancelToken,
) -> Result<Vec<Trial>, EvalError> {
    if cancel.is_cancelled() {
        return Ok(Vec::new());
    }
    let page = load_page(document, config.template_px)?;
    let template = template_of(document, &page)?;
    let template_size = template.size();
    // A template that gives a method no features fails that method's trials on the page, each
    // keeping the error, instead of stopping the whole run.
    let mut indexes: Vec<Result<Box<dyn TemplateIndex>, String>> = Vec::new();
    for matcher in matchers {
        match matcher.index_template(&template, cache) {
            Ok(index) => indexes.push(Ok(index)),
            Err(error @ VisionError::TemplateWithoutFeatures { .. }) => indexes.push(Err(error.to_string())),
            Err(error) => return Err(error.into()),
        }
    }
    let seed = document_seed(config.seed, document);
    let fragments = cut_fragments(&page, config.fragments_per_document, seed, &config.tear)?;
    let page_px = f64::from(page.cols()) * f64::from(page.rows());
    let mut trials = Vec::new();
    for (index, cut) in fragments.iter().enumerate() {
        let fragment_area_cm2 = cut.area_px / page_px * config.tear.page_area_cm2;
        for &level in &config.levels {
            let kind = medium_variant(config.family, position * config.fragments_per_document + index);
            let variant = (level == DamageLevel::Medium).then_some(kind);
            let damage = Damage::for_level(config.family, level, kind);
            let damaged = apply_damage(&cut.rgba, &damage, damage_seed(seed, index, level))?;
            for &experiment in &config.experiments {
                for value in experiment.values() {
                    let (image, new_t_old) = experiment.apply(&damaged, value)?;
                    let truth = cut.template_t_fragment.then_after(&new_t_old.inverse());
                    let label = format!(
                        "{}#{} {} {} {}",
                        document.name,
                        index,
                        level.name(),
                        experiment.name(),
                        experiment.label(value)
                    );
                    let condition = Condition {
                        document,
                        index,
                        fragment_area_cm2,
                        family: config.family,
                        level,
                        variant,
                        experiment,
                        value,
                    };
                    for (matcher, template_index) in matchers.iter().zip(indexes.iter_mut()) {
                        if cancel.is_cancelled() {
                            return Ok(trials);
                        }
                        let trial = match template_index {
                            Ok(template_index) => locate_trial(
                                &condition,
                                matcher.name(),
                                template_index.as_mut(),
                                &label,
                                &image,
                                &truth,
                                template_size,
                            )?,
                            Err(why) => Trial {
                                error: Some(why.clone()),
                                ..failed_trial(&condition, matcher.name())
                            },
                        };
                        progress.step(&label);
                        trials.push(trial);
                    }
                }
            }
        }
    }
    Ok(trials)
}

/// What a trial is about, apart from the method.
struct Condition<'a> {
    document: &'a Document,
    index: usize,
    fragment_area_cm2: f64,
    family: DamageFamily,
    level: DamageLevel,
    variant: Option<MediumVariant>,
    experiment: Experiment,
    value: f64,
}

/// The trial of `method` under `condition` before it runs: not found, failed, no time.
fn failed_trial(condition: &Condition, method: &str) -> Trial {
    Trial {
        document: condition.document.name.clone(),
        document_type: condition.document.document_type.clone(),
        fragment: condition.index,
        fragment_area_cm2: condition.fragment_area_cm2,
        family: condition.family,
        level: condition.level,
        variant: condition.variant,
        experiment: condition.experiment,
        value: condition.value,
        method: method.to_string(),
        found: false,
        corner_mae_px: None,
        iou: None,
        grade: Grade::Failed,
        inliers: 0,
        verification: None,
        ms: 0.0,
        stages: Vec::new(),
        error: None,
    }
}

fn locate_trial(
    condition: &Condition,
    method: &str,
    index: &mut dyn TemplateIndex,
    label: &str,
    image: &Mat,
    truth: &Similarity2,
    template_size: (i32, i32),
) -> Result<Trial, EvalError> {
    let mut trial = failed_trial(condition, method);
    let started = Instant::now();
    let result =
        FragmentImage::from_bgra(label, image).and_then(|fragment| index.locate(&fragment).map(|r| (fragment, r)));
    trial.ms = started.elapsed().as_secs_f64() * 1000.0;
    trial.stages = index.last_stages();
    match result {
        Err(error) => trial.error = Some(error.to_string()),
        Ok((_, None)) => {}
        Ok((fragment, Some(located))) => {
            let bbox = imgproc::bounding_rect(&fragment.mask)?;
            let mae = corner_mae(bbox, &located.pose, truth);
            trial.found = true;
            trial.corner_mae_px = Some(mae);
            trial.iou = Some(footprint_iou(&fragment.mask, &located.pose, truth, template_size)?);
            trial.grade = Grade::of(Some(mae));
            trial.inliers = located.inliers;
            trial.verification = located.verification;
        }
    }
    Ok(trial)
}

/// Makes OpenCV run every function sequentially in the calling thread, so that parallel documents
/// do not oversubscribe the cores. (With a TBB build, `setNumThreads(1)` would instead funnel
/// all threads through one shared arena and serialise them.)
pub fn single_threaded_opencv() -> Result<(), EvalError> {
    core::set_num_threads(0)?;
    Ok(())
}
