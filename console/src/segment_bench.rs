//! `folio bench segment`: every segmentation method on the same synthetic table scenes built
//! from the bundled references (5 to 20 fragments each, some touching, some nearly touching,
//! shadows, textured tables), scored against the truth; writes `segmentation.json`,
//! `segmentation.md` and the first scene as `segmentation-scene.png`.

use anyhow::Context;
use clap::Args;
use folio_eval::segmentation::{run_segmentation_bench, MethodPrediction, MethodResult, SegmentationBenchConfig};
use folio_eval::table_scene::{ScenePages, SceneParams};
use folio_vision::onnx::ModelStore;
use folio_vision::segment::{SegmentMethod, SegmentedFragment};
use indicatif::{ProgressBar, ProgressStyle};
use opencv::core::{Mat, Point, Scalar, Vector};
use opencv::prelude::*;
use opencv::{imgcodecs, imgproc};
use std::fmt::Write as _;
use std::path::PathBuf;
use std::process::ExitCode;

/// Arguments of `folio bench segment`.
#[derive(Args)]
pub struct SegmentBenchArgs {
    /// Folder of reference pages, `<type>/<name>.png|jpg`.
    #[arg(long, default_value = concat!(env!("CARGO_MANIFEST_DIR"), "/../data/references"))]
    references: PathBuf,
    /// Methods (comma separated): u2netp-int8, u2netp, u2net, classical.
    #[arg(long, value_delimiter = ',', default_value = "u2netp-int8,u2netp,u2net,classical")]
    methods: Vec<String>,
    /// Scenes to render and segment.
    #[arg(long, default_value_t = 20, value_parser = clap::value_parser!(u64).range(1..))]
    scenes: u64,
    /// Seed of the first scene; scene k uses seed + k.
    #[arg(long, default_value_t = 2026)]
    seed: u64,
    /// CPU threads for the networks.
    #[arg(long, default_value_t = 2)]
    threads: usize,
    /// Bare table the scenes leave along the image border, pixels (0: fragments may lie at
    /// the edge of the view).
    #[arg(long, default_value_t = SceneParams::default().margin_px)]
    margin_px: i32,
    /// Report folder.
    #[arg(long, default_value = "bench-report")]
    out: PathBuf,
}

/// Runs `folio bench segment`.
pub fn run(args: SegmentBenchArgs) -> anyhow::Result<ExitCode> {
    let methods = args
        .methods
        .iter()
        .map(|name| SegmentMethod::from_name(name))
        .collect::<Result<Vec<_>, _>>()?;
    let params = SceneParams {
        margin_px: args.margin_px.max(0),
        ..SceneParams::default()
    };
    let pages = ScenePages::from_references(&args.references, params.px_per_cm)?;
    let progress = ProgressBar::new(args.scenes);
    progress.set_style(
        ProgressStyle::with_template("{elapsed_precise} [{bar:40}] {pos}/{len} scenes, eta {eta}")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    let store = ModelStore::in_user_cache_dir();
    let config = SegmentationBenchConfig {
        methods,
        scenes: args.scenes,
        first_seed: args.seed,
        scene: params,
        threads: args.threads,
    };
    // The first scene and what each method found in it, for the pictures.
    let mut sample: Option<(Mat, Vec<MethodPrediction>)> = None;
    let results = run_segmentation_bench(&pages, &config, &store, |outcome| {
        progress.inc(1);
        if sample.is_none() {
            sample = Some((outcome.scene.image.try_clone()?, outcome.predictions.to_vec()));
        }
        Ok(())
    })?;
    progress.finish_and_clear();

    std::fs::create_dir_all(&args.out).with_context(|| format!("{}: cannot create the folder", args.out.display()))?;
    let json_path = args.out.join("segmentation.json");
    std::fs::write(&json_path, serde_json::to_string_pretty(&results)? + "\n")
        .with_context(|| format!("{}: cannot write", json_path.display()))?;
    let markdown_path = args.out.join("segmentation.md");
    std::fs::write(&markdown_path, markdown(&results, &args))
        .with_context(|| format!("{}: cannot write", markdown_path.display()))?;
    if let Some((image, predictions)) = &sample {
        let sample_path = args.out.join("segmentation-scene.png");
        anyhow::ensure!(
            imgcodecs::imwrite(&sample_path, image, &Vector::new())?,
            "{}: cannot write",
            sample_path.display()
        );
        for (method, fragments) in predictions {
            let overlay_path = args.out.join(format!("segmentation-{}.png", method.name()));
            write_overlay(image, fragments, &overlay_path)?;
        }
    }
    tracing::info!("segmentation report written to {}", args.out.display());
    let summary: Vec<serde_json::Value> = results.iter().map(summary_of).collect();
    println!("{}", serde_json::to_string(&summary)?);
    Ok(ExitCode::SUCCESS)
}

/// `image` with `fragments` outlined (holes too) and numbered, so that a person can see what a
/// method found.
fn write_overlay(image: &Mat, fragments: &[SegmentedFragment], path: &std::path::Path) -> anyhow::Result<()> {
    let mut overlay = image.try_clone()?;
    let colour = Scalar::new(60.0, 220.0, 60.0, 0.0);
    for fragment in fragments {
        let mut outlines = Vector::<Vector<Point>>::new();
        for contour in std::iter::once(&fragment.outer_contour).chain(&fragment.inner_contours) {
            outlines.push(contour.iter().map(|&[x, y]| Point::new(x, y)).collect());
        }
        imgproc::polylines(&mut overlay, &outlines, true, colour, 2, imgproc::LINE_AA, 0)?;
        let [cx, cy] = fragment.centroid;
        let at = Point::new(cx.round() as i32 - 10, cy.round() as i32 + 10);
        let label = fragment.index.to_string();
        imgproc::put_text(
            &mut overlay,
            &label,
            at,
            imgproc::FONT_HERSHEY_SIMPLEX,
            1.0,
            Scalar::new(0.0, 0.0, 255.0, 0.0),
            2,
            imgproc::LINE_AA,
            false,
        )?;
    }
    anyhow::ensure!(
        imgcodecs::imwrite(path, &overlay, &Vector::new())?,
        "{}: cannot write",
        path.display()
    );
    Ok(())
}

fn summary_of(result: &MethodResult) -> serde_json::Value {
    match &result.missing {
        Some(why) => serde_json::json!({"method": result.method, "missing": why}),
        None => {
            let (found, fragments) = result.found();
            serde_json::json!({
                "method": result.method,
                "mean_iou": result.mean_iou(),
                "found": found,
                "fragments": fragments,
                "extra": result.extra(),
                "perfect_scenes": result.perfect_scenes(),
                "median_ms": result.median_ms(),
            })
        }
    }
}

fn markdown(results: &[MethodResult], args: &SegmentBenchArgs) -> String {
    let mut text = format!(
        "# Segmentation on synthetic table scenes\n\n`folio bench segment --scenes {} --seed {} --margin-px {}`: {} scenes of 1920×1080 px, \
         5–20 fragments each.\n\n| method | mean IoU | found | extra | scenes with every fragment and nothing else | median ms per frame |\n|---|---|---|---|---|---|\n",
        args.scenes,
        args.seed,
        args.margin_px,
        args.scenes
    );
    for result in results {
        match &result.missing {
            Some(why) => {
                let _ = writeln!(text, "| {} | missing: {why} | | | | |", result.method);
            }
            None => {
                let (found, fragments) = result.found();
                let _ = writeln!(
                    text,
                    "| {} | {:.4} | {found}/{fragments} | {} | {}/{} | {:.0} |",
                    result.method,
                    result.mean_iou(),
                    result.extra(),
                    result.perfect_scenes(),
                    result.scenes.len(),
                    result.median_ms()
                );
            }
        }
    }
    text
}
