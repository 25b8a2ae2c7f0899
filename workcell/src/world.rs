//! The world: the cell's layout, the torn page's pieces, and the simulated UR3 whose gripper
//! holds where each piece lies. A piece moves only while the gripper holds it (the
//! simulator's rule: air on before contact) and lands where it is released; the world reads
//! every pose from the simulator, so its truth is always the robot's.
//!
//! A piece's pose is that of its centroid: the simulator's fragment centre (base frame) and
//! yaw; [`World::table_h_piece`] turns it into the map from the piece's picture to table
//! metres.

use crate::camera::{on_table, Layer, Lighting, SimCamera};
use crate::cell_protocol::{CellTruth, PieceTruth};
use crate::layout::CellLayout;
use crate::page::{tear_page, PagePiece};
use crate::pipeline::HandMove;
use crate::scatter::scatter;
use crate::table_mat::draw_target;
use crate::WorkcellError;
use folio_core::{Rigid3, Similarity2};
use folio_eval::damage::{apply_damage, Damage, DamageFamily, DamageLevel};
use folio_robot::dashboard::DashboardClient;
use folio_robot::sim::gripper::TableFragment;
use folio_robot::sim::{Noise, SimConfig, Ursim};
use nalgebra::{Matrix3, Point2, Point3, Vector3};
use opencv::core::{Mat, Scalar, CV_8UC3};
use opencv::prelude::*;
use std::net::{IpAddr, Ipv4Addr};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::Duration;

/// How long connecting to the simulator's dashboard may take.
const CONNECT_TIMEOUT: Duration = Duration::from_secs(5);

/// What the world is made of.
#[derive(Debug, Clone)]
pub struct WorldSettings {
    /// The page (BGR) the pieces are torn from, at the world's resolution.
    pub page: Mat,
    /// How many pieces.
    pub pieces: usize,
    /// Seed of the tear, the damage, the scatter and the textures.
    pub seed: u64,
    /// Damage applied to the pieces (the medium level cycles through burn, stain, crumple).
    pub damage: DamageLevel,
    /// The simulator's address and ports (0: any free one).
    pub host: IpAddr,
    /// Dashboard, secondary and RTDE ports.
    pub ports: [u16; 3],
    /// Simulated seconds per wall-clock second.
    pub time_scale: f64,
    /// The arm's and the gripper's imperfection.
    pub noise: Noise,
}

impl WorldSettings {
    /// A plain page of `pieces` undamaged pieces on free loopback ports, the robot at
    /// `time_scale`: a cell for calibration runs and tests, where the page does not matter.
    pub fn blank_page(pieces: usize, seed: u64, time_scale: f64) -> Result<Self, WorkcellError> {
        Ok(Self {
            page: Mat::new_rows_cols_with_default(800, 600, CV_8UC3, Scalar::new(225.0, 230.0, 235.0, 0.0))?,
            pieces,
            seed,
            damage: DamageLevel::None,
            host: IpAddr::V4(Ipv4Addr::LOCALHOST),
            ports: [0, 0, 0],
            time_scale,
            noise: Noise::default(),
        })
    }
}

/// One piece of the page in the world.
pub struct WorldPiece {
    /// Its picture, BGRA, damaged as the world was asked.
    pub bgra: Mat,
    /// Picture pixels to page pixels.
    pub page_t_piece: Similarity2,
    /// Its centroid in its picture, pixels.
    pub centroid_px: Point2<f64>,
}

/// The running world.
pub struct World {
    /// The truth.
    pub layout: CellLayout,
    /// The page the pieces were torn from.
    pub page: Mat,
    /// Page pixels to metres on paper.
    pub metres_per_page_px: f64,
    /// The pieces, in tear order.
    pub pieces: Vec<WorldPiece>,
    /// The simulated arm.
    pub sim: Ursim,
    camera: SimCamera,
    /// Where each piece lies once laid out: centroid x, y and yaw, table frame.
    scattered: Vec<[f64; 3]>,
    target: (Mat, Matrix3<f64>),
    target_mounted: AtomicBool,
    /// The room's lamps as a share of the working light (`f64` bits).
    room_light: AtomicU64,
}

impl World {
    /// Tears the page, damages the pieces, chooses where they will lie apart in the detection
    /// area, and starts the simulated UR3 (powered on, brakes released) over an empty table:
    /// the cell is calibrated before the pieces are laid out ([`World::lay_out`]).
    pub fn start(layout: CellLayout, settings: &WorldSettings) -> Result<Self, WorkcellError> {
        let page = &settings.page;
        let longest = page.cols().max(page.rows());
        if longest <= 0 {
            return Err(WorkcellError::Invalid("the page image is empty".into()));
        }
        let metres_per_page_px = layout.page_long_side_m / f64::from(longest);
        let torn = tear_page(page, settings.pieces, settings.seed)?;
        let pieces = torn
            .into_iter()
            .enumerate()
            .map(|(k, piece)| damaged(piece, settings.damage, settings.seed.wrapping_add(k as u64), k))
            .collect::<Result<Vec<_>, _>>()?;
        let poses = scatter(&layout.detection_area, &pieces, metres_per_page_px, settings.seed)?;
        let sim = start_sim(&layout, settings)?;
        Ok(Self {
            scattered: poses,
            camera: SimCamera::new(&layout, settings.seed)?,
            target: draw_target(&layout.target_board)?,
            target_mounted: AtomicBool::new(false),
            room_light: AtomicU64::new(1f64.to_bits()),
            layout,
            page: page.try_clone()?,
            metres_per_page_px,
            pieces,
            sim,
        })
    }

    /// Empties the envelope: the pieces lie where the scatter put them (nothing happens once
    /// they are on the table).
    pub fn lay_out(&self) {
        let shared = self.sim.runner.shared();
        let mut state = shared.lock();
        if !state.gripper.fragments.is_empty() {
            return;
        }
        for (piece, pose) in self.pieces.iter().zip(&self.scattered) {
            let fragment = table_fragment(&self.layout, piece, pose, self.metres_per_page_px);
            state.gripper.fragments.push(fragment);
        }
        shared.sync_gripper(&mut state);
    }

    /// Mounts (true) or takes off (false) the calibration target on the tool.
    pub fn mount_target(&self, mounted: bool) {
        self.target_mounted.store(mounted, Ordering::SeqCst);
    }

    /// Dims (below 1) or restores (1) the room's lamps.
    pub fn set_room_light(&self, share: f64) {
        self.room_light.store(share.clamp(0.0, 1.0).to_bits(), Ordering::SeqCst);
    }

    /// The room's lamps as a share of the working light.
    pub fn room_light(&self) -> f64 {
        f64::from_bits(self.room_light.load(Ordering::SeqCst))
    }

    /// The TCP in the base frame, as the simulator has it now.
    pub fn base_t_tcp(&self) -> Rigid3 {
        let shared = self.sim.runner.shared();
        let q = shared.lock().q;
        shared.tcp(&q)
    }

    /// Where piece `k` lies now: its picture's pixels to table metres, and its height above
    /// the table (0 unless the gripper holds it).
    pub fn table_h_piece(&self, k: usize) -> Option<(Similarity2, f64)> {
        let shared = self.sim.runner.shared();
        let state = shared.lock();
        let fragment = *state.gripper.fragments.get(k)?;
        let height = if state.gripper.held() == Some(k) {
            let tcp = shared.tcp(&state.q).translation();
            (tcp.z - state.gripper.table_z - fragment.thickness).max(0.0)
        } else {
            0.0
        };
        drop(state);
        let piece = self.pieces.get(k)?;
        Some((self.piece_in_table(&fragment, piece), height))
    }

    /// The map from `piece`'s picture to table metres when the simulator's `fragment` lies
    /// where it lies.
    fn piece_in_table(&self, fragment: &TableFragment, piece: &WorldPiece) -> Similarity2 {
        let table_t_base = self.layout.table_t_base();
        let centre = table_t_base.apply(&Point3::new(fragment.centre[0], fragment.centre[1], 0.0));
        let (s, c) = fragment.yaw_rad.sin_cos();
        let along = table_t_base.rotation() * Vector3::new(c, s, 0.0);
        let yaw = along.y.atan2(along.x);
        let turned = Similarity2::new(self.metres_per_page_px, yaw, 0.0, 0.0);
        let offset = turned.apply(piece.centroid_px);
        Similarity2::new(self.metres_per_page_px, yaw, centre.x - offset.x, centre.y - offset.y)
    }

    /// The piece lying under camera pixel `pixel`, by the truth: the one whose centroid is
    /// nearest the table point the pixel sees, within 4 cm.
    pub fn piece_under_pixel(&self, pixel: Point2<f64>) -> Option<usize> {
        let ideal = self.layout.camera.pinhole_pixel(pixel).ok()?;
        let table_h_ideal = self.layout.ideal_h_table().try_inverse()?;
        self.piece_at_table(folio_calib::homography::transfer(&table_h_ideal, &ideal))
    }

    /// The piece lying on the table with its centroid nearest table point `p`, within 4 cm.
    pub fn piece_at_table(&self, p: Point2<f64>) -> Option<usize> {
        (0..self.pieces.len())
            .filter_map(|k| {
                let (pose, height) = self.table_h_piece(k)?;
                let centre = pose.apply(self.pieces[k].centroid_px);
                (height == 0.0).then_some((k, (centre - p).norm()))
            })
            .filter(|&(_, distance)| distance < 0.04)
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .map(|(k, _)| k)
    }

    /// A person's move of piece `k`: its centroid set down at `shown.to_m`, turned by
    /// `shown.turn_rad` from how it lies.
    pub fn move_piece(&self, k: usize, shown: &HandMove) -> Result<(), WorkcellError> {
        let (pose, _) = self
            .table_h_piece(k)
            .ok_or_else(|| WorkcellError::Invalid(format!("piece {k} is not on the table")))?;
        let yaw = pose.angle_rad() + shown.turn_rad;
        self.put_piece(k, Point2::new(shown.to_m[0], shown.to_m[1]), yaw);
        Ok(())
    }

    /// The piece the gripper holds, if any.
    pub fn held_piece(&self) -> Option<usize> {
        self.sim.runner.shared().lock().gripper.held()
    }

    /// Where every piece lies and belongs, by the truth (for scoring).
    pub fn truth(&self) -> CellTruth {
        let pieces = self
            .pieces
            .iter()
            .enumerate()
            .filter_map(|(k, piece)| {
                let (table_t_piece, height_m) = self.table_h_piece(k)?;
                Some(PieceTruth {
                    page_t_piece: piece.page_t_piece,
                    table_t_piece,
                    centroid_px: [piece.centroid_px.x, piece.centroid_px.y],
                    height_m,
                })
            })
            .collect();
        CellTruth {
            page_px: [self.page.cols(), self.page.rows()].map(|n| u32::try_from(n).unwrap_or(0)),
            metres_per_page_px: self.metres_per_page_px,
            pieces,
        }
    }

    /// Puts piece `k` down by hand with its centroid at `centre` (table metres), its picture's
    /// x axis turned `yaw` from the table's.
    pub fn put_piece(&self, k: usize, centre: Point2<f64>, yaw: f64) {
        let (at, base_yaw) = in_base(&self.layout, centre, yaw);
        let shared = self.sim.runner.shared();
        let mut state = shared.lock();
        if let Some(fragment) = state.gripper.fragments.get_mut(k) {
            fragment.centre = at;
            fragment.yaw_rad = base_yaw;
        }
        shared.sync_gripper(&mut state);
    }

    /// How far piece `k` lies from where `table_t_template` (the page's template, of
    /// `template_size` pixels, on the table) puts it, by the truth.
    pub fn true_error(
        &self,
        k: usize,
        table_t_template: &Similarity2,
        template_size: [u32; 2],
    ) -> Option<folio_core::placement::PlacementError> {
        let piece = self.pieces.get(k)?;
        let (lies, height) = self.table_h_piece(k)?;
        let page_size = (self.page.cols(), self.page.rows());
        let template_t_page = Similarity2::resize_map(page_size, (template_size[0] as i32, template_size[1] as i32));
        let belongs = table_t_template
            .then_after(&template_t_page)
            .then_after(&piece.page_t_piece);
        let turn = lies.angle_rad() - belongs.angle_rad();
        let c = piece.centroid_px;
        Some(folio_core::placement::PlacementError {
            distance_mm: ((lies.apply(c) - belongs.apply(c)).norm().hypot(height)) * 1e3,
            angle_deg: turn.sin().atan2(turn.cos()).to_degrees(),
        })
    }

    /// A camera frame of the world as it is now, lit by `lighting`; `seed` drives the noise.
    pub fn capture(&self, lighting: &Lighting, seed: u64) -> Result<Mat, WorkcellError> {
        let mut lying = Vec::new();
        let mut lifted = Vec::new();
        for k in 0..self.pieces.len() {
            let Some((table_h_piece, height)) = self.table_h_piece(k) else {
                continue;
            };
            let layer = Layer {
                bgra: &self.pieces[k].bgra,
                ideal_h_layer: on_table(&self.layout, table_h_piece.matrix(), height),
                casts_shadow: height == 0.0,
            };
            if height == 0.0 {
                lying.push(layer);
            } else {
                lifted.push(layer);
            }
        }
        let mut layers = lying;
        layers.append(&mut lifted);
        if self.target_mounted.load(Ordering::SeqCst) {
            let cam_t_target = self
                .layout
                .cam_t_table
                .then_after(&self.layout.table_t_base())
                .then_after(&self.base_t_tcp())
                .then_after(&self.layout.tool_t_target);
            let board_from_render = self
                .target
                .1
                .try_inverse()
                .ok_or_else(|| WorkcellError::Invalid("the target's picture has no scale".into()))?;
            layers.push(Layer {
                bgra: &self.target.0,
                ideal_h_layer: crate::layout::plane_homography(&self.layout.camera, &cam_t_target) * board_from_render,
                casts_shadow: false,
            });
        }
        Ok(self.camera.capture(&layers, lighting, seed)?)
    }
}

/// Damage for piece `k`: the medium level takes burn, stain and crumple in turn.
fn damaged(piece: PagePiece, level: DamageLevel, seed: u64, k: usize) -> Result<WorldPiece, WorkcellError> {
    let kinds = DamageFamily::Classic.kinds();
    let damage = Damage::for_level(DamageFamily::Classic, level, kinds[k % kinds.len()]);
    let bgra = if damage.is_none() {
        piece.bgra
    } else {
        apply_damage(&piece.bgra, &damage, seed)?
    };
    let centroid_px = alpha_centroid(&bgra)?;
    Ok(WorldPiece {
        bgra,
        page_t_piece: piece.page_t_piece,
        centroid_px,
    })
}

/// The alpha-weighted centroid of a BGRA picture.
fn alpha_centroid(bgra: &Mat) -> Result<Point2<f64>, WorkcellError> {
    let (mut sum, mut sx, mut sy) = (0.0, 0.0, 0.0);
    let cols = bgra.cols() as usize;
    for (i, pixel) in bgra.data_bytes()?.chunks_exact(4).enumerate() {
        let a = f64::from(pixel[3]);
        sum += a;
        sx += a * (i % cols) as f64;
        sy += a * (i / cols) as f64;
    }
    if sum <= 0.0 {
        return Err(WorkcellError::Invalid("a piece has no paper left".into()));
    }
    Ok(Point2::new(sx / sum, sy / sum))
}

/// The simulator's fragment for `piece` with its centroid at `pose` (table x, y, yaw).
/// A pose on the table (centre in table metres, yaw from the table's x axis) as the
/// simulator's gripper keeps it: the centre's x and y in the base frame, the yaw about its z.
fn in_base(layout: &CellLayout, centre: Point2<f64>, yaw: f64) -> ([f64; 2], f64) {
    let base_t_table = layout.base_t_table;
    let at = base_t_table.apply(&Point3::new(centre.x, centre.y, 0.0));
    let along = base_t_table.rotation() * Vector3::new(yaw.cos(), yaw.sin(), 0.0);
    ([at.x, at.y], along.y.atan2(along.x))
}

fn table_fragment(layout: &CellLayout, piece: &WorldPiece, pose: &[f64; 3], metres_per_px: f64) -> TableFragment {
    let (centre, yaw_rad) = in_base(layout, Point2::new(pose[0], pose[1]), pose[2]);
    // The gripper's rectangle covers the piece around its centroid.
    let (w, h) = (f64::from(piece.bgra.cols()), f64::from(piece.bgra.rows()));
    let reach_x = piece.centroid_px.x.max(w - piece.centroid_px.x);
    let reach_y = piece.centroid_px.y.max(h - piece.centroid_px.y);
    TableFragment {
        centre,
        yaw_rad,
        size: [2.0 * reach_x * metres_per_px, 2.0 * reach_y * metres_per_px],
        thickness: layout.paper_thickness_m,
    }
}

/// The simulated UR3 of `settings`, its table at the layout's height, powered on with the
/// brakes released.
fn start_sim(layout: &CellLayout, settings: &WorldSettings) -> Result<Ursim, WorkcellError> {
    let table_z = layout.base_t_table.translation().z;
    let config = SimConfig {
        host: settings.host,
        dashboard_port: settings.ports[0],
        secondary_port: settings.ports[1],
        rtde_port: settings.ports[2],
        time_scale: settings.time_scale,
        noise: settings.noise,
        table_z,
        ..SimConfig::default()
    };
    let sim =
        Ursim::start(&config).map_err(|e| WorkcellError::Robot(format!("cannot start the simulated UR3: {e}")))?;
    let robot = |e: folio_robot::client_error::ClientError| WorkcellError::Robot(e.to_string());
    let mut dashboard = DashboardClient::connect(sim.dashboard, CONNECT_TIMEOUT).map_err(robot)?;
    dashboard.power_on().map_err(robot)?;
    dashboard.brake_release().map_err(robot)?;
    Ok(sim)
}
