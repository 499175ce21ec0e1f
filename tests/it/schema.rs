//! Every document the tools write, and every document shipped in examples/ and tests/fixtures/,
//! conforms to docs/path-document.schema.json.

use crate::common;

use common::{root, run};
use serde_json::Value;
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

fn stage(bin: &str, args: &[&str], input: &[u8]) -> Vec<u8> {
    let out = run(bin, args, input);
    assert!(
        out.status.success(),
        "{bin}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    out.stdout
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
