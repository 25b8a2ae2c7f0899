//! Test data for `folio locate` with its ground truth: fragments torn from a page ([`crate::tear`]),
//! damaged at one level of one family ([`crate::damage`], medium taking the family's kinds in turn), and
//! optionally turned fragment k by the k-th angle of the rotation experiment, each with its
//! true `template_T_fragment`. `folio tear` writes them; the speed benchmark scores against
//! them.

use crate::bench::medium_variant;
use crate::damage::{apply_damage, Damage, DamageFamily, DamageLevel};
use crate::experiment::Experiment;
use crate::tear::{cut_fragments, TearParams};
use crate::EvalError;
use folio_core::Similarity2;
use opencv::core::Mat;
use opencv::prelude::*;

/// What to tear.
#[derive(Debug, Clone, PartialEq)]
pub struct TestSetSettings {
    /// Fragments to tear.
    pub count: usize,
    /// The family of their damage.
    pub family: DamageFamily,
    /// Their damage.
    pub level: DamageLevel,
    /// Whether fragment k is turned by the k-th angle of the rotation experiment.
    pub rotate: bool,
    /// Seed of the tearing and the damage.
    pub seed: u64,
    /// Fragment shape and size.
    pub tear: TearParams,
}

/// One fragment of the set.
pub struct TestFragment {
    /// BGRA, alpha = the mask.
    pub image: Mat,
    /// Maps the image's pixels to the page's (the template's).
    pub template_t_fragment: Similarity2,
    /// Its area on an A4 page, cm².
    pub area_cm2: f64,
}

/// Tears, damages and turns the fragments of `page` (the template, BGR).
pub fn torn_test_set(page: &Mat, settings: &TestSetSettings) -> Result<Vec<TestFragment>, EvalError> {
    let tear = &settings.tear;
    let fragments = cut_fragments(page, settings.count, settings.seed, tear)?;
    let page_px = f64::from(page.cols()) * f64::from(page.rows());
    let angles = Experiment::Rotation.values();
    fragments
        .iter()
        .enumerate()
        .map(|(index, cut)| {
            let damage = Damage::for_level(settings.family, settings.level, medium_variant(settings.family, index));
            let damaged = apply_damage(&cut.rgba, &damage, settings.seed.wrapping_add(index as u64 + 1))?;
            let angle = if settings.rotate {
                angles[index % angles.len()]
            } else {
                0.0
            };
            let (image, new_t_old) = Experiment::Rotation.apply(&damaged, angle)?;
            Ok(TestFragment {
                image,
                template_t_fragment: cut.template_t_fragment.then_after(&new_t_old.inverse()),
                area_cm2: cut.area_px / page_px * tear.page_area_cm2,
            })
        })
        .collect()
}
