//! Runs killed with SIGKILL at their output steps leave the old output or
//! the whole new one, never a mix, and the next run leaves no temporaries.
//!
//! The kill points come from the binary's test hook: `ARCMAP_TEST_KILL_AT=N`
//! makes it SIGKILL itself at its Nth output step (each change on disk, and
//! the middle of each file), so every point is reached deterministically.
//! Each trial writes the other variant of the command than the one in
//! place, so that an old and a new output always differ.
#![cfg(unix)]

use sha2::Digest;
use std::collections::BTreeMap;
use std::os::unix::process::ExitStatusExt;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

const BIN: &str = env!("CARGO_BIN_EXE_arcmap");
const KILL_AT: &str = "ARCMAP_TEST_KILL_AT";
const TEMP_PREFIX: &str = ".arcmap-tmp-";

/// Runs arcmap to the end and checks it succeeded.
fn run(args: &[String]) {
    let out = Command::new(BIN)
        .args(args)
        .stdin(Stdio::null())
        .output()
        .expect("run arcmap");
    assert!(
        out.status.success(),
        "arcmap {args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// Runs arcmap with the kill hook at step `at`: its pid and whether it was
/// killed (else it finished, successfully).
fn run_killed_at(args: &[String], at: u64) -> (u32, bool) {
    let child = Command::new(BIN)
        .args(args)
        .env(KILL_AT, at.to_string())
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("run arcmap");
    let pid = child.id();
    let out = child.wait_with_output().expect("wait for arcmap");
    if out.status.signal() == Some(9) {
        return (pid, true);
    }
    assert!(
        out.status.success(),
        "arcmap {args:?} at step {at}: {:?} {}",
        out.status,
        String::from_utf8_lossy(&out.stderr)
    );
    (pid, false)
}

/// What is at `path`: a file's bytes (under the name ""), a folder's files
/// by name, or nothing.
type Snapshot = Option<BTreeMap<String, Vec<u8>>>;

fn snapshot(path: &Path) -> Snapshot {
    let meta = std::fs::metadata(path).ok()?;
    let mut files = BTreeMap::new();
    if meta.is_file() {
        files.insert(String::new(), std::fs::read(path).unwrap());
        return Some(files);
    }
    for entry in std::fs::read_dir(path).unwrap() {
        let entry = entry.unwrap();
        assert!(entry.file_type().unwrap().is_file(), "{:?}", entry.path());
        let name = entry.file_name().to_string_lossy().into_owned();
        files.insert(name, std::fs::read(entry.path()).unwrap());
    }
    Some(files)
}

/// Whether `files` is one whole output set: its `report.json` parses and
/// lists every other file, by name, size and SHA-256, and nothing else is
/// there.
fn is_whole_set(files: &BTreeMap<String, Vec<u8>>) -> bool {
    let Some(report) = files.get("report.json") else {
        return false;
    };
    let Ok(report) = serde_json::from_slice::<serde_json::Value>(report) else {
        return false;
    };
    let Some(listed) = report["files"].as_array() else {
        return false;
    };
    let mut names: Vec<&str> = Vec::new();
    for f in listed {
        let (Some(name), Some(bytes), Some(sha)) = (
            f["name"].as_str(),
            f["bytes"].as_u64(),
            f["sha256"].as_str(),
        ) else {
            return false;
        };
        let Some(content) = files.get(name) else {
            return false;
        };
        let digest: String = sha2::Sha256::digest(content)
            .iter()
            .map(|b| format!("{b:02x}"))
            .collect();
        if content.len() as u64 != bytes || digest != sha {
            return false;
        }
        names.push(name);
    }
    names.len() + 1 == files.len()
}

/// The pids in the names of arcmap's temporaries in `folder`.
fn temporaries(folder: &Path) -> Vec<u32> {
    std::fs::read_dir(folder)
        .unwrap()
        .filter_map(|e| {
            let name = e.unwrap().file_name().to_string_lossy().into_owned();
            let rest = name.strip_prefix(TEMP_PREFIX)?.to_string();
            Some(
                rest.split('-')
                    .next()?
                    .parse()
                    .expect("pid in a temporary's name"),
            )
        })
        .collect()
}

/// What the trials saw.
#[derive(Debug, Default, PartialEq, Eq)]
struct Seen {
    kills: usize,
    old_kept: usize,
    new_whole: usize,
    temporaries_left: usize,
}

/// Kills a run of one of `variants` (the one `target` does not hold) at
/// each step of `schedule` and then at every later step until a run
/// finishes. After each run, `target` must be
/// what it was before or the whole new output (`is_new`), and the only
/// temporaries beside it the last run's: every older one is gone. The run
/// that finishes leaves none.
fn kill_at_steps(
    target: &Path,
    variants: &[Vec<String>; 2],
    schedule: &[u64],
    is_new: impl Fn(usize, &BTreeMap<String, Vec<u8>>) -> bool,
) -> Seen {
    let folder = target.parent().unwrap();
    run(&variants[0]);
    let mut seen = Seen::default();
    let mut at = schedule[0];
    let mut next = 1;
    // The variant `target` holds; each trial writes the other.
    let mut current = 0;
    loop {
        let variant = 1 - current;
        let before = snapshot(target);
        let (pid, killed) = run_killed_at(&variants[variant], at);
        let after = snapshot(target);
        if after == before {
            seen.old_kept += 1;
        } else {
            let files = after
                .as_ref()
                .unwrap_or_else(|| panic!("step {at}: output gone"));
            assert!(
                is_new(variant, files),
                "step {at}: neither the old output nor the new one"
            );
            seen.new_whole += 1;
            current = variant;
        }
        let temps = temporaries(folder);
        assert!(
            temps.iter().all(|&p| p == pid),
            "step {at}: an earlier run's temporaries remain: {temps:?} (this run: {pid})"
        );
        seen.temporaries_left += usize::from(!temps.is_empty());
        if !killed {
            assert_eq!(temps, Vec::<u32>::new(), "a finished run left temporaries");
            break;
        }
        seen.kills += 1;
        at = match schedule.get(next) {
            Some(&s) => s,
            None => at + 1,
        };
        next += 1;
        assert!(
            at < 100,
            "still killed at step {at}: the run never finishes"
        );
    }
    seen
}

fn strings(args: &[&str]) -> Vec<String> {
    args.iter().map(|s| s.to_string()).collect()
}

fn path_str(p: &Path) -> String {
    p.to_str().unwrap().to_string()
}

/// Room 1 with wall following, seeds 0 and 1, in `dir`.
fn room1_logs(dir: &Path) -> [PathBuf; 2] {
    [0, 1].map(|seed| {
        let p = dir.join(format!("room1-seed{seed}.mcap"));
        run(&strings(&[
            "simulate",
            "--world",
            "room1",
            "--seed",
            &seed.to_string(),
            "-o",
            &path_str(&p),
        ]));
        p
    })
}

#[test]
fn simulate_killed_at_every_step_leaves_the_old_log_or_the_new_one() {
    let inputs = tempfile::tempdir().unwrap();
    let reference = room1_logs(inputs.path()).map(|p| std::fs::read(p).unwrap());
    assert_ne!(reference[0], reference[1]);
    let dir = tempfile::tempdir().unwrap();
    let target = dir.path().join("room1.mcap");
    let variants = [0, 1].map(|seed| {
        strings(&[
            "simulate",
            "--world",
            "room1",
            "--seed",
            &seed.to_string(),
            "-o",
            &path_str(&target),
        ])
    });
    let seen = kill_at_steps(&target, &variants, &[1], |v, files| {
        files.len() == 1 && files[""] == reference[v]
    });
    // Four steps: before the temporary file, with part of the log in it,
    // with all of it, after the rename; the old log stays through the
    // first three.
    let expected = Seen {
        kills: 4,
        old_kept: 3,
        new_whole: 2,
        temporaries_left: 2,
    };
    assert_eq!(seen, expected);
}

#[test]
fn import_killed_at_every_step_leaves_the_old_log_or_the_new_one() {
    // Two ROS 2 bags from the third-party Python writer (the moving robot
    // and the still one in a corridor) import to different logs.
    let inputs = tempfile::tempdir().unwrap();
    let script = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../tests/python/write_ros2_bag.py"
    );
    let bags = ["robot", "corridor"].map(|scenario| {
        let bag = inputs.path().join(format!("{scenario}.mcap"));
        let out = Command::new("python3")
            .args([script, scenario, &path_str(&bag)])
            .output()
            .expect("python3 (needs `python3 -m pip install -r tests/requirements.txt`)");
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        bag
    });
    let reference = bags.clone().map(|bag| {
        let stem = bag.file_stem().unwrap().to_string_lossy();
        let log = inputs.path().join(format!("{stem}-log.mcap"));
        run(&strings(&[
            "import",
            &path_str(&bag),
            "-o",
            &path_str(&log),
        ]));
        std::fs::read(log).unwrap()
    });
    assert_ne!(reference[0], reference[1]);
    let dir = tempfile::tempdir().unwrap();
    let target = dir.path().join("imported.mcap");
    let variants =
        [0, 1].map(|v| strings(&["import", &path_str(&bags[v]), "-o", &path_str(&target)]));
    let seen = kill_at_steps(&target, &variants, &[1], |v, files| {
        files.len() == 1 && files[""] == reference[v]
    });
    // The same four steps as `simulate -o`: one writer for every log.
    let expected = Seen {
        kills: 4,
        old_kept: 3,
        new_whole: 2,
        temporaries_left: 2,
    };
    assert_eq!(seen, expected);
}

#[test]
fn process_killed_at_every_step_leaves_the_old_set_or_the_new_one() {
    let inputs = tempfile::tempdir().unwrap();
    let logs = room1_logs(inputs.path());
    // Different logs and methods: the sets differ in every file and in
    // their names, and both have five files.
    let args = |v: usize, out: &Path| {
        strings(&[
            "process",
            "-m",
            ["vt", "dm"][v],
            "-i",
            &path_str(&logs[v]),
            "--out",
            &path_str(out),
        ])
    };
    let reference = [0, 1].map(|v| {
        let out = inputs.path().join(format!("reference{v}"));
        run(&args(v, &out));
        let mut files = snapshot(&out).unwrap();
        assert!(is_whole_set(&files));
        // Only report.json's cpu_ms may differ between runs.
        files.remove("report.json");
        files
    });
    let dir = tempfile::tempdir().unwrap();
    let target = dir.path().join("out");
    let variants = [0, 1].map(|v| args(v, &target));
    let seen = kill_at_steps(&target, &variants, &[1], |v, files| {
        let mut rest = files.clone();
        rest.remove("report.json");
        is_whole_set(files) && rest == reference[v]
    });
    // Ten steps: before and after making the temporary folder, the middle
    // of each of the five files, before and after the swap, after the old
    // set's removal. The old set stays through the first eight; temporaries
    // are there from the second to the ninth.
    let expected = Seen {
        kills: 10,
        old_kept: 8,
        new_whole: 3,
        temporaries_left: 8,
    };
    assert_eq!(seen, expected);
}

#[test]
fn reproduce_killed_at_its_steps_leaves_the_old_set_or_the_new_one() {
    let dir = tempfile::tempdir().unwrap();
    let target = dir.path().join("reproduction");
    // Eight sheets, fourteen charts, tables.md and report.json; the CPU
    // times they print make every run's set differ from the last.
    let variants =
        [(), ()].map(|_| strings(&["reproduce", "--seeds", "1", "--out", &path_str(&target)]));
    // A reproduction takes seconds in the debug profile, so not every step
    // (process's test takes each): the empty temporary folder, mid-way
    // through the sheets, then every step from the whole new set on (before
    // the swap, after it, after the old set's removal, the end).
    let seen = kill_at_steps(&target, &variants, &[2, 8, 27], |_, files| {
        is_whole_set(files) && files.len() == 24
    });
    let expected = Seen {
        kills: 5,
        old_kept: 3,
        new_whole: 3,
        temporaries_left: 4,
    };
    assert_eq!(seen, expected);
}

/// `process --nav2 DIR --mcap FILE` killed at every step: each of the two
/// ROS outputs is the old one or the whole new one, whatever the others.
#[test]
fn process_with_ros_outputs_killed_at_every_step_leaves_each_old_or_whole() {
    let inputs = tempfile::tempdir().unwrap();
    let logs = room1_logs(inputs.path());
    let args = |v: usize, out: &Path, nav2: &Path, mcap: &Path| {
        strings(&[
            "process",
            "-m",
            ["vt", "dm"][v],
            "-i",
            &path_str(&logs[v]),
            "--out",
            &path_str(out),
            "--nav2",
            &path_str(nav2),
            "--mcap",
            &path_str(mcap),
        ])
    };
    let reference = [0, 1].map(|v| {
        let d = inputs.path().join(format!("reference{v}"));
        std::fs::create_dir(&d).unwrap();
        let (nav2, mcap) = (d.join("nav2"), d.join("maps.mcap"));
        run(&args(v, &d.join("out"), &nav2, &mcap));
        let nav2 = snapshot(&nav2).unwrap();
        assert!(is_whole_set(&nav2));
        (nav2, snapshot(&mcap).unwrap())
    });
    for watch_nav2 in [true, false] {
        let dir = tempfile::tempdir().unwrap();
        let (out, nav2, mcap) = (
            dir.path().join("out"),
            dir.path().join("nav2"),
            dir.path().join("maps.mcap"),
        );
        let variants = [0, 1].map(|v| args(v, &out, &nav2, &mcap));
        let target = if watch_nav2 { &nav2 } else { &mcap };
        let seen = kill_at_steps(target, &variants, &[1], |v, files| {
            let want = if watch_nav2 {
                &reference[v].0
            } else {
                &reference[v].1
            };
            files == want
        });
        // Killed before its turn and after it: the old output kept, and
        // the whole new one.
        assert!(seen.kills > 10, "{seen:?}");
        assert!(seen.old_kept > 1 && seen.new_whole > 1, "{seen:?}");
    }
}
