//! 8-bit grayscale images: the frames `track` reads and the photos `calibrate` reads.
//!
//! Pixel `(x, y)` is column `x`, row `y`, row-major; pixel centres are at integer coordinates,
//! as in OpenCV, so a centroid or corner at `(10.0, 20.0)` is the centre of pixel (10, 20).
//! PGM (P5, 8-bit) is read and written here directly, keeping a `# t=SECONDS` header comment (the
//! frame's capture time); PNG and JPEG go through the `image` crate.

use crate::error::{Error, Result};
use std::path::Path;

/// A grayscale image.
#[derive(Debug, Clone, PartialEq)]
pub struct Gray {
    /// Width, pixels.
    pub width: usize,
    /// Height, pixels.
    pub height: usize,
    /// Row-major pixels, `width * height` of them.
    pub data: Vec<u8>,
}

/// The largest side accepted from a file, pixels: a photo bigger than this is refused rather
/// than allowed to exhaust memory.
pub const MAX_SIDE: usize = 16_384;

impl Gray {
    /// A black image.
    pub fn new(width: usize, height: usize) -> Gray {
        Gray {
            width,
            height,
            data: vec![0; width * height],
        }
    }

    /// The pixel at `(x, y)`.
    #[inline]
    pub fn at(&self, x: usize, y: usize) -> u8 {
        self.data[y * self.width + x]
    }

    /// One row.
    #[inline]
    pub fn row(&self, y: usize) -> &[u8] {
        &self.data[y * self.width..(y + 1) * self.width]
    }

    /// Bilinear sample at a subpixel position (pixel centres at integers); edges are clamped.
    pub fn sample(&self, x: f64, y: f64) -> f64 {
        bilinear(&self.data, self.width, self.height, x, y)
    }

    /// Decodes PGM (P5), PNG or JPEG bytes; colour images are converted to luma. `name` is the
    /// file's name for messages.
    pub fn decode(bytes: &[u8], name: &str) -> Result<(Gray, Option<f64>)> {
        if bytes.starts_with(b"P5") {
            return read_pgm(bytes).map_err(|e| Error::invalid("", e).in_file(name));
        }
        let reader = image::ImageReader::new(std::io::Cursor::new(bytes))
            .with_guessed_format()
            .map_err(|e| Error::invalid("", e).in_file(name))?;
        if reader.format().is_none() {
            return Err(Error::invalid("", "not a PNG, JPEG or PGM image").in_file(name));
        }
        let (w, h) = reader
            .into_dimensions()
            .map_err(|e| Error::invalid("", format!("cannot read the image: {e}")).in_file(name))?;
        if w as usize > MAX_SIDE || h as usize > MAX_SIDE || w == 0 || h == 0 {
            return Err(
                Error::invalid("", format!("image is {w}x{h} pixels (at most {MAX_SIDE} a side)"))
                    .in_file(name),
            );
        }
        let img = image::load_from_memory(bytes)
            .map_err(|e| Error::invalid("", format!("cannot decode the image: {e}")).in_file(name))?;
        let l = img.into_luma8();
        let (w, h) = l.dimensions();
        Ok((
            Gray {
                width: w as usize,
                height: h as usize,
                data: l.into_raw(),
            },
            None,
        ))
    }

    /// Reads an image file: the image and the capture time from a PGM `# t=` comment.
    pub fn read(path: &Path) -> Result<(Gray, Option<f64>)> {
        let bytes = std::fs::read(path).map_err(|e| Error::read(path, e))?;
        Gray::decode(&bytes, &path.display().to_string())
    }

    /// Encodes as binary PGM, with a `# t=` comment when a time is given.
    pub fn to_pgm(&self, t: Option<f64>) -> Vec<u8> {
        let mut out = Vec::with_capacity(self.data.len() + 64);
        out.extend_from_slice(b"P5\n");
        if let Some(t) = t {
            out.extend_from_slice(format!("# t={t:.6}\n").as_bytes());
        }
        out.extend_from_slice(format!("{} {}\n255\n", self.width, self.height).as_bytes());
        out.extend_from_slice(&self.data);
        out
    }

    /// Encodes as an 8-bit grayscale PNG.
    pub fn to_png(&self) -> Result<Vec<u8>> {
        let mut out = Vec::new();
        let img = image::GrayImage::from_raw(self.width as u32, self.height as u32, self.data.clone())
            .ok_or_else(|| Error::Runtime("image buffer has the wrong size".into()))?;
        img.write_to(&mut std::io::Cursor::new(&mut out), image::ImageFormat::Png)
            .map_err(|e| Error::Runtime(format!("cannot encode PNG: {e}")))?;
        Ok(out)
    }
}

/// A binary PGM's header: the raster's size, the `# t=` capture time, where the raster starts.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PgmHeader {
    /// Width, pixels.
    pub width: usize,
    /// Height, pixels.
    pub height: usize,
    /// Capture time from a `# t=SECONDS` comment.
    pub t: Option<f64>,
    /// Offset of the raster's first byte.
    pub raster: usize,
}

/// Parses the header at the start of `bytes` (a binary PGM, `P5`): `Ok(None)` when `bytes` end
/// before it does (a stream reader waits for more), an error for one that is not a readable
/// 8-bit PGM header.
pub fn pgm_header(bytes: &[u8]) -> std::result::Result<Option<PgmHeader>, String> {
    match bytes.get(..2) {
        None => return Ok(None),
        Some(m) if m != b"P5" => return Err("not a binary PGM (P5)".into()),
        _ => {}
    }
    let mut pos = 2;
    let mut fields = [0usize; 3];
    let mut t = None;
    for f in &mut fields {
        // Skip whitespace and comments.
        loop {
            match bytes.get(pos) {
                None => return Ok(None),
                Some(b) if b.is_ascii_whitespace() => pos += 1,
                Some(b'#') => {
                    let Some(e) = bytes[pos..].iter().position(|&b| b == b'\n') else {
                        return Ok(None);
                    };
                    let end = pos + e;
                    let comment = String::from_utf8_lossy(&bytes[pos + 1..end]);
                    if let Some(v) = comment.trim().strip_prefix("t=") {
                        t = v.trim().parse::<f64>().ok().filter(|v| v.is_finite());
                    }
                    pos = end;
                }
                _ => break,
            }
        }
        let start = pos;
        while bytes.get(pos).is_some_and(u8::is_ascii_digit) {
            pos += 1;
        }
        if pos == bytes.len() {
            // The number may go on.
            return Ok(None);
        }
        *f = std::str::from_utf8(&bytes[start..pos])
            .ok()
            .and_then(|s| s.parse().ok())
            .ok_or("PGM header: expected width, height and maximum value")?;
    }
    let [w, h, max] = fields;
    if max != 255 {
        return Err(format!(
            "PGM maximum value {max}: only 8-bit (255) frames are read"
        ));
    }
    if w == 0 || h == 0 || w > MAX_SIDE || h > MAX_SIDE {
        return Err(format!("PGM is {w}x{h} pixels (at most {MAX_SIDE} a side)"));
    }
    Ok(Some(PgmHeader {
        width: w,
        height: h,
        t,
        // The single whitespace byte before the raster.
        raster: pos + 1,
    }))
}

/// Parses a binary 8-bit PGM, returning the image and a `# t=SECONDS` comment's time.
fn read_pgm(bytes: &[u8]) -> std::result::Result<(Gray, Option<f64>), String> {
    let hd = pgm_header(bytes)?.ok_or("PGM header: expected width, height and maximum value")?;
    let need = hd.width * hd.height;
    let data = bytes.get(hd.raster..hd.raster + need).ok_or_else(|| {
        format!(
            "PGM raster is truncated: {} of {need} bytes",
            bytes.len().saturating_sub(hd.raster)
        )
    })?;
    Ok((
        Gray {
            width: hd.width,
            height: hd.height,
            data: data.to_vec(),
        },
        hd.t,
    ))
}

/// Bilinear sampling of a `w x h` row-major image at `(x, y)` pixels (pixel centres at
/// integers), clamped to the image: [`Gray::sample`], and the detectors' float images.
pub fn bilinear<T: Copy + Into<f64>>(data: &[T], w: usize, h: usize, x: f64, y: f64) -> f64 {
    let x = x.clamp(0.0, (w - 1) as f64);
    let y = y.clamp(0.0, (h - 1) as f64);
    let (x0, y0) = (x.floor() as usize, y.floor() as usize);
    let (x1, y1) = ((x0 + 1).min(w - 1), (y0 + 1).min(h - 1));
    let (fx, fy) = (x - x0 as f64, y - y0 as f64);
    let g = |x: usize, y: usize| -> f64 { data[y * w + x].into() };
    (g(x0, y0) * (1.0 - fx) + g(x1, y0) * fx) * (1.0 - fy) + (g(x0, y1) * (1.0 - fx) + g(x1, y1) * fx) * fy
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pgm_round_trips_with_its_time() {
        let mut g = Gray::new(5, 3);
        g.data[7] = 200;
        let bytes = g.to_pgm(Some(12.5));
        let (back, t) = Gray::decode(&bytes, "f.pgm").unwrap();
        assert_eq!(back, g);
        assert_eq!(t, Some(12.5));
        let png = g.to_png().unwrap();
        assert_eq!(Gray::decode(&png, "f.png").unwrap().0, g);
    }

    #[test]
    fn bad_images_are_refused_with_the_file_name() {
        let e = Gray::decode(b"P5\n4 4\n255\n\x01\x02", "cut.pgm").unwrap_err();
        assert!(
            e.to_string().starts_with("cut.pgm: PGM raster is truncated"),
            "{e}"
        );
        let e = Gray::decode(b"hello", "x.png").unwrap_err();
        assert!(e.to_string().contains("x.png"), "{e}");
        assert_eq!(e.exit_code(), 2);
        let e = Gray::decode(b"P5\n4 4\n65535\n", "deep.pgm").unwrap_err();
        assert!(e.to_string().contains("8-bit"), "{e}");
    }

    #[test]
    fn bilinear_sampling_interpolates_between_centres() {
        let mut g = Gray::new(2, 1);
        g.data = vec![0, 100];
        assert!((g.sample(0.25, 0.0) - 25.0).abs() < 1e-9);
        assert!((g.sample(5.0, 0.0) - 100.0).abs() < 1e-9);
    }
}
