//! The state file: what has been painted, so that a flight can be resumed exactly.
//!
//! JSON, written atomically (temporary file, fsync, rename) after every valve event and, while
//! the valve is open, every half second of flight:
//!
//! ```json
//! { "format": "muralist/fly-state", "version": 1,
//!   "plan_sha256": "9f2c…", "plan": "plan.json",
//!   "paths": { "12": { "id": "p12", "length": 2.31, "painted": [[0.0, 1.204]],
//!                      "open": null, "retries": 1, "skipped": null, "suspect": [] } } }
//! ```
//!
//! Per path (keyed by its index in the plan): `painted`, the arc-length intervals (metres along
//! its `points`) known to be painted; `open`, while the valve is open, `{from, progress}`: where
//! this burst began and how far it had come at the last save (after a `kill -9` the next run
//! finds it here; `confirmed` once the vehicle showed the opening, by its ack or servo output);
//! `retries` spent; `skipped`, the reason when fly gave up on the path; `suspect`, stretches
//! where paint may have landed off the path (the valve stayed open while the link was lost) or
//! twice (an opening the vehicle never showed, painted again; a close it never showed).
//! `plan_sha256` is the SHA-256 of the plan's `paths` array as JSON: a state file of another
//! plan is refused.

use super::line::Intervals;
use crate::atomic::write_atomic;
use crate::doc::Document;
use crate::error::{Error, Result};
use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};
use std::collections::BTreeMap;
use std::path::Path;

/// The value of `format`.
pub const FORMAT: &str = "muralist/fly-state";

/// A valve burst in progress.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Open {
    /// Where paint began, m along `points`.
    pub from: f64,
    /// How far it had come at the last save, m.
    pub progress: f64,
    /// The vehicle showed the opening (an accepted COMMAND_ACK, or the servo output shown
    /// pressed). A burst never confirmed may have painted nothing (the command lost on the
    /// way, a link dropping as it went out): it is recorded unpainted, to be painted again,
    /// and marked suspect. Absent (older files): true.
    #[serde(default = "confirmed_when_absent")]
    pub confirmed: bool,
}

fn confirmed_when_absent() -> bool {
    true
}

/// What is known of one path.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct PathState {
    /// The path's id (checked on resume).
    pub id: String,
    /// Length of its `points`, m.
    pub length: f64,
    /// Painted intervals, m along `points`.
    #[serde(default)]
    pub painted: Intervals,
    /// The burst in progress, if the valve is (or was, when fly stopped) open.
    #[serde(default)]
    pub open: Option<Open>,
    /// Retries spent.
    #[serde(default)]
    pub retries: u32,
    /// Why fly gave up on the path, if it did.
    #[serde(default)]
    pub skipped: Option<String>,
    /// Stretches that may have been painted off the path, m along `points`.
    #[serde(default)]
    pub suspect: Vec<[f64; 2]>,
}

/// The whole state file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct State {
    /// Always [`FORMAT`].
    pub format: String,
    /// Always 1.
    pub version: u32,
    /// SHA-256 of the plan's paths.
    pub plan_sha256: String,
    /// The plan's file name, for people.
    #[serde(default)]
    pub plan: String,
    /// Per path index.
    #[serde(default)]
    pub paths: BTreeMap<usize, PathState>,
    /// The take-off point of the first flight, wall frame `[x, y, d]` (where a resume in the
    /// air flies home to).
    #[serde(default)]
    pub home: Option<[f64; 3]>,
}

/// The SHA-256 of a plan's `paths`, hex.
pub fn plan_hash(doc: &Document) -> String {
    let bytes = serde_json::to_vec(&doc.paths).expect("paths serialise");
    let d = Sha256::digest(&bytes);
    d.iter().map(|b| format!("{b:02x}")).collect()
}

impl State {
    /// A fresh state for `doc`.
    pub fn new(doc: &Document, plan_name: &str) -> State {
        State {
            format: FORMAT.into(),
            version: 1,
            plan_sha256: plan_hash(doc),
            plan: plan_name.into(),
            paths: BTreeMap::new(),
            home: None,
        }
    }

    /// The entry of path `i`, made on first use.
    pub fn path_mut(&mut self, doc: &Document, i: usize) -> &mut PathState {
        self.paths.entry(i).or_insert_with(|| PathState {
            id: doc.paths[i].id.clone(),
            length: doc.paths[i].length(),
            ..PathState::default()
        })
    }

    /// What is still to paint of path `i`: gaps of at least `min_gap` metres.
    pub fn remaining(&self, doc: &Document, i: usize, min_gap: f64) -> Vec<[f64; 2]> {
        let len = doc.paths[i].length();
        match self.paths.get(&i) {
            Some(p) => p.painted.gaps(len, min_gap),
            None => vec![[0.0, len]],
        }
    }

    /// Parses a state file's text and checks it belongs to `doc`.
    pub fn parse(text: &str, doc: &Document) -> Result<State> {
        let st: State = serde_json::from_str(text)
            .map_err(|e| Error::invalid("", format!("not a fly state file (damaged?): {e}")))?;
        if st.format != FORMAT || st.version != 1 {
            return Err(Error::invalid(
                "format",
                format!(
                    "expected {FORMAT} version 1, found {} version {}",
                    st.format, st.version
                ),
            ));
        }
        if st.plan_sha256 != plan_hash(doc) {
            return Err(Error::invalid(
                "plan_sha256",
                format!(
                    "this state belongs to another plan ({}): fly it with that plan, or remove the state file to start over",
                    if st.plan.is_empty() { "unnamed" } else { &st.plan }
                ),
            ));
        }
        for (&i, p) in &st.paths {
            let ok = doc.paths.get(i).is_some_and(|q| q.id == p.id);
            let finite = p.painted.0.iter().flatten().all(|v| v.is_finite())
                && p.open
                    .is_none_or(|o| o.from.is_finite() && o.progress.is_finite());
            if !ok || !finite {
                return Err(Error::invalid(
                    format!("paths.{i}"),
                    "does not match the plan's path (damaged state file?)",
                ));
            }
        }
        Ok(st)
    }

    /// Reads and checks a state file; errors name the file.
    pub fn load(path: &Path, doc: &Document) -> Result<State> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::read(path, e))?;
        State::parse(&text, doc).map_err(|e| e.in_file(&path.display().to_string()))
    }

    /// Writes the state atomically.
    pub fn save(&self, path: &Path) -> Result<()> {
        let mut s = serde_json::to_string_pretty(self).expect("the state serialises");
        s.push('\n');
        write_atomic(path, s.as_bytes())
    }

    /// True when every path of `picked` is painted (or skipped).
    pub fn finished(&self, doc: &Document, picked: &[usize], min_gap: f64) -> bool {
        picked.iter().all(|&i| {
            self.paths.get(&i).is_some_and(|p| p.skipped.is_some())
                || self.remaining(doc, i, min_gap).is_empty()
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::doc::{Cap, Color, Path as DocPath, Role};

    fn plan() -> Document {
        let mut d = Document::default();
        d.paths.push(DocPath::new(
            "p0",
            Role::Stroke,
            Color::BLACK,
            Cap::Thin,
            0.04,
            vec![[0.0, 1.0], [2.0, 1.0]],
        ));
        d
    }

    #[test]
    fn a_state_round_trips_through_its_file() {
        let d = plan();
        let dir = tempfile::tempdir().unwrap();
        let f = dir.path().join("s.json");
        let mut st = State::new(&d, "plan.json");
        st.path_mut(&d, 0).painted.add(0.0, 1.2);
        st.path_mut(&d, 0).open = Some(Open {
            from: 1.2,
            progress: 1.5,
            confirmed: false,
        });
        st.save(&f).unwrap();
        let back = State::load(&f, &d).unwrap();
        assert_eq!(back, st);
        // A file written before `confirmed` existed reads as confirmed.
        let mut old: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&f).unwrap()).unwrap();
        let open = old["paths"]["0"]["open"].as_object_mut().unwrap();
        assert_eq!(open.remove("confirmed"), Some(serde_json::Value::Bool(false)));
        let old = old.to_string();
        let back = State::parse(&old, &d).unwrap();
        assert!(back.paths[&0].open.unwrap().confirmed);
        assert_eq!(back.remaining(&d, 0, 0.01), vec![[1.2, 2.0]]);
        assert!(!back.finished(&d, &[0], 0.01));
    }

    #[test]
    fn another_plan_or_a_damaged_file_is_refused() {
        let d = plan();
        let st = State::new(&d, "plan.json");
        let text = serde_json::to_string(&st).unwrap();
        let mut other = plan();
        other.paths[0].points[1] = [3.0, 1.0];
        let e = State::parse(&text, &other).unwrap_err();
        assert!(e.to_string().contains("another plan"), "{e}");
        assert_eq!(e.exit_code(), 2);
        let e = State::parse(&text[..text.len() / 2], &d).unwrap_err();
        assert!(e.to_string().contains("damaged"), "{e}");
        let bad = text.replace("\"paths\":{}", "\"paths\":{\"5\":{\"id\":\"x\",\"length\":1}}");
        assert!(State::parse(&bad, &d).is_err());
    }
}
