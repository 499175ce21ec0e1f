//! The ground camera: calibration from ArUco markers, the IR-LED tracker, and the overlay.
//!
//! - [`gray`]: 8-bit frames and photos (PGM with a capture time, PNG, JPEG).
//! - [`camera`]: OpenCV's camera model (pinhole + `k1 k2 p1 p2 k3`) and the pose in the wall
//!   frame; a pixel's ray meets the plane at the drone's standoff ([`camera::Camera::pixel_to_plane`]).
//! - [`aruco`]: DICT_4X4_50 detection with subpixel corners; [`pnp`]: planar pose.
//! - [`capture`]: `track`'s frames, from a folder or a V4L2 camera.
//! - [`render`]: synthetic photos and IR frames with known truth, for tests, benchmarks and `sim`.

pub mod aruco;
pub mod calibrate;
pub mod camera;
pub mod capture;
pub mod chessboard;
pub mod gray;
pub mod leds;
pub mod overlay;
pub mod pnp;
pub mod render;
pub mod track;
