//! The end-to-end tests: one test binary (one link instead of one per file; see docs/testing.md).
//! Each module runs the built tools (`env!("CARGO_BIN_EXE_<tool>")`) on real inputs.

mod common;

mod bounds;
mod claims;
mod contract;
mod corpus;
mod docs;
mod erase;
mod extend_paths;
mod fly;
mod fly_sensors;
mod infill;
mod inspect;
mod intrinsics;
mod messages;
mod plan_spray;
mod preview;
mod proof;
mod schema;
mod score;
mod select;
mod sensors;
mod sim;
mod sort_paths;
mod split_corners;
mod svg2paths;
mod vision;
mod wall;
