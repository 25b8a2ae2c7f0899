//! A method made of two: the first answers every fragment it can verify, the second only the
//! fragments the first found no trusted pose for. `cascade-disk` is `cascade` (SIFT, fast) then
//! `disk-lightglue` (learned, slow, strong where shrinking and damage beat SIFT);
//! `cascade-aliked` is `cascade` then `aliked-lightglue`. The second
//! method indexes the template only when a fragment first needs it, so a set that the first
//! method places entirely costs nothing more.
//!
//! When the second method cannot run here (its models are not installed), the staged method
//! still locates with the first alone and says so once, with the reason, as a warning: the
//! default `folio locate` method is staged, and a machine without the learned models should
//! still locate what SIFT can. `folio bench` reports such a method as missing instead, since it
//! compares methods.

use crate::cache::FeatureCache;
use crate::matcher::{Matcher, StageRun, TemplateIndex};
use crate::{FragmentImage, Template, VisionError};
use folio_core::Located;
use opencv::prelude::*;
use serde_json::json;
use std::sync::Arc;
use std::time::Instant;

/// Two methods in turn.
pub struct Staged {
    name: &'static str,
    summary: &'static str,
    first: Box<dyn Matcher>,
    second: Arc<dyn Matcher>,
}

impl Staged {
    /// `first`, then `second` for what `first` cannot place.
    pub fn new(name: &'static str, summary: &'static str, first: Box<dyn Matcher>, second: Arc<dyn Matcher>) -> Self {
        Self {
            name,
            summary,
            first,
            second,
        }
    }
}

impl Matcher for Staged {
    fn name(&self) -> &'static str {
        self.name
    }

    fn summary(&self) -> &'static str {
        self.summary
    }

    fn settings(&self) -> serde_json::Value {
        json!({
            self.first.name(): self.first.settings(),
            self.second.name(): self.second.settings(),
        })
    }

    fn missing(&self) -> Option<String> {
        self.first.missing().or_else(|| self.second.missing())
    }

    fn index_template(&self, template: &Template, cache: &FeatureCache) -> Result<Box<dyn TemplateIndex>, VisionError> {
        let second_method = match self.second.missing() {
            None => Some(Arc::clone(&self.second)),
            Some(reason) => {
                tracing::warn!(
                    "{}: {} cannot run ({reason}); locating with {} alone",
                    self.name,
                    self.second.name(),
                    self.first.name()
                );
                None
            }
        };
        Ok(Box::new(StagedIndex {
            first: self.first.index_template(template, cache)?,
            second_method,
            template: Template {
                name: template.name.clone(),
                gray: template.gray.try_clone()?,
                content_key: template.content_key.clone(),
            },
            cache: cache.clone(),
            second: None,
            second_name: self.second.name(),
            second_run: None,
        }))
    }
}

/// A template indexed by the first method, and by the second once a fragment needs it.
struct StagedIndex {
    first: Box<dyn TemplateIndex>,
    /// The second method, until it is indexed or found unable to run here.
    second_method: Option<Arc<dyn Matcher>>,
    template: Template,
    cache: FeatureCache,
    second: Option<Box<dyn TemplateIndex>>,
    /// The second method's name, for [`StageRun`]s.
    second_name: &'static str,
    /// The second method's run on the last fragment, when it ran.
    second_run: Option<StageRun>,
}

impl StagedIndex {
    /// The second method's index, built the first time it is asked for. A template the second
    /// method cannot index (no features it can use, say) leaves the first alone, said once: it
    /// is not any fragment's fault.
    fn second(&mut self) -> Option<&mut Box<dyn TemplateIndex>> {
        if self.second.is_none() {
            let method = self.second_method.take()?;
            match method.index_template(&self.template, &self.cache) {
                Ok(index) => self.second = Some(index),
                Err(error) => tracing::warn!("{}: {error}; locating with the first stage alone", method.name()),
            }
        }
        self.second.as_mut()
    }
}

impl TemplateIndex for StagedIndex {
    fn template_size(&self) -> (i32, i32) {
        self.first.template_size()
    }

    fn locate_checked(&mut self, fragment: &FragmentImage) -> Result<Option<Located>, VisionError> {
        self.second_run = None;
        if let Some(located) = self.first.locate_checked(fragment)? {
            return Ok(Some(located));
        }
        let Some(second) = self.second() else {
            return Ok(None);
        };
        let started = Instant::now();
        let located = second.locate_checked(fragment)?;
        self.second_run = Some(StageRun {
            stage: self.second_name.to_string(),
            ms: started.elapsed().as_secs_f64() * 1000.0,
            answered: located.is_some(),
        });
        Ok(located)
    }

    /// The first method's stages, then the second method as one stage when it ran.
    fn last_stages(&self) -> Vec<StageRun> {
        let mut stages = self.first.last_stages();
        stages.extend(self.second_run.clone());
        stages
    }
}
