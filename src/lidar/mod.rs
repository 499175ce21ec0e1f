//! The drone's YDLidar X4: protocol, serial driver, synthetic scans and the wall fit.
//!
//! - [`protocol`]: packets (checksum, angles, triangulation correction), a resynchronising
//!   streaming parser that counts bad packets, and revolutions.
//! - [`driver`]: the device over a serial port (`serialport`): start, stop, scans.
//! - [`fit`]: RANSAC + least-squares wall line: distance, yaw and residual.
//! - [`render`]: revolutions of a brick wall with joints, windows, a person and clutter, as
//!   samples or as the device's bytes, with the truth.

pub mod driver;
pub mod fit;
pub mod protocol;
pub mod render;
