//! A learned method whose model is not installed is reported as missing by `folio bench`,
//! with the reason (the first file it lacks), and the other methods still run; `folio locate`
//! with a staged method whose learned stage is missing locates with its first stage and warns.

mod common;
use common::folio_with_env;
use serde_json::Value;
use std::path::{Path, PathBuf};

/// Runs a one-fragment `folio bench` of `methods` with the model store `store`; returns the
/// printed summary and the report folder.
fn bench_with_store(store: &Path, methods: &str, dir: &Path) -> (Value, PathBuf) {
    let out = dir.join("report");
    let args = [
        "bench",
        "--methods",
        methods,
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
    let output = folio_with_env(&args, &[("FOLIO_MODELS_DIR", store.to_str().unwrap())]);
    assert!(output.status.success(), "{}", String::from_utf8_lossy(&output.stderr));
    (serde_json::from_slice(&output.stdout).unwrap(), out)
}

/// A model store in `dir` holding `files`, each a few bytes (never loaded: a method that lacks
/// any of its files is missing).
fn store_holding(dir: &Path, files: &[&str]) -> PathBuf {
    let store = dir.join("models");
    std::fs::create_dir_all(&store).unwrap();
    for file in files {
        std::fs::write(store.join(file), b"present").unwrap();
    }
    store
}

#[test]
fn a_method_without_its_model_is_reported_missing_and_the_rest_runs() {
    let dir = tempfile::tempdir().unwrap();
    let empty_store = store_holding(dir.path(), &[]);
    let (summary, out) = bench_with_store(&empty_store, "sift-bf,xfeat-mnn,xfeat-mnn-int8", dir.path());
    for (method, file) in [("xfeat-mnn", "xfeat.onnx"), ("xfeat-mnn-int8", "xfeat-int8.onnx")] {
        let reason = summary["missing"][method].as_str().unwrap();
        assert!(
            reason.contains(&format!("/{file}")) && reason.contains("scripts/models/fetch.py"),
            "{method}: {reason}"
        );
    }
    assert!(summary["timing_ms"]["sift-bf"].is_array(), "sift-bf ran");
    let report = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(report.contains("`xfeat-mnn`: **missing, not run**"), "{report}");
    assert!(
        !report.contains("## `xfeat-mnn`: failure rate"),
        "no empty table for the missing method"
    );
}

#[test]
fn a_learned_method_names_the_file_it_lacks_and_how_to_get_it() {
    let dir = tempfile::tempdir().unwrap();
    // XFeat is there, its matcher is not; ALIKED's dense graph is there, its descriptor head is
    // not.
    // SE2-LoFTR's fine graph is there, its coarse graph is not.
    let store = store_holding(dir.path(), &["xfeat.onnx", "aliked-n16rot.onnx", "se2loftr-fine.onnx"]);
    let (summary, _) = bench_with_store(
        &store,
        "sift-bf,xfeat-lighterglue,disk-lightglue,aliked-lightglue,cascade-aliked,superpoint-nn,se2loftr",
        dir.path(),
    );
    let lighterglue = summary["missing"]["xfeat-lighterglue"].as_str().unwrap();
    assert!(lighterglue.contains("xfeat-lighterglue.onnx"), "{lighterglue}");
    let disk = summary["missing"]["disk-lightglue"].as_str().unwrap();
    assert!(disk.contains("disk.onnx"), "{disk}");
    for method in ["aliked-lightglue", "cascade-aliked"] {
        let aliked = summary["missing"][method].as_str().unwrap();
        assert!(aliked.contains("aliked-n16rot-descriptors.onnx"), "{method}: {aliked}");
    }
    // No registry has SuperPoint's weights: the reason says how to export the official ones.
    let superpoint = summary["missing"]["superpoint-nn"].as_str().unwrap();
    assert!(
        superpoint.contains("superpoint.onnx") && superpoint.contains("export_superpoint.py --checkpoint"),
        "{superpoint}"
    );
    let se2loftr = summary["missing"]["se2loftr"].as_str().unwrap();
    assert!(
        se2loftr.contains("se2loftr-coarse.onnx is not installed")
            && se2loftr.contains("export_se2loftr.py coarse --checkpoint")
            && se2loftr.contains("export_se2loftr.py fine --checkpoint"),
        "{se2loftr}"
    );
    assert!(summary["timing_ms"]["sift-bf"].is_array(), "sift-bf ran");
}

#[test]
fn superglue_is_named_with_its_export_command_when_superpoint_is_there() {
    let dir = tempfile::tempdir().unwrap();
    let store = store_holding(dir.path(), &["superpoint.onnx"]);
    let (summary, _) = bench_with_store(&store, "sift-bf,superpoint-superglue", dir.path());
    let superglue = summary["missing"]["superpoint-superglue"].as_str().unwrap();
    assert!(
        superglue.contains("superglue.onnx") && superglue.contains("export_superglue.py --checkpoint"),
        "{superglue}"
    );
}

#[test]
fn a_staged_method_without_its_learned_models_locates_with_sift_and_warns() {
    let dir = tempfile::tempdir().unwrap();
    let empty_store = store_holding(dir.path(), &[]);
    let env = [
        ("FOLIO_MODELS_DIR", empty_store.to_str().unwrap()),
        ("FOLIO_CACHE_DIR", dir.path().to_str().unwrap()),
    ];
    let out = dir.path().join("fragments");
    let page = Path::new(env!("CARGO_MANIFEST_DIR")).join("../data/references/typewritten/form.png");
    let torn = folio_with_env(
        &[
            "tear",
            "--page",
            page.to_str().unwrap(),
            "--count",
            "2",
            "--out",
            out.to_str().unwrap(),
        ],
        &env,
    );
    assert!(torn.status.success(), "{}", String::from_utf8_lossy(&torn.stderr));
    let template = out.join("template.png");
    let fragments: Vec<PathBuf> = (1..=2).map(|i| out.join(format!("fragment-{i:03}.png"))).collect();
    let mut args = vec![
        "locate",
        "--method",
        "cascade-aliked",
        "--template",
        template.to_str().unwrap(),
    ];
    args.extend(fragments.iter().map(|f| f.to_str().unwrap()));
    let located = folio_with_env(&args, &env);
    let stderr = String::from_utf8_lossy(&located.stderr);
    assert!(located.status.success(), "{stderr}");
    assert!(
        stderr.contains("aliked-lightglue cannot run") && stderr.contains("aliked-n16rot.onnx"),
        "{stderr}"
    );
    let lines: Vec<Value> = String::from_utf8_lossy(&located.stdout)
        .lines()
        .map(|line| serde_json::from_str(line).unwrap())
        .collect();
    assert_eq!(lines.len(), 2);
    assert!(lines.iter().all(|line| line["found"] == Value::Bool(true)), "{lines:?}");
}
