//! `arcmap simulate` end to end: where the log goes, that it is the same
//! bytes every time and with any number of threads, that it works through a
//! real pipe into `arcmap inspect -`, and that every error is one line,
//! exit code 1 and no file left behind.

use std::io::Read;
use std::path::Path;
use std::process::{Command, Output, Stdio};

fn arcmap() -> Command {
    Command::new(env!("CARGO_BIN_EXE_arcmap"))
}

fn stderr_of(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

/// Exit code 1, exactly one line on stderr starting `arcmap: error:` and
/// containing `needle`, and nothing on stdout.
fn assert_one_error_line(out: &Output, needle: &str) {
    let err = stderr_of(out);
    assert_eq!(out.status.code(), Some(1), "stderr: {err}");
    assert_eq!(err.lines().count(), 1, "stderr: {err}");
    assert!(err.starts_with("arcmap: error: "), "stderr: {err}");
    assert!(err.contains(needle), "expected '{needle}' in: {err}");
    assert!(out.stdout.is_empty(), "stdout is not empty");
}

/// Every entry of `dir`, sorted.
fn entries(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

/// `arcmap simulate` with `args` and stdout captured (a pipe, so with no
/// `-o` the log comes out on stdout).
fn simulate_to_stdout(args: &[&str], threads: Option<usize>, cwd: &Path) -> Vec<u8> {
    let mut cmd = arcmap();
    cmd.arg("simulate").args(args).current_dir(cwd);
    if let Some(n) = threads {
        cmd.env("RAYON_NUM_THREADS", n.to_string());
    }
    let out = cmd.output().unwrap();
    assert!(out.status.success(), "stderr: {}", stderr_of(&out));
    out.stdout
}

#[test]
fn unknown_world_is_one_line_and_no_file() {
    let dir = tempfile::tempdir().unwrap();
    let out = arcmap()
        .args(["simulate", "--world", "room9", "-o", "x.mcap"])
        .current_dir(dir.path())
        .output()
        .unwrap();
    assert_one_error_line(&out, "unknown world 'room9'");
    assert!(entries(dir.path()).is_empty());
}

#[test]
fn unknown_planner_is_one_line_and_no_file() {
    let dir = tempfile::tempdir().unwrap();
    let out = arcmap()
        .args(["simulate", "--world", "room1", "--planner", "zigzag"])
        .args(["-o", "x.mcap"])
        .current_dir(dir.path())
        .output()
        .unwrap();
    assert_one_error_line(&out, "unknown planner 'zigzag'");
    assert!(entries(dir.path()).is_empty());
}

#[test]
fn missing_output_folder_is_one_line_and_not_created() {
    let dir = tempfile::tempdir().unwrap();
    let out = arcmap()
        .args(["simulate", "--world", "room1", "-o", "nowhere/x.mcap"])
        .current_dir(dir.path())
        .output()
        .unwrap();
    assert_one_error_line(&out, "output folder 'nowhere' does not exist");
    assert!(entries(dir.path()).is_empty());
}

#[test]
fn a_folder_as_output_is_one_line_and_no_file() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::create_dir(dir.path().join("logs")).unwrap();
    let out = arcmap()
        .args(["simulate", "--world", "room1", "-o", "logs"])
        .current_dir(dir.path())
        .output()
        .unwrap();
    assert_one_error_line(&out, "is a folder");
    assert!(entries(&dir.path().join("logs")).is_empty());
}

#[test]
fn output_file_is_an_echo_log_that_inspect_reads() {
    let dir = tempfile::tempdir().unwrap();
    let out = arcmap()
        .args([
            "simulate", "--world", "room1", "--seed", "3", "-o", "r1.mcap",
        ])
        .current_dir(dir.path())
        .output()
        .unwrap();
    assert!(out.status.success(), "stderr: {}", stderr_of(&out));
    assert!(
        out.stdout.is_empty(),
        "a log written to a file is not echoed"
    );
    assert_eq!(entries(dir.path()), vec!["r1.mcap"], "no temporary left");

    let set = arcmap_core::echolog::read_echo_set_file(dir.path().join("r1.mcap")).unwrap();
    assert_eq!(set.scenario.world.name, "room1");
    assert_eq!(set.scenario.planner.short_name(), "wf");
    assert_eq!(set.scenario.seed, 3);
    assert!(!set.scenario.poses.is_empty());
    assert!(!set.echoes.is_empty());

    let out = arcmap()
        .args(["inspect", "r1.mcap", "--json"])
        .current_dir(dir.path())
        .output()
        .unwrap();
    assert!(out.status.success(), "stderr: {}", stderr_of(&out));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["world"], "room1");
    assert_eq!(v["seed"], 3);
    assert_eq!(v["poses"], set.scenario.poses.len());
    assert_eq!(v["echoes"], set.echoes.len());
    assert_eq!(v["missed_firings"], set.missed_firings());
}

#[test]
fn piped_stdout_and_dash_give_the_log_and_no_file() {
    let dir = tempfile::tempdir().unwrap();
    let piped = simulate_to_stdout(&["--world", "room1"], None, dir.path());
    let dash = simulate_to_stdout(&["--world", "room1", "-o", "-"], None, dir.path());
    assert!(
        entries(dir.path()).is_empty(),
        "nothing written to the folder"
    );
    assert_eq!(piped, dash);
    let set = arcmap_core::echolog::read_echo_set(&piped[..]).unwrap();
    assert_eq!(set.scenario.seed, 0, "the default seed is 0");
    // The log on stdout is the same bytes as the log in a file.
    let out = arcmap()
        .args(["simulate", "--world", "room1", "-o", "f.mcap"])
        .current_dir(dir.path())
        .output()
        .unwrap();
    assert!(out.status.success(), "stderr: {}", stderr_of(&out));
    assert_eq!(std::fs::read(dir.path().join("f.mcap")).unwrap(), piped);
}

#[test]
fn same_seed_gives_identical_bytes_twice_and_with_1_or_2_threads() {
    let dir = tempfile::tempdir().unwrap();
    let args = ["--world", "room2", "--seed", "11"];
    let a = simulate_to_stdout(&args, Some(1), dir.path());
    let b = simulate_to_stdout(&args, Some(1), dir.path());
    let c = simulate_to_stdout(&args, Some(2), dir.path());
    assert!(!a.is_empty());
    assert_eq!(a, b, "two runs differ");
    assert_eq!(a, c, "1 and 2 threads differ");
    let other = simulate_to_stdout(&["--world", "room2", "--seed", "12"], Some(2), dir.path());
    assert_ne!(a, other, "the seed must matter");
}

#[test]
fn simulate_pipes_into_inspect() {
    let mut sim = arcmap()
        .args(["simulate", "--world", "room1", "--seed", "5"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let sim_out = sim.stdout.take().unwrap();
    let inspect = arcmap()
        .args(["inspect", "-"])
        .stdin(Stdio::from(sim_out))
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let inspected = inspect.wait_with_output().unwrap();
    let mut sim_err = String::new();
    sim.stderr
        .take()
        .unwrap()
        .read_to_string(&mut sim_err)
        .unwrap();
    assert!(sim.wait().unwrap().success(), "simulate: {sim_err}");
    assert!(
        inspected.status.success(),
        "inspect: {}",
        stderr_of(&inspected)
    );
    let text = String::from_utf8(inspected.stdout).unwrap();
    assert!(text.contains("standard input"), "{text}");
    let line = |key: &str| {
        text.lines()
            .find(|l| l.starts_with(key))
            .unwrap_or_else(|| panic!("no {key} in {text}"))
            .to_string()
    };
    assert!(line("world").ends_with("room1"));
    assert!(line("seed").ends_with('5'));
    for kind in ["  aa", "  ab", "  ba", "  bb"] {
        line(kind);
    }
    assert!(line("range (m)").contains("median"));
}

#[test]
fn every_world_simulates_with_its_default_planner() {
    let dir = tempfile::tempdir().unwrap();
    for world in arcmap_sim::WORLD_NAMES {
        let bytes = simulate_to_stdout(&["--world", world], None, dir.path());
        let set = arcmap_core::echolog::read_echo_set(&bytes[..]).unwrap();
        assert_eq!(set.scenario.world.name, world);
        assert!(!set.echoes.is_empty(), "{world} gave no echoes");
    }
}

/// With no `-o` and a terminal on stdout, the log goes to a named file and
/// stderr says so. `script` (util-linux, part of every Debian) gives the
/// command a pseudo-terminal.
#[test]
fn terminal_stdout_gets_a_named_file_instead_of_binary() {
    let dir = tempfile::tempdir().unwrap();
    let cmd = format!(
        "'{}' simulate --world room1 --seed 9",
        env!("CARGO_BIN_EXE_arcmap")
    );
    let out = Command::new("script")
        .args(["-qec", &cmd, "/dev/null"])
        .current_dir(dir.path())
        .stdin(Stdio::null())
        .output()
        .expect("`script` (util-linux) is needed to run a command on a pseudo-terminal");
    let screen = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{screen}");
    assert_eq!(entries(dir.path()), vec!["room1-wf-seed9.mcap"]);
    assert!(screen.contains("room1-wf-seed9.mcap"), "{screen}");
    assert!(!screen.contains("MCAP"), "binary reached the terminal");
    let set =
        arcmap_core::echolog::read_echo_set_file(dir.path().join("room1-wf-seed9.mcap")).unwrap();
    assert_eq!(set.scenario.seed, 9);
}

/// A folder nobody can create files in (root included): /proc.
#[cfg(target_os = "linux")]
#[test]
fn unwritable_output_location_is_one_line_and_no_file() {
    let out = arcmap()
        .args([
            "simulate",
            "--world",
            "room1",
            "-o",
            "/proc/arcmap-test.mcap",
        ])
        .output()
        .unwrap();
    assert_one_error_line(&out, "cannot write '/proc/arcmap-test.mcap'");
    assert!(!Path::new("/proc/arcmap-test.mcap").exists());
}

/// A world file (the serde form of `World`) simulates like a built-in world
/// and keeps its own name; a broken one is one error line and no log.
#[test]
fn world_files_are_simulated_and_bad_ones_refused() {
    let dir = tempfile::tempdir().unwrap();
    let mut world = arcmap_sim::rooms::room(2);
    world.name = "my-room".into();
    let path = dir.path().join("my-room.json");
    std::fs::write(&path, serde_json::to_string(&world).unwrap()).unwrap();
    let log = dir.path().join("my.mcap");
    let out = arcmap()
        .args(["simulate", "--world"])
        .arg(&path)
        .arg("-o")
        .arg(&log)
        .output()
        .unwrap();
    assert!(out.status.success(), "stderr: {}", stderr_of(&out));
    let set = arcmap_core::echolog::read_echo_set_file(&log).unwrap();
    assert_eq!(set.scenario.world.name, "my-room");
    let builtin = arcmap_sim::simulate(
        &arcmap_sim::rooms::room(2),
        &arcmap_core::PlannerKind::WallFollowing,
        &Default::default(),
        0,
    )
    .unwrap();
    assert_eq!(set.echoes, builtin.echoes);

    let bad = dir.path().join("bad.json");
    std::fs::write(&bad, "{\"name\": \"x\"").unwrap();
    let log2 = dir.path().join("bad.mcap");
    let out = arcmap()
        .args(["simulate", "--world"])
        .arg(&bad)
        .arg("-o")
        .arg(&log2)
        .output()
        .unwrap();
    assert_one_error_line(&out, "bad.json");
    assert!(!log2.exists());
}

/// A reader that stops early (`arcmap simulate | head -c 10`) ends the
/// writer quietly with exit 0, as coreutils and ripgrep do: the log is
/// larger than a pipe's buffer, so the writer is still writing when the
/// reader goes.
#[test]
fn a_reader_that_stops_early_is_not_an_error() {
    let mut child = arcmap()
        .args(["simulate", "--world", "room1", "-o", "-"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut stdout = child.stdout.take().unwrap();
    let mut first = [0u8; 10];
    stdout.read_exact(&mut first).unwrap();
    drop(stdout);
    let out = child.wait_with_output().unwrap();
    assert_eq!(out.status.code(), Some(0), "stderr: {}", stderr_of(&out));
    assert!(out.stderr.is_empty(), "stderr: {}", stderr_of(&out));
    assert_eq!(&first[..8], b"\x89MCAP0\r\n");
}

#[test]
fn bad_command_lines_are_one_error_line_and_exit_1() {
    for args in [
        vec!["simulate"],
        vec!["simulate", "--bogus"],
        vec!["simulate", "--world", "room1", "--sensor", "nope"],
        vec!["reproduce", "--seeds", "0"],
        vec!["frobnicate"],
    ] {
        let out = arcmap().args(&args).stdin(Stdio::null()).output().unwrap();
        assert_eq!(out.status.code(), Some(1), "{args:?}");
        let err = stderr_of(&out);
        assert_eq!(err.lines().count(), 1, "{args:?}: {err}");
        assert!(err.starts_with("arcmap: error: "), "{args:?}: {err}");
        assert!(out.stdout.is_empty());
    }
    // The missing argument is named on that line.
    let out = arcmap().arg("simulate").output().unwrap();
    assert!(stderr_of(&out).contains("--world"));
    // So is a negative count: clap's "unexpected argument '-1'" did not.
    for (args, flag) in [
        (
            vec!["simulate", "--world", "room1", "--seed", "-1"],
            "--seed",
        ),
        (vec!["reproduce", "--seeds", "-2"], "--seeds"),
    ] {
        let out = arcmap().args(&args).stdin(Stdio::null()).output().unwrap();
        assert_one_error_line(
            &out,
            &format!("invalid value '{}' for '{flag}", args[args.len() - 1]),
        );
    }
    // Help and version are answers, not errors.
    for flag in ["--help", "--version"] {
        let out = arcmap().arg(flag).output().unwrap();
        assert_eq!(out.status.code(), Some(0), "{flag}");
        assert!(!out.stdout.is_empty());
    }
}

#[test]
fn control_characters_from_input_are_escaped_in_errors() {
    let out = arcmap()
        .args(["simulate", "--world", "\u{1b}[2Jroom\u{7}"])
        .stdin(Stdio::null())
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    let err = stderr_of(&out);
    assert!(!err.chars().any(|c| c.is_control() && c != '\n'), "{err:?}");
    assert!(err.contains("\\u{1b}[2Jroom\\u{7}"), "{err}");
}

#[test]
fn a_missing_world_file_names_its_cause_once() {
    let out = arcmap()
        .args(["simulate", "--world", "/nonexistent/w.json"])
        .stdin(Stdio::null())
        .output()
        .unwrap();
    let err = stderr_of(&out);
    assert_eq!(err.matches("No such file").count(), 1, "{err}");
}
