//! A pick and place stopped half-way on the virtual workcell: the piece stays on the cup,
//! moves with the arm and nothing else moves; resumed, the placement finishes where it was
//! sent.

mod common;

use folio_core::job::{CancelToken, Progress};
use folio_robot::motion::{MotionError, StopReason};
use folio_robot::pick_place::executor::{Cell, ExecError, Stage};
use folio_robot::pick_place::{plan, PickPlaceConfig, TablePose};
use folio_workcell::camera::Lighting;
use folio_workcell::layout::CellLayout;
use folio_workcell::world::World;
use nalgebra::Point3;
use std::time::{Duration, Instant};

fn world() -> World {
    let world = World::start(CellLayout::standard().unwrap(), &common::blank_page_world(3, 9, 2.0)).unwrap();
    world.lay_out();
    world
}

/// Where piece `k`'s centroid lies, base frame.
fn centroid_in_base(world: &World, k: usize) -> Point3<f64> {
    let (pose, _) = world.table_h_piece(k).unwrap();
    let c = pose.apply(world.pieces[k].centroid_px);
    world.layout.base_t_table.apply(&Point3::new(c.x, c.y, 0.0))
}

#[test]
fn a_stopped_placement_keeps_the_piece_on_the_cup_and_the_world_consistent() {
    let world = world();
    let lighting = Lighting {
        ambient: 1.0,
        projector_bgra: None,
        projector_gain: 0.0,
    };
    let thickness = world.layout.paper_thickness_m;
    let from = centroid_in_base(&world, 0);
    let target = world.layout.reconstruction_area.centre();
    let to = world.layout.base_t_table.apply(&Point3::new(target[0], target[1], 0.0));
    let job = plan(
        &TablePose {
            position: [from.x, from.y, thickness],
            yaw_rad: 0.0,
        },
        &TablePose {
            position: [to.x, to.y, thickness],
            yaw_rad: 0.5,
        },
        &PickPlaceConfig::default(),
    )
    .unwrap();
    let others_before: Vec<_> = (1..3).map(|k| world.table_h_piece(k).unwrap()).collect();
    let mut cell = Cell::connect(world.sim.addresses(), Duration::from_secs(5)).unwrap();
    let cancel = CancelToken::new();
    let worker = {
        let (cancel, job) = (cancel.clone(), job.clone());
        std::thread::spawn(move || {
            let result = cell.resume_job(&job, Stage::Idle, &Progress::silent(), &cancel);
            (cell, result)
        })
    };
    let deadline = Instant::now() + Duration::from_secs(60);
    while world.table_h_piece(0).unwrap().1 < 0.02 {
        assert!(Instant::now() < deadline, "the piece was never lifted");
        std::thread::sleep(Duration::from_millis(5));
    }
    cancel.cancel();
    let (mut cell, result) = worker.join().unwrap();
    let error = result.unwrap_err();
    assert!(
        matches!(
            error,
            ExecError::Motion(MotionError::Stopped {
                reason: StopReason::Operator,
                ..
            })
        ),
        "{error}"
    );
    // Held where the arm stopped: above the table, under the cup, and the others as they were.
    let (held, height) = world.table_h_piece(0).unwrap();
    let tcp = world.base_t_tcp().translation();
    let under_cup = world.layout.base_t_table.apply(&{
        let c = held.apply(world.pieces[0].centroid_px);
        Point3::new(c.x, c.y, 0.0)
    });
    assert!(height > 0.01, "lifted {height} m");
    assert!(
        (under_cup.x - tcp.x).hypot(under_cup.y - tcp.y) < 1e-6,
        "the piece is under the cup"
    );
    let others_after: Vec<_> = (1..3).map(|k| world.table_h_piece(k).unwrap()).collect();
    assert_eq!(others_before, others_after);
    let frame = world.capture(&lighting, 1).unwrap();
    assert_eq!(opencv::prelude::MatTraitConst::cols(&frame), 1920);
    // Resumed from where it stopped, the piece lands on its target.
    let air_on_at_m = 0.01;
    cell.resume(&job, Stage::Holding { air_on_at_m }).unwrap();
    let landed = centroid_in_base(&world, 0);
    assert!(
        (landed.x - to.x).hypot(landed.y - to.y) < 1e-4,
        "landed at {landed}, sent to {to}"
    );
    assert_eq!(world.table_h_piece(0).unwrap().1, 0.0);
}
