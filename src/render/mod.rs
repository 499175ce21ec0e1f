//! Rendering path documents: the operator's preview and a rasteriser for measurements.

pub mod preview;
pub mod proof;
pub mod raster;
pub mod wall;

use crate::error::{Error, Result};

/// Draws `svg` with resvg over `pixmap` (a blank canvas or a photo), its text set in `fonts`,
/// and encodes the result as PNG: the one render of `preview --png` and `overlay`. `what` names
/// the image in errors (`preview`, `overlay`).
pub fn svg_onto_png(
    svg: &str,
    fonts: usvg::fontdb::Database,
    mut pixmap: resvg::tiny_skia::Pixmap,
    what: &str,
) -> Result<Vec<u8>> {
    let mut opt = usvg::Options {
        font_family: "sans-serif".to_string(),
        ..usvg::Options::default()
    };
    *opt.fontdb_mut() = fonts;
    let tree = usvg::Tree::from_str(svg, &opt)
        .map_err(|e| Error::Runtime(format!("cannot read the {what} SVG: {e}")))?;
    resvg::render(
        &tree,
        resvg::tiny_skia::Transform::default(),
        &mut pixmap.as_mut(),
    );
    pixmap
        .encode_png()
        .map_err(|e| Error::Runtime(format!("cannot encode the {what} PNG: {e}")))
}
