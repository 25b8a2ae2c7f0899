//! The cell's true geometry: where the table mat, its areas, the camera, the projector and the
//! robot are. Calibration must find these; the tests and the demo measure against them.
//!
//! The table frame is the frame board's (DESIGN.md's `table`): origin at the mat's top-left
//! outer corner as the camera sees it, x along the mat's long side, y along its short side, z
//! into the table. The mat is a ChArUco board of which only the outer two rings of squares
//! show, the rest under a felt on which the fragments lie: the detection area on the left, the
//! reconstruction area on the right, the robot's base past the far edge between them.

use folio_calib::board::BoardSpec;
use folio_calib::homography::{direct_linear_transform, transfer};
use folio_calib::CalibError;
use folio_core::{CameraIntrinsics, Rigid3};
use nalgebra::{Matrix3, Point2, Rotation3, Vector3};
use serde::{Deserialize, Serialize};

/// An axis-aligned rectangle on the table, metres (table frame).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TableRect {
    /// Smallest x and y.
    pub min: [f64; 2],
    /// Largest x and y.
    pub max: [f64; 2],
}

impl TableRect {
    /// Width (x) and height (y), metres.
    pub fn size(&self) -> [f64; 2] {
        [self.max[0] - self.min[0], self.max[1] - self.min[1]]
    }

    /// The centre.
    pub fn centre(&self) -> [f64; 2] {
        [(self.min[0] + self.max[0]) / 2.0, (self.min[1] + self.max[1]) / 2.0]
    }

    /// Whether the point lies inside (edges included).
    pub fn contains(&self, p: Point2<f64>) -> bool {
        (self.min[0]..=self.max[0]).contains(&p.x) && (self.min[1]..=self.max[1]).contains(&p.y)
    }

    /// The corners, clockwise from the smallest x and y.
    pub fn corners(&self) -> [Point2<f64>; 4] {
        [
            Point2::new(self.min[0], self.min[1]),
            Point2::new(self.max[0], self.min[1]),
            Point2::new(self.max[0], self.max[1]),
            Point2::new(self.min[0], self.max[1]),
        ]
    }
}

/// Everything that is true of the cell.
#[derive(Debug, Clone, PartialEq)]
pub struct CellLayout {
    /// The camera's intrinsics, distortion included.
    pub camera: CameraIntrinsics,
    /// The table frame in the camera frame.
    pub cam_t_table: Rigid3,
    /// The table frame in the robot base frame.
    pub base_t_table: Rigid3,
    /// The mat's ChArUco board; its board frame is the table frame.
    pub frame_board: BoardSpec,
    /// The felt over the mat's inner squares.
    pub felt: TableRect,
    /// Where fragments are laid to be found.
    pub detection_area: TableRect,
    /// Where the page is put back together.
    pub reconstruction_area: TableRect,
    /// The projector's resolution, pixels.
    pub projector_size: [u32; 2],
    /// Projector pixels to table metres (the projector is a pinhole, the table a plane).
    pub table_h_projector: Matrix3<f64>,
    /// The calibration target the robot carries for intrinsics and hand-eye.
    pub target_board: BoardSpec,
    /// The target on the tool.
    pub tool_t_target: Rigid3,
    /// Paper thickness, metres.
    pub paper_thickness_m: f64,
    /// Length of the page's longer side, metres ([`CellLayout::with_page`] sets it).
    pub page_long_side_m: f64,
}

/// The page's area on the table, square metres: a third of the detection area, so that its
/// pieces can lie apart there.
pub const PAGE_AREA_M2: f64 = 0.02;

/// The page's longest side, metres, whatever its shape: it must fit the reconstruction area.
pub const MAX_PAGE_SIDE_M: f64 = 0.17;

/// Squares of the mat that show around the felt, on each side: corners between the outer two
/// rings have a marker on both sides, which ChArUco interpolation needs.
pub const VISIBLE_RINGS: u32 = 2;

impl CellLayout {
    /// The cell the demo and the tests use: a 26 × 16 mat of 25 mm squares, a camera 0.85 m
    /// above it, a projector covering the felt with some keystone, and the robot's base just
    /// past the mat's far edge, between the two areas' ends.
    pub fn standard() -> Result<Self, CalibError> {
        let frame_board = BoardSpec {
            squares_x: 26,
            squares_y: 16,
            square_length_m: 0.025,
            marker_length_m: 0.019,
            dictionary: "DICT_4X4_250".into(),
        };
        let ring = f64::from(VISIBLE_RINGS) * frame_board.square_length_m;
        let (mat_w, mat_h) = (
            f64::from(frame_board.squares_x) * frame_board.square_length_m,
            f64::from(frame_board.squares_y) * frame_board.square_length_m,
        );
        let felt = TableRect {
            min: [ring, ring],
            max: [mat_w - ring, mat_h - ring],
        };
        let camera = CameraIntrinsics {
            width: 1920,
            height: 1080,
            fx: 2000.0,
            fy: 2002.5,
            cx: 962.3,
            cy: 538.1,
            distortion: [-0.12, 0.09, 0.0006, -0.0004, 0.0],
        };
        // Above the mat's centre, 0.85 m up, looking down with a slight tilt.
        let table_t_cam = Rigid3::from_parts(
            Rotation3::from_euler_angles(0.008, -0.016, 0.012),
            Vector3::new(mat_w / 2.0 + 0.004, mat_h / 2.0 + 0.002, -0.85),
        );
        // The base stands past the mat's far edge, facing the areas; its z is up, the
        // table's down.
        let base_at = [mat_w / 2.0, mat_h + 0.05];
        let table_t_base = Rigid3::from_parts(
            Rotation3::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI),
            Vector3::new(base_at[0], base_at[1], 0.0),
        );
        let projector_size = [1920, 1080];
        let table_h_projector = quad_homography(
            [1919.0, 1079.0],
            [
                [felt.min[0] + 0.006, felt.min[1] + 0.004],
                [felt.max[0] - 0.002, felt.min[1] - 0.002],
                [felt.max[0] + 0.003, felt.max[1] + 0.001],
                [felt.min[0] + 0.002, felt.max[1] - 0.003],
            ],
        )?;
        Ok(Self {
            camera,
            cam_t_table: table_t_cam.inverse(),
            base_t_table: table_t_base.inverse(),
            frame_board,
            // The areas keep 0.15 m from the base's axis, where the arm cannot reach.
            detection_area: TableRect {
                min: [felt.min[0] + 0.01, felt.min[1] + 0.01],
                max: [base_at[0] + 0.005, base_at[1] - 0.15],
            },
            reconstruction_area: TableRect {
                min: [base_at[0] + 0.035, felt.min[1] + 0.01],
                max: [felt.max[0] - 0.01, base_at[1] - 0.15],
            },
            felt,
            projector_size,
            table_h_projector,
            // An A4 plate of 9 × 7 squares: the larger the target in the views, the better
            // the focal length, and the table's depth scales with its error.
            target_board: BoardSpec {
                squares_x: 9,
                squares_y: 7,
                ..BoardSpec::default()
            },
            // The plate's centre about 1 mm off the tool's axis, slightly turned.
            tool_t_target: Rigid3::from_rotation_vector(
                Vector3::new(0.004, -0.003, 0.012),
                Vector3::new(-0.1352, -0.1048, 0.0061),
            ),
            paper_thickness_m: 0.0002,
            page_long_side_m: MAX_PAGE_SIDE_M,
        })
    }

    /// This cell with a page of `width` × `height` pixels: [`PAGE_AREA_M2`] of paper, its
    /// longer side at most [`MAX_PAGE_SIDE_M`].
    pub fn with_page(mut self, width: i32, height: i32) -> Self {
        let (long, short) = (f64::from(width.max(height)), f64::from(width.min(height).max(1)));
        self.page_long_side_m = (PAGE_AREA_M2 * long / short).sqrt().min(MAX_PAGE_SIDE_M);
        self
    }

    /// Table metres to undistorted camera pixels: `K · [r1 r2 t]` of `cam_T_table`.
    pub fn ideal_h_table(&self) -> Matrix3<f64> {
        plane_homography(&self.camera, &self.cam_t_table)
    }

    /// Projector pixels to undistorted camera pixels.
    pub fn ideal_h_projector(&self) -> Matrix3<f64> {
        self.ideal_h_table() * self.table_h_projector
    }

    /// The camera pixel, lens distortion included, that sees table point `p`.
    pub fn true_pixel_of_table(&self, p: Point2<f64>) -> Option<Point2<f64>> {
        let camera = &self.camera;
        let ideal = transfer(&self.ideal_h_table(), &p);
        camera.project(&Vector3::new(
            (ideal.x - camera.cx) / camera.fx,
            (ideal.y - camera.cy) / camera.fy,
            1.0,
        ))
    }

    /// The base frame in the table frame.
    pub fn table_t_base(&self) -> Rigid3 {
        self.base_t_table.inverse()
    }
}

/// `K · [r1 r2 t]`: the plane z = 0 of the frame `cam_t_plane` to undistorted pixels.
pub fn plane_homography(camera: &CameraIntrinsics, cam_t_plane: &Rigid3) -> Matrix3<f64> {
    let k = Matrix3::new(camera.fx, 0.0, camera.cx, 0.0, camera.fy, camera.cy, 0.0, 0.0, 1.0);
    let r = cam_t_plane.rotation();
    let t = cam_t_plane.translation();
    k * Matrix3::from_columns(&[r.matrix().column(0).into(), r.matrix().column(1).into(), t])
}

/// The homography that takes the corners of a `[w, h]` pixel frame (clockwise from the
/// origin) to `quad`.
fn quad_homography(frame: [f64; 2], quad: [[f64; 2]; 4]) -> Result<Matrix3<f64>, CalibError> {
    let from = [[0.0, 0.0], [frame[0], 0.0], [frame[0], frame[1]], [0.0, frame[1]]];
    let points = |corners: [[f64; 2]; 4]| corners.map(|[x, y]| Point2::new(x, y));
    direct_linear_transform(&points(from), &points(quad))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_projector_covers_the_felt_and_the_camera_sees_the_whole_mat() {
        let layout = CellLayout::standard().unwrap();
        let corner = transfer(&layout.table_h_projector, &Point2::new(1919.0, 1079.0));
        assert!((corner.x - (layout.felt.max[0] + 0.003)).abs() < 1e-9, "{corner}");
        let mat = TableRect {
            min: [0.0, 0.0],
            max: [0.65, 0.40],
        };
        for p in mat.corners() {
            let seen = transfer(&layout.ideal_h_table(), &p);
            assert!(
                (20.0..1900.0).contains(&seen.x) && (20.0..1060.0).contains(&seen.y),
                "mat corner {p} at {seen}"
            );
        }
        assert!(layout.detection_area.max[0] < layout.reconstruction_area.min[0]);
    }
}
