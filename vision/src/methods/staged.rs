//! A method made of two: the first answers every fragment it can verify, the second only the
//! fragments the first found no trusted pose for. `cascade-disk` is `cascade` (SIFT, fast) then
//! `disk-lightglue` (learned, slow, strong where shrinking and damage beat SIFT).

use crate::cache::FeatureCache;
use crate::matcher::{Matcher, TemplateIndex};
use crate::{FragmentImage, Template, VisionError};
use folio_core::Located;
use serde_json::json;

/// Two methods in turn.
pub struct Staged {
    name: &'static str,
    summary: &'static str,
    first: Box<dyn Matcher>,
    second: Box<dyn Matcher>,
}

impl Staged {
    /// `first`, then `second` for what `first` cannot place.
    pub fn new(name: &'static str, summary: &'static str, first: Box<dyn Matcher>, second: Box<dyn Matcher>) -> Self {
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
            second: self.second.index_template(template, cache)?,
        }))
    }
}

/// A template indexed by both methods.
struct StagedIndex {
    first: Box<dyn TemplateIndex>,
    second: Box<dyn TemplateIndex>,
}

impl TemplateIndex for StagedIndex {
    fn template_size(&self) -> (i32, i32) {
        self.first.template_size()
    }

    fn locate_checked(&mut self, fragment: &FragmentImage) -> Result<Option<Located>, VisionError> {
        match self.first.locate_checked(fragment)? {
            Some(located) => Ok(Some(located)),
            None => self.second.locate_checked(fragment),
        }
    }
}
