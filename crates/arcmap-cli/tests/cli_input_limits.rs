//! End-to-end tests of what input may ask for. `--max-memory`: a budget
//! small enough to trip on an ordinary room refuses the run before
//! allocating, with one error line that says what was asked, how many bytes
//! and how to raise it, exit 1 and nothing written; a budget above the
//! estimate lets the same run through. A duplicated echo: accepted, with a
//! warning on stderr and in report.json.

mod common;
use common::{arcmap, scratch};
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

fn path(name: &str) -> PathBuf {
    scratch().join(name)
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// Room 1 with wall following, seed 0 (default budget).
fn room1_log() -> &'static Path {
    static LOG: OnceLock<PathBuf> = OnceLock::new();
    LOG.get_or_init(|| {
        let p = path("room1.mcap");
        let out = arcmap(&["simulate", "--world", "room1", "-o", s(&p)]);
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        p
    })
}

/// Runs `args`, which must fail on the budget: exit 1, one line naming
/// `asked`, a byte count and `--max-memory`, and nothing at `output`.
fn refused(args: &[&str], asked: &str, output: &Path) {
    let out = arcmap(args);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{args:?}: {err}");
    assert_eq!(err.lines().count(), 1, "one line expected: {err}");
    assert!(err.starts_with("arcmap: error: "), "{err}");
    assert!(err.contains(asked), "{err} should say {asked}");
    assert!(err.contains(" bytes)"), "{err} should give the bytes");
    assert!(err.contains("over the memory budget of "), "{err}");
    assert!(err.contains("raise it with --max-memory"), "{err}");
    assert!(!output.exists(), "{} was written", output.display());
}

#[test]
fn process_of_a_room_over_budget_is_refused_and_above_it_runs() {
    let out = path("process-1m");
    refused(
        &[
            "process",
            "-i",
            s(room1_log()),
            "--max-memory",
            "1M",
            "--out",
            s(&out),
        ],
        "processing a grid of 860 x 710 cells",
        &out,
    );
    // The flag is global: before the subcommand too.
    refused(
        &[
            "--max-memory",
            "1024K",
            "process",
            "-i",
            s(room1_log()),
            "--out",
            s(&out),
        ],
        "860 x 710",
        &out,
    );
    let run = arcmap(&[
        "process",
        "-i",
        s(room1_log()),
        "-m",
        "all",
        "--max-memory",
        "64M",
        "--out",
        s(&out),
    ]);
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    assert!(out.join("report.json").is_file());
    assert!(out.join("bu.png").is_file());
}

#[test]
fn reproduce_over_budget_is_refused_before_any_output() {
    let out = path("reproduce-1m");
    refused(
        &[
            "reproduce",
            "--seeds",
            "1",
            "--max-memory",
            "1M",
            "--out",
            s(&out),
        ],
        "processing a grid of",
        &out,
    );
}

#[test]
fn the_thesis_sensor_raster_of_a_big_world_is_refused_before_allocation() {
    // office4x4 is 200 m a side: 20000 x 20000 cells of 1 cm, 50 MB of bits.
    let log = path("office4x4.mcap");
    refused(
        &[
            "simulate", "--world", "office4x4", "--sensor", "thesis", "--max-memory", "1M", "-o",
            s(&log),
        ],
        "the thesis sensor's raster of world 'office4x4' (20000 x 20000 cells of 0.01 m) would take 47.7 MiB (50000000 bytes)",
        &log,
    );
}

/// An 8-bit grey PNG of `side` x `side` pixels, all zero votes.
fn zeros_png(side: u32) -> Vec<u8> {
    let img = image::GrayImage::new(side, side);
    let mut bytes = std::io::Cursor::new(Vec::new());
    img.write_to(&mut bytes, image::ImageFormat::Png).unwrap();
    bytes.into_inner()
}

#[test]
fn a_picture_over_budget_is_refused_from_its_header() {
    let png = zeros_png(1000);
    let full = path("votes-1000.png");
    std::fs::write(&full, &png).unwrap();
    // Signature and IHDR only: no pixel data at all. The refusal comes from
    // the header, before decoding (which would fail on this file).
    let header = path("votes-1000-header.png");
    std::fs::write(&header, &png[..33]).unwrap();
    let out = path("votes-1m");
    for p in [&full, &header] {
        refused(
            &[
                "process",
                "--votes",
                s(p),
                "-m",
                "vt",
                "--max-memory",
                "1M",
                "--out",
                s(&out),
            ],
            "decoding a vote-grid PNG of 1000 x 1000 pixels would take 5.7 MiB (6000000 bytes)",
            &out,
        );
    }
    // Decoded within budget, the run on its grid is checked too.
    refused(
        &[
            "process",
            "--votes",
            s(&full),
            "-m",
            "vt",
            "--max-memory",
            "7M",
            "--out",
            s(&out),
        ],
        "processing a grid of 1000 x 1000 cells",
        &out,
    );
    let run = arcmap(&["process", "--votes", s(&full), "-m", "vt", "--out", s(&out)]);
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    assert!(out.join("vt.png").is_file());
}

fn report(dir: &Path) -> serde_json::Value {
    serde_json::from_slice(&std::fs::read(dir.join("report.json")).unwrap()).unwrap()
}

#[test]
fn a_duplicated_echo_is_processed_with_a_warning_on_stderr_and_in_the_report() {
    let mut set = arcmap_core::echolog::read_echo_set_file(room1_log()).unwrap();
    assert!(
        set.duplicate_echoes().is_empty(),
        "a simulated log repeats nothing"
    );
    let n = set.echoes.len();
    let again = set.echoes[10];
    set.echoes.insert(11, again);
    // One bit off is another reading, not a repeat.
    let mut near = set.echoes[20];
    near.path_length = f64::from_bits(near.path_length.to_bits() + 1);
    set.echoes.push(near);
    // Every repeat, in order of the repeats, each with its first occurrence.
    let mut many = set.clone();
    for k in [3, 1, 3] {
        many.echoes.push(many.echoes[k]);
    }
    let len = many.echoes.len();
    assert_eq!(
        many.duplicate_echoes(),
        vec![(10, 11), (3, len - 3), (1, len - 2), (3, len - 1)]
    );
    let dup_log = path("room1-duplicate.mcap");
    arcmap_core::echolog::write_echo_set_file(&set, &dup_log).unwrap();

    let clean = path("dup-clean");
    let run = arcmap(&[
        "process",
        "-i",
        s(room1_log()),
        "-m",
        "vt",
        "--out",
        s(&clean),
    ]);
    assert!(run.status.success());
    assert!(!String::from_utf8_lossy(&run.stderr).contains("warning"));
    assert_eq!(report(&clean)["warnings"], serde_json::json!([]));

    let out = path("dup");
    let run = arcmap(&["process", "-i", s(&dup_log), "-m", "vt", "--out", s(&out)]);
    let err = String::from_utf8_lossy(&run.stderr);
    assert!(run.status.success(), "{err}");
    let warnings: Vec<&str> = err
        .lines()
        .filter(|l| l.starts_with("arcmap: warning: "))
        .collect();
    assert_eq!(warnings.len(), 1, "{err}");
    assert!(
        warnings[0].contains("1 echo(es) repeat an earlier echo exactly"),
        "{err}"
    );
    assert!(warnings[0].contains("echo 11 repeats echo 10"), "{err}");
    let r = report(&out);
    let listed = r["warnings"].as_array().unwrap();
    assert_eq!(listed.len(), 1);
    assert_eq!(
        format!("arcmap: warning: {}", listed[0].as_str().unwrap()),
        warnings[0]
    );
    // Processed as given: the repeat (and the near one) are arcs too.
    assert_eq!(r["scenario"]["echoes"].as_u64(), Some(n as u64 + 2));
    assert_eq!(
        r["arcs"]["count"].as_u64().unwrap(),
        report(&clean)["arcs"]["count"].as_u64().unwrap() + 2
    );
}
