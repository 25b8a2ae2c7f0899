fn main() -> anyhow::Result<()> {
    folio_core::logging::init_stderr("info");
    use folio_workcell::{layout::*, world::*};
    let page = opencv::imgcodecs::imread("data/references/handwritten/letter-1882.jpg", 1)?;
    let mut small = opencv::core::Mat::default();
    let f =
        1200.0 / (opencv::prelude::MatTraitConst::cols(&page).max(opencv::prelude::MatTraitConst::rows(&page))) as f64;
    opencv::imgproc::resize(
        &page,
        &mut small,
        opencv::core::Size::new(0, 0),
        f,
        f,
        opencv::imgproc::INTER_AREA,
    )?;
    let t = std::time::Instant::now();
    let world = World::start(
        CellLayout::standard()?,
        &WorldSettings {
            page: small,
            pieces: 10,
            seed: 4,
            damage: folio_eval::damage::DamageLevel::Medium,
            host: "127.0.0.1".parse()?,
            ports: [0, 0, 0],
            time_scale: 10.0,
            noise: Default::default(),
        },
    )?;
    let dir = tempfile::tempdir()?;
    let mut projector = folio_workcell::projector_link::HeadlessProjector::start(
        &folio_workcell::projector_link::projector_binary()?,
        dir.path(),
        [1920, 1080],
    )?;
    eprintln!("world+projector {:?}", t.elapsed());
    let (progress, rx) = folio_core::job::Progress::channel("calibrate");
    std::thread::spawn(move || {
        for e in rx {
            eprintln!("{} {}/{} {}", e.job, e.done, e.total, e.message);
        }
    });
    let run = folio_workcell::calibrate::calibrate_cell(
        &world,
        &mut projector,
        &progress,
        &folio_core::job::CancelToken::new(),
    )?;
    eprintln!("{:?} in {:?}", run.check, t.elapsed());
    world.lay_out();
    Ok(())
}
