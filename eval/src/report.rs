//! The benchmark report folder: failure-rate tables in Markdown and JSON with the study's
//! numbers beside them, the comparison of the best method with plain SIFT, accuracy and speed
//! per method, every trial as JSON, and SVG plots of corner MAE against damage level and of
//! failure rate against each experiment's condition.

use crate::bench::{BenchConfig, BenchRun, Trial};
use crate::chart::{draw_category_chart, ChartLayout};
use crate::contact_sheet::write_contact_sheet;
use crate::damage::DamageLevel;
use crate::documents::load_page;
use crate::error::{io_error, EvalError};
use crate::experiment::Experiment;
use crate::metrics::{Grade, MODERATE_MAX_PX};
use crate::report_breakdown::breakdown_markdown;
use crate::study::{study_failure_rates, study_methods};
use folio_core::stats;
use plotters::prelude::*;
use serde::Serialize;
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::Path;

/// The plain-SIFT baselines, in the order one is chosen for the comparison: `sift-flann` is
/// the OpenCV-Python script's pipeline (SIFT, FLANN, ratio test, RANSAC), `sift-bf` the study's.
const PLAIN_SIFTS: [&str; 2] = ["sift-flann", "sift-bf"];

/// The plain SIFT that the best method is compared with: the first of [`PLAIN_SIFTS`] that
/// ran (`sift-bf` when neither did, so that the report says what is missing).
pub fn plain_sift(config: &BenchConfig) -> &'static str {
    PLAIN_SIFTS
        .into_iter()
        .find(|baseline| config.methods.iter().any(|m| m == baseline))
        .unwrap_or("sift-bf")
}
/// Methods that reproduce the study rather than compete with it.
const BASELINES: [&str; 2] = ["sift-bf", "sift-flann"];
/// Corner MAE beyond this is drawn at this value in the MAE plots (not found counts as it too).
const MAE_PLOT_CAP_PX: f64 = 50.0;

/// Failed out of total for one cell.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct Tally {
    /// Trials graded Failed.
    pub failed: usize,
    /// All trials.
    pub total: usize,
}

impl Tally {
    /// Failure rate in percent (0 when empty).
    pub fn percent(&self) -> f64 {
        if self.total == 0 {
            0.0
        } else {
            100.0 * self.failed as f64 / self.total as f64
        }
    }

    fn add(&mut self, failed: bool) {
        self.total += 1;
        self.failed += usize::from(failed);
    }
}

/// One row of `failure-rates.json`.
#[derive(Debug, Clone, Serialize)]
pub struct FailureCell {
    /// Method.
    pub method: String,
    /// Document type, or `all`.
    pub document_type: String,
    /// Damage level.
    pub level: DamageLevel,
    /// Experiment.
    pub experiment: Experiment,
    /// Failed trials.
    pub failed: usize,
    /// All trials.
    pub total: usize,
    /// Failure rate in percent.
    pub percent: f64,
}

/// The best method against plain SIFT in one level-and-experiment cell.
#[derive(Debug, Clone, Serialize)]
pub struct ComparisonCell {
    /// Damage level.
    pub level: DamageLevel,
    /// Experiment.
    pub experiment: Experiment,
    /// Plain SIFT's failure rate, percent.
    pub plain_sift_percent: f64,
    /// The best method's failure rate, percent.
    pub best_percent: f64,
    /// Where plain SIFT fails more than 10 %: whether the best method fails at most half as often.
    pub at_most_half: Option<bool>,
}

/// The headline numbers of a run.
#[derive(Debug, Clone, Serialize)]
pub struct Summary {
    /// The non-baseline method with the lowest overall failure rate.
    pub best_method: Option<String>,
    /// Its failure rate per experiment, percent.
    pub best_overall_percent: BTreeMap<String, f64>,
    /// Plain SIFT's failure rate per experiment, percent.
    pub plain_sift_overall_percent: BTreeMap<String, f64>,
    /// Per level-and-experiment comparison.
    pub comparison: Vec<ComparisonCell>,
    /// Per method: median and mean milliseconds per fragment.
    pub timing_ms: BTreeMap<String, (f64, f64)>,
    /// Methods asked for that could not run, and why.
    pub missing: BTreeMap<String, String>,
    /// Wall-clock seconds of the run.
    pub seconds: f64,
}

type CellKey = (String, String, DamageLevel, Experiment);

fn tallies(trials: &[Trial]) -> BTreeMap<CellKey, Tally> {
    let mut cells: BTreeMap<CellKey, Tally> = BTreeMap::new();
    for trial in trials {
        let failed = trial.grade == Grade::Failed;
        for document_type in [trial.document_type.clone(), "all".to_string()] {
            cells
                .entry((trial.method.clone(), document_type, trial.level, trial.experiment))
                .or_default()
                .add(failed);
        }
    }
    cells
}

fn overall(trials: &[Trial], method: &str, experiment: Experiment) -> Tally {
    let mut tally = Tally::default();
    for trial in trials
        .iter()
        .filter(|t| t.method == method && t.experiment == experiment)
    {
        tally.add(trial.grade == Grade::Failed);
    }
    tally
}

/// Computes the headline numbers.
pub fn summarise(config: &BenchConfig, run: &BenchRun) -> Summary {
    let cells = tallies(&run.trials);
    let overall_of = |method: &str| -> f64 {
        let mut tally = Tally::default();
        for trial in run.trials.iter().filter(|t| t.method == method) {
            tally.add(trial.grade == Grade::Failed);
        }
        tally.percent()
    };
    let best_method = config
        .methods
        .iter()
        .filter(|m| !BASELINES.contains(&m.as_str()))
        .min_by(|a, b| overall_of(a).total_cmp(&overall_of(b)))
        .cloned();
    let per_experiment = |method: &str| -> BTreeMap<String, f64> {
        config
            .experiments
            .iter()
            .map(|&e| (e.name().to_string(), overall(&run.trials, method, e).percent()))
            .collect()
    };
    let mut comparison = Vec::new();
    if let Some(best) = &best_method {
        for &level in &config.levels {
            for &experiment in &config.experiments {
                let cell = |method: &str| {
                    cells
                        .get(&(method.to_string(), "all".to_string(), level, experiment))
                        .copied()
                };
                let (Some(plain), Some(best_cell)) = (cell(plain_sift(config)), cell(best)) else {
                    continue;
                };
                let plain_sift_percent = plain.percent();
                let best_percent = best_cell.percent();
                comparison.push(ComparisonCell {
                    level,
                    experiment,
                    plain_sift_percent,
                    best_percent,
                    at_most_half: (plain_sift_percent > 10.0).then_some(best_percent <= plain_sift_percent / 2.0),
                });
            }
        }
    }
    let timing_ms = config
        .methods
        .iter()
        .map(|m| {
            let times = || run.trials.iter().filter(|t| &t.method == m).map(|t| t.ms);
            let (median, mean) = (stats::median(times()), stats::mean(times()));
            (m.clone(), (median.unwrap_or(f64::NAN), mean.unwrap_or(0.0)))
        })
        .collect();
    Summary {
        best_overall_percent: best_method.as_deref().map(per_experiment).unwrap_or_default(),
        plain_sift_overall_percent: if config.methods.iter().any(|m| m == plain_sift(config)) {
            per_experiment(plain_sift(config))
        } else {
            BTreeMap::new()
        },
        best_method,
        comparison,
        timing_ms,
        missing: run.missing.iter().cloned().collect(),
        seconds: run.seconds,
    }
}

/// Writes the whole report folder and returns the summary.
pub fn write_report(config: &BenchConfig, run: &BenchRun, dir: &Path) -> Result<Summary, EvalError> {
    std::fs::create_dir_all(dir).map_err(io_error(dir))?;
    let summary = summarise(config, run);
    let cells = tallies(&run.trials);
    let failure_cells: Vec<FailureCell> = cells
        .iter()
        .map(|((method, document_type, level, experiment), tally)| FailureCell {
            method: method.clone(),
            document_type: document_type.clone(),
            level: *level,
            experiment: *experiment,
            failed: tally.failed,
            total: tally.total,
            percent: tally.percent(),
        })
        .collect();
    let study: Vec<serde_json::Value> = study_failure_rates()
        .iter()
        .map(|r| {
            serde_json::json!({"method": r.method, "document_type": r.document_type, "level": r.level,
                "experiment": r.experiment, "percent": r.percent})
        })
        .collect();
    write_json(
        &dir.join("failure-rates.json"),
        &serde_json::json!({"ours": failure_cells, "study": study, "summary": summary}),
    )?;
    write_json(
        &dir.join("results.json"),
        &serde_json::json!({"config": config, "run": run}),
    )?;
    let markdown = markdown_report(config, run, &cells, &summary);
    let report_path = dir.join("report.md");
    std::fs::write(&report_path, markdown).map_err(io_error(&report_path))?;
    for &experiment in &config.experiments {
        plot_mae_by_level(
            config,
            run,
            experiment,
            &dir.join(format!("mae-{}.svg", experiment.name())),
        )?;
        plot_failure_by_condition(
            config,
            run,
            experiment,
            &dir.join(format!("failure-{}.svg", experiment.name())),
        )?;
    }
    Ok(summary)
}

impl BenchRun {
    /// Writes the whole report folder of this run of `config` into `dir`: the tables, plots
    /// and JSON of [`write_report`] for the methods that ran (the missing ones listed apart),
    /// and `contact-sheet.png` with a page of each document type under every damage. Returns
    /// the headline numbers.
    pub fn write_report(&self, config: &BenchConfig, dir: &Path) -> Result<Summary, EvalError> {
        let config = BenchConfig {
            methods: self.methods.iter().map(|m| m.name.clone()).collect(),
            ..config.clone()
        };
        let summary = write_report(&config, self, dir)?;
        let mut samples = Vec::new();
        let mut seen_types = Vec::new();
        for document in &config.documents {
            if !seen_types.contains(&document.document_type) {
                seen_types.push(document.document_type.clone());
                samples.push((document.name.clone(), load_page(document, config.template_px)?));
            }
        }
        write_contact_sheet(
            config.family,
            &samples,
            config.seed,
            &config.tear,
            &dir.join("contact-sheet.png"),
        )?;
        Ok(summary)
    }
}

fn write_json(path: &Path, value: &serde_json::Value) -> Result<(), EvalError> {
    let text = serde_json::to_string_pretty(value).map_err(|e| EvalError::Config(e.to_string()))?;
    std::fs::write(path, text).map_err(io_error(path))
}

fn document_types(run: &BenchRun) -> Vec<String> {
    let mut types: Vec<String> = run.trials.iter().map(|t| t.document_type.clone()).collect();
    types.sort();
    types.dedup();
    types
}

/// The Markdown failure tables of every method, then the study's, then the comparison.
pub fn markdown_report(
    config: &BenchConfig,
    run: &BenchRun,
    cells: &BTreeMap<CellKey, Tally>,
    summary: &Summary,
) -> String {
    let mut out = String::new();
    let _ = writeln!(out, "# Folio robustness benchmark\n");
    let _ = writeln!(
        out,
        "{} documents, {} fragments each, {} damage, levels {}, experiments {}; {} trials in {:.0} s. A trial fails when the corner MAE exceeds {MODERATE_MAX_PX} template px or no pose is returned. Cells read `rotation / scale` failure rate in %.\n",
        config.documents.len(),
        config.fragments_per_document,
        config.family,
        config.levels.iter().map(|l| l.name()).collect::<Vec<_>>().join(", "),
        config.experiments.iter().map(|e| e.name()).collect::<Vec<_>>().join(", "),
        run.trials.len(),
        run.seconds
    );
    let types = document_types(run);
    let cell_text = |method: &str, document_type: &str, level: DamageLevel| -> String {
        let rate = |experiment: Experiment| {
            cells
                .get(&(method.to_string(), document_type.to_string(), level, experiment))
                .map(|t| format!("{:.0}", t.percent()))
                .unwrap_or_else(|| "–".into())
        };
        format!("{} / {}", rate(Experiment::Rotation), rate(Experiment::Scale))
    };
    for method in &config.methods {
        let _ = writeln!(out, "## `{method}`: failure rate (%), rotation / scale\n");
        let _ = writeln!(
            out,
            "| document type | {} |",
            config.levels.iter().map(|l| l.name()).collect::<Vec<_>>().join(" | ")
        );
        let _ = writeln!(out, "|---|{}", "---|".repeat(config.levels.len()));
        for document_type in types.iter().map(String::as_str).chain(["all"]) {
            let row: Vec<String> = config
                .levels
                .iter()
                .map(|&l| cell_text(method, document_type, l))
                .collect();
            let _ = writeln!(out, "| {document_type} | {} |", row.join(" | "));
        }
        let _ = writeln!(out);
    }
    let study = study_failure_rates();
    let study_levels = [DamageLevel::Medium, DamageLevel::Strong, DamageLevel::VeryStrong];
    for method in study_methods() {
        let _ = writeln!(
            out,
            "## The study's {method} (published): failure rate (%), rotation / scale\n"
        );
        let _ = writeln!(
            out,
            "| document type | medium | strong | very-strong |\n|---|---|---|---|"
        );
        for document_type in ["handwritten", "typewritten", "blueprint", "landscape"] {
            let row: Vec<String> = study_levels
                .iter()
                .map(|&level| {
                    let rate = |experiment: Experiment| {
                        study
                            .iter()
                            .find(|r| {
                                r.method == method
                                    && r.document_type == document_type
                                    && r.level == level
                                    && r.experiment == experiment
                            })
                            .map(|r| format!("{:.0}", r.percent))
                            .unwrap_or_default()
                    };
                    format!("{} / {}", rate(Experiment::Rotation), rate(Experiment::Scale))
                })
                .collect();
            let _ = writeln!(out, "| {document_type} | {} |", row.join(" | "));
        }
        let _ = writeln!(out);
    }
    if let Some(best) = &summary.best_method {
        if summary.comparison.is_empty() {
            let _ = writeln!(out, "## Best method `{best}`, all documents (no plain SIFT was run)\n");
        } else {
            let _ = writeln!(
                out,
                "## Best method `{best}` against plain SIFT (`{}`), all documents\n",
                plain_sift(config)
            );
            let _ = writeln!(
                out,
                "| level | experiment | plain SIFT % | {best} % | at most half where SIFT > 10 % |\n|---|---|---|---|---|"
            );
            for cell in &summary.comparison {
                let verdict = match cell.at_most_half {
                    Some(true) => "yes",
                    Some(false) => "**no**",
                    None => "(SIFT ≤ 10 %)",
                };
                let _ = writeln!(
                    out,
                    "| {} | {} | {:.1} | {:.1} | {verdict} |",
                    cell.level.name(),
                    cell.experiment.name(),
                    cell.plain_sift_percent,
                    cell.best_percent
                );
            }
            let _ = writeln!(out);
        }
        for (experiment, percent) in &summary.best_overall_percent {
            let sift = summary
                .plain_sift_overall_percent
                .get(experiment)
                .map_or_else(|| "not run".to_string(), |p| format!("{p:.1} %"));
            let _ = writeln!(
                out,
                "- overall {experiment}: `{best}` {percent:.1} % failed, plain SIFT {sift}"
            );
        }
        let _ = writeln!(out);
    }
    out.push_str(&breakdown_markdown(config, run));
    let _ = writeln!(out, "## Accuracy and time per fragment\n");
    let _ = writeln!(out, "| method | Good % | Moderate % | Failed % | wrong pose returned % | median corner MAE of located (px) | mean IoU of located | median ms | mean ms |\n|---|---|---|---|---|---|---|---|---|");
    for method in &config.methods {
        let trials: Vec<&Trial> = run.trials.iter().filter(|t| &t.method == method).collect();
        let share = |grade: Grade| {
            100.0 * trials.iter().filter(|t| t.grade == grade).count() as f64 / trials.len().max(1) as f64
        };
        let located: Vec<&&Trial> = trials.iter().filter(|t| t.grade != Grade::Failed).collect();
        let mae = stats::median(located.iter().filter_map(|t| t.corner_mae_px)).unwrap_or(f64::NAN);
        let iou = located.iter().filter_map(|t| t.iou).sum::<f64>() / located.len().max(1) as f64;
        let (median_ms, mean_ms) = summary.timing_ms.get(method).copied().unwrap_or((f64::NAN, f64::NAN));
        let wrong = 100.0 * trials.iter().filter(|t| t.found && t.grade == Grade::Failed).count() as f64
            / trials.len().max(1) as f64;
        let _ = writeln!(
            out,
            "| {method} | {:.1} | {:.1} | {:.1} | {wrong:.1} | {mae:.2} | {iou:.3} | {median_ms:.1} | {mean_ms:.1} |",
            share(Grade::Good),
            share(Grade::Moderate),
            share(Grade::Failed)
        );
    }
    let _ = writeln!(out, "\n## Methods as run\n");
    for method in &run.methods {
        let _ = writeln!(out, "- `{}`: {}", method.name, method.summary);
    }
    for (name, reason) in &run.missing {
        let _ = writeln!(out, "- `{name}`: **missing, not run**: {reason}");
    }
    let _ = writeln!(out, "\nPlots: `mae-rotation.svg`, `mae-scale.svg` (mean corner MAE per level, capped at {MAE_PLOT_CAP_PX} px, not found counted as the cap), `failure-rotation.svg`, `failure-scale.svg` (failure rate per condition). Contact sheet of the damage: `contact-sheet.png`. Every trial: `results.json`.");
    out
}

/// A line chart: x positions with labels, one series of y values per method.
fn line_chart(
    path: &Path,
    title: &str,
    y_label: &str,
    x_labels: &[String],
    y_max: f64,
    series: &[(String, Vec<f64>)],
) -> Result<(), EvalError> {
    let layout = ChartLayout {
        size: (900, 520),
        title,
        y_label,
        x_labels,
        x_margin: 0.2,
        y_max,
        x_grid: true,
        legend: SeriesLabelPosition::UpperLeft,
    };
    draw_category_chart(path, &layout, |chart| {
        for (number, (name, values)) in series.iter().enumerate() {
            let colour = Palette99::pick(number).to_rgba();
            let points: Vec<(f64, f64)> = values.iter().enumerate().map(|(i, &v)| (i as f64, v)).collect();
            chart
                .draw_series(LineSeries::new(points.clone(), colour.stroke_width(2)))
                .map_err(|e| e.to_string())?
                .label(name.clone())
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(2)));
            chart
                .draw_series(points.into_iter().map(|p| Circle::new(p, 4, colour.filled())))
                .map_err(|e| e.to_string())?;
        }
        Ok(())
    })
}

fn plot_mae_by_level(
    config: &BenchConfig,
    run: &BenchRun,
    experiment: Experiment,
    path: &Path,
) -> Result<(), EvalError> {
    let series: Vec<(String, Vec<f64>)> = config
        .methods
        .iter()
        .map(|method| {
            let values = config
                .levels
                .iter()
                .map(|&level| {
                    let capped: Vec<f64> = run
                        .trials
                        .iter()
                        .filter(|t| &t.method == method && t.level == level && t.experiment == experiment)
                        .map(|t| t.corner_mae_px.unwrap_or(MAE_PLOT_CAP_PX).min(MAE_PLOT_CAP_PX))
                        .collect();
                    capped.iter().sum::<f64>() / capped.len().max(1) as f64
                })
                .collect();
            (method.clone(), values)
        })
        .collect();
    let labels: Vec<String> = config.levels.iter().map(|l| l.name().to_string()).collect();
    line_chart(
        path,
        &format!("Corner MAE against damage level, {} experiment", experiment.name()),
        &format!("mean corner MAE (px, capped at {MAE_PLOT_CAP_PX})"),
        &labels,
        MAE_PLOT_CAP_PX,
        &series,
    )
}

fn plot_failure_by_condition(
    config: &BenchConfig,
    run: &BenchRun,
    experiment: Experiment,
    path: &Path,
) -> Result<(), EvalError> {
    let values = experiment.values();
    let series: Vec<(String, Vec<f64>)> = config
        .methods
        .iter()
        .map(|method| {
            let rates =
                values
                    .iter()
                    .map(|&value| {
                        let mut tally = Tally::default();
                        for trial in run.trials.iter().filter(|t| {
                            &t.method == method && t.experiment == experiment && (t.value - value).abs() < 1e-9
                        }) {
                            tally.add(trial.grade == Grade::Failed);
                        }
                        tally.percent()
                    })
                    .collect();
            (method.clone(), rates)
        })
        .collect();
    let labels: Vec<String> = values.iter().map(|&v| experiment.label(v)).collect();
    line_chart(
        path,
        &format!(
            "Failure rate per condition, {} experiment (all levels and documents)",
            experiment.name()
        ),
        "failed (%)",
        &labels,
        100.0,
        &series,
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bench::MethodInfo;
    use crate::damage::DamageFamily;
    use crate::documents::Document;
    use crate::tear::TearParams;

    fn trial(method: &str, value: f64, failed: bool) -> Trial {
        Trial {
            document: "page".into(),
            document_type: "typewritten".into(),
            fragment: 0,
            fragment_area_cm2: 10.0,
            family: DamageFamily::Classic,
            level: DamageLevel::Strong,
            variant: None,
            experiment: Experiment::Scale,
            value,
            method: method.into(),
            found: !failed,
            corner_mae_px: (!failed).then_some(1.0),
            iou: (!failed).then_some(0.97),
            grade: if failed { Grade::Failed } else { Grade::Good },
            inliers: 10,
            verification: None,
            ms: 5.0,
            stages: Vec::new(),
            error: None,
        }
    }

    /// One typewritten page, strong classic damage, the scale experiment, `methods`.
    fn config(methods: &[&str]) -> BenchConfig {
        BenchConfig {
            documents: vec![Document {
                name: "page".into(),
                document_type: "typewritten".into(),
                path: "page.png".into(),
            }],
            methods: methods.iter().map(|m| m.to_string()).collect(),
            family: DamageFamily::Classic,
            levels: vec![DamageLevel::Strong],
            experiments: vec![Experiment::Scale],
            fragments_per_document: 1,
            seed: 1,
            template_px: 1600,
            tear: TearParams::default(),
        }
    }

    /// A finished run of `config`'s methods made of `trials`.
    fn run_of(config: &BenchConfig, trials: Vec<Trial>) -> BenchRun {
        let methods = config
            .methods
            .iter()
            .map(|m| MethodInfo {
                name: m.clone(),
                summary: String::new(),
                settings: serde_json::Value::Null,
            })
            .collect();
        BenchRun {
            methods,
            missing: Vec::new(),
            trials,
            seconds: 1.0,
            cancelled: false,
        }
    }

    #[test]
    fn report_compares_the_best_method_with_plain_sift_and_writes_every_file() {
        let config = config(&["sift-bf", "cascade"]);
        let values = Experiment::Scale.values();
        let mut trials = Vec::new();
        for (i, &value) in values.iter().enumerate() {
            trials.push(trial("sift-bf", value, i >= 6)); // 40 % failed
            let mut staged = trial("cascade", value, i >= 9); // 10 % failed
            staged.stages.push(folio_vision::StageRun {
                stage: "fast".into(),
                ms: 4.0,
                answered: i < 5,
            });
            if i >= 5 {
                staged.stages.push(folio_vision::StageRun {
                    stage: "thorough".into(),
                    ms: 20.0,
                    answered: i < 9,
                });
            }
            trials.push(staged);
        }
        let run = run_of(&config, trials);
        let dir = tempfile::tempdir().expect("tempdir");
        let summary = write_report(&config, &run, dir.path()).expect("report");
        assert_eq!(summary.best_method.as_deref(), Some("cascade"));
        assert_eq!(summary.comparison.len(), 1);
        let cell = &summary.comparison[0];
        assert_eq!(
            (cell.plain_sift_percent, cell.best_percent, cell.at_most_half),
            (40.0, 10.0, Some(true))
        );
        for file in [
            "report.md",
            "failure-rates.json",
            "results.json",
            "mae-scale.svg",
            "failure-scale.svg",
        ] {
            assert!(dir.path().join(file).is_file(), "{file} written");
        }
        let markdown = std::fs::read_to_string(dir.path().join("report.md")).expect("report.md");
        for row in [
            "| 10 % | 100.0 | 100.0 |",
            "| 60 % | 0.0 | 0.0 |",
            "| 40 % | 100.0 | 0.0 |",
            "| cascade | fast | 100.0 | 50.0 | 4 | 0 |",
            "| cascade | thorough | 50.0 | 80.0 | 20 | 0 |",
            "- `sift-bf`: 0 of 1 fragments",
        ] {
            assert!(markdown.contains(row), "{row} missing from:\n{markdown}");
        }
        let markdown = std::fs::read_to_string(dir.path().join("report.md")).expect("read");
        assert!(markdown.contains("| typewritten | – / 40 |"), "{markdown}");
        assert!(markdown.contains("| all | – / 10 |"), "{markdown}");
    }

    #[test]
    fn a_report_without_plain_sift_says_so_instead_of_comparing() {
        let config = config(&["cascade"]);
        let trials = Experiment::Scale
            .values()
            .iter()
            .enumerate()
            .map(|(i, &value)| trial("cascade", value, i >= 9))
            .collect();
        let run = run_of(&config, trials);
        let dir = tempfile::tempdir().expect("tempdir");
        let summary = write_report(&config, &run, dir.path()).expect("report");
        assert!(summary.comparison.is_empty());
        let markdown = std::fs::read_to_string(dir.path().join("report.md")).expect("report.md");
        assert!(markdown.contains("(no plain SIFT was run)"), "{markdown}");
        assert!(markdown.contains("10.0 % failed, plain SIFT not run"), "{markdown}");
        assert!(
            !markdown.contains("NaN") && !markdown.contains("| level | experiment | plain SIFT %"),
            "{markdown}"
        );
    }
}
