//! The one interface every localisation method implements, and the registry of methods by
//! name, so that `folio locate --method NAME` and a benchmark row are the same thing.

use crate::cache::FeatureCache;
use crate::methods::staged::Staged;
use crate::methods::{
    learned::LearnedMethod, robust_sift::RobustSift, se2loftr::Se2LoftrMethod, sift_nn::SiftNearestNeighbour,
};
use crate::{FragmentImage, Template, VisionError};
use folio_core::Located;
use opencv::prelude::MatTraitConst;
use std::sync::Arc;

/// The method `folio locate` uses when none is named: `cascade` (SIFT, verified), then
/// ALIKED + LightGlue for the fragments it cannot verify (`cascade` alone, with a warning, where
/// the ALIKED models are not installed).
pub const DEFAULT_METHOD: &str = "cascade-aliked";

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

/// Every method this build provides, the study's baselines first.
pub fn available_methods() -> Vec<Box<dyn Matcher>> {
    vec![
        Box::new(SiftNearestNeighbour::brute_force()),
        Box::new(SiftNearestNeighbour::flann()),
        Box::new(RobustSift::fast()),
        Box::new(RobustSift::thorough()),
        Box::new(RobustSift::cascade()),
        Box::new(LearnedMethod::xfeat_mnn()),
        Box::new(LearnedMethod::xfeat_mnn_int8()),
        Box::new(LearnedMethod::xfeat_lighterglue()),
        Box::new(LearnedMethod::disk_lightglue()),
        Box::new(LearnedMethod::aliked_lightglue()),
        Box::new(LearnedMethod::aliked_n16_lightglue()),
        Box::new(LearnedMethod::superpoint_nn()),
        Box::new(LearnedMethod::superpoint_superglue()),
        Box::new(Se2LoftrMethod::official()),
        Box::new(Staged::new(
            "cascade-disk",
            "cascade, then disk-lightglue for the fragments cascade cannot verify",
            Box::new(RobustSift::cascade()),
            Arc::new(LearnedMethod::disk_lightglue()),
        )),
        Box::new(Staged::new(
            "cascade-aliked",
            "cascade, then aliked-lightglue for the fragments cascade cannot verify",
            Box::new(RobustSift::cascade()),
            Arc::new(LearnedMethod::aliked_lightglue()),
        )),
    ]
}

/// The method called `name`, or an error listing the names that exist.
pub fn method_by_name(name: &str) -> Result<Box<dyn Matcher>, VisionError> {
    let methods = available_methods();
    let available = methods.iter().map(|m| m.name()).collect::<Vec<_>>().join(", ");
    methods
        .into_iter()
        .find(|m| m.name() == name)
        .ok_or_else(|| VisionError::UnknownMethod {
            name: name.to_string(),
            available,
        })
}
