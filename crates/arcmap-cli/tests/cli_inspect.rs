//! `arcmap inspect` end to end on hand-made logs (independent of the
//! simulator): the summary's numbers, `--json`, standard input, and one
//! clear error line with exit code 1 for every kind of bad input.

use arcmap_core::echolog::write_echo_set_file;
use arcmap_core::geometry::{Aabb, Segment};
use arcmap_core::world::{Scoring, World};
use arcmap_core::{Echo, EchoSet, Firing, PairPose, PlannerKind, Point2, Scenario, SensorParams};
use std::path::Path;
use std::process::{Command, Output, Stdio};

fn arcmap() -> Command {
    Command::new(env!("CARGO_BIN_EXE_arcmap"))
}

/// Three poses; firing counts aa 3, ab 1, ba 2, bb 3; ranges 0.5..1.3 m.
fn sample_set() -> EchoSet {
    let world = World {
        name: "box".into(),
        bounds: Aabb::new((0.0, 0.0), (3.0, 2.0)),
        segments: vec![Segment::new((0.0, 0.0), (3.0, 0.0))],
        solids: vec![],
        scoring: Scoring::None,
    };
    let sensor = SensorParams::default();
    let poses: Vec<PairPose> = (0..3)
        .map(|i| PairPose {
            id: i,
            position: Point2::new(1.0 + 0.1 * i as f64, 1.0),
            bearing: -std::f64::consts::FRAC_PI_2,
            time: i as f64,
        })
        .collect();
    let pattern: [(u32, Firing, f64); 9] = [
        (0, Firing::Aa, 0.5),
        (0, Firing::Ab, 0.6),
        (0, Firing::Ba, 0.7),
        (0, Firing::Bb, 0.8),
        (1, Firing::Aa, 0.9),
        (1, Firing::Bb, 1.0),
        (2, Firing::Aa, 1.1),
        (2, Firing::Ba, 1.2),
        (2, Firing::Bb, 1.3),
    ];
    let echoes = pattern
        .iter()
        .map(|&(pair, firing, range)| {
            let p = poses[pair as usize];
            let a = Point2::new(p.position.x - 0.045, p.position.y);
            let b = Point2::new(p.position.x + 0.045, p.position.y);
            let (t, r) = match firing {
                Firing::Aa => (a, a),
                Firing::Ab => (a, b),
                Firing::Ba => (b, a),
                Firing::Bb => (b, b),
            };
            Echo {
                time: p.time,
                pair_id: pair,
                firing,
                transmitter: t,
                receiver: r,
                pair_position: p.position,
                bearing: p.bearing,
                half_beamwidth: sensor.half_beamwidth,
                path_length: 2.0 * range,
            }
        })
        .collect();
    EchoSet {
        scenario: Scenario {
            world,
            planner: PlannerKind::SweepingRows,
            sensor,
            seed: 7,
            arcmap_version: arcmap_core::VERSION.to_string(),
            poses,
        },
        echoes,
    }
}

fn write_sample(dir: &Path) -> std::path::PathBuf {
    let p = dir.join("sample.mcap");
    write_echo_set_file(&sample_set(), &p).unwrap();
    p
}

/// Exit code 1, exactly one line on stderr starting `arcmap: error:`,
/// containing `needle`, and nothing on stdout.
fn assert_one_error_line(out: &Output, needle: &str) {
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "stderr: {err}");
    assert_eq!(err.lines().count(), 1, "stderr: {err}");
    assert!(err.starts_with("arcmap: error: "), "stderr: {err}");
    assert!(err.contains(needle), "expected '{needle}' in: {err}");
    assert!(out.stdout.is_empty());
}

fn field<'a>(text: &'a str, key: &str) -> &'a str {
    text.lines()
        .find_map(|l| {
            l.strip_prefix(key)
                .filter(|rest| rest.starts_with("  "))
                .map(str::trim)
        })
        .unwrap_or_else(|| panic!("no '{key}' line in:\n{text}"))
}

#[test]
fn inspect_prints_the_summary() {
    let dir = tempfile::tempdir().unwrap();
    let p = write_sample(dir.path());
    let out = arcmap().arg("inspect").arg(&p).output().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8(out.stdout).unwrap();
    assert_eq!(field(&text, "world"), "box");
    assert_eq!(field(&text, "planner"), "rows");
    assert_eq!(field(&text, "seed"), "7");
    assert_eq!(field(&text, "sensor model"), "exact");
    assert_eq!(field(&text, "arcmap version"), arcmap_core::VERSION);
    assert_eq!(field(&text, "poses"), "3");
    assert_eq!(field(&text, "echoes"), "9");
    assert_eq!(field(&text, "  aa"), "3");
    assert_eq!(field(&text, "  ab"), "1");
    assert_eq!(field(&text, "  ba"), "2");
    assert_eq!(field(&text, "  bb"), "3");
    assert_eq!(field(&text, "missed firings"), "3");
    assert_eq!(
        field(&text, "range (m)"),
        "min 0.500  median 0.900  max 1.300"
    );
}

#[test]
fn inspect_json_has_the_same_numbers() {
    let dir = tempfile::tempdir().unwrap();
    let p = write_sample(dir.path());
    let out = arcmap()
        .args(["inspect", "--json"])
        .arg(&p)
        .output()
        .unwrap();
    assert!(out.status.success());
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["world"], "box");
    assert_eq!(v["seed"], 7);
    assert_eq!(v["sensor_model"], "exact");
    assert_eq!(v["poses"], 3);
    assert_eq!(v["echoes"], 9);
    assert_eq!(v["echoes_per_firing"]["ba"], 2);
    assert_eq!(v["missed_firings"], 3);
    assert!((v["range_m"]["median"].as_f64().unwrap() - 0.9).abs() < 1e-12);
}

#[test]
fn inspect_names_the_thesis_sensor_model() {
    let out = arcmap()
        .args([
            "simulate", "--world", "room1", "--sensor", "thesis", "-o", "-",
        ])
        .output()
        .unwrap();
    assert!(out.status.success());
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("t.mcap");
    std::fs::write(&p, &out.stdout).unwrap();
    let text = arcmap().arg("inspect").arg(&p).output().unwrap();
    let text = String::from_utf8(text.stdout).unwrap();
    assert_eq!(field(&text, "sensor model"), "thesis");
}

#[test]
fn inspect_reads_standard_input() {
    let dir = tempfile::tempdir().unwrap();
    let p = write_sample(dir.path());
    let out = arcmap()
        .args(["inspect", "-"])
        .stdin(std::fs::File::open(&p).unwrap())
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8(out.stdout).unwrap();
    assert_eq!(field(&text, "log"), "standard input");
    assert_eq!(field(&text, "echoes"), "9");
}

#[test]
fn inspect_of_a_missing_file_is_one_error_line() {
    let dir = tempfile::tempdir().unwrap();
    let out = arcmap()
        .arg("inspect")
        .arg(dir.path().join("nothing.mcap"))
        .output()
        .unwrap();
    assert_one_error_line(&out, "No such file");
}

#[test]
fn inspect_of_foreign_bytes_says_not_mcap() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("picture.png");
    std::fs::write(&p, b"\x89PNG\r\n\x1a\n0000000000000000").unwrap();
    let out = arcmap().arg("inspect").arg(&p).output().unwrap();
    assert_one_error_line(&out, "not an MCAP file");
}

#[test]
fn inspect_of_empty_stdin_says_not_mcap() {
    let out = arcmap()
        .args(["inspect", "-"])
        .stdin(Stdio::null())
        .output()
        .unwrap();
    assert_one_error_line(&out, "not an MCAP file: the input is empty");
}

#[test]
fn inspect_of_a_truncated_log_says_truncated() {
    let dir = tempfile::tempdir().unwrap();
    let p = write_sample(dir.path());
    let bytes = std::fs::read(&p).unwrap();
    for cut in [9, bytes.len() / 2, bytes.len() - 1] {
        std::fs::write(&p, &bytes[..cut]).unwrap();
        let out = arcmap().arg("inspect").arg(&p).output().unwrap();
        assert_one_error_line(&out, "truncated or corrupt");
    }
}

#[test]
fn inspect_of_an_mcap_without_echoes_says_so() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("other.mcap");
    {
        let f = std::io::BufWriter::new(std::fs::File::create(&p).unwrap());
        let mut w = mcap::WriteOptions::new()
            .compression(None)
            .create(f)
            .unwrap();
        let ch = w
            .add_channel(0, "/imu", "json", &Default::default())
            .unwrap();
        w.write_to_known_channel(
            &mcap::records::MessageHeader {
                channel_id: ch,
                sequence: 0,
                log_time: 1,
                publish_time: 1,
            },
            b"{}",
        )
        .unwrap();
        w.finish().unwrap();
    }
    let out = arcmap().arg("inspect").arg(&p).output().unwrap();
    // Neither an echo log nor a bag: what the file holds (issue 9).
    assert_one_error_line(
        &out,
        "no sensor_msgs/Range or arcmap echoes: topics are /imu (no schema, json)",
    );
}
