//! `folio bench robot` end to end, a few cycles per size: without noise the fragments land
//! within 0.3 mm of their targets; with the default noise model they land off by about what
//! the model predicts; the report folder has its three files; bad settings are refused.

use serde_json::Value;

mod common;
use common::folio;

#[test]
fn a_short_run_places_within_bounds_and_writes_the_report() {
    let dir = tempfile::tempdir().expect("tempdir");
    let out = dir.path().join("report");
    let output = folio(&[
        "bench",
        "robot",
        "--moves",
        "4",
        "--noise-free-moves",
        "2",
        "--out",
        &out.to_string_lossy(),
    ]);
    assert!(output.status.success(), "{}", String::from_utf8_lossy(&output.stderr));
    let report: Value = serde_json::from_str(&std::fs::read_to_string(out.join("robot.json")).unwrap()).unwrap();
    let summaries = report["summaries"].as_array().unwrap();
    assert_eq!(summaries.len(), 6, "three sizes, noise on and off");
    let number = |s: &Value, key: &str| s[key].as_f64().unwrap();
    let (noisy, noise_free): (Vec<&Value>, Vec<&Value>) = summaries.iter().partition(|s| s["noisy"] == true);
    let areas: Vec<f64> = noisy.iter().map(|s| number(s, "area_cm2")).collect();
    assert_eq!(areas, [4.0, 16.0, 64.0]);
    for s in &noise_free {
        assert_eq!(number(s, "moves"), 2.0);
        assert!(
            number(s, "rmse_mm") <= 0.3,
            "noise-free placement RMSE {}",
            s["rmse_mm"]
        );
    }
    let expected = number(&report, "expected_rmse_mm");
    let pooled = (noisy.iter().map(|s| number(s, "rmse_mm").powi(2)).sum::<f64>() / 3.0).sqrt();
    assert!(
        pooled > expected / 3.0 && pooled < expected * 3.0,
        "placement RMSE {pooled} mm with the noise on, the model predicts {expected} mm"
    );
    for s in &noisy {
        assert_eq!((number(s, "moves"), number(s, "failed")), (4.0, 0.0));
        assert!(number(s, "rmse_mm") > 0.01, "the noise moves the fragments: {s}");
    }
    let table = std::fs::read_to_string(out.join("robot.md")).unwrap();
    assert!(table.contains("| 64 cm² (8×8 cm) | on | 4 | 0 |"), "{table}");
    let plot = std::fs::read_to_string(out.join("robot-boxplot.svg")).unwrap();
    assert!(plot.starts_with("<svg") && plot.contains("placement error (mm)"));
}

#[test]
fn a_time_scale_or_sigma_that_cannot_run_and_matcher_options_are_refused() {
    for args in [
        &["bench", "robot", "--time-scale", "0"][..],
        &["bench", "robot", "--time-scale", "inf"],
        &["bench", "robot", "--capture-sigma-mm", "-0.1"],
        &["bench", "robot", "--moves", "0"],
        &["bench", "--methods", "sift-bf", "robot"],
    ] {
        let output = folio(args);
        assert!(!output.status.success(), "{args:?} was accepted");
        assert!(output.stdout.is_empty(), "{args:?} printed a result");
    }
}
