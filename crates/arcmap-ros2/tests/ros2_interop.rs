//! Interoperability: ROS 2 bags written by a third-party implementation,
//! the Python `mcap-ros2-support` writer (pinned in tests/requirements.txt),
//! through `tests/python/write_ros2_bag.py`, imported echo by echo.
//!
//! The script computes what must come out from its motion model, not from
//! the TF samples it writes, so a wrong interpolation, composition or
//! projection shows here. Python 3 and the package are required: CI
//! installs them with the README's test command; a missing one fails these
//! tests with the command to run.

use arcmap_ros2::{import_file, ImportCounts, ImportError, ImportOptions, PoseSource};
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::Command;

const SCRIPT: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../../tests/python/write_ros2_bag.py"
);
const INSTALL: &str = "python3 -m pip install -r tests/requirements.txt";

/// Writes the scenario's bag into `dir`; returns its path and what the
/// script says must be imported.
fn write_bag(dir: &Path, scenario: &str) -> (PathBuf, Value) {
    let path = dir.join(format!("{scenario}.mcap"));
    let out = Command::new("python3")
        .arg(SCRIPT)
        .arg(scenario)
        .arg(&path)
        .output()
        .unwrap_or_else(|e| panic!("cannot run python3 ({e}): these tests need `{INSTALL}`"));
    let err = String::from_utf8_lossy(&out.stderr);
    match out.status.code() {
        Some(0) => {}
        Some(3) => panic!("{err}these tests need `{INSTALL}`"),
        _ => panic!("write_ros2_bag.py failed:\n{err}"),
    }
    let v = serde_json::from_slice(&out.stdout).expect("the script prints one JSON object");
    (path, v)
}

fn count(v: &Value, key: &str) -> usize {
    v["counts"][key]
        .as_u64()
        .unwrap_or_else(|| panic!("count {key}")) as usize
}

fn assert_counts(c: &ImportCounts, v: &Value) {
    assert_eq!(c.range_messages, count(v, "range_messages"));
    assert_eq!(c.echoes, count(v, "echoes"));
    assert_eq!(c.no_return, count(v, "no_return"));
    assert_eq!(c.too_close, count(v, "too_close"));
    assert_eq!(c.nan, count(v, "nan"));
    assert_eq!(c.out_of_limits, count(v, "out_of_limits"));
    assert_eq!(c.bad_field_of_view, count(v, "bad_field_of_view"));
    assert_eq!(c.no_pose, count(v, "no_pose"));
    assert_eq!(c.transforms, count(v, "transforms"));
    assert_eq!(
        (c.invalid, c.not_ultrasound, c.transforms_rejected),
        (0, 0, 0)
    );
    let skipped = c.no_return
        + c.too_close
        + c.nan
        + c.out_of_limits
        + c.bad_field_of_view
        + c.no_pose
        + c.invalid
        + c.not_ultrasound;
    assert_eq!(
        c.echoes + skipped,
        c.range_messages,
        "every reading counted once"
    );
}

/// Every echo where the script says, in its order.
fn assert_echoes(set: &arcmap_core::EchoSet, v: &Value) {
    let want = v["echoes"].as_array().expect("echoes");
    assert_eq!(set.echoes.len(), want.len());
    // Echo times count from the first Range reading, echo or not.
    let t0 = v["first_stamp_ns"].as_i64().unwrap();
    for (i, (e, w)) in set.echoes.iter().zip(want).enumerate() {
        let f = |k: &str| w[k].as_f64().unwrap();
        let msg = format!("echo {i}: {e:?} vs {w}");
        assert!((e.transmitter.x - f("x")).abs() < 1e-9, "{msg}");
        assert!((e.transmitter.y - f("y")).abs() < 1e-9, "{msg}");
        assert_eq!(e.transmitter, e.receiver, "{msg}");
        assert_eq!(e.transmitter, e.pair_position, "{msg}");
        assert!((e.bearing - f("bearing")).abs() < 1e-9, "{msg}");
        assert_eq!(e.path_length, 2.0 * f("range"), "{msg}");
        assert_eq!(e.half_beamwidth, f("half_beamwidth"), "{msg}");
        assert_eq!(e.firing, arcmap_core::Firing::Aa, "{msg}");
        assert_eq!(e.pair_id as usize, i, "{msg}");
        let t = (w["stamp_ns"].as_i64().unwrap() - t0) as f64 * 1e-9;
        assert!((e.time - t).abs() < 1e-12, "{msg}");
        assert!(e.validate().is_ok(), "{msg}");
    }
}

#[test]
fn a_moving_robot_with_two_sonars_imports_echo_by_echo() {
    let dir = tempfile::tempdir().unwrap();
    let (bag, v) = write_bag(dir.path(), "robot");
    let imp = import_file(&bag, &ImportOptions::default()).unwrap();
    assert_counts(&imp.counts, &v);
    // The script's special readings are all there to be counted.
    assert!(imp.counts.no_return == 1 && imp.counts.nan == 1 && imp.counts.no_pose == 1);
    assert_echoes(&imp.set, &v);
    assert_eq!(imp.provenance.fixed_frame, "odom");
    assert_eq!(imp.provenance.pose_source, PoseSource::Tf);
    assert_eq!(imp.provenance.range_topics, ["/sonar/left", "/sonar/right"]);
    // The empty world encloses every sensor and its range.
    let b = imp.set.scenario.world.bounds;
    for e in &imp.set.echoes {
        let r = e.range();
        assert!(b.min.x <= e.transmitter.x - r + 1e-12 && b.max.x >= e.transmitter.x + r - 1e-12);
        assert!(b.min.y <= e.transmitter.y - r + 1e-12 && b.max.y >= e.transmitter.y + r - 1e-12);
    }
    assert!(imp.set.scenario.world.segments.is_empty());
    assert_eq!(imp.set.scenario.poses.len(), imp.set.echoes.len());

    // Through the echo log and back: the same set.
    let log = dir.path().join("echoes.mcap");
    arcmap_core::echolog::write_echo_set_file(&imp.set, &log).unwrap();
    let back = arcmap_core::echolog::read_echo_set_file(&log).unwrap();
    assert_eq!(back, imp.set);
}

#[test]
fn one_topic_can_be_chosen() {
    let dir = tempfile::tempdir().unwrap();
    let (bag, v) = write_bag(dir.path(), "robot");
    let opts = ImportOptions {
        range_topics: vec!["/sonar/right".into()],
        fixed_frame: Some("odom".into()),
    };
    let imp = import_file(&bag, &opts).unwrap();
    let right: Vec<&Value> = v["echoes"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|e| e["topic"] == "/sonar/right")
        .collect();
    assert_eq!(imp.set.echoes.len(), right.len());
    assert_eq!(imp.counts.range_messages, 20);
    for (e, w) in imp.set.echoes.iter().zip(right) {
        assert!((e.transmitter.x - w["x"].as_f64().unwrap()).abs() < 1e-9);
        assert!((e.bearing - w["bearing"].as_f64().unwrap()).abs() < 1e-9);
    }
}

#[test]
fn a_robot_standing_still_in_a_corridor_sees_both_walls_at_their_distance() {
    let dir = tempfile::tempdir().unwrap();
    let (bag, v) = write_bag(dir.path(), "corridor");
    let imp = import_file(&bag, &ImportOptions::default()).unwrap();
    assert_counts(&imp.counts, &v);
    assert_echoes(&imp.set, &v);
    assert_eq!(
        imp.provenance.pose_source,
        PoseSource::Odometry("/odom".into())
    );
    // Each echo's arc centre lies on its wall: y = 1.3 looking left, y =
    // -0.7 looking right, at the robot's x.
    let (mut left, mut right) = (0, 0);
    for e in &imp.set.echoes {
        let tip_x = e.transmitter.x + e.range() * e.bearing.cos();
        let tip_y = e.transmitter.y + e.range() * e.bearing.sin();
        assert!((tip_x - 2.0).abs() < 1e-6, "{e:?}");
        if e.bearing > 0.0 {
            assert!((tip_y - 1.3).abs() < 1e-6, "{e:?}");
            left += 1;
        } else {
            assert!((tip_y + 0.7).abs() < 1e-6, "{e:?}");
            right += 1;
        }
    }
    assert_eq!((left, right), (10, 10));
}

#[test]
fn a_negative_field_of_view_is_a_counted_skip() {
    let dir = tempfile::tempdir().unwrap();
    let (bag, v) = write_bag(dir.path(), "negative_fov");
    let imp = import_file(&bag, &ImportOptions::default()).unwrap();
    assert_counts(&imp.counts, &v);
    assert_eq!(imp.counts.bad_field_of_view, 21);
    assert_echoes(&imp.set, &v);
}

#[test]
fn a_tf_loop_and_an_unknown_frame_are_clean_errors() {
    let dir = tempfile::tempdir().unwrap();
    let (bag, _) = write_bag(dir.path(), "loop");
    let e = import_file(&bag, &ImportOptions::default()).unwrap_err();
    assert!(matches!(e, ImportError::Frame { .. }), "{e}");
    assert!(e.to_string().contains("the TF tree has a loop"), "{e}");
    let (bag, _) = write_bag(dir.path(), "unknown_frame");
    let e = import_file(&bag, &ImportOptions::default()).unwrap_err();
    assert!(
        e.to_string()
            .contains("frame 'sonar_ghost' is not named by any transform"),
        "{e}"
    );
}

#[test]
fn every_truncation_of_a_real_bag_is_a_clean_error() {
    let dir = tempfile::tempdir().unwrap();
    let (bag, _) = write_bag(dir.path(), "robot");
    let bytes = std::fs::read(&bag).unwrap();
    // Every 97th length and the last few: no panic, a typed error.
    let lengths = (0..bytes.len())
        .step_by(97)
        .chain(bytes.len().saturating_sub(8)..bytes.len());
    for n in lengths {
        match arcmap_ros2::import(&bytes[..n], "cut", &ImportOptions::default()) {
            Err(ImportError::NotMcap(_) | ImportError::Corrupt(_)) => {}
            other => panic!("{n} of {} bytes: {other:?}", bytes.len()),
        }
    }
}
