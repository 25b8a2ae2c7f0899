//! A method made of two: the first answers every fragment it can verify, the second only the
//! fragments the first found no trusted pose for. `cascade-disk` is `cascade` (SIFT, fast) then
//! `disk-lightglue` (learned, slow, strong where shrinking and damage beat SIFT);
//! `cascade-aliked` is `cascade` then `aliked-lightglue`. The second
//! method indexes the template only when a fragment first needs it, so a set that the first
//! method places entirely costs nothing more.

use crate::cache::FeatureCache;
use crate::matcher::{Matcher, TemplateIndex};
use crate::{FragmentImage, Template, VisionError};
use folio_core::Located;
use opencv::prelude::*;
use serde_json::json;
use std::sync::Arc;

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
        Ok(Box::new(StagedIndex {
            first: self.first.index_template(template, cache)?,
            second_method: Arc::clone(&self.second),
            template: Template {
                name: template.name.clone(),
                gray: template.gray.try_clone()?,
                content_key: template.content_key.clone(),
            },
            cache: cache.clone(),
            second: None,
        }))
    }
}

/// A template indexed by the first method, and by the second once a fragment needs it.
struct StagedIndex {
    first: Box<dyn TemplateIndex>,
    second_method: Arc<dyn Matcher>,
    template: Template,
    cache: FeatureCache,
    second: Option<Box<dyn TemplateIndex>>,
}

impl TemplateIndex for StagedIndex {
    fn template_size(&self) -> (i32, i32) {
        self.first.template_size()
    }

    fn locate_checked(&mut self, fragment: &FragmentImage) -> Result<Option<Located>, VisionError> {
        match self.first.locate_checked(fragment)? {
            Some(located) => Ok(Some(located)),
            None => {
                if self.second.is_none() {
                    self.second = Some(self.second_method.index_template(&self.template, &self.cache)?);
                }
                match self.second.as_mut() {
                    Some(second) => second.locate_checked(fragment),
                    None => Ok(None),
                }
            }
        }
    }
}
