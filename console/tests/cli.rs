//! End-to-end tests of the `folio` binary on real reference pages: fragments torn by
//! `folio tear` are located by `folio locate` against their known truth, and bad input gets
//! the one-line errors and exit status of the contract.

use opencv::core::{self, Mat, Rect, Scalar};
use opencv::imgcodecs;
use opencv::prelude::*;
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn reference(relative: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../data/references")
        .join(relative)
}

fn folio(args: &[&str], cache: &Path) -> Output {
    Command::new(env!("CARGO_BIN_EXE_folio"))
        .args(args)
        .env("FOLIO_CACHE_DIR", cache)
        .env("RUST_LOG", "warn")
        .output()
        .expect("run folio")
}

fn json_lines(output: &Output) -> Vec<Value> {
    String::from_utf8_lossy(&output.stdout)
        .lines()
        .map(|line| serde_json::from_str(line).expect("each stdout line is JSON"))
        .collect()
}

fn write_png(path: &Path, image: &Mat) {
    assert!(imgcodecs::imwrite_def(path, image).expect("imwrite"));
}

#[test]
fn located_fragments_of_a_real_letter_match_their_truth() {
    let dir = tempfile::tempdir().expect("tempdir");
    let out = dir.path().join("fragments");
    let page = reference("handwritten/letter-1882.jpg");
    let torn = folio(
        &[
            "tear",
            "--page",
            &page.to_string_lossy(),
            "--count",
            "5",
            "--rotate",
            "--level",
            "medium",
            "--out",
            &out.to_string_lossy(),
        ],
        dir.path(),
    );
    assert!(
        torn.status.success(),
        "tear failed: {}",
        String::from_utf8_lossy(&torn.stderr)
    );
    let truth: Vec<Value> =
        serde_json::from_str(&std::fs::read_to_string(out.join("truth.json")).expect("truth")).expect("json");
    let files: Vec<String> = truth
        .iter()
        .map(|t| {
            out.join(t["file"].as_str().expect("file"))
                .to_string_lossy()
                .into_owned()
        })
        .collect();
    let template = out.join("template.png").to_string_lossy().into_owned();
    let mut args = vec!["locate", "--template", template.as_str()];
    args.extend(files.iter().map(String::as_str));
    let located = folio(&args, dir.path());
    assert!(
        located.status.success(),
        "locate failed: {}",
        String::from_utf8_lossy(&located.stderr)
    );
    let lines = json_lines(&located);
    assert_eq!(lines.len(), truth.len());
    for (line, file) in lines.iter().zip(&files) {
        assert_eq!(
            line["fragment"].as_str(),
            Some(file.as_str()),
            "answers come in input order"
        );
        assert_eq!(line["found"], Value::Bool(true), "{line}");
    }
    // `folio score` grades them against the truth: every fragment Good (corner MAE <= 8 px).
    let run = dir.path().join("run.jsonl");
    std::fs::write(&run, &located.stdout).expect("write the run");
    let truth_path = out.join("truth.json").to_string_lossy().into_owned();
    let scored = folio(&["score", "--truth", &truth_path, &run.to_string_lossy()], dir.path());
    assert!(scored.status.success(), "{}", String::from_utf8_lossy(&scored.stderr));
    let score: Value = serde_json::from_slice(&scored.stdout).expect("one JSON line");
    assert_eq!(score["fragments"], 5);
    assert_eq!(score["located"], serde_json::json!([5]), "{score}");
    assert!(score["median_ms"].as_f64().is_some_and(|ms| ms > 0.0), "{score}");
    let strict = folio(
        &[
            "score",
            "--truth",
            &truth_path,
            "--tolerance-px",
            "0",
            &run.to_string_lossy(),
        ],
        dir.path(),
    );
    let strict: Value = serde_json::from_slice(&strict.stdout).expect("one JSON line");
    assert_eq!(
        strict["located"],
        serde_json::json!([0]),
        "no pose is exact to the pixel"
    );
    // The second call reads the template features from the cache written by the first.
    let cached = std::fs::read_dir(dir.path())
        .expect("cache dir")
        .filter_map(Result::ok)
        .any(|e| e.path().extension().is_some_and(|x| x == "features"));
    assert!(cached, "the template's features were cached");
}

#[test]
fn bad_fragments_get_one_line_errors_and_the_others_are_still_answered() {
    let dir = tempfile::tempdir().expect("tempdir");
    let out = dir.path().join("fragments");
    let page = reference("landscape/forest-path.jpg");
    let torn = folio(
        &[
            "tear",
            "--page",
            &page.to_string_lossy(),
            "--count",
            "1",
            "--out",
            &out.to_string_lossy(),
        ],
        dir.path(),
    );
    assert!(torn.status.success());
    let corrupt = dir.path().join("corrupt.png");
    std::fs::write(&corrupt, b"\x89PNG\r\n\x1a\n\0\0\0\rIHDR garbage").expect("write");
    let empty = dir.path().join("empty-mask.png");
    write_png(
        &empty,
        &Mat::new_rows_cols_with_default(50, 50, core::CV_8UC4, Scalar::all(0.0)).expect("mat"),
    );
    let opaque = dir.path().join("opaque.png");
    write_png(
        &opaque,
        &Mat::new_rows_cols_with_default(50, 50, core::CV_8UC4, Scalar::all(255.0)).expect("mat"),
    );
    let good = out.join("fragment-001.png");
    let template = out.join("template.png");
    let paths = [&corrupt, &good, &empty, &opaque].map(|p| p.to_string_lossy().into_owned());
    let mut args = vec![
        "locate".to_string(),
        "--template".into(),
        template.to_string_lossy().into_owned(),
    ];
    args.extend(paths.iter().cloned());
    let output = folio(&args.iter().map(String::as_str).collect::<Vec<_>>(), dir.path());
    assert_eq!(output.status.code(), Some(2), "bad input gives a non-zero exit");
    let lines = json_lines(&output);
    assert_eq!(lines.len(), 4, "every fragment is answered");
    assert_eq!(
        lines[1]["found"],
        Value::Bool(true),
        "the good fragment is still located: {}",
        lines[1]
    );
    for (index, expected) in [(0, "not a readable image"), (2, "mask is empty"), (3, "fully opaque")] {
        let error = lines[index]["error"].as_str().unwrap_or_default();
        assert!(error.contains(&paths[index]) && error.contains(expected), "{error}");
        assert_eq!(lines[index]["found"], Value::Bool(false));
    }
    let stderr = String::from_utf8_lossy(&output.stderr);
    let error_lines: Vec<&str> = stderr.lines().filter(|l| l.starts_with("folio: ")).collect();
    assert_eq!(error_lines.len(), 3, "one line per bad fragment: {stderr}");
}

#[test]
fn a_blank_template_is_refused_by_name() {
    let dir = tempfile::tempdir().expect("tempdir");
    let template = dir.path().join("blank.png");
    write_png(
        &template,
        &Mat::new_rows_cols_with_default(600, 400, core::CV_8UC3, Scalar::all(255.0)).expect("mat"),
    );
    let fragment = dir.path().join("fragment.png");
    let mut image = Mat::new_rows_cols_with_default(60, 60, core::CV_8UC4, Scalar::all(0.0)).expect("mat");
    opencv::imgproc::rectangle(
        &mut image,
        Rect::new(10, 10, 30, 30),
        Scalar::all(200.0),
        -1,
        opencv::imgproc::LINE_8,
        0,
    )
    .expect("draw");
    write_png(&fragment, &image);
    let output = folio(
        &[
            "locate",
            "--template",
            &template.to_string_lossy(),
            &fragment.to_string_lossy(),
        ],
        dir.path(),
    );
    assert_eq!(output.status.code(), Some(1));
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(
        stderr.contains("blank.png") && stderr.contains("no usable features"),
        "{stderr}"
    );
}

#[test]
fn a_fragment_larger_than_the_template_is_refused_by_name() {
    let dir = tempfile::tempdir().expect("tempdir");
    let page = imgcodecs::imread(reference("typewritten/letter-1972.png"), imgcodecs::IMREAD_COLOR).expect("read");
    let small_template = Mat::roi(&page, Rect::new(200, 700, 300, 200))
        .expect("roi")
        .try_clone()
        .expect("clone");
    let template = dir.path().join("small-template.png");
    write_png(&template, &small_template);
    let mut big = Mat::new_rows_cols_with_default(400, 500, core::CV_8UC4, Scalar::all(0.0)).expect("mat");
    opencv::imgproc::rectangle(
        &mut big,
        Rect::new(5, 5, 480, 380),
        Scalar::new(40.0, 40.0, 40.0, 255.0),
        -1,
        opencv::imgproc::LINE_8,
        0,
    )
    .expect("draw");
    let fragment = dir.path().join("huge-fragment.png");
    write_png(&fragment, &big);
    let output = folio(
        &[
            "locate",
            "--template",
            &template.to_string_lossy(),
            &fragment.to_string_lossy(),
        ],
        dir.path(),
    );
    assert_eq!(output.status.code(), Some(2));
    let lines = json_lines(&output);
    let error = lines[0]["error"].as_str().unwrap_or_default();
    assert!(
        error.contains("huge-fragment.png") && error.contains("larger than the template"),
        "{error}"
    );
}

#[test]
fn images_that_declare_too_many_pixels_are_refused_before_decoding() {
    let dir = tempfile::tempdir().expect("tempdir");
    // 10 000 × 10 000 black pixels compress to a file of about 100 KB.
    let bomb = dir.path().join("bomb.png");
    write_png(
        &bomb,
        &Mat::new_rows_cols_with_default(10_000, 10_000, core::CV_8UC1, Scalar::all(0.0)).expect("mat"),
    );
    assert!(std::fs::metadata(&bomb).unwrap().len() < 1 << 20);
    let letter = reference("typewritten/letter-1972.png");
    let fragment = dir.path().join("fragment.png");
    write_png(
        &fragment,
        &Mat::new_rows_cols_with_default(60, 60, core::CV_8UC4, Scalar::all(0.0)).expect("mat"),
    );
    let run = |args: &[&str], max_pixels: Option<&str>| {
        let mut command = Command::new(env!("CARGO_BIN_EXE_folio"));
        command
            .args(args)
            .env("FOLIO_CACHE_DIR", dir.path())
            .env("RUST_LOG", "warn");
        if let Some(max) = max_pixels {
            command.env("FOLIO_MAX_IMAGE_PIXELS", max);
        }
        let started = std::time::Instant::now();
        let output = command.output().expect("run folio");
        assert!(started.elapsed().as_secs() < 20, "took {:?}", started.elapsed());
        assert!(!output.status.success());
        String::from_utf8_lossy(&output.stderr).into_owned()
    };
    let (bomb, letter, fragment) = (
        bomb.to_str().unwrap(),
        letter.to_str().unwrap(),
        fragment.to_str().unwrap(),
    );
    let out = dir.path().join("out");
    let stderr = run(&["segment", bomb, "--out", out.to_str().unwrap()], None);
    assert!(
        stderr.contains("bomb.png") && stderr.contains("10000x10000"),
        "{stderr}"
    );
    let stderr = run(&["locate", "--template", bomb, fragment], None);
    assert!(
        stderr.contains("bomb.png") && stderr.contains("10000x10000"),
        "{stderr}"
    );
    // The limit is the environment's to set: a real page is refused under a small one, and a
    // limit that is not a number is named.
    let stderr = run(&["locate", "--template", letter, fragment], Some("100000"));
    assert!(
        stderr.contains("letter-1972.png") && stderr.contains("100000 pixels"),
        "{stderr}"
    );
    let stderr = run(&["locate", "--template", letter, fragment], Some("lots"));
    assert!(stderr.contains("FOLIO_MAX_IMAGE_PIXELS=\"lots\""), "{stderr}");
}

#[test]
fn the_console_refuses_a_missing_or_malformed_configuration_before_it_starts() {
    let dir = tempfile::tempdir().unwrap();
    let run = |config: &Path| {
        Command::new(env!("CARGO_BIN_EXE_folio"))
            .arg("--config")
            .arg(config)
            .env("XDG_CONFIG_HOME", dir.path())
            .current_dir(dir.path())
            .output()
            .unwrap()
    };
    let missing = dir.path().join("session.toml");
    let out = run(&missing);
    assert!(!out.status.success());
    let said = String::from_utf8_lossy(&out.stderr);
    assert!(
        said.contains(&format!("{}: no such configuration file", missing.display())),
        "{said}"
    );

    std::fs::write(&missing, "[robot]\nmax_speed_m_s = 9.0\n").unwrap();
    let out = run(&missing);
    assert!(!out.status.success());
    let said = String::from_utf8_lossy(&out.stderr);
    assert!(
        said.contains("session.toml") && said.contains("robot.max_speed_m_s"),
        "{said}"
    );
    assert_eq!(said.lines().count(), 1, "one line: {said}");

    std::fs::write(&missing, "[camera\nsource = 3\n").unwrap();
    let said = String::from_utf8_lossy(&run(&missing).stderr).into_owned();
    assert!(said.contains("session.toml"), "{said}");
    assert!(!dir.path().join("folio-workspace").exists(), "nothing is written");

    // A valid configuration without a terminal (a pipe, a cron job) is one line too.
    std::fs::write(&missing, "[session]\nmode = \"manual\"\n").unwrap();
    let out = run(&missing);
    assert_eq!(out.status.code(), Some(1));
    let said = String::from_utf8_lossy(&out.stderr);
    assert!(said.contains("the console needs a terminal"), "{said}");
    assert!(!dir.path().join("folio-workspace").exists(), "nothing is written");
}
