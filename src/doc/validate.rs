//! Checks that a document means something: the rules of `docs/format.md` that types alone
//! cannot express. Every error names the JSON location of the first problem found.

use super::{Covers, Document, Point};
use crate::error::{Error, Result};
use std::collections::HashMap;

/// Largest coordinate accepted, metres: no wall is 100 km wide; anything larger is a unit mistake.
pub const MAX_COORD: f64 = 1.0e5;

/// Distance under which two points count as the same, metres.
pub(crate) const SAME_POINT: f64 = 1e-6;

/// Validates a parsed document, its flights included: flights that no longer fit the paths
/// (see [`super::flights`]) are an error.
pub fn validate(doc: &Document) -> Result<()> {
    validate_contents(doc)?;
    super::flights::check(doc)
}

/// Validates everything but whether the flights fit the paths (their own fields are checked).
pub(crate) fn validate_contents(doc: &Document) -> Result<()> {
    let mut ids: HashMap<&str, String> = HashMap::new();
    for (i, p) in doc.paths.iter().enumerate() {
        let at = format!("paths[{i}]");
        unique_id(&mut ids, &p.id, &at)?;
        positive(p.width, &format!("{at}.width"), "width")?;
        points(&p.points, &format!("{at}.points"), 2)?;
        if crate::geom::polyline_length(&p.points) <= SAME_POINT {
            return Err(Error::invalid(
                format!("{at}.points"),
                format!("path {} has zero length: nothing to paint", p.id),
            ));
        }
        if p.closed && dist(p.points[0], p.points[p.points.len() - 1]) > SAME_POINT {
            return Err(Error::invalid(
                format!("{at}.points"),
                format!("path {} is closed but its last point is not its first", p.id),
            ));
        }
        if let Some(lead) = &p.lead_in {
            points(lead, &format!("{at}.lead_in"), 2)?;
            if dist(lead[lead.len() - 1], p.points[0]) > SAME_POINT {
                return Err(Error::invalid(
                    format!("{at}.lead_in"),
                    "does not end at the path's first point",
                ));
            }
        }
        if let Some(lead) = &p.lead_out {
            points(lead, &format!("{at}.lead_out"), 2)?;
            if dist(lead[0], p.end()) > SAME_POINT {
                return Err(Error::invalid(
                    format!("{at}.lead_out"),
                    "does not start at the path's last point",
                ));
            }
        }
        if let Some(speed) = p.speed {
            positive(speed, &format!("{at}.speed"), "speed")?;
        }
        if let Some(s) = &p.spray {
            for (v, name) in [(s.on, "on"), (s.off, "off")] {
                non_negative(v, &format!("{at}.spray.{name}"), name, "metres")?;
            }
            if s.off < s.on {
                return Err(Error::invalid(format!("{at}.spray"), "off comes before on"));
            }
            non_negative(s.latency, &format!("{at}.spray.latency"), "latency", "seconds")?;
            if let Some(c) = s.close_latency {
                non_negative(
                    c,
                    &format!("{at}.spray.close_latency"),
                    "close_latency",
                    "seconds",
                )?;
            }
        }
        if let Some(src) = &p.source
            && src.is_empty()
        {
            return Err(Error::invalid(format!("{at}.source"), "source is empty"));
        }
        for (k, id) in p.joined.iter().enumerate() {
            if id.is_empty() {
                return Err(Error::invalid(format!("{at}.joined[{k}]"), "id is empty"));
            }
        }
        for (c, name) in [(&p.erases, "erases"), (&p.repaints, "repaints")] {
            if let Some(c) = c {
                covers(c, &format!("{at}.{name}"))?;
            }
        }
    }
    for (i, r) in doc.regions.iter().enumerate() {
        let at = format!("regions[{i}]");
        unique_id(&mut ids, &r.id, &at)?;
        if r.source.as_deref() == Some("") {
            return Err(Error::invalid(format!("{at}.source"), "source is empty"));
        }
        if r.rings.is_empty() {
            return Err(Error::invalid(
                format!("{at}.rings"),
                "a region needs at least one ring",
            ));
        }
        for (j, ring) in r.rings.iter().enumerate() {
            let at = format!("{at}.rings[{j}]");
            points(ring, &at, 3)?;
            let mut distinct = ring.to_vec();
            distinct.dedup_by(|a, b| dist(*a, *b) <= SAME_POINT);
            if distinct.len() < 3 {
                return Err(Error::invalid(at, "a ring needs at least three distinct points"));
            }
        }
    }
    for (i, f) in doc.flights.iter().enumerate() {
        let at = format!("flights[{i}]");
        non_negative(f.paint_g, &format!("{at}.paint_g"), "paint_g", "grams")?;
        non_negative(f.time_s, &format!("{at}.time_s"), "time_s", "seconds")?;
        if f.can == Some(0) {
            return Err(Error::invalid(
                format!("{at}.can"),
                "cans are counted from 1, found 0",
            ));
        }
    }
    if let Some(w) = &doc.wall {
        for (v, name) in [(w.width, "width"), (w.height, "height")] {
            if let Some(v) = v {
                positive(v, &format!("wall.{name}"), name)?;
            }
        }
        if !w.origin_height.is_finite() {
            return Err(Error::invalid("wall.origin_height", "must be finite"));
        }
    }
    Ok(())
}

/// What an eraser patch covers: a segment `0 <= from <= to`, or a box with `x0 <= x1`, `y0 <= y1`.
fn covers(c: &Covers, at: &str) -> Result<()> {
    match c {
        Covers::Segment(s) => {
            if s.path.is_empty() {
                return Err(Error::invalid(format!("{at}.path"), "id is empty"));
            }
            non_negative(s.from, &format!("{at}.from"), "from", "metres")?;
            non_negative(s.to, &format!("{at}.to"), "to", "metres")?;
            if s.to < s.from {
                return Err(Error::invalid(
                    at,
                    format!("the segment ends ({} m) before it starts ({} m)", s.to, s.from),
                ));
            }
            if s.line == Some(0) {
                return Err(Error::invalid(
                    format!("{at}.line"),
                    "lines are counted from 1, found 0",
                ));
            }
        }
        Covers::Box(b) => {
            let r = b.rect;
            if !r.iter().all(|v| v.is_finite() && v.abs() <= MAX_COORD) {
                return Err(Error::invalid(
                    format!("{at}.box"),
                    format!("corners must be finite wall coordinates, found {r:?}"),
                ));
            }
            if r[0] > r[2] || r[1] > r[3] {
                return Err(Error::invalid(
                    format!("{at}.box"),
                    format!("expected [x0, y0, x1, y1] with x0 <= x1 and y0 <= y1, found {r:?}"),
                ));
            }
        }
    }
    Ok(())
}

/// A finite number >= 0 (and at most [`MAX_COORD`]: more is a unit mistake), in `unit`.
fn non_negative(v: f64, at: &str, name: &str, unit: &str) -> Result<()> {
    if v.is_finite() && (0.0..=MAX_COORD).contains(&v) {
        Ok(())
    } else {
        Err(Error::invalid(
            at,
            format!("{name} must be a finite number of {unit} >= 0, found {v}"),
        ))
    }
}

fn unique_id<'a>(ids: &mut HashMap<&'a str, String>, id: &'a str, at: &str) -> Result<()> {
    if id.is_empty() {
        return Err(Error::invalid(format!("{at}.id"), "id is empty"));
    }
    if let Some(first) = ids.insert(id, at.to_string()) {
        return Err(Error::invalid(
            format!("{at}.id"),
            format!("id '{id}' is already used by {first}"),
        ));
    }
    Ok(())
}

fn positive(v: f64, at: &str, name: &str) -> Result<()> {
    if v.is_finite() && v > 0.0 && v <= MAX_COORD {
        Ok(())
    } else {
        Err(Error::invalid(
            at,
            format!("{name} must be a positive finite number, found {v}"),
        ))
    }
}

fn points(pts: &[Point], at: &str, min: usize) -> Result<()> {
    if pts.len() < min {
        return Err(Error::invalid(
            at,
            format!("needs at least {min} points, found {}", pts.len()),
        ));
    }
    for (k, p) in pts.iter().enumerate() {
        if !(p[0].is_finite() && p[1].is_finite()) {
            return Err(Error::invalid(format!("{at}[{k}]"), "coordinate is not finite"));
        }
        if p[0].abs() > MAX_COORD || p[1].abs() > MAX_COORD {
            return Err(Error::invalid(
                format!("{at}[{k}]"),
                format!(
                    "coordinate {:?} is absurd for a wall (more than {MAX_COORD} m)",
                    p
                ),
            ));
        }
    }
    Ok(())
}

fn dist(a: Point, b: Point) -> f64 {
    (a[0] - b[0]).hypot(a[1] - b[1])
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::doc::{Cap, Color, Document, Extra, FillRule, Flight, Path, Region, Role};

    fn doc() -> Document {
        let mut d = Document::default();
        d.paths.push(Path::new(
            "a",
            Role::Stroke,
            Color::BLACK,
            Cap::Thin,
            0.02,
            vec![[0.0, 0.0], [1.0, 0.0]],
        ));
        d.paths.push(Path::new(
            "b",
            Role::Stroke,
            Color::BLACK,
            Cap::Thin,
            0.02,
            vec![[0.0, 1.0], [1.0, 1.0]],
        ));
        d
    }

    fn msg(d: &Document) -> String {
        validate(d).unwrap_err().to_string()
    }

    #[test]
    fn a_good_document_passes() {
        validate(&doc()).unwrap();
    }

    #[test]
    fn duplicate_ids_are_named() {
        let mut d = doc();
        d.paths[1].id = "a".into();
        assert_eq!(msg(&d), "paths[1].id: id 'a' is already used by paths[0]");
    }

    #[test]
    fn short_and_non_finite_points_are_named() {
        let mut d = doc();
        d.paths[1].points.truncate(1);
        assert_eq!(msg(&d), "paths[1].points: needs at least 2 points, found 1");
        let mut d = doc();
        d.paths[0].points[1][1] = f64::NAN;
        assert_eq!(msg(&d), "paths[0].points[1]: coordinate is not finite");
        let mut d = doc();
        d.paths[0].points[1][0] = 3.0e7;
        assert!(msg(&d).starts_with("paths[0].points[1]: coordinate"));
    }

    #[test]
    fn zero_length_paths_are_rejected() {
        let mut d = doc();
        d.paths[0].points = vec![[2.0, 2.0], [2.0, 2.0]];
        assert_eq!(
            msg(&d),
            "paths[0].points: path a has zero length: nothing to paint"
        );
    }

    #[test]
    fn degenerate_rings_and_bad_widths_are_rejected() {
        let mut d = doc();
        d.regions.push(Region {
            id: "r".into(),
            color: Color::BLACK,
            fill_rule: FillRule::Evenodd,
            rings: vec![vec![[0.0, 0.0], [0.0, 0.0], [1.0, 1.0]]],
            source: None,
            layer: None,
            extra: Extra::new(),
        });
        assert_eq!(
            msg(&d),
            "regions[0].rings[0]: a ring needs at least three distinct points"
        );
        let mut d = doc();
        d.paths[0].width = 0.0;
        assert!(msg(&d).starts_with("paths[0].width"));
    }

    #[test]
    fn leads_must_touch_the_path_and_flights_must_fit() {
        let mut d = doc();
        d.paths[0].lead_in = Some(vec![[-1.0, 0.0], [-0.5, 0.0]]);
        assert_eq!(
            msg(&d),
            "paths[0].lead_in: does not end at the path's first point"
        );
        let mut d = doc();
        d.flights.push(Flight {
            paths: [0, 3],
            color: Color::BLACK,
            paint_g: 1.0,
            time_s: 1.0,
            can: None,
            fresh_can: None,
            limit: None,
            extra: Extra::new(),
        });
        assert!(msg(&d).starts_with("flights[0].paths"));
    }
}
