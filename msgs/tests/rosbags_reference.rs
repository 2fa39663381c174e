//! Byte-exact CDR and definition texts against an independent implementation: the Python
//! `rosbags` package's ROS 2 Jazzy typestore (swan_msgs and people_msgs registered there from
//! their .msg files by `tests/python/rosbags_reference.py`).
//!
//! Needs the test virtual environment: `tools/python-env.sh` creates it and prints its
//! python; `SWAN_PYTHON` overrides the path. Without it this test fails (it never skips).

use std::path::{Path, PathBuf};
use std::process::Command;

use proptest::prelude::*;
use proptest::strategy::ValueTree;
use proptest::test_runner::{Config, RngAlgorithm, TestRng, TestRunner};
use serde_json::Value;
use swan_msgs::{RosMessage, decode, encode};

/// Random samples per message type.
const SAMPLES_PER_TYPE: usize = 12;

struct Sample {
    type_name: String,
    value: Value,
    cdr: Vec<u8>,
    debug: String,
    decode_debug: fn(&[u8]) -> Result<String, swan_msgs::CdrError>,
}

fn decode_debug<M: RosMessage>(bytes: &[u8]) -> Result<String, swan_msgs::CdrError> {
    decode::<M>(bytes).map(|m| format!("{m:?}"))
}

/// JSON cannot carry NaN or infinities (serde_json writes them as `null`, and no mirror has
/// an optional field, so every `null` is one): make them 0 for this cross-check. Their wire
/// form is the IEEE bit pattern either way, which the round-trip tests cover.
fn finite(value: Value) -> Value {
    match value {
        Value::Null => Value::from(0.0),
        Value::Array(items) => Value::Array(items.into_iter().map(finite).collect()),
        Value::Object(map) => Value::Object(map.into_iter().map(|(k, v)| (k, finite(v))).collect()),
        other => other,
    }
}

fn samples_of<M: RosMessage + Arbitrary + Default>(runner: &mut TestRunner, out: &mut Vec<Sample>) {
    let strategy = any::<M>();
    for _ in 0..SAMPLES_PER_TYPE {
        let generated = strategy
            .new_tree(runner)
            .expect("strategy generates")
            .current();
        let value = finite(serde_json::to_value(&generated).expect("serialisable to JSON"));
        // Read back so the Rust value is exactly what Python sees (f32 through decimal text).
        let msg: M = serde_json::from_value(value.clone()).expect("JSON reads back");
        out.push(Sample {
            type_name: M::type_name(),
            value,
            cdr: encode(&msg),
            debug: format!("{msg:?}"),
            decode_debug: decode_debug::<M>,
        });
    }
    // The default message too: empty strings and sequences are edge cases of their own.
    let msg = M::default();
    out.push(Sample {
        type_name: M::type_name(),
        value: serde_json::to_value(&msg).expect("serialisable"),
        cdr: encode(&msg),
        debug: format!("{msg:?}"),
        decode_debug: decode_debug::<M>,
    });
}

macro_rules! collect_samples {
    ($($ty:ty),* $(,)?) => {
        fn all_samples() -> Vec<Sample> {
            let mut runner = TestRunner::new_with_rng(
                Config::default(),
                TestRng::from_seed(RngAlgorithm::ChaCha, &[42; 32]),
            );
            let mut out = Vec::new();
            $(samples_of::<$ty>(&mut runner, &mut out);)*
            out
        }

        fn all_definitions() -> Vec<(String, String)> {
            vec![$((<$ty as RosMessage>::type_name(), <$ty as RosMessage>::definition())),*]
        }
    };
}
swan_msgs::for_all_messages!(collect_samples);

fn python() -> PathBuf {
    if let Some(path) = std::env::var_os("SWAN_PYTHON") {
        return PathBuf::from(path);
    }
    let venv = std::env::var_os("SWAN_VENV")
        .map(PathBuf::from)
        .unwrap_or_else(|| {
            let home = std::env::var_os("HOME").expect("HOME or SWAN_PYTHON must be set");
            Path::new(&home).join(".cache/swan/venv")
        });
    venv.join("bin/python")
}

fn run_reference(request: &Value) -> Value {
    let python = python();
    assert!(
        python.exists(),
        "the test Python {} does not exist: run `tools/python-env.sh` (it creates the virtual \
         environment with rosbags) or set SWAN_PYTHON to a python that has rosbags",
        python.display()
    );
    let dir = std::env::temp_dir().join(format!("swan-msgs-rosbags-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let request_path = dir.join("request.json");
    let response_path = dir.join("response.json");
    std::fs::write(&request_path, request.to_string()).expect("write request");
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/python/rosbags_reference.py");
    let output = Command::new(&python)
        .arg(&script)
        .arg(&request_path)
        .arg(&response_path)
        .output()
        .unwrap_or_else(|e| panic!("cannot run {}: {e}", python.display()));
    assert!(
        output.status.success(),
        "{} failed ({}):\n{}",
        script.display(),
        output.status,
        String::from_utf8_lossy(&output.stderr)
    );
    let response = std::fs::read_to_string(&response_path).expect("reference wrote a response");
    std::fs::remove_dir_all(&dir).ok();
    serde_json::from_str(&response).expect("response is JSON")
}

fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

fn unhex(text: &str) -> Vec<u8> {
    (0..text.len())
        .step_by(2)
        .map(|i| u8::from_str_radix(&text[i..i + 2], 16).expect("hex from the reference"))
        .collect()
}

#[test]
fn cdr_bytes_and_definitions_match_rosbags_jazzy() {
    let samples = all_samples();
    let definitions = all_definitions();
    let request = serde_json::json!({
        "definitions": definitions.iter().map(|(name, _)| name).collect::<Vec<_>>(),
        "samples": samples
            .iter()
            .map(|s| serde_json::json!({"type": s.type_name, "value": s.value}))
            .collect::<Vec<_>>(),
    });
    let response = run_reference(&request);

    let mut failures = Vec::new();
    for (name, ours) in &definitions {
        let theirs = response["definitions"][name]
            .as_str()
            .unwrap_or("<missing>");
        if ours != theirs {
            failures.push(format!(
                "definition of {name} differs:\n--- ours\n{ours}--- rosbags\n{theirs}"
            ));
        }
    }
    let cdr = response["cdr"].as_array().expect("cdr list");
    assert_eq!(
        cdr.len(),
        samples.len(),
        "one reference encoding per sample"
    );
    for (sample, theirs) in samples.iter().zip(cdr) {
        let theirs = unhex(theirs.as_str().expect("hex string"));
        if theirs != sample.cdr {
            failures.push(format!(
                "{} {}: bytes differ\n ours    {}\n rosbags {}",
                sample.type_name,
                sample.value,
                hex(&sample.cdr),
                hex(&theirs)
            ));
            continue;
        }
        match (sample.decode_debug)(&theirs) {
            Ok(debug) if debug == sample.debug => {}
            other => failures.push(format!(
                "{}: decoding rosbags' bytes gave {other:?}",
                sample.type_name
            )),
        }
    }
    assert!(
        failures.is_empty(),
        "{} mismatches with rosbags:\n{}",
        failures.len(),
        failures.join("\n")
    );
    // Guard against a vacuous pass: every type was checked with several samples.
    assert_eq!(samples.len(), definitions.len() * (SAMPLES_PER_TYPE + 1));
}
