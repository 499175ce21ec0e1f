//! Reading and writing path documents as JSON.

use super::flights::StaleFlights;
use super::validate::validate_contents;
use super::{Document, FORMAT, VERSION, validate};
use crate::error::{Error, Result};
use serde_json::Value;

/// Parses and validates a document from JSON text.
///
/// Errors name the JSON location (`paths[3].points[1]`) or, for broken JSON, the line and column.
pub fn read_str(text: &str) -> Result<Document> {
    let doc = parse(text)?;
    validate(&doc)?;
    Ok(doc)
}

/// Parses and validates a document, but drops flights that no longer fit its paths (see
/// [`super::flights`]) instead of refusing it, and returns them with the reason.
pub fn read_str_lenient(text: &str) -> Result<(Document, Option<StaleFlights>)> {
    let mut doc = parse(text)?;
    validate_contents(&doc)?;
    let stale = super::flights::drop_stale(&mut doc);
    Ok((doc, stale))
}

/// Parses a document: syntax, header and types, not the rules of [`validate`].
fn parse(text: &str) -> Result<Document> {
    if text.trim().is_empty() {
        return Err(Error::invalid(
            "",
            "empty input: expected a muralist path document (JSON)",
        ));
    }
    if !text.trim_start().starts_with('{') && serde_json::from_str::<serde::de::IgnoredAny>(text).is_ok() {
        return Err(Error::invalid(
            "",
            "not a muralist path document: expected a JSON object",
        ));
    }
    // First pass: syntax and the header only (everything else is skipped without building a
    // tree), so that a wrong format or version is reported as such, not as a type error.
    let header: Header = serde_json::from_str(text).map_err(|e| match e.classify() {
        serde_json::error::Category::Data if e.to_string().starts_with("duplicate field") => {
            let msg = strip_position(&e.to_string()).replace("duplicate field", "duplicate key");
            Error::invalid(
                format!("line {} column {}", e.line(), e.column()),
                format!("{msg}: a key appears twice at the top level"),
            )
        }
        serde_json::error::Category::Data => {
            Error::invalid("", "not a muralist path document: expected a JSON object")
        }
        _ => Error::invalid(
            format!("line {} column {}", e.line(), e.column()),
            format!("not valid JSON: {}", strip_position(&e.to_string())),
        ),
    })?;
    check_header(&header)?;
    // Unknown fields are kept in maps, where a second copy of a key would silently replace the
    // first: every object of the document is checked for a key that appears twice.
    let mut de = serde_json::Deserializer::from_str(text);
    if let Err(e) = serde_path_to_error::deserialize::<_, NoDuplicates>(&mut de) {
        let at = e.path().to_string();
        return Err(Error::invalid(
            if at == "." { String::new() } else { at },
            e.into_inner().to_string(),
        ));
    }
    let mut de = serde_json::Deserializer::from_str(text);
    let doc: Document = serde_path_to_error::deserialize(&mut de).map_err(|e| {
        let at = e.path().to_string();
        Error::invalid(if at == "." { String::new() } else { at }, e.into_inner())
    })?;
    Ok(doc)
}

/// Any JSON value in which no object has the same key twice (the value itself is not kept).
struct NoDuplicates;

impl<'de> serde::Deserialize<'de> for NoDuplicates {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        struct V;
        impl<'de> serde::de::Visitor<'de> for V {
            type Value = NoDuplicates;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("a JSON value")
            }
            fn visit_bool<E>(self, _: bool) -> std::result::Result<NoDuplicates, E> {
                Ok(NoDuplicates)
            }
            fn visit_i64<E>(self, _: i64) -> std::result::Result<NoDuplicates, E> {
                Ok(NoDuplicates)
            }
            fn visit_u64<E>(self, _: u64) -> std::result::Result<NoDuplicates, E> {
                Ok(NoDuplicates)
            }
            fn visit_f64<E>(self, _: f64) -> std::result::Result<NoDuplicates, E> {
                Ok(NoDuplicates)
            }
            fn visit_str<E>(self, _: &str) -> std::result::Result<NoDuplicates, E> {
                Ok(NoDuplicates)
            }
            fn visit_unit<E>(self) -> std::result::Result<NoDuplicates, E> {
                Ok(NoDuplicates)
            }
            fn visit_seq<A: serde::de::SeqAccess<'de>>(
                self,
                mut a: A,
            ) -> std::result::Result<NoDuplicates, A::Error> {
                while a.next_element::<NoDuplicates>()?.is_some() {}
                Ok(NoDuplicates)
            }
            fn visit_map<A: serde::de::MapAccess<'de>>(
                self,
                mut a: A,
            ) -> std::result::Result<NoDuplicates, A::Error> {
                let mut seen = std::collections::HashSet::new();
                while let Some(k) = a.next_key::<String>()? {
                    if seen.contains(&k) {
                        return Err(serde::de::Error::custom(format!(
                            "duplicate key `{k}`: a key appears twice in one object (the second would replace the first)"
                        )));
                    }
                    seen.insert(k);
                    a.next_value::<NoDuplicates>()?;
                }
                Ok(NoDuplicates)
            }
        }
        d.deserialize_any(V)
    }
}

/// Reads and validates a document from a reader.
pub fn read(mut reader: impl std::io::Read) -> Result<Document> {
    let mut text = String::new();
    reader
        .read_to_string(&mut text)
        .map_err(|e| Error::invalid("", format!("cannot read input: {e}")))?;
    read_str(&text)
}

/// Serialises a document as pretty JSON with a final newline.
pub fn write_string(doc: &Document) -> String {
    let mut s = serde_json::to_string_pretty(doc).expect("a document always serialises: keys are strings");
    s.push('\n');
    s
}

/// Writes a document as pretty JSON.
pub fn write(doc: &Document, mut w: impl std::io::Write) -> std::io::Result<()> {
    w.write_all(write_string(doc).as_bytes())
}

/// The top-level fields that say what a document is.
#[derive(serde::Deserialize)]
struct Header {
    #[serde(default)]
    format: Value,
    #[serde(default)]
    version: Value,
    #[serde(default)]
    units: Value,
}

fn check_header(h: &Header) -> Result<()> {
    match h.format.as_str() {
        Some(FORMAT) => {}
        Some(other) => {
            return Err(Error::invalid(
                "format",
                format!("expected \"{FORMAT}\", found \"{other}\""),
            ));
        }
        None => {
            return Err(Error::invalid(
                "format",
                format!("missing: not a muralist path document (expected \"format\": \"{FORMAT}\")"),
            ));
        }
    }
    // `1.0` is the integer 1 to JSON Schema, so to the reader too.
    let whole = h.version.as_u64().or_else(|| {
        h.version
            .as_f64()
            .filter(|v| v.fract() == 0.0 && (0.0..1e15).contains(v))
            .map(|v| v as u64)
    });
    match whole {
        Some(v) if v == u64::from(VERSION) => {}
        Some(v) => {
            return Err(Error::invalid(
                "version",
                format!("version {v} is not supported: this build reads version {VERSION}"),
            ));
        }
        None => return Err(Error::invalid("version", "missing or not a whole number")),
    }
    match h.units.as_str() {
        Some("m") => Ok(()),
        Some(u) => Err(Error::invalid("units", format!("expected \"m\", found \"{u}\""))),
        None => Err(Error::invalid("units", "missing: expected \"m\"")),
    }
}

fn strip_position(msg: &str) -> String {
    match msg.rfind(" at line ") {
        Some(i) => msg[..i].to_string(),
        None => msg.to_string(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MINIMAL: &str = r##"{"format":"muralist/paths","version":1,"units":"m",
        "paths":[{"id":"p0","role":"stroke","color":"#102030","cap":"thin","width":0.02,
                  "points":[[0,0],[1,0]],"brush":"soft"}],
        "custom":{"a":1}}"##;

    fn err(text: &str) -> String {
        read_str(text).unwrap_err().to_string()
    }

    #[test]
    fn unknown_fields_survive_a_round_trip() {
        let doc = read_str(MINIMAL).unwrap();
        let again = read_str(&write_string(&doc)).unwrap();
        assert_eq!(doc, again);
        let v: Value = serde_json::from_str(&write_string(&doc)).unwrap();
        assert_eq!(v["custom"]["a"], 1);
        assert_eq!(v["paths"][0]["brush"], "soft");
    }

    #[test]
    fn unknown_fields_survive_at_every_level() {
        let text = r##"{"format":"muralist/paths","version":1,"units":"m","top":1,
            "wall":{"width":10,"height":5,"w":2},
            "history":[{"tool":"svg2paths","version":"0.1.0","args":[],"h":3}],
            "regions":[{"id":"r0","color":"#00ff00","fill_rule":"nonzero","r":4,
                        "rings":[[[0,0],[1,0],[1,1]]]}],
            "paths":[{"id":"p0","role":"stroke","color":"#102030","cap":"thin","width":0.02,
                      "points":[[0,0],[1,0]],"p":5,"spray":{"on":0,"off":1,"latency":0.1,"s":6}}],
            "flights":[{"paths":[0,1],"color":"#102030","paint_g":1,"time_s":2,"f":7}]}"##;
        let v: Value = serde_json::from_str(&write_string(&read_str(text).unwrap())).unwrap();
        let kept = [
            &v["top"],
            &v["wall"]["w"],
            &v["history"][0]["h"],
            &v["regions"][0]["r"],
            &v["paths"][0]["p"],
            &v["paths"][0]["spray"]["s"],
            &v["flights"][0]["f"],
        ];
        let want: Vec<Value> = (1..=7).map(Value::from).collect();
        assert_eq!(kept.into_iter().cloned().collect::<Vec<_>>(), want);
    }

    #[test]
    fn a_duplicate_key_is_named_as_such() {
        let e = err(r#"{"format":"muralist/paths","version":1,"units":"m","version":1}"#);
        assert!(e.starts_with("line 1 column 60: duplicate key `version`"), "{e}");
        let e = err(r#"{"format":"muralist/paths","version":1,"units":"m","paths":[{"id":"a","id":"b"}]}"#);
        assert!(e.starts_with("paths[0]: duplicate key `id`"), "{e}");
        // Unknown keys too, at any depth: kept in maps, the second copy would replace the first.
        let e =
            err(r#"{"format":"muralist/paths","version":1,"units":"m","crew":"a","crew":"b","paths":[]}"#);
        assert!(
            e.starts_with("line 1 column") || e.starts_with("duplicate key `crew`"),
            "{e}"
        );
        assert!(e.contains("duplicate key `crew`"), "{e}");
        let bad = MINIMAL.replacen(
            "\"points\"",
            "\"brush\":\"soft\",\"brush\":\"hard\",\"points\"",
            1,
        );
        let e = err(&bad);
        assert!(
            e.starts_with("paths[0]") && e.contains("duplicate key `brush`"),
            "{e}"
        );
    }

    #[test]
    fn a_point_with_three_numbers_says_so() {
        let bad = MINIMAL.replace("[1,0]", "[1,0,2]");
        let e = err(&bad);
        assert!(
            e.contains("paths[0].points") && e.contains("point 1 has 3 numbers: a point is [x, y]"),
            "{e}"
        );
        let bad = MINIMAL.replace("[1,0]", "[1]");
        assert!(err(&bad).contains("point 1 has 1 number: a point is [x, y]"));
    }

    #[test]
    fn broken_json_names_line_and_column() {
        let e = err("{\n\"format\": \"muralist/paths\",\n  oops }");
        assert!(e.starts_with("line 3 column 3: not valid JSON"), "{e}");
    }

    #[test]
    fn wrong_format_version_units_are_named() {
        assert!(err(r#"{"format":"x","version":1,"units":"m"}"#).starts_with("format: expected"));
        assert!(
            err(r#"{"format":"muralist/paths","version":2,"units":"m"}"#)
                .contains("version 2 is not supported")
        );
        assert!(err(r#"{"format":"muralist/paths","version":1,"units":"mm"}"#).starts_with("units:"));
        assert!(err("[1,2]").contains("expected a JSON object"));
        assert!(err("  ").starts_with("empty input"));
    }

    #[test]
    fn type_errors_name_the_json_location() {
        let bad = MINIMAL.replace("[1,0]", "[1,\"x\"]");
        let e = err(&bad);
        assert!(e.starts_with("paths[0]"), "{e}");
        let bad = MINIMAL.replace("#102030", "blue");
        let e = err(&bad);
        assert!(e.contains("'blue' is not a colour"), "{e}");
    }

    /// docs/format.md's defaults and write rules: `history`, `regions`, `paths` default to `[]`,
    /// `wall.origin_height` to 0; `flights`, `closed: false` and an empty `joined` are omitted on
    /// write; a colour is read in either case and written lowercase; points closer than 1 µm are
    /// one point; coordinates and spray numbers beyond 100 km / 100 000 are refused.
    #[test]
    fn format_md_defaults_and_write_rules_hold() {
        let d =
            read_str(r#"{"format":"muralist/paths","version":1,"units":"m","wall":{"width":4}}"#).unwrap();
        assert!(d.history.is_empty() && d.regions.is_empty() && d.paths.is_empty());
        assert_eq!(d.wall.as_ref().map(|w| w.origin_height), Some(0.0));
        let text = MINIMAL.replace("#102030", "#D0A0FF");
        let v: Value = serde_json::from_str(&write_string(&read_str(&text).unwrap())).unwrap();
        assert_eq!(v["paths"][0]["color"], "#d0a0ff");
        assert!(v.get("flights").is_none(), "flights is omitted when empty");
        for absent in ["closed", "joined", "lead_in", "speed", "spray"] {
            assert!(v["paths"][0].get(absent).is_none(), "{absent} is omitted");
        }
        let close = MINIMAL.replace("[1,0]", "[0.0000009,0]");
        assert!(err(&close).contains("zero length"), "{}", err(&close));
        let far = MINIMAL.replace("[1,0]", "[100001000,0]");
        assert!(err(&far).starts_with("paths[0].points[1]"), "{}", err(&far));
        let spray = MINIMAL.replace(
            r#""brush":"soft""#,
            r#""speed":0.5,"spray":{"on":0,"off":200000,"latency":0.1}"#,
        );
        assert!(err(&spray).starts_with("paths[0].spray"), "{}", err(&spray));
    }
}
