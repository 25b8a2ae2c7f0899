//! The reference documents a benchmark runs on: `DIR/<type>/<name>.{png,jpg}`, where the folder
//! name is the document type (handwritten, typewritten, blueprint, landscape), and the template
//! each becomes (the page resized so that its longer side has a set number of pixels).

use crate::error::{io_error, EvalError};
use folio_vision::Template;
use opencv::core::{Mat, Size};
use opencv::prelude::*;
use opencv::{imgcodecs, imgproc};
use std::path::{Path, PathBuf};

/// One reference page.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Document {
    /// File stem, e.g. `letter-1882`.
    pub name: String,
    /// The folder it lies in, e.g. `handwritten`.
    pub document_type: String,
    /// The image file.
    pub path: PathBuf,
}

/// Every image under `dir/<type>/`, sorted by type then name.
pub fn discover_documents(dir: &Path) -> Result<Vec<Document>, EvalError> {
    let mut documents = Vec::new();
    for type_entry in std::fs::read_dir(dir).map_err(io_error(dir))? {
        let type_dir = type_entry.map_err(io_error(dir))?.path();
        if !type_dir.is_dir() {
            continue;
        }
        let document_type = type_dir
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        for entry in std::fs::read_dir(&type_dir).map_err(io_error(&type_dir))? {
            let path = entry.map_err(io_error(&type_dir))?.path();
            let is_image = path
                .extension()
                .map(|e| {
                    matches!(
                        e.to_string_lossy().to_lowercase().as_str(),
                        "png" | "jpg" | "jpeg" | "tif" | "tiff"
                    )
                })
                .unwrap_or(false);
            if is_image {
                let name = path
                    .file_stem()
                    .map(|n| n.to_string_lossy().into_owned())
                    .unwrap_or_default();
                documents.push(Document {
                    name,
                    document_type: document_type.clone(),
                    path,
                });
            }
        }
    }
    documents.sort_by(|a, b| (&a.document_type, &a.name).cmp(&(&b.document_type, &b.name)));
    if documents.is_empty() {
        return Err(EvalError::Config(format!(
            "{}: no reference images (expected <type>/<name>.png|jpg)",
            dir.display()
        )));
    }
    Ok(documents)
}

/// Keeps the documents whose name or type equals one of `filters`; all when `filters` is empty.
pub fn select_documents(documents: Vec<Document>, filters: &[String]) -> Result<Vec<Document>, EvalError> {
    if filters.is_empty() {
        return Ok(documents);
    }
    let selected: Vec<Document> = documents
        .into_iter()
        .filter(|d| filters.iter().any(|f| f == &d.name || f == &d.document_type))
        .collect();
    if selected.is_empty() {
        return Err(EvalError::Config(format!("no document matches {}", filters.join(", "))));
    }
    Ok(selected)
}

/// The document's page as a BGR image whose longer side is `longest_side_px` pixels.
pub fn load_page(document: &Document, longest_side_px: i32) -> Result<Mat, EvalError> {
    let page = imgcodecs::imread(&document.path, imgcodecs::IMREAD_COLOR)?;
    if page.empty() {
        return Err(EvalError::Document {
            path: document.path.clone(),
            problem: "not a readable image".into(),
        });
    }
    let longest = page.cols().max(page.rows());
    let factor = f64::from(longest_side_px) / f64::from(longest);
    let size = Size::new(
        (f64::from(page.cols()) * factor).round() as i32,
        (f64::from(page.rows()) * factor).round() as i32,
    );
    let mut resized = Mat::default();
    let interpolation = if factor < 1.0 {
        imgproc::INTER_AREA
    } else {
        imgproc::INTER_CUBIC
    };
    imgproc::resize(&page, &mut resized, size, 0.0, 0.0, interpolation)?;
    Ok(resized)
}

/// The template of a page, named after its document.
pub fn template_of(document: &Document, page: &Mat) -> Result<Template, EvalError> {
    Ok(Template::from_image(
        &format!("{}/{}", document.document_type, document.name),
        page,
    )?)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn references() -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../data/references")
    }

    #[test]
    fn finds_the_thirteen_bundled_references_in_four_types() {
        let documents = discover_documents(&references()).expect("discover");
        assert_eq!(documents.len(), 13);
        let mut types: Vec<&str> = documents.iter().map(|d| d.document_type.as_str()).collect();
        types.dedup();
        assert_eq!(types, vec!["blueprint", "handwritten", "landscape", "typewritten"]);
    }

    #[test]
    fn selects_by_type_or_name() {
        let documents = discover_documents(&references()).expect("discover");
        let landscape = select_documents(documents.clone(), &["landscape".into()]).expect("type");
        assert_eq!(landscape.len(), 3);
        let one = select_documents(documents.clone(), &["form".into()]).expect("name");
        assert_eq!(one[0].document_type, "typewritten");
        assert!(select_documents(documents, &["nothing".into()]).is_err());
    }

    #[test]
    fn pages_are_resized_to_the_longest_side() {
        let documents = discover_documents(&references()).expect("discover");
        let page = load_page(&documents[0], 1600).expect("page");
        assert_eq!(page.cols().max(page.rows()), 1600);
    }
}
