//! Every document the tools write, and every document shipped in examples/ and tests/fixtures/,
//! conforms to docs/path-document.schema.json.

use crate::common;

use common::{root, stage};
use serde_json::{Value, json};
use std::collections::BTreeSet;
use std::path::Path;

fn validator() -> jsonschema::Validator {
    let text = std::fs::read_to_string(root().join("docs/path-document.schema.json")).unwrap();
    let schema: Value = serde_json::from_str(&text).expect("the schema is JSON");
    jsonschema::validator_for(&schema).expect("the schema is a valid JSON Schema")
}

fn assert_conforms(v: &jsonschema::Validator, doc: &Value, what: &str) {
    let errors: Vec<String> = v
        .iter_errors(doc)
        .map(|e| format!("{}: {e}", e.instance_path))
        .collect();
    assert!(
        errors.is_empty(),
        "{what} does not conform to the schema:\n{}",
        errors.join("\n")
    );
}

#[test]
fn every_stage_of_the_pipeline_writes_schema_valid_documents() {
    let v = validator();
    let args = common::harbour_args(&[]);
    let argv: Vec<&str> = args.iter().map(String::as_str).collect();
    let mut doc = stage(env!("CARGO_BIN_EXE_svg2paths"), &argv, b"");
    let stages: [(&str, &[&str]); 5] = [
        (env!("CARGO_BIN_EXE_split-corners"), &[]),
        (env!("CARGO_BIN_EXE_infill"), &[]),
        (env!("CARGO_BIN_EXE_sort-paths"), &[]),
        (env!("CARGO_BIN_EXE_extend-paths"), &[]),
        (env!("CARGO_BIN_EXE_plan-spray"), &[]),
    ];
    assert_conforms(&v, &serde_json::from_slice(&doc).unwrap(), "svg2paths output");
    for (bin, args) in stages {
        doc = stage(bin, args, &doc);
        let name = Path::new(bin).file_name().unwrap().to_string_lossy().into_owned();
        let value: Value = serde_json::from_slice(&doc).unwrap();
        assert_conforms(&v, &value, &format!("{name} output"));
    }
    let plan: Value = serde_json::from_slice(&doc).unwrap();
    assert!(plan["paths"].as_array().is_some_and(|p| !p.is_empty()));
    assert!(plan["flights"].as_array().is_some_and(|f| !f.is_empty()));
    let (_dir, plan_file) = common::temp_file("plan.json", &doc);
    let (_dir2, bad) = common::temp_file("bad.txt", b"0\n");
    let patch = stage(
        env!("CARGO_BIN_EXE_erase"),
        &[
            "--segments",
            &bad.display().to_string(),
            &plan_file.display().to_string(),
        ],
        b"",
    );
    assert_conforms(&v, &serde_json::from_slice(&patch).unwrap(), "erase output");
}

#[test]
fn shipped_documents_conform() {
    let v = validator();
    let mut checked = 0;
    let mut stack = vec![root().join("examples"), root().join("tests/fixtures")];
    while let Some(dir) = stack.pop() {
        let Ok(rd) = std::fs::read_dir(&dir) else { continue };
        for e in rd.flatten() {
            let p = e.path();
            if p.is_dir() {
                stack.push(p);
            } else if p.extension().is_some_and(|x| x == "json") {
                let Ok(value) = serde_json::from_str::<Value>(&std::fs::read_to_string(&p).unwrap()) else {
                    continue; // deliberately broken fixtures
                };
                let is_doc = value.get("format").and_then(Value::as_str) == Some("muralist/paths");
                let meant_bad = p.to_string_lossy().contains("bad");
                if is_doc && !meant_bad {
                    assert_conforms(&v, &value, &p.display().to_string());
                    checked += 1;
                }
            }
        }
    }
    eprintln!("schema: {checked} shipped documents checked");
}

/// A valid document that sets every typed field: one path of each kind of `erases`, a region,
/// a flight, a wall and a history entry.
fn full() -> Value {
    json!({
        "format": "muralist/paths", "version": 1, "units": "m",
        "wall": {"width": 10.0, "height": 5.0, "origin_height": 0.5, "background": "#f2efe9"},
        "history": [{"tool": "svg2paths", "version": "0.1.0", "args": ["--width", "10"]}],
        "regions": [{"id": "r0", "color": "#00aa00", "fill_rule": "evenodd", "source": "sea", "layer": 0,
                     "rings": [[[5.0, 1.0], [6.0, 1.0], [6.0, 2.0]]]}],
        "paths": [
            {"id": "p0", "role": "stroke", "color": "#aa2200", "cap": "thin", "width": 0.03,
             "points": [[1.0, 1.0], [2.0, 1.0], [1.0, 1.0]], "closed": true,
             "lead_in": [[0.7, 1.0], [1.0, 1.0]], "lead_out": [[1.0, 1.0], [1.3, 1.0]],
             "speed": 0.6, "spray": {"on": 0.21, "off": 2.21, "latency": 0.15, "close_latency": 0.1},
             "source": "gull", "layer": 1, "joined": ["p0", "p3"]},
            {"id": "e0", "role": "erase", "color": "#f2efe9", "cap": "wide", "width": 0.1,
             "points": [[1.0, 2.0], [2.0, 2.0]],
             "erases": {"path": "p9", "index": 9, "from": 0.4, "to": 0.95, "line": 2}},
            {"id": "e1", "role": "erase", "color": "#f2efe9", "cap": "wide", "width": 0.15,
             "points": [[1.0, 3.0], [2.0, 3.0]], "erases": {"box": [1.0, 2.9, 2.0, 3.1]}},
            {"id": "f0", "role": "stroke", "color": "#aa2200", "cap": "thin", "width": 0.03,
             "points": [[1.0, 4.0], [2.0, 4.0]],
             "repaints": {"path": "p9", "index": 9, "from": 0.4, "to": 0.95}}
        ],
        "flights": [{"paths": [0, 1], "color": "#aa2200", "paint_g": 12.5, "time_s": 300.0,
                     "can": 1, "fresh_can": true, "limit": "colour"},
                    {"paths": [1, 3], "color": "#f2efe9", "paint_g": 3.0, "time_s": 100.0},
                    {"paths": [3, 4], "color": "#aa2200", "paint_g": 1.0, "time_s": 60.0,
                     "can": 1, "fresh_can": false, "limit": "last"}]
    })
}

/// One rule broken: `edit` applied to [`full`].
type Case = (&'static str, fn(&mut Value));

/// Documents that break one documented rule each; the schema and the reader must both refuse
/// every one (and both accept [`full`]).
fn broken() -> Vec<Case> {
    vec![
        ("version 2", |d| d["version"] = json!(2)),
        ("units mm", |d| d["units"] = json!("mm")),
        ("a colour name", |d| d["paths"][0]["color"] = json!("red")),
        ("one point", |d| d["paths"][3]["points"] = json!([[0, 0]])),
        ("a 3-number point", |d| {
            d["paths"][3]["points"][0] = json!([0, 0, 1])
        }),
        ("a coordinate beyond 100 km", |d| {
            d["paths"][3]["points"][0] = json!([2e5, 0])
        }),
        ("zero width", |d| d["paths"][3]["width"] = json!(0)),
        ("absurd width", |d| d["paths"][3]["width"] = json!(1e6)),
        ("negative speed", |d| d["paths"][0]["speed"] = json!(-1)),
        ("unknown role", |d| d["paths"][3]["role"] = json!("paint")),
        ("unknown cap", |d| d["paths"][3]["cap"] = json!("fat")),
        ("empty id", |d| d["paths"][3]["id"] = json!("")),
        ("closed not a boolean", |d| d["paths"][0]["closed"] = json!("yes")),
        ("a one-point lead-in", |d| {
            d["paths"][0]["lead_in"] = json!([[1.0, 1.0]])
        }),
        ("negative spray.on", |d| d["paths"][0]["spray"]["on"] = json!(-1)),
        ("spray without latency", |d| {
            d["paths"][0]["spray"].as_object_mut().unwrap().remove("latency");
        }),
        ("negative close_latency", |d| {
            d["paths"][0]["spray"]["close_latency"] = json!(-5)
        }),
        ("close_latency a string", |d| {
            d["paths"][0]["spray"]["close_latency"] = json!("fast")
        }),
        ("a numeric source", |d| d["paths"][0]["source"] = json!(5)),
        ("an empty source", |d| d["paths"][0]["source"] = json!("")),
        ("a numeric region source", |d| {
            d["regions"][0]["source"] = json!(5)
        }),
        ("a negative layer", |d| d["paths"][0]["layer"] = json!(-1)),
        ("a fractional layer", |d| d["paths"][0]["layer"] = json!(1.5)),
        ("a layer as a string", |d| d["paths"][0]["layer"] = json!("top")),
        ("a region layer beyond 32 bits", |d| {
            d["regions"][0]["layer"] = json!(5_000_000_000u64)
        }),
        ("joined not strings", |d| d["paths"][0]["joined"] = json!([1, 2])),
        ("joined an empty id", |d| d["paths"][0]["joined"] = json!([""])),
        ("erases without index", |d| {
            d["paths"][1]["erases"].as_object_mut().unwrap().remove("index");
        }),
        ("erases a negative from", |d| {
            d["paths"][1]["erases"]["from"] = json!(-0.5)
        }),
        ("erases a line 0", |d| d["paths"][1]["erases"]["line"] = json!(0)),
        ("erases a 3-number box", |d| {
            d["paths"][2]["erases"]["box"] = json!([1, 2, 3])
        }),
        ("erases a string", |d| d["paths"][2]["erases"] = json!("p0")),
        ("repaints without path", |d| {
            d["paths"][3]["repaints"].as_object_mut().unwrap().remove("path");
        }),
        ("a ring of two points", |d| {
            d["regions"][0]["rings"] = json!([[[0, 0], [1, 1]]])
        }),
        ("no rings", |d| d["regions"][0]["rings"] = json!([])),
        ("unknown fill rule", |d| {
            d["regions"][0]["fill_rule"] = json!("winding")
        }),
        ("a negative wall width", |d| d["wall"]["width"] = json!(-1)),
        ("a wall colour name", |d| d["wall"]["background"] = json!("white")),
        ("a history entry without tool", |d| {
            d["history"][0].as_object_mut().unwrap().remove("tool");
        }),
        ("a one-number flight range", |d| {
            d["flights"][0]["paths"] = json!([0])
        }),
        ("negative paint", |d| d["flights"][0]["paint_g"] = json!(-1)),
        ("negative flight time", |d| d["flights"][0]["time_s"] = json!(-3)),
        ("can 0", |d| d["flights"][0]["can"] = json!(0)),
        ("fresh_can a string", |d| {
            d["flights"][0]["fresh_can"] = json!("yes")
        }),
        ("unknown limit", |d| d["flights"][0]["limit"] = json!("fuel")),
        ("paths not an array", |d| d["paths"] = json!({})),
        ("an empty region source", |d| {
            d["regions"][0]["source"] = json!("")
        }),
        ("can beyond 32 bits", |d| {
            d["flights"][0]["can"] = json!(5_000_000_000u64)
        }),
        ("a null speed", |d| d["paths"][0]["speed"] = json!(null)),
        ("a null source", |d| d["paths"][0]["source"] = json!(null)),
        ("a null layer", |d| d["paths"][0]["layer"] = json!(null)),
        ("a null lead-in", |d| d["paths"][0]["lead_in"] = json!(null)),
        ("a null spray", |d| d["paths"][0]["spray"] = json!(null)),
        ("a null close_latency", |d| {
            d["paths"][0]["spray"]["close_latency"] = json!(null)
        }),
        ("a null erases", |d| d["paths"][1]["erases"] = json!(null)),
        ("a null line", |d| d["paths"][1]["erases"]["line"] = json!(null)),
        ("a null region layer", |d| d["regions"][0]["layer"] = json!(null)),
        ("a null wall", |d| d["wall"] = json!(null)),
        ("a null wall width", |d| d["wall"]["width"] = json!(null)),
        ("a null background", |d| d["wall"]["background"] = json!(null)),
        ("a null can", |d| d["flights"][0]["can"] = json!(null)),
        ("a null fresh_can", |d| d["flights"][0]["fresh_can"] = json!(null)),
        ("a null limit", |d| d["flights"][0]["limit"] = json!(null)),
        ("a fractional flight range", |d| {
            d["flights"][0]["paths"] = json!([0, 1.5])
        }),
        ("a fractional erased index", |d| {
            d["paths"][1]["erases"]["index"] = json!(9.5)
        }),
    ]
}

/// Documents that differ from [`full`] only in how they write a value both the schema and the
/// reader accept: integers with a zero fraction (JSON Schema counts `1.0` as an integer).
fn equivalent() -> Vec<Case> {
    vec![
        ("version 1.0", |d| d["version"] = json!(1.0)),
        ("layer 1.0", |d| d["paths"][0]["layer"] = json!(1.0)),
        ("region layer 0.0", |d| d["regions"][0]["layer"] = json!(0.0)),
        ("erased index 9.0", |d| {
            d["paths"][1]["erases"]["index"] = json!(9.0)
        }),
        ("line 2.0", |d| d["paths"][1]["erases"]["line"] = json!(2.0)),
        ("can 1.0", |d| d["flights"][0]["can"] = json!(1.0)),
        ("flight range [0.0, 1.0]", |d| {
            d["flights"][0]["paths"] = json!([0.0, 1.0])
        }),
    ]
}

#[test]
fn the_schema_and_the_reader_accept_integers_written_with_a_zero_fraction() {
    let v = validator();
    let want = muralist::doc::read_str(&full().to_string()).unwrap();
    for (name, edit) in equivalent() {
        let mut d = full();
        edit(&mut d);
        let text = d.to_string();
        assert!(v.is_valid(&d), "the schema refuses {name}: {text}");
        let got = muralist::doc::read_str(&text).unwrap_or_else(|e| panic!("the reader refuses {name}: {e}"));
        assert_eq!(got, want, "{name} reads as another document");
    }
}

#[test]
fn the_schema_and_the_reader_refuse_the_same_broken_documents() {
    let v = validator();
    let good = full();
    assert_conforms(&v, &good, "the full document");
    muralist::doc::read_str(&good.to_string()).expect("the reader accepts the full document");
    for (name, edit) in broken() {
        let mut d = full();
        edit(&mut d);
        let text = d.to_string();
        assert!(!v.is_valid(&d), "the schema accepts {name}: {text}");
        let e = muralist::doc::read_str(&text).expect_err(&format!("the reader accepts {name}: {text}"));
        assert_eq!(e.exit_code(), 2, "{name}");
    }
}

/// The keys of a JSON object.
fn keys(v: &Value) -> BTreeSet<String> {
    v.as_object()
        .map(|o| o.keys().cloned().collect())
        .unwrap_or_default()
}

#[test]
fn the_schema_describes_exactly_the_typed_fields() {
    // The full document read into the types and written back sets every typed field; the
    // schema's properties of each object must be exactly those.
    let doc = muralist::doc::read_str(&full().to_string()).unwrap();
    let written: Value = serde_json::from_str(&muralist::doc::write_string(&doc)).unwrap();
    let text = std::fs::read_to_string(root().join("docs/path-document.schema.json")).unwrap();
    let schema: Value = serde_json::from_str(&text).unwrap();
    let defs = &schema["$defs"];
    let path_keys: BTreeSet<String> = written["paths"]
        .as_array()
        .unwrap()
        .iter()
        .flat_map(keys)
        .collect();
    let cover_keys: BTreeSet<String> = written["paths"]
        .as_array()
        .unwrap()
        .iter()
        .filter_map(|p| p.get("erases").or(p.get("repaints")))
        .flat_map(keys)
        .collect();
    let schema_cover: BTreeSet<String> = keys(&defs["covers"]["then"]["properties"])
        .union(&keys(&defs["covers"]["else"]["properties"]))
        .cloned()
        .collect();
    let pairs = [
        ("document", keys(&written), keys(&schema["properties"])),
        ("wall", keys(&written["wall"]), keys(&defs["wall"]["properties"])),
        (
            "history",
            keys(&written["history"][0]),
            keys(&defs["history"]["properties"]),
        ),
        (
            "region",
            keys(&written["regions"][0]),
            keys(&defs["region"]["properties"]),
        ),
        ("path", path_keys, keys(&defs["path"]["properties"])),
        (
            "spray",
            keys(&written["paths"][0]["spray"]),
            keys(&defs["path"]["properties"]["spray"]["properties"]),
        ),
        ("erases", cover_keys, schema_cover),
        (
            "flight",
            keys(&written["flights"][0]),
            keys(&defs["flight"]["properties"]),
        ),
    ];
    let format_md = std::fs::read_to_string(root().join("docs/format.md")).unwrap();
    for (what, typed, described) in pairs {
        assert_eq!(
            typed, described,
            "{what}: typed fields (left) and schema properties (right) differ"
        );
        for field in &typed {
            assert!(
                format_md.contains(&format!("`{field}`")),
                "docs/format.md does not describe the {what} field `{field}`"
            );
        }
    }
}

#[test]
fn the_schema_rejects_what_the_reader_rejects() {
    let v = validator();
    let bad = [
        r##"{"format":"muralist/paths","version":2,"units":"m"}"##,
        r##"{"format":"muralist/paths","version":1,"units":"m","paths":[{"id":"a","role":"stroke","color":"red","cap":"thin","width":0.1,"points":[[0,0],[1,1]]}]}"##,
        r##"{"format":"muralist/paths","version":1,"units":"m","paths":[{"id":"a","role":"stroke","color":"#ff0000","cap":"thin","width":0.1,"points":[[0,0]]}]}"##,
        r##"{"format":"muralist/paths","version":1,"units":"m","regions":[{"id":"r","color":"#ff0000","fill_rule":"nonzero","rings":[[[0,0],[1,1]]]}]}"##,
    ];
    for text in bad {
        let value: Value = serde_json::from_str(text).unwrap();
        assert!(!v.is_valid(&value), "the schema accepts {text}");
        assert!(
            muralist::doc::read_str(text).is_err(),
            "the reader accepts {text}"
        );
    }
}
