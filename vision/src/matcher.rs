//! The one interface every localisation method implements: a [`Matcher`] indexes a template,
//! the [`TemplateIndex`] locates fragment after fragment in it. The methods by name are
//! `crate::registry`'s.

use crate::cache::FeatureCache;
use crate::{FragmentImage, Template, VisionError};
use folio_core::Located;
use opencv::prelude::MatTraitConst;
use serde::{Deserialize, Serialize};

/// One stage of a staged method as it ran on the last fragment.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StageRun {
    /// The stage's name, e.g. `fast`, `thorough`, `dense` or a second method's name.
    pub stage: String,
    /// Its time, milliseconds.
    pub ms: f64,
    /// Whether it found a pose good enough to end the search.
    pub answered: bool,
}

/// A localisation method: turns a template into a searchable index.
pub trait Matcher: Send + Sync {
    /// The name used on the command line and in reports.
    fn name(&self) -> &'static str;
    /// One line on what the method does.
    fn summary(&self) -> &'static str;
    /// Every setting, as JSON, recorded in reports and in the feature-cache key.
    fn settings(&self) -> serde_json::Value;
    /// Computes (or loads from `cache`) the template's features and indexes them.
    fn index_template(&self, template: &Template, cache: &FeatureCache) -> Result<Box<dyn TemplateIndex>, VisionError>;

    /// Why the method cannot run here (its model or ONNX Runtime is not installed), or `None`
    /// when it can. A benchmark reports such a method as missing instead of running it.
    fn missing(&self) -> Option<String> {
        None
    }
}

/// A template prepared by one method, answering fragment after fragment.
pub trait TemplateIndex: Send {
    /// Width and height of the template in pixels.
    fn template_size(&self) -> (i32, i32);

    /// Locates a fragment already known to be no larger than the template. `None` when the
    /// method finds no pose it trusts.
    fn locate_checked(&mut self, fragment: &FragmentImage) -> Result<Option<Located>, VisionError>;

    /// The stages the last locate ran, in order; empty for a method of one stage. Benchmarks
    /// read it to say how often each stage runs and what it costs.
    fn last_stages(&self) -> Vec<StageRun> {
        Vec::new()
    }

    /// Locates a fragment; a fragment larger than the template is an error.
    fn locate(&mut self, fragment: &FragmentImage) -> Result<Option<Located>, VisionError> {
        let (template_w, template_h) = self.template_size();
        let (fragment_w, fragment_h) = (fragment.gray.cols(), fragment.gray.rows());
        let larger_area = i64::from(fragment.area_px()?) > i64::from(template_w) * i64::from(template_h);
        if larger_area || (fragment_w > template_w && fragment_h > template_h) {
            return Err(VisionError::FragmentLargerThanTemplate {
                name: fragment.name.clone(),
                fragment_w,
                fragment_h,
                template_w,
                template_h,
            });
        }
        self.locate_checked(fragment)
    }
}
