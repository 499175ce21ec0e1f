//! Colour science for the cans: CIELAB, the CIEDE2000 colour difference, palettes of cans, merging
//! near-duplicate colours, and the colour a translucent paint makes over what lies beneath.
//!
//! Colours are sRGB (`#rrggbb`, D65). [`lab`] converts to CIELAB (D65) with the `palette` crate, and
//! [`delta_e`] is its CIEDE2000 difference (Sharma, Wu and Dalal's formulation; the unit tests
//! check it against their published test data). A difference of about 1 is the smallest a
//! trained eye sees side by side; 2-3 is what a spray can range distinguishes between neighbouring
//! shades; over 10 the colour is plainly another colour.

use crate::doc::Color;
use crate::error::{Error, Result};
use palette::color_difference::Ciede2000;
use palette::{FromColor, Lab, Srgb};

/// CIELAB (D65) of an sRGB colour: `[L, a, b]`.
pub fn lab(c: Color) -> [f64; 3] {
    let rgb = Srgb::new(c.0[0], c.0[1], c.0[2]).into_format::<f64>();
    let l: Lab<palette::white_point::D65, f64> = Lab::from_color(rgb.into_linear());
    [l.l, l.a, l.b]
}

/// CIEDE2000 difference of two CIELAB colours.
pub fn delta_e_lab(a: [f64; 3], b: [f64; 3]) -> f64 {
    let la: Lab<palette::white_point::D65, f64> = Lab::new(a[0], a[1], a[2]);
    let lb: Lab<palette::white_point::D65, f64> = Lab::new(b[0], b[1], b[2]);
    la.difference(lb)
}

/// CIEDE2000 difference of two sRGB colours.
pub fn delta_e(a: Color, b: Color) -> f64 {
    delta_e_lab(lab(a), lab(b))
}

/// Relative luminance as a mask sees it: `0.2125 R + 0.7154 G + 0.0721 B` of the sRGB values,
/// 0 to 1 (the coefficients SVG's luminance masks use).
pub fn luminance(c: [f64; 3]) -> f64 {
    (0.2125 * c[0] + 0.7154 * c[1] + 0.0721 * c[2]) / 255.0
}

/// The colour `top` at opacity `alpha` makes over `under` (sRGB values, 0-255, blended as SVG
/// renderers do, in sRGB).
pub fn over(top: [f64; 3], alpha: f64, under: [f64; 3]) -> [f64; 3] {
    let a = alpha.clamp(0.0, 1.0);
    [0, 1, 2].map(|i| top[i] * a + under[i] * (1.0 - a))
}

/// A colour's channels as floats.
pub fn rgb(c: Color) -> [f64; 3] {
    c.0.map(f64::from)
}

/// The nearest 8-bit colour to float channels.
pub fn to_color(c: [f64; 3]) -> Color {
    Color(c.map(|v| v.round().clamp(0.0, 255.0) as u8))
}

/// One can of paint.
#[derive(Debug, Clone, PartialEq)]
pub struct Can {
    /// Its colour.
    pub color: Color,
    /// Its name, e.g. from the maker's list.
    pub name: String,
    lab: [f64; 3],
}

impl Can {
    /// A can of this colour and name.
    pub fn new(color: Color, name: impl Into<String>) -> Can {
        Can {
            color,
            name: name.into(),
            lab: lab(color),
        }
    }
}

/// The cans a crew has: the colours they can paint.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Palette {
    /// The cans, in the file's order.
    pub cans: Vec<Can>,
}

impl Palette {
    /// Parses a palette file: one can a line, `#rrggbb` then a space and the can's name (which
    /// may contain spaces); blank lines and lines starting with `#` followed by a space, or `//`,
    /// are comments. Errors name the line.
    pub fn parse(text: &str) -> Result<Palette> {
        let mut cans: Vec<Can> = Vec::new();
        for (i, line) in text.lines().enumerate() {
            let at = format!("line {}", i + 1);
            let line = line.trim();
            if line.is_empty() || line.starts_with("//") || line.starts_with("# ") || line == "#" {
                continue;
            }
            let (hex, name) = match line.split_once(char::is_whitespace) {
                Some((h, n)) => (h, n.trim()),
                None => (line, ""),
            };
            let color = Color::parse(hex).ok_or_else(|| {
                Error::invalid(
                    &at,
                    format!("'{hex}' is not a colour: expected '#rrggbb NAME' (one can a line)"),
                )
            })?;
            if name.is_empty() {
                return Err(Error::invalid(
                    &at,
                    format!("the can {color} has no name: expected '#rrggbb NAME'"),
                ));
            }
            if let Some(c) = cans.iter().find(|c| c.name == name) {
                return Err(Error::invalid(
                    &at,
                    format!("the can name '{name}' is already used by {}", c.color),
                ));
            }
            cans.push(Can::new(color, name));
        }
        if cans.is_empty() {
            return Err(Error::invalid("", "the palette lists no cans"));
        }
        Ok(Palette { cans })
    }

    /// The can nearest to a colour (CIEDE2000) and its difference; the first listed wins a tie.
    pub fn nearest(&self, c: Color) -> Option<(&Can, f64)> {
        let l = lab(c);
        self.cans
            .iter()
            .map(|can| (can, delta_e_lab(l, can.lab)))
            .min_by(|a, b| a.1.total_cmp(&b.1))
    }
}

/// How one colour of the art is painted.
#[derive(Debug, Clone, PartialEq)]
pub struct Mapping {
    /// The colour in the art.
    pub from: Color,
    /// The colour painted.
    pub to: Color,
    /// The can's name (with a palette), else empty.
    pub can: String,
    /// CIEDE2000 difference between the two.
    pub delta_e: f64,
    /// How much of the art has this colour (area, m², or any weight).
    pub weight: f64,
}

/// Maps colours (with their weights, e.g. painted area) to cans: each to the nearest can of the
/// palette. The result is in the order of the input.
pub fn map_to_palette(colours: &[(Color, f64)], palette: &Palette) -> Vec<Mapping> {
    colours
        .iter()
        .map(|&(from, weight)| {
            let (can, de) = palette
                .nearest(from)
                .expect("a parsed palette has at least one can");
            Mapping {
                from,
                to: can.color,
                can: can.name.clone(),
                delta_e: de,
                weight,
            }
        })
        .collect()
}

/// Merges colours closer than `max_delta_e` (CIEDE2000): the colours are taken most used first
/// (largest weight; ties by colour), and each joins the first kept colour within `max_delta_e`
/// of it, else is kept itself. A kept colour is a colour of the art (not an average, which no
/// can may match). `max_delta_e = 0` merges only identical colours. Output in the input's order.
pub fn merge(colours: &[(Color, f64)], max_delta_e: f64) -> Vec<Mapping> {
    let mut order: Vec<usize> = (0..colours.len()).collect();
    order.sort_by(|&a, &b| {
        colours[b]
            .1
            .total_cmp(&colours[a].1)
            .then(colours[a].0.cmp(&colours[b].0))
    });
    let mut kept: Vec<(Color, [f64; 3])> = Vec::new();
    let mut out: Vec<Option<Mapping>> = vec![None; colours.len()];
    for i in order {
        let (from, weight) = colours[i];
        let l = lab(from);
        let target = kept
            .iter()
            .map(|&(c, kl)| (c, delta_e_lab(l, kl)))
            .find(|&(_, de)| de < max_delta_e && max_delta_e > 0.0);
        let (to, de) = match target {
            Some(t) => t,
            None => {
                kept.push((from, l));
                (from, 0.0)
            }
        };
        out[i] = Some(Mapping {
            from,
            to,
            can: String::new(),
            delta_e: de,
            weight,
        });
    }
    out.into_iter()
        .map(|m| m.expect("every colour is mapped"))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Sharma, Wu, Dalal (2005), "The CIEDE2000 color-difference formula: implementation notes,
    /// supplementary test data, and mathematical observations", Table 1: all 34 pairs.
    const SHARMA: [([f64; 3], [f64; 3], f64); 34] = [
        ([50.0, 2.6772, -79.7751], [50.0, 0.0, -82.7485], 2.0425),
        ([50.0, 3.1571, -77.2803], [50.0, 0.0, -82.7485], 2.8615),
        ([50.0, 2.8361, -74.0200], [50.0, 0.0, -82.7485], 3.4412),
        ([50.0, -1.3802, -84.2814], [50.0, 0.0, -82.7485], 1.0000),
        ([50.0, -1.1848, -84.8006], [50.0, 0.0, -82.7485], 1.0000),
        ([50.0, -0.9009, -85.5211], [50.0, 0.0, -82.7485], 1.0000),
        ([50.0, 0.0, 0.0], [50.0, -1.0, 2.0], 2.3669),
        ([50.0, -1.0, 2.0], [50.0, 0.0, 0.0], 2.3669),
        ([50.0, 2.4900, -0.0010], [50.0, -2.4900, 0.0009], 7.1792),
        ([50.0, 2.4900, -0.0010], [50.0, -2.4900, 0.0010], 7.1792),
        ([50.0, 2.4900, -0.0010], [50.0, -2.4900, 0.0011], 7.2195),
        ([50.0, 2.4900, -0.0010], [50.0, -2.4900, 0.0012], 7.2195),
        ([50.0, -0.0010, 2.4900], [50.0, 0.0009, -2.4900], 4.8045),
        ([50.0, -0.0010, 2.4900], [50.0, 0.0010, -2.4900], 4.8045),
        ([50.0, -0.0010, 2.4900], [50.0, 0.0011, -2.4900], 4.7461),
        ([50.0, 2.5, 0.0], [50.0, 0.0, -2.5], 4.3065),
        ([50.0, 2.5, 0.0], [73.0, 25.0, -18.0], 27.1492),
        ([50.0, 2.5, 0.0], [61.0, -5.0, 29.0], 22.8977),
        ([50.0, 2.5, 0.0], [56.0, -27.0, -3.0], 31.9030),
        ([50.0, 2.5, 0.0], [58.0, 24.0, 15.0], 19.4535),
        ([50.0, 2.5, 0.0], [50.0, 3.1736, 0.5854], 1.0000),
        ([50.0, 2.5, 0.0], [50.0, 3.2972, 0.0], 1.0000),
        ([50.0, 2.5, 0.0], [50.0, 1.8634, 0.5757], 1.0000),
        ([50.0, 2.5, 0.0], [50.0, 3.2592, 0.3350], 1.0000),
        ([60.2574, -34.0099, 36.2677], [60.4626, -34.1751, 39.4387], 1.2644),
        ([63.0109, -31.0961, -5.8663], [62.8187, -29.7946, -4.0864], 1.2630),
        ([61.2901, 3.7196, -5.3901], [61.4292, 2.2480, -4.9620], 1.8731),
        ([35.0831, -44.1164, 3.7933], [35.0232, -40.0716, 1.5901], 1.8645),
        ([22.7233, 20.0904, -46.6940], [23.0331, 14.9730, -42.5619], 2.0373),
        ([36.4612, 47.8580, 18.3852], [36.2715, 50.5065, 21.2231], 1.4146),
        ([90.8027, -2.0831, 1.4410], [91.1528, -1.6435, 0.0447], 1.4441),
        ([90.9257, -0.5406, -0.9208], [88.6381, -0.8985, -0.7239], 1.5381),
        ([6.7747, -0.2908, -2.4247], [5.8714, -0.0985, -2.2286], 0.6377),
        ([2.0776, 0.0795, -1.1350], [0.9033, -0.0636, -0.5514], 0.9082),
    ];

    #[test]
    fn ciede2000_matches_sharmas_published_test_data() {
        for (i, (a, b, want)) in SHARMA.iter().enumerate() {
            let got = delta_e_lab(*a, *b);
            assert!((got - want).abs() < 5e-5, "pair {}: {got} vs {want}", i + 1);
            // Symmetric.
            assert!(
                (delta_e_lab(*b, *a) - want).abs() < 5e-5,
                "pair {} reversed",
                i + 1
            );
        }
    }

    #[test]
    fn lab_of_srgb_primaries_matches_the_standard_values() {
        // White is L 100, a = b = 0; sRGB red is about (53.24, 80.09, 67.20) in D65 CIELAB.
        let w = lab(Color([255, 255, 255]));
        assert!(
            (w[0] - 100.0).abs() < 1e-3 && w[1].abs() < 1e-2 && w[2].abs() < 1e-2,
            "{w:?}"
        );
        let r = lab(Color([255, 0, 0]));
        for (g, e) in r.iter().zip([53.24, 80.09, 67.20]) {
            assert!((g - e).abs() < 0.05, "{r:?}");
        }
        assert_eq!(delta_e(Color([10, 20, 30]), Color([10, 20, 30])), 0.0);
    }

    #[test]
    fn palettes_parse_with_names_and_name_their_bad_lines() {
        let p = Palette::parse("# Montana Gold\n#000000 Shock Black\n\n#f8f8f0 Shock White matt\n").unwrap();
        assert_eq!(p.cans.len(), 2);
        assert_eq!(p.cans[1].name, "Shock White matt");
        let e = Palette::parse("#000000 Black\nred Red\n")
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("line 2: 'red' is not a colour"), "{e}");
        let e = Palette::parse("#000000\n").unwrap_err().to_string();
        assert!(e.contains("line 1") && e.contains("no name"), "{e}");
        assert!(Palette::parse("\n// nothing\n").is_err());
        let e = Palette::parse("#000000 A\n#111111 A\n").unwrap_err().to_string();
        assert!(e.contains("line 2") && e.contains("already used"), "{e}");
    }

    #[test]
    fn the_nearest_can_is_found_by_ciede2000() {
        let p = Palette::parse("#000000 black\n#ffffff white\n#c00000 red\n#2040a0 blue\n").unwrap();
        let (can, de) = p.nearest(Color([0x11, 0x11, 0x11])).unwrap();
        assert_eq!(can.name, "black");
        assert!(de > 0.0 && de < 10.0, "{de}");
        assert_eq!(p.nearest(Color([0xd0, 0x30, 0x20])).unwrap().0.name, "red");
        assert_eq!(p.nearest(Color([0x30, 0x50, 0xb0])).unwrap().0.name, "blue");
        let m = map_to_palette(&[(Color([250, 250, 250]), 1.0)], &p);
        assert_eq!((m[0].to, m[0].can.as_str()), (Color([255, 255, 255]), "white"));
    }

    #[test]
    fn merging_keeps_the_most_used_colour_of_each_cluster() {
        let black = Color([0, 0, 0]);
        let near = Color([0x11, 0x11, 0x11]);
        let red = Color([200, 0, 0]);
        let de = delta_e(black, near);
        let cols = [(near, 1.0), (black, 5.0), (red, 2.0)];
        let m = merge(&cols, de + 0.1);
        assert_eq!(m[0].to, black, "the rarer near-black joins black");
        assert!((m[0].delta_e - de).abs() < 1e-9);
        assert_eq!((m[1].to, m[2].to), (black, red));
        // Below the difference nothing merges; zero merges only equal colours.
        assert!(merge(&cols, de - 0.1).iter().all(|m| m.to == m.from));
        assert!(merge(&cols, 0.0).iter().all(|m| m.to == m.from));
    }

    #[test]
    fn translucent_paint_blends_with_what_is_beneath() {
        let c = over([255.0, 0.0, 0.0], 0.5, [255.0, 255.0, 255.0]);
        assert_eq!(to_color(c), Color([255, 128, 128]));
        assert_eq!(over([0.0; 3], 1.0, [9.0; 3]), [0.0; 3]);
        assert!((luminance([255.0; 3]) - 1.0).abs() < 1e-9);
        assert!(luminance([0.0, 255.0, 0.0]) > 0.5 && luminance([255.0, 0.0, 0.0]) < 0.5);
    }
}
