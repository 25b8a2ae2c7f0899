//! Where each method breaks: the benchmark's failure rates broken down by damage kind (the
//! medium level, where each fragment has one kind), by each experiment's condition, by
//! document, and by fragment, in Markdown for the report.

use crate::bench::{BenchConfig, BenchRun, Trial};
use crate::damage::DamageLevel;
use crate::experiment::Experiment;
use crate::metrics::Grade;
use folio_core::stats;
use folio_vision::StageRun;
use std::collections::BTreeMap;
use std::fmt::Write as _;

/// Fragments that fail this share of their trials or more are listed by name.
const CLUSTER_SHARE: f64 = 0.5;

/// The breakdown sections of the report.
pub fn breakdown_markdown(config: &BenchConfig, run: &BenchRun) -> String {
    let mut out = String::new();
    by_kind(config, run, &mut out);
    for &experiment in &config.experiments {
        by_condition(config, run, experiment, &mut out);
    }
    by_document(config, run, &mut out);
    failing_fragments(config, run, &mut out);
    stages(config, run, &mut out);
    out
}

/// How often each stage of a staged method runs, how often it ends the search, and its time.
fn stages(config: &BenchConfig, run: &BenchRun, out: &mut String) {
    let mut rows = Vec::new();
    for method in &config.methods {
        let trials = select(run, |t| &t.method == method);
        // Stage names in the order they first ran.
        let mut names: Vec<&str> = Vec::new();
        for stage in trials.iter().flat_map(|t| &t.stages) {
            if !names.contains(&stage.stage.as_str()) {
                names.push(&stage.stage);
            }
        }
        for name in names {
            let runs: Vec<&StageRun> = trials
                .iter()
                .flat_map(|t| &t.stages)
                .filter(|s| s.stage == name)
                .collect();
            let answered = runs.iter().filter(|s| s.answered).count();
            let total_ms: f64 = runs.iter().map(|s| s.ms).sum();
            let median = stats::median(runs.iter().map(|s| s.ms)).unwrap_or(f64::NAN);
            rows.push(format!(
                "| {method} | {name} | {:.1} | {:.1} | {median:.0} | {:.0} |",
                100.0 * runs.len() as f64 / trials.len().max(1) as f64,
                100.0 * answered as f64 / runs.len().max(1) as f64,
                total_ms / 1000.0
            ));
        }
    }
    if rows.is_empty() {
        return;
    }
    let _ = writeln!(
        out,
        "## Stages: how often each runs, how often it ends the search, and its time\n"
    );
    let _ = writeln!(
        out,
        "| method | stage | runs on % of trials | ends the search % of its runs | median ms | total s |\n|---|---|---|---|---|---|"
    );
    for row in rows {
        let _ = writeln!(out, "{row}");
    }
    let _ = writeln!(out);
}

/// `failed of total` as a percentage, `–` when there were no trials.
fn rate(trials: &[&Trial]) -> String {
    if trials.is_empty() {
        return "–".into();
    }
    let failed = trials.iter().filter(|t| t.grade == Grade::Failed).count();
    format!("{:.1}", 100.0 * failed as f64 / trials.len() as f64)
}

fn header(out: &mut String, first: &str, config: &BenchConfig) {
    let _ = writeln!(out, "| {first} | {} |", config.methods.join(" | "));
    let _ = writeln!(out, "|---|{}", "---|".repeat(config.methods.len()));
}

fn by_kind(config: &BenchConfig, run: &BenchRun, out: &mut String) {
    if !config.levels.contains(&DamageLevel::Medium) {
        return;
    }
    let _ = writeln!(
        out,
        "## Failure rate (%) by damage kind, medium level ({} family), rotation and scale together\n",
        config.family
    );
    header(out, "kind", config);
    for &kind in config.family.kinds() {
        let row: Vec<String> = config
            .methods
            .iter()
            .map(|method| rate(&select(run, |t| &t.method == method && t.variant == Some(kind))))
            .collect();
        let _ = writeln!(out, "| {} | {} |", kind.name(), row.join(" | "));
    }
    let _ = writeln!(out);
}

fn by_condition(config: &BenchConfig, run: &BenchRun, experiment: Experiment, out: &mut String) {
    let _ = writeln!(
        out,
        "## Failure rate (%) by {} condition, all levels\n",
        experiment.name()
    );
    header(out, experiment.name(), config);
    for value in experiment.values() {
        let row: Vec<String> = config
            .methods
            .iter()
            .map(|method| {
                rate(&select(run, |t| {
                    &t.method == method && t.experiment == experiment && (t.value - value).abs() < 1e-9
                }))
            })
            .collect();
        let _ = writeln!(out, "| {} | {} |", experiment.label(value), row.join(" | "));
    }
    let _ = writeln!(out);
}

fn by_document(config: &BenchConfig, run: &BenchRun, out: &mut String) {
    let _ = writeln!(out, "## Failure rate (%) by document, all conditions\n");
    header(out, "document", config);
    for document in &config.documents {
        let row: Vec<String> = config
            .methods
            .iter()
            .map(|method| rate(&select(run, |t| &t.method == method && t.document == document.name)))
            .collect();
        let _ = writeln!(
            out,
            "| {}/{} | {} |",
            document.document_type,
            document.name,
            row.join(" | ")
        );
    }
    let _ = writeln!(out);
}

/// Fragments that fail at least [`CLUSTER_SHARE`] of their trials, per method: failures
/// cluster by fragment, so these say more than the rates.
fn failing_fragments(config: &BenchConfig, run: &BenchRun, out: &mut String) {
    let _ = writeln!(
        out,
        "## Fragments failing {:.0} % of their trials or more\n",
        CLUSTER_SHARE * 100.0
    );
    for method in &config.methods {
        let mut per_fragment: BTreeMap<(String, usize), (usize, usize, f64)> = BTreeMap::new();
        for trial in run.trials.iter().filter(|t| &t.method == method) {
            let entry =
                per_fragment
                    .entry((trial.document.clone(), trial.fragment))
                    .or_insert((0, 0, trial.fragment_area_cm2));
            entry.0 += usize::from(trial.grade == Grade::Failed);
            entry.1 += 1;
        }
        let listed: Vec<String> = per_fragment
            .iter()
            .filter(|(_, (failed, total, _))| *failed as f64 >= CLUSTER_SHARE * *total as f64)
            .map(|((document, fragment), (failed, total, area))| {
                format!("{document}#{fragment} ({area:.0} cm², {failed}/{total})")
            })
            .collect();
        let _ = writeln!(
            out,
            "- `{method}`: {} of {} fragments{}{}",
            listed.len(),
            per_fragment.len(),
            if listed.is_empty() { "" } else { ": " },
            listed.join(", ")
        );
    }
    let _ = writeln!(out);
}

fn select(run: &BenchRun, keep: impl Fn(&Trial) -> bool) -> Vec<&Trial> {
    run.trials.iter().filter(|t| keep(t)).collect()
}
