//! `fly`: the mission executive that paints a plan with the drone (docs/tools/fly.md).
//!
//! The parts, each in its own module with its tests:
//! - [`select`]: which paths of the plan a run paints (`--paths A..B`, `--flight N`, `--ids`), and
//!   whether the plan can be flown at all.
//! - [`line`]: a path's flown line (lead-in, points, lead-out) by arc length, projection of the
//!   spray point, and the painted-interval bookkeeping.
//! - [`state`]: the state file, written atomically after every valve event, for `--resume`.
//! - [`telemetry`]: what the vehicle said, and the vehicle clock that paces everything.
//! - [`source`]: the position and wall-distance sources ([`source::PoseSource`], the seam for
//!   camera + LiDAR localisation) and where the spray lands; [`fused`]: the camera + LiDAR one.
//! - [`control`]: the control law while painting and the waypoint-chasing baseline.
//! - [`safety`]: battery and paint projected forward, early warnings; [`timing`]: how long
//!   fly takes over a pass and between paths (plan-spray's budget uses it too).
//! - [`mission`]: the executive, a state machine from the first heartbeat to the last disarm,
//!   with no I/O: it turns messages and vehicle time into [`mission::Effect`]s.
//! - [`run`]: the loop over a MAVLink link, and a lock-step driver against the simulator library.
//! - [`log`]: the MCAP flight log; [`operator`]: keys in the terminal and the voice.

pub mod control;
pub mod disturbance;
pub mod fused;
pub mod line;
pub mod log;
pub mod mission;
pub mod operator;
pub mod run;
pub mod safety;
pub mod select;
pub mod source;
pub mod state;
pub mod telemetry;
pub mod timing;

pub use mission::{Controller, Effect, Executive, Level, Options, Outcome};
