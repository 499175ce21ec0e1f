//! muralist: turn an artist's SVG into flight paths for a spray-painting mural drone.
//!
//! The tools form a pipeline over one JSON document, the *path document* ([`doc`]):
//!
//! ```text
//! svg2paths art.svg | split-corners | infill | sort-paths | extend-paths | plan-spray > plan.json
//! ```
//!
//! - [`doc`]: the document types, reading with validation, writing.
//! - [`plan`]: one algorithm per module: [`plan::svg`] (svg2paths), [`plan::corners`]
//!   (split-corners), and the later planning steps.
//! - [`render`]: the operator's preview and the rasteriser that tests measure coverage with.
//! - [`vision`], [`lidar`], [`fixlink`], [`fusion`]: localization (ground camera, LiDAR wall fit,
//!   signed fixes, their fusion into the pose `fly` flies on).
//! - [`cli`]: the only code that talks to the terminal; [`error`]: the error type and exit codes.

pub mod args;
pub mod atomic;
pub mod cli;
pub mod doc;
pub mod error;
pub mod fixlink;
pub mod fly;
pub mod footprint;
pub mod fusion;
pub mod geom;
pub mod inspect;
pub mod lidar;
pub mod mav;
pub mod plan;
pub mod render;
pub mod report;
pub mod rig;
pub mod score;
pub mod show;
pub mod sim;
pub mod vision;

pub use error::{Error, Result, Warning};
