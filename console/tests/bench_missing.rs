//! A learned method whose model is not installed is reported as missing by `folio bench`,
//! with the reason, and the other methods still run.

mod common;
use common::folio_with_env;
use serde_json::Value;

#[test]
fn a_method_without_its_model_is_reported_missing_and_the_rest_runs() {
    let dir = tempfile::tempdir().unwrap();
    let empty_store = dir.path().join("models");
    std::fs::create_dir_all(&empty_store).unwrap();
    let out = dir.path().join("report");
    let args = [
        "bench",
        "--methods",
        "sift-bf,xfeat-mnn",
        "--documents",
        "form",
        "--levels",
        "none",
        "--experiments",
        "rotation",
        "--fragments",
        "1",
        "--out",
        out.to_str().unwrap(),
    ];
    let output = folio_with_env(&args, &[("FOLIO_MODELS_DIR", empty_store.to_str().unwrap())]);
    assert!(output.status.success(), "{}", String::from_utf8_lossy(&output.stderr));
    let summary: Value = serde_json::from_slice(&output.stdout).unwrap();
    let reason = summary["missing"]["xfeat-mnn"].as_str().unwrap();
    assert!(
        reason.contains("xfeat.onnx") && reason.contains("scripts/models/fetch.py"),
        "{reason}"
    );
    assert!(summary["timing_ms"]["sift-bf"].is_array(), "sift-bf ran");
    let report = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(report.contains("`xfeat-mnn`: **missing, not run**"), "{report}");
    assert!(
        !report.contains("## `xfeat-mnn`: failure rate"),
        "no empty table for the missing method"
    );
}
