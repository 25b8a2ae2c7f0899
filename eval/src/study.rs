//! The published robustness study's failure rates, printed beside ours in every report.
//! Percent of fragments Failed (corner MAE > 22 px), per method, document type and damage level,
//! for the rotation and the scale experiment.

use crate::damage::DamageLevel;
use crate::experiment::Experiment;

/// One published number.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StudyFailureRate {
    /// The study's method name.
    pub method: &'static str,
    /// Document type (the folder name under `data/references/`).
    pub document_type: &'static str,
    /// Damage level.
    pub level: DamageLevel,
    /// Experiment.
    pub experiment: Experiment,
    /// Failure rate in percent.
    pub percent: f64,
}

/// Rotation and scale failure rates (%) at medium, strong and very strong damage.
type LevelRates = [(f64, f64); 3];

/// (method, document type, rates).
const TABLE: [(&str, &str, LevelRates); 12] = [
    ("SIFT", "handwritten", [(0.0, 40.0), (0.0, 60.0), (100.0, 100.0)]),
    ("SIFT", "typewritten", [(0.0, 30.0), (0.0, 60.0), (0.0, 70.0)]),
    ("SIFT", "blueprint", [(0.0, 50.0), (0.0, 70.0), (0.0, 70.0)]),
    ("SIFT", "landscape", [(0.0, 20.0), (0.0, 30.0), (0.0, 70.0)]),
    ("SE2-LoFTR", "handwritten", [(0.0, 30.0), (20.0, 50.0), (40.0, 60.0)]),
    ("SE2-LoFTR", "typewritten", [(0.0, 50.0), (10.0, 80.0), (10.0, 80.0)]),
    ("SE2-LoFTR", "blueprint", [(40.0, 50.0), (50.0, 60.0), (50.0, 60.0)]),
    ("SE2-LoFTR", "landscape", [(0.0, 30.0), (0.0, 30.0), (0.0, 40.0)]),
    (
        "SuperPoint+SuperGlue",
        "handwritten",
        [(50.0, 90.0), (100.0, 100.0), (100.0, 100.0)],
    ),
    (
        "SuperPoint+SuperGlue",
        "typewritten",
        [(0.0, 60.0), (20.0, 80.0), (10.0, 80.0)],
    ),
    (
        "SuperPoint+SuperGlue",
        "blueprint",
        [(0.0, 30.0), (20.0, 60.0), (0.0, 50.0)],
    ),
    (
        "SuperPoint+SuperGlue",
        "landscape",
        [(0.0, 20.0), (0.0, 30.0), (0.0, 30.0)],
    ),
];

/// Every published failure rate.
pub fn study_failure_rates() -> Vec<StudyFailureRate> {
    let levels = [DamageLevel::Medium, DamageLevel::Strong, DamageLevel::VeryStrong];
    let mut rates = Vec::new();
    for (method, document_type, cells) in TABLE {
        for (level, (rotation, scale)) in levels.into_iter().zip(cells) {
            for (experiment, percent) in [(Experiment::Rotation, rotation), (Experiment::Scale, scale)] {
                rates.push(StudyFailureRate {
                    method,
                    document_type,
                    level,
                    experiment,
                    percent,
                });
            }
        }
    }
    rates
}

/// The study's method names, in its order.
pub fn study_methods() -> [&'static str; 3] {
    ["SIFT", "SE2-LoFTR", "SuperPoint+SuperGlue"]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn holds_every_cell_of_the_published_table() {
        let rates = study_failure_rates();
        assert_eq!(rates.len(), 3 * 4 * 3 * 2);
        let sift_handwritten_very_strong_scale = rates
            .iter()
            .find(|r| {
                r.method == "SIFT"
                    && r.document_type == "handwritten"
                    && r.level == DamageLevel::VeryStrong
                    && r.experiment == Experiment::Scale
            })
            .map(|r| r.percent);
        assert_eq!(sift_handwritten_very_strong_scale, Some(100.0));
    }
}
