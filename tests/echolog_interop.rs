//! Interoperability: an echo log written by arcmap is read by a third-party
//! reader, the Python `mcap` package (pinned in tests/requirements.txt),
//! through `tests/python/read_log.py`, both from a file (seeking reader,
//! summary section) and from a pipe (streaming reader, CRCs checked). The
//! script checks every message against the log's own JSON Schema and prints
//! a summary that must match what arcmap wrote.
//!
//! Python 3 and the package are required: CI installs them with the README's
//! test command; a missing one fails this test with the command to run.

use arcmap::core::echolog::{self, ECHO_SCHEMA_NAME, ECHO_TOPIC, FORMAT_VERSION};
use arcmap::core::{EchoSet, Firing, SensorParams};
use std::io::Write;
use std::path::Path;
use std::process::{Command, Output, Stdio};

const SCRIPT: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/python/read_log.py");
const INSTALL: &str = "python3 -m pip install -r tests/requirements.txt";

fn room1() -> EchoSet {
    let world = arcmap::sim::world_by_name("room1").unwrap();
    let planner = arcmap::sim::default_planner(&world);
    arcmap::sim::simulate(&world, &planner, &SensorParams::default(), 17).unwrap()
}

fn python(args: &[&str]) -> Command {
    let mut c = Command::new("python3");
    c.arg(SCRIPT).args(args);
    c
}

fn check_ran(out: std::io::Result<Output>) -> serde_json::Value {
    let out = out.unwrap_or_else(|e| {
        panic!("cannot run python3 ({e}): the interop test needs Python 3 and `{INSTALL}`")
    });
    let err = String::from_utf8_lossy(&out.stderr);
    match out.status.code() {
        Some(0) => {}
        Some(3) => panic!("{err}the interop test needs `{INSTALL}`"),
        _ => panic!("the Python mcap reader rejected arcmap's log:\n{err}"),
    }
    serde_json::from_slice(&out.stdout).expect("read_log.py prints one JSON object")
}

/// The summary must describe `set` exactly.
fn assert_summary_matches(v: &serde_json::Value, set: &EchoSet) {
    assert_eq!(v["topics"], serde_json::json!([ECHO_TOPIC]));
    assert_eq!(v["schema_name"], ECHO_SCHEMA_NAME);
    assert_eq!(v["schema_encoding"], "jsonschema");
    assert_eq!(v["message_encoding"], "json");
    assert_eq!(v["count"], set.echoes.len());
    for f in Firing::ALL {
        let n = set.echoes.iter().filter(|e| e.firing == f).count();
        assert_eq!(v["per_firing"][f.as_str()], n, "firing {f}");
    }
    let sum: f64 = set.echoes.iter().map(|e| e.path_length).sum();
    let py_sum = v["path_length_sum"].as_f64().unwrap();
    assert!(
        (py_sum - sum).abs() < 1e-9 * sum.max(1.0),
        "{py_sum} vs {sum}"
    );
    let s = &set.scenario;
    assert_eq!(v["world"], s.world.name.as_str());
    assert_eq!(v["planner"], s.planner.short_name());
    assert_eq!(v["seed"], s.seed.to_string());
    assert_eq!(v["arcmap_version"], s.arcmap_version.as_str());
    assert_eq!(v["format_version"], FORMAT_VERSION.to_string());
    assert_eq!(v["poses"], s.poses.len());
    assert_eq!(v["sensor_half_beamwidth"], s.sensor.half_beamwidth);
    // Field by field, bit for bit (both sides print shortest round-trip floats).
    for (key, e) in [
        ("first", set.echoes[0]),
        ("last", *set.echoes.last().unwrap()),
    ] {
        let m = &v[key];
        assert_eq!(m["time"], e.time, "{key}");
        assert_eq!(m["pair_id"], e.pair_id, "{key}");
        assert_eq!(m["firing"], e.firing.as_str(), "{key}");
        assert_eq!(
            m["transmitter"],
            serde_json::json!([e.transmitter.x, e.transmitter.y])
        );
        assert_eq!(
            m["receiver"],
            serde_json::json!([e.receiver.x, e.receiver.y])
        );
        assert_eq!(
            m["pair_position"],
            serde_json::json!([e.pair_position.x, e.pair_position.y])
        );
        assert_eq!(m["bearing"], e.bearing, "{key}");
        assert_eq!(m["half_beamwidth"], e.half_beamwidth, "{key}");
        assert_eq!(m["path_length"], e.path_length, "{key}");
    }
}

#[test]
fn python_mcap_reads_a_log_file() {
    let set = room1();
    assert!(set.echoes.len() > 100, "room1 gives a real log");
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("room1.mcap");
    echolog::write_echo_set(&set, std::fs::File::create(&path).unwrap()).unwrap();
    let v = check_ran(python(&[path.to_str().unwrap()]).output());
    assert_summary_matches(&v, &set);
}

#[test]
fn python_mcap_reads_a_log_from_a_pipe() {
    let set = room1();
    let mut child = python(&["-"])
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap_or_else(|e| {
            panic!("cannot run python3 ({e}): the interop test needs Python 3 and `{INSTALL}`")
        });
    {
        let mut stdin = child.stdin.take().unwrap();
        echolog::write_echo_set_stream(&set, &mut stdin).unwrap();
        stdin.flush().unwrap();
    }
    let v = check_ran(child.wait_with_output());
    assert_summary_matches(&v, &set);
}

#[test]
fn python_mcap_refuses_a_truncated_log() {
    let set = room1();
    let mut bytes = Vec::new();
    echolog::write_echo_set_stream(&set, &mut bytes).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("cut.mcap");
    std::fs::write(&path, &bytes[..bytes.len() / 2]).unwrap();
    let out = python(&["-"])
        .stdin(std::fs::File::open(&path).unwrap())
        .output()
        .unwrap_or_else(|e| panic!("cannot run python3 ({e}): needs `{INSTALL}`"));
    // The checker is not blind: half a log is not a log.
    assert_ne!(out.status.code(), Some(0));
    assert_ne!(
        out.status.code(),
        Some(3),
        "the mcap package is missing: `{INSTALL}`"
    );
    assert!(Path::new(SCRIPT).exists());
}
