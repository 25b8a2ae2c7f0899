//! `folio tear`: writes the test set of `folio_eval::test_set` (fragments torn from a page
//! digitally, as RGBA PNGs) with their ground truth, and the page itself resized as the
//! template: test data for `folio locate` and for the speed benchmark.

use anyhow::{bail, Context};
use clap::Args;
use folio_eval::damage::{DamageFamily, DamageLevel};
use folio_eval::documents::{load_page, Document};
use folio_eval::tear::TearParams;
use folio_eval::test_set::{torn_test_set, TestSetSettings};
use opencv::imgcodecs;
use serde_json::json;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// Arguments of `folio tear`.
#[derive(Args)]
pub struct TearArgs {
    /// The page to tear.
    #[arg(long)]
    page: PathBuf,
    /// Longer side of the written template in pixels.
    #[arg(long, default_value_t = 1600)]
    template_px: i32,
    /// Number of fragments.
    #[arg(long, default_value_t = 10)]
    count: usize,
    /// Damage level: none, medium, strong, very-strong.
    #[arg(long, default_value = "none")]
    level: DamageLevel,
    /// Damage family: classic (burn, stain, crumple) or archival (water, ageing, fading,
    /// loss, tape, camera).
    #[arg(long, default_value = "classic")]
    family: DamageFamily,
    /// Turn fragment k by the k-th angle of the rotation experiment (0°, 36°, ...).
    #[arg(long)]
    rotate: bool,
    /// Seed of the generator and the damage.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Output folder: template.png, fragment-NNN.png, truth.json.
    #[arg(long)]
    out: PathBuf,
}

/// Runs `folio tear`.
pub fn run(args: TearArgs) -> anyhow::Result<ExitCode> {
    let document = Document {
        name: String::new(),
        document_type: String::new(),
        path: args.page.clone(),
    };
    let page = load_page(&document, args.template_px)?;
    std::fs::create_dir_all(&args.out).with_context(|| format!("{}: cannot create the folder", args.out.display()))?;
    write_png(&args.out.join("template.png"), &page)?;
    let settings = TestSetSettings {
        count: args.count,
        family: args.family,
        level: args.level,
        rotate: args.rotate,
        seed: args.seed,
        tear: TearParams::default(),
    };
    let fragments = torn_test_set(&page, &settings)?;
    let mut truth = Vec::new();
    for (index, fragment) in fragments.iter().enumerate() {
        let file = format!("fragment-{:03}.png", index + 1);
        write_png(&args.out.join(&file), &fragment.image)?;
        truth.push(json!({
            "file": file,
            "matrix": fragment.template_t_fragment.to_rows(),
            "area_cm2": fragment.area_cm2,
        }));
    }
    let truth_path = args.out.join("truth.json");
    std::fs::write(&truth_path, serde_json::to_string_pretty(&truth)?)
        .with_context(|| format!("{}: cannot write", truth_path.display()))?;
    tracing::info!("{} fragments written to {}", fragments.len(), args.out.display());
    Ok(ExitCode::SUCCESS)
}

fn write_png(path: &Path, image: &opencv::core::Mat) -> anyhow::Result<()> {
    if !imgcodecs::imwrite_def(path, image)? {
        bail!("{}: cannot write the image", path.display());
    }
    Ok(())
}
