//! Rendering path documents: the operator's preview and a rasteriser for measurements.

pub mod preview;
pub mod proof;
pub mod raster;
pub mod wall;
