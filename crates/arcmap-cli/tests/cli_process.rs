//! End-to-end tests of `arcmap process`: files written, pictures upright and
//! of the right size, the report's fields, determinism across thread counts,
//! MATLAB semantics on vote-grid pictures, and every error case.

mod common;
use common::{arcmap, scratch, BIN};

use image::{ImageBuffer, Luma};
use serde_json::Value;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::sync::OnceLock;

const METHODS: [&str; 7] = ["vt", "mp", "dm", "atm", "bu", "pm", "tbf"];

fn ok(out: &Output) {
    assert!(
        out.status.success(),
        "arcmap failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// Room 1 with wall following, seed 0, simulated once.
fn room1_log() -> &'static Path {
    static LOG: OnceLock<PathBuf> = OnceLock::new();
    LOG.get_or_init(|| {
        let p = scratch().join("room1-wf.mcap");
        ok(&arcmap(&[
            "simulate",
            "--world",
            "room1",
            "--planner",
            "wf",
            "--seed",
            "0",
            "-o",
            p.to_str().unwrap(),
        ]));
        p
    })
}

/// Processes room 1 with all methods once; returns the output folder.
fn room1_all() -> &'static Path {
    static OUT: OnceLock<PathBuf> = OnceLock::new();
    OUT.get_or_init(|| {
        let out = scratch().join("room1-all");
        ok(&arcmap(&[
            "process",
            "--method",
            "all",
            "-i",
            room1_log().to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ]));
        out
    })
}

fn report(dir: &Path) -> Value {
    let text = std::fs::read_to_string(dir.join("report.json")).expect("report.json");
    serde_json::from_str(&text).expect("report.json parses")
}

fn files_in(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .map(|rd| {
            rd.map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
                .collect()
        })
        .unwrap_or_default();
    v.sort();
    v
}

fn gray16_png(w: u32, h: u32, f: impl Fn(u32, u32) -> u16) -> Vec<u8> {
    let img: ImageBuffer<Luma<u16>, Vec<u16>> = ImageBuffer::from_fn(w, h, |x, y| Luma([f(x, y)]));
    let mut bytes = std::io::Cursor::new(Vec::new());
    img.write_to(&mut bytes, image::ImageFormat::Png).unwrap();
    bytes.into_inner()
}

fn write_votes_png(name: &str, w: u32, h: u32, f: impl Fn(u32, u32) -> u16) -> PathBuf {
    let p = scratch().join(name);
    std::fs::write(&p, gray16_png(w, h, f)).unwrap();
    p
}

/// Black pixels (value 0) of an 8-bit map picture, as (x, y), y down.
fn black_pixels(path: &Path) -> (u32, u32, Vec<(u32, u32)>) {
    let img = image::open(path).expect("decode").to_luma8();
    let black = img
        .enumerate_pixels()
        .filter(|(_, _, p)| p[0] == 0)
        .map(|(x, y, _)| (x, y))
        .collect();
    (img.width(), img.height(), black)
}

#[test]
fn every_method_writes_every_file_with_the_grid_size() {
    let out = room1_all();
    let mut expected = vec![
        "report.json".to_string(),
        "votes-view.png".into(),
        "votes.png".into(),
    ];
    for m in METHODS {
        expected.push(format!("{m}.png"));
        expected.push(format!("{m}-overlay.png"));
    }
    expected.sort();
    assert_eq!(files_in(out), expected);
    let r = report(out);
    let (w, h) = (
        r["grid"]["width"].as_u64().unwrap() as u32,
        r["grid"]["height"].as_u64().unwrap() as u32,
    );
    // Room 1 is 360 x 210 cm, padded by 250 cells on every side.
    assert_eq!((w, h), (860, 710));
    for f in &expected {
        if f.ends_with(".png") {
            let img = image::open(out.join(f)).unwrap_or_else(|e| panic!("{f}: {e}"));
            assert_eq!((img.width(), img.height()), (w, h), "{f}");
        }
    }
    let votes = image::open(out.join("votes.png")).unwrap();
    assert_eq!(votes.color(), image::ColorType::L16);
    let overlay = image::open(out.join("vt-overlay.png")).unwrap();
    assert_eq!(overlay.color(), image::ColorType::Rgb8);
}

#[test]
fn report_has_every_documented_field() {
    let r = report(room1_all());
    assert_eq!(r["schema_version"], 1);
    assert!(r["arcmap_version"].is_string());
    assert_eq!(r["input_kind"], "echo_log");
    assert!(r["input"].is_string());
    let s = &r["scenario"];
    assert_eq!(s["world"], "room1");
    assert_eq!(s["planner"], "wf");
    assert_eq!(s["seed"], 0);
    for k in ["poses", "echoes", "missed_firings"] {
        assert!(s[k].is_u64(), "{k}");
    }
    assert!(s["poses"].as_u64().unwrap() > 100);
    assert!(s["echoes"].as_u64().unwrap() > 100);
    assert!(s["log_arcmap_version"].is_string());
    assert!(s["planner_detail"].is_object());
    assert!((s["sensor"]["separation"].as_f64().unwrap() - 0.09).abs() < 1e-12);
    for k in ["origin", "resolution", "width", "height"] {
        assert!(!r["grid"][k].is_null(), "grid.{k}");
    }
    assert!(r["arcs"]["count"].as_u64().unwrap() > 100);
    assert!(r["arcs"]["bistatic_half_span_deg"].is_number());
    assert!(r["max_votes"].as_u64().unwrap() >= 4);
    let methods = r["methods"].as_array().unwrap();
    let names: Vec<&str> = methods
        .iter()
        .map(|m| m["method"].as_str().unwrap())
        .collect();
    assert_eq!(names, METHODS);
    for m in methods {
        let name = m["method"].as_str().unwrap();
        assert!(m["params"].is_object(), "{name} params");
        assert!(m["cpu_ms"].as_f64().unwrap() >= 0.0, "{name} cpu_ms");
        let occupied = m["occupied_cells"].as_u64().unwrap();
        assert!(occupied > 0, "{name} map is empty");
        let ms = &m["measures"];
        for k in [
            "mae_px",
            "fill_pct",
            "lines",
            "mae_filled_px",
            "occupied_detection_pct",
            "empty_detection_pct",
            "wall_within_2cm_pct",
            "wall_within_5cm_pct",
            "mean_cell_error_cm",
            "full_correct_detection_pct",
            "empty_correct_detection_pct",
        ] {
            assert!(ms[k].is_number(), "{name}.measures.{k} = {}", ms[k]);
        }
        assert_eq!(ms["occupied_cells"].as_u64(), Some(occupied));
        let fill = ms["fill_pct"].as_f64().unwrap();
        assert!((0.0..=100.0).contains(&fill), "{name} fill {fill}");
    }
    // The thesis's indoor defaults.
    assert_eq!(methods[0]["params"]["threshold"], 4);
    assert_eq!(methods[1]["params"]["op"], "thin");
    assert_eq!(methods[1]["params"]["iterations"], 4);
    assert_eq!(methods[2]["params"]["doi"], "groups");
    assert_eq!(methods[2]["params"]["post_passes"], 0);
}

#[test]
fn flags_override_the_defaults() {
    let out = scratch().join("room1-flags");
    ok(&arcmap(&[
        "process",
        "--method",
        "vt,mp",
        "-i",
        room1_log().to_str().unwrap(),
        "--threshold",
        "7",
        "--mp-op",
        "open",
        "--iterations",
        "2",
        "--out",
        out.to_str().unwrap(),
    ]));
    let r = report(&out);
    let m = r["methods"].as_array().unwrap();
    assert_eq!(m.len(), 2);
    assert_eq!(m[0]["params"]["threshold"], 7);
    assert_eq!(m[1]["params"]["op"], "open");
    assert_eq!(m[1]["params"]["iterations"], 2);
    // A higher threshold keeps fewer cells than the default 4.
    let default_vt = report(room1_all())["methods"][0]["occupied_cells"]
        .as_u64()
        .unwrap();
    assert!(m[0]["occupied_cells"].as_u64().unwrap() < default_vt);
    assert!(!out.join("dm.png").exists());
}

#[test]
fn dm_ties_by_curvature_is_a_flag_and_changes_the_room1_map() {
    let log = room1_log();
    let with_ties = |ties: &str, out: &Path| {
        arcmap(&[
            "process",
            "--method",
            "dm",
            "-i",
            log.to_str().unwrap(),
            "--dm-ties",
            ties,
            "--out",
            out.to_str().unwrap(),
        ])
    };
    let out = scratch().join("room1-ties");
    ok(&with_ties("curvature", &out));
    assert_eq!(report(&out)["methods"][0]["params"]["ties"], "curvature");
    // The default is the thesis's order, and room 1 has ties to break: the
    // maps differ.
    let default = report(room1_all());
    let order = default["methods"]
        .as_array()
        .unwrap()
        .iter()
        .find(|m| m["method"] == "dm")
        .unwrap();
    assert_eq!(order["params"]["ties"], "order");
    assert_ne!(
        std::fs::read(out.join("dm.png")).unwrap(),
        std::fs::read(room1_all().join("dm.png")).unwrap()
    );
    let bad = with_ties("random", &scratch().join("room1-ties-bad"));
    assert_eq!(bad.status.code(), Some(1));
}

/// `arcmap simulate ARGS | arcmap process --method METHOD --out OUT` through
/// a real pipe; returns the report.
fn simulate_into_process(sim_args: &[&str], method: &str, out: &Path) -> Value {
    let mut sim = Command::new(BIN)
        .arg("simulate")
        .args(sim_args)
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    let sim_out = sim.stdout.take().unwrap();
    let process = Command::new(BIN)
        .args([
            "process",
            "--method",
            method,
            "--out",
            out.to_str().unwrap(),
        ])
        .stdin(Stdio::from(sim_out))
        .output()
        .unwrap();
    assert!(sim.wait().unwrap().success());
    ok(&process);
    report(out)
}

#[test]
fn simulate_pipes_into_process() {
    let out = scratch().join("pipe-atm");
    let r = simulate_into_process(&["--world", "room1", "--planner", "wf"], "atm", &out);
    assert_eq!(r["input"], "-");
    assert_eq!(r["methods"][0]["method"], "atm");
    assert!(out.join("atm.png").exists() && out.join("atm-overlay.png").exists());
    // The same as reading the file.
    let from_file = report(room1_all());
    assert_eq!(
        r["methods"][0]["measures"],
        from_file["methods"][3]["measures"]
    );
}

#[test]
fn thesis_sensor_simulation_pipes_into_dm() {
    let out = scratch().join("pipe-thesis-dm");
    let r = simulate_into_process(&["--world", "room2", "--sensor", "thesis"], "dm", &out);
    assert_eq!(r["scenario"]["sensor_model"], "thesis");
    assert_eq!(r["scenario"]["sensor"]["model"]["kind"], "thesis");
    assert_eq!(
        r["scenario"]["sensor"]["model"]["perpendicular_tolerance"],
        10
    );
    // The thesis sensor fills room 2's corner lines that the exact one
    // leaves empty: DM's fill ratio is higher than on the exact log.
    let thesis_fill = r["methods"][0]["measures"]["fill_pct"].as_f64().unwrap();
    let exact_dir = scratch().join("exact-room2-dm");
    let exact_log = scratch().join("room2-exact.mcap");
    ok(&arcmap(&[
        "simulate",
        "--world",
        "room2",
        "-o",
        exact_log.to_str().unwrap(),
    ]));
    ok(&arcmap(&[
        "process",
        "-i",
        exact_log.to_str().unwrap(),
        "--method",
        "dm",
        "--out",
        exact_dir.to_str().unwrap(),
    ]));
    let e = report(&exact_dir);
    assert_eq!(e["scenario"]["sensor_model"], "exact");
    let exact_fill = e["methods"][0]["measures"]["fill_pct"].as_f64().unwrap();
    assert!(
        thesis_fill > exact_fill,
        "thesis {thesis_fill} vs exact {exact_fill}"
    );
    assert!(out.join("dm.png").exists());
}

#[test]
fn explicit_stdin_dash_reads_the_log() {
    let out = scratch().join("stdin-dash");
    let mut child = Command::new(BIN)
        .args([
            "process",
            "-m",
            "vt",
            "-i",
            "-",
            "--out",
            out.to_str().unwrap(),
        ])
        .stdin(Stdio::piped())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let bytes = std::fs::read(room1_log()).unwrap();
    child.stdin.take().unwrap().write_all(&bytes).unwrap();
    let o = child.wait_with_output().unwrap();
    ok(&o);
    assert_eq!(
        report(&out)["methods"][0]["measures"],
        report(room1_all())["methods"][0]["measures"]
    );
}

/// Drops the `cpu_ms` values, the only part allowed to differ between runs.
fn without_timings(text: &str) -> String {
    text.lines()
        .filter(|l| !l.trim_start().starts_with("\"cpu_ms\""))
        .collect::<Vec<_>>()
        .join("\n")
}

#[test]
fn zero_threads_is_refused() {
    let o = arcmap(&["--threads", "0", "process", "-i", "x.mcap", "--out", "x"]);
    // A usage error: one line and exit 1, like every error.
    assert_eq!(o.status.code(), Some(1));
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(
        err.starts_with("arcmap: error: ") && err.contains("--threads"),
        "{err}"
    );
}

#[test]
fn one_and_two_threads_give_the_same_report_and_pictures() {
    let mut texts = Vec::new();
    let mut dirs = Vec::new();
    for threads in ["1", "2"] {
        let out = scratch().join(format!("threads-{threads}"));
        let o = Command::new(BIN)
            .args([
                "--threads",
                threads,
                "process",
                "--method",
                "all",
                "-i",
                room1_log().to_str().unwrap(),
                "--out",
                out.to_str().unwrap(),
            ])
            .output()
            .unwrap();
        ok(&o);
        texts.push(without_timings(
            &std::fs::read_to_string(out.join("report.json")).unwrap(),
        ));
        dirs.push(out);
    }
    assert_eq!(texts[0], texts[1]);
    for f in files_in(&dirs[0]) {
        if f.ends_with(".png") {
            assert_eq!(
                std::fs::read(dirs[0].join(&f)).unwrap(),
                std::fs::read(dirs[1].join(&f)).unwrap(),
                "{f} differs between 1 and 2 threads"
            );
        }
    }
}

#[test]
fn votes_picture_keeps_its_size_and_stays_upright() {
    // 7 x 5 picture with one mark of 9 votes in the top-left corner.
    let input = write_votes_png(
        "mark.png",
        7,
        5,
        |x, y| if (x, y) == (0, 0) { 9 } else { 0 },
    );
    let out = scratch().join("votes-mark");
    ok(&arcmap(&on_picture(
        &input,
        &["--method", "all", "--threshold", "1"],
        &out,
    )));
    // `all` on a picture runs the methods a picture allows; no overlays.
    let mut expected: Vec<String> = [
        "dm.png",
        "mp.png",
        "report.json",
        "votes-view.png",
        "votes.png",
        "vt.png",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    expected.sort();
    assert_eq!(files_in(&out), expected);
    let (w, h, black) = black_pixels(&out.join("vt.png"));
    assert_eq!((w, h), (7, 5));
    assert_eq!(black, vec![(0, 0)]);
    let (_, _, black) = black_pixels(&out.join("votes-view.png"));
    assert_eq!(black, vec![(0, 0)]);
    // votes.png gives the input back.
    let back = image::open(out.join("votes.png")).unwrap().to_luma16();
    assert_eq!(back.get_pixel(0, 0)[0], 9);
    assert_eq!(back.pixels().filter(|p| p[0] != 0).count(), 1);
    let r = report(&out);
    assert_eq!(r["input_kind"], "votes_png");
    assert!(r.get("scenario").is_none());
    assert!(r["methods"][0].get("measures").is_none());
    assert_eq!(r["grid"]["width"], 7);
    assert_eq!(r["grid"]["height"], 5);
    assert_eq!(r["max_votes"], 9);
}

#[test]
fn eight_bit_votes_pictures_are_read_too() {
    let img: ImageBuffer<Luma<u8>, Vec<u8>> =
        ImageBuffer::from_fn(3, 2, |x, y| Luma([if (x, y) == (2, 1) { 5 } else { 0 }]));
    let p = scratch().join("eight.png");
    img.save(&p).unwrap();
    let out = scratch().join("votes-eight");
    ok(&arcmap(&on_picture(&p, &["-m", "vt"], &out)));
    assert_eq!(black_pixels(&out.join("vt.png")).2, vec![(2, 1)]);
}

/// A grayscale PNG written by hand (stored deflate blocks), so the tests
/// can make bit depths and sizes no encoder here writes: `rows` are the
/// filtered scanlines (filter byte first), possibly fewer than `height`.
fn handmade_png(width: u32, height: u32, bit_depth: u8, rows: &[u8]) -> Vec<u8> {
    use common::crc32;
    fn chunk(out: &mut Vec<u8>, kind: &[u8; 4], data: &[u8]) {
        out.extend((data.len() as u32).to_be_bytes());
        let mut body = kind.to_vec();
        body.extend_from_slice(data);
        out.extend(&body);
        out.extend(crc32(&body).to_be_bytes());
    }
    let mut png = b"\x89PNG\r\n\x1a\n".to_vec();
    let mut ihdr = Vec::new();
    ihdr.extend(width.to_be_bytes());
    ihdr.extend(height.to_be_bytes());
    ihdr.extend([bit_depth, 0, 0, 0, 0]); // grayscale, deflate, no filter, no interlace
    chunk(&mut png, b"IHDR", &ihdr);
    // zlib: header, one stored block, Adler-32.
    let mut z = vec![0x78, 0x01, 0x01];
    z.extend((rows.len() as u16).to_le_bytes());
    z.extend((!(rows.len() as u16)).to_le_bytes());
    z.extend_from_slice(rows);
    let (mut a, mut b) = (1u32, 0u32);
    for &x in rows {
        a = (a + u32::from(x)) % 65521;
        b = (b + a) % 65521;
    }
    z.extend(((b << 16) | a).to_be_bytes());
    chunk(&mut png, b"IDAT", &z);
    chunk(&mut png, b"IEND", &[]);
    png
}

#[test]
fn low_bit_depth_and_oversized_pictures_are_refused() {
    let out = scratch().join("votes-refused");
    // 8 pixels of 1 bit: the decoder would read a set bit as 255 votes.
    for (depth, name) in [
        (1u8, "one-bit.png"),
        (2, "two-bit.png"),
        (4, "four-bit.png"),
    ] {
        let p = scratch().join(name);
        std::fs::write(&p, handmade_png(8, 1, depth, &[0, 0x80, 0, 0, 0])).unwrap();
        fails(&on_picture(&p, &["-m", "vt"], &out), &out, "8 or 16 bit");
    }
    // A header claiming 20000 x 20000 pixels with almost no data: refused
    // from the header, before anything of that size is allocated.
    let p = scratch().join("huge.png");
    std::fs::write(&p, handmade_png(20_000, 20_000, 8, &[0, 0, 0])).unwrap();
    fails(&on_picture(&p, &["-m", "vt"], &out), &out, "over the limit");
    // The hand-made writer itself makes readable pictures.
    let p = scratch().join("handmade-8bit.png");
    std::fs::write(&p, handmade_png(3, 1, 8, &[0, 0, 9, 0])).unwrap();
    let good = scratch().join("votes-handmade");
    ok(&arcmap(&on_picture(&p, &["-m", "vt"], &good)));
    assert_eq!(black_pixels(&good.join("vt.png")).2, vec![(1, 0)]);
}

#[test]
fn dm_ties_on_a_picture_go_to_the_leftmost_or_topmost_cell() {
    // Every cell has 5 votes: each row (or column) is one long tie.
    let input = write_votes_png("flat.png", 4, 3, |_, _| 5);
    for (doi, expect) in [
        ("rows", vec![(0, 0), (0, 1), (0, 2)]),
        ("cols", vec![(0, 0), (1, 0), (2, 0), (3, 0)]),
    ] {
        let out = scratch().join(format!("votes-dm-{doi}"));
        ok(&arcmap(&on_picture(
            &input,
            &["-m", "dm", "--doi", doi],
            &out,
        )));
        let (_, _, mut black) = black_pixels(&out.join("dm.png"));
        black.sort_by_key(|&(x, y)| (y, x));
        let mut expect = expect;
        expect.sort_by_key(|&(x, y)| (y, x));
        assert_eq!(black, expect, "--doi {doi}");
        assert_eq!(report(&out)["methods"][0]["params"]["doi"], doi);
    }
}

/// MATLAB's `bwmorph(BW,'thin',n)` on a picture (row 0 on top), written from
/// its documented algorithm (Lam, Lee & Suen 1992, p. 879: two
/// subiterations, neighbours x1..x8 counter-clockwise from east, north being
/// the row above), as an independent reference.
fn matlab_thin(img: &[Vec<bool>], n: usize) -> Vec<Vec<bool>> {
    let h = img.len() as i64;
    let w = img[0].len() as i64;
    let mut cur = img.to_vec();
    for _ in 0..n {
        let before = cur.clone();
        for sub in 0..2 {
            let src = cur.clone();
            let at =
                |x: i64, y: i64| x >= 0 && y >= 0 && x < w && y < h && src[y as usize][x as usize];
            for y in 0..h {
                for x in 0..w {
                    if !src[y as usize][x as usize] {
                        continue;
                    }
                    // x1 = E, x2 = NE, x3 = N, x4 = NW, x5 = W, x6 = SW, x7 = S, x8 = SE.
                    let nb = [
                        at(x + 1, y),
                        at(x + 1, y - 1),
                        at(x, y - 1),
                        at(x - 1, y - 1),
                        at(x - 1, y),
                        at(x - 1, y + 1),
                        at(x, y + 1),
                        at(x + 1, y + 1),
                    ];
                    let xk = |k: usize| nb[(k - 1) % 8];
                    let xh = (1..=4)
                        .filter(|&i| !xk(2 * i - 1) && (xk(2 * i) || xk(2 * i + 1)))
                        .count();
                    let n1 = (1..=4).filter(|&k| xk(2 * k - 1) || xk(2 * k)).count();
                    let n2 = (1..=4).filter(|&k| xk(2 * k) || xk(2 * k + 1)).count();
                    let g2 = (2..=3).contains(&n1.min(n2));
                    let g3 = if sub == 0 {
                        !((xk(2) || xk(3) || !xk(8)) && xk(1))
                    } else {
                        !((xk(6) || xk(7) || !xk(4)) && xk(5))
                    };
                    if xh == 1 && g2 && g3 {
                        cur[y as usize][x as usize] = false;
                    }
                }
            }
        }
        if cur == before {
            break;
        }
    }
    cur
}

#[test]
fn thinning_a_picture_matches_matlab() {
    // An asymmetric blob: a 2 x 2 block (MATLAB thins it to its bottom-left
    // pixel, so a flipped picture would give a different answer), an L and
    // a thick bar.
    let rows = [
        "..........",
        ".##.......",
        ".##...##..",
        "......##..",
        "..#######.",
        "..#######.",
        "..#####...",
        "..##......",
        "..........",
    ];
    let pic: Vec<Vec<bool>> = rows
        .iter()
        .map(|r| r.chars().map(|c| c == '#').collect())
        .collect();
    let (w, h) = (pic[0].len() as u32, pic.len() as u32);
    let input = write_votes_png("blob.png", w, h, |x, y| pic[y as usize][x as usize] as u16);
    for n in [1usize, 4] {
        let out = scratch().join(format!("votes-thin-{n}"));
        ok(&arcmap(&on_picture(
            &input,
            &[
                "-m",
                "mp",
                "--mp-op",
                "thin",
                "--iterations",
                &n.to_string(),
            ],
            &out,
        )));
        let expect = matlab_thin(&pic, n);
        let (_, _, black) = black_pixels(&out.join("mp.png"));
        let mut got = vec![vec![false; w as usize]; h as usize];
        for (x, y) in black {
            got[y as usize][x as usize] = true;
        }
        assert_eq!(got, expect, "thin x{n}");
    }
    // The 2 x 2 block's survivor is its bottom-left pixel (x 1, y 2).
    assert!(matlab_thin(&pic, 1)[2][1]);
    assert!(!matlab_thin(&pic, 1)[1][1]);
}

/// `arcmap process --votes PICTURE FLAGS --out OUT`, as arguments.
fn on_picture<'a>(picture: &'a Path, flags: &[&'a str], out: &'a Path) -> Vec<&'a str> {
    let (picture, out) = (picture.to_str().unwrap(), out.to_str().unwrap());
    [&["process", "--votes", picture], flags, &["--out", out]].concat()
}

/// Runs a failing command: exit status 1, one error line, nothing written.
fn fails(args: &[&str], out: &Path, needle: &str) {
    let o = arcmap(args);
    assert_eq!(o.status.code(), Some(1), "{args:?} should fail");
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(err.lines().count(), 1, "one line expected: {err}");
    assert!(err.starts_with("arcmap: error: "), "{err}");
    assert!(
        err.to_lowercase().contains(&needle.to_lowercase()),
        "{err} should mention {needle}"
    );
    assert!(files_in(out).is_empty(), "{} not empty", out.display());
}

#[test]
fn unreadable_input_is_one_error_line() {
    let out = scratch().join("err-unreadable");
    fails(
        &[
            "process",
            "-i",
            "/nonexistent/log.mcap",
            "--out",
            out.to_str().unwrap(),
        ],
        &out,
        "/nonexistent/log.mcap",
    );
    assert!(!out.exists());
}

#[test]
fn a_non_mcap_input_is_refused() {
    let p = scratch().join("not-a-log.txt");
    std::fs::write(&p, "hello, I am not an MCAP file\n").unwrap();
    let out = scratch().join("err-notmcap");
    fails(
        &[
            "process",
            "-i",
            p.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ],
        &out,
        "MCAP",
    );
}

#[test]
fn a_grid_too_large_is_refused() {
    let out = scratch().join("err-huge");
    fails(
        &[
            "process",
            "-i",
            room1_log().to_str().unwrap(),
            "--resolution",
            "1e-6",
            "--out",
            out.to_str().unwrap(),
        ],
        &out,
        // The line says what fits: room 1 with 2.5 m of padding is 8.6 m a
        // side, 8,600 cells at 1 mm.
        "too large (limit 268435456 cells); --resolution 0.001 or coarser fits",
    );
}

#[test]
fn a_missing_output_parent_is_refused() {
    let out = scratch().join("no-such-parent").join("out");
    fails(
        &[
            "process",
            "-i",
            room1_log().to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ],
        &out,
        "does not exist",
    );
    assert!(!out.parent().unwrap().exists());
}

#[test]
fn a_rerun_replaces_its_set_but_a_foreign_folder_is_left_alone() {
    let log = room1_log().to_str().unwrap();
    let out = scratch().join("rerun");
    let run = |m: &str| {
        ok(&arcmap(&[
            "process",
            "-m",
            m,
            "-i",
            log,
            "--out",
            out.to_str().unwrap(),
        ]))
    };
    run("vt");
    run("dm");
    // The second set in place of the first, not beside it.
    assert_eq!(
        files_in(&out),
        [
            "dm-overlay.png",
            "dm.png",
            "report.json",
            "votes-view.png",
            "votes.png"
        ]
    );

    std::fs::write(out.join("notes.txt"), b"mine").unwrap();
    let o = arcmap(&[
        "process",
        "-m",
        "vt",
        "-i",
        log,
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(1));
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(err.contains("holds 'notes.txt'"), "{err}");
    assert_eq!(std::fs::read(out.join("notes.txt")).unwrap(), b"mine");
    assert!(out.join("dm.png").exists() && !out.join("vt.png").exists());
}

#[test]
fn atm_and_bu_need_an_echo_log() {
    let input = write_votes_png("for-atm.png", 4, 4, |_, _| 1);
    for m in ["atm", "bu"] {
        let out = scratch().join(format!("err-votes-{m}"));
        fails(&on_picture(&input, &["-m", m], &out), &out, "echoes");
    }
}

/// Rewrites an echo log with the first echo message changed by `patch`
/// (a valid MCAP with valid CRCs, so only the echo check can refuse it).
fn log_with_first_echo(bytes: &[u8], patch: impl Fn(&mut Value)) -> Vec<u8> {
    let metadata: Vec<mcap::records::Metadata> = mcap::read::LinearReader::new(bytes)
        .unwrap()
        .filter_map(|r| match r.unwrap() {
            mcap::records::Record::Metadata(m) => Some(m),
            _ => None,
        })
        .collect();
    let mut out = std::io::Cursor::new(Vec::new());
    {
        let mut w = mcap::WriteOptions::new()
            .compression(None)
            .profile("")
            .create(&mut out)
            .unwrap();
        for m in &metadata {
            w.write_metadata(m).unwrap();
        }
        let mut channel = None;
        for (i, msg) in mcap::MessageStream::new(bytes).unwrap().enumerate() {
            let msg = msg.unwrap();
            let id = *channel.get_or_insert_with(|| {
                let s = msg.channel.schema.as_ref().unwrap();
                let sid = w.add_schema(&s.name, &s.encoding, &s.data).unwrap();
                w.add_channel(
                    sid,
                    &msg.channel.topic,
                    &msg.channel.message_encoding,
                    &msg.channel.metadata,
                )
                .unwrap()
            });
            let mut data = msg.data.to_vec();
            if i == 0 {
                let mut v: Value = serde_json::from_slice(&data).unwrap();
                patch(&mut v);
                data = serde_json::to_vec(&v).unwrap();
            }
            w.write_to_known_channel(
                &mcap::records::MessageHeader {
                    channel_id: id,
                    sequence: msg.sequence,
                    log_time: msg.log_time,
                    publish_time: msg.publish_time,
                },
                &data,
            )
            .unwrap();
        }
        w.finish().unwrap();
    }
    out.into_inner()
}

#[test]
fn invalid_ranges_are_refused() {
    let bytes = std::fs::read(room1_log()).unwrap();
    // Unchanged, the rewritten log is accepted: the rewriting is faithful.
    let same = scratch().join("rewritten.mcap");
    std::fs::write(&same, log_with_first_echo(&bytes, |_| {})).unwrap();
    let out = scratch().join("rewritten-out");
    ok(&arcmap(&[
        "process",
        "-m",
        "vt",
        "-i",
        same.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]));
    // JSON has no NaN: serde_json writes a non-finite number as null.
    for (name, value) in [("negative", serde_json::json!(-0.5)), ("nan", Value::Null)] {
        let p = scratch().join(format!("bad-{name}.mcap"));
        std::fs::write(
            &p,
            log_with_first_echo(&bytes, |v| v["path_length"] = value.clone()),
        )
        .unwrap();
        let out = scratch().join(format!("err-range-{name}"));
        fails(
            &[
                "process",
                "-i",
                p.to_str().unwrap(),
                "--out",
                out.to_str().unwrap(),
            ],
            &out,
            "echo message 0",
        );
    }
}

#[test]
fn absurd_bearings_are_refused_not_hung_on() {
    // A bearing of 1e300 (or 3e19) once sent the rasterizer round whole
    // turns that an f64 cannot add: now it is one error line.
    let bytes = std::fs::read(room1_log()).unwrap();
    for (name, value) in [("1e300", 1e300), ("3e19", 3e19), ("minus", -2e6)] {
        let p = scratch().join(format!("bad-bearing-{name}.mcap"));
        std::fs::write(
            &p,
            log_with_first_echo(&bytes, |v| v["bearing"] = serde_json::json!(value)),
        )
        .unwrap();
        let out = scratch().join(format!("err-bearing-{name}"));
        fails(
            &[
                "process",
                "-i",
                p.to_str().unwrap(),
                "--out",
                out.to_str().unwrap(),
            ],
            &out,
            "bearing",
        );
    }
}

#[test]
fn unknown_flag_values_are_refused() {
    let out = scratch().join("err-flags");
    let log = room1_log().to_str().unwrap();
    fails(
        &[
            "process",
            "-i",
            log,
            "-m",
            "xx",
            "--out",
            out.to_str().unwrap(),
        ],
        &out,
        "unknown method",
    );
    fails(
        &[
            "process",
            "-i",
            log,
            "--doi",
            "diagonal",
            "--out",
            out.to_str().unwrap(),
        ],
        &out,
        "doi",
    );
    fails(
        &[
            "process",
            "-i",
            log,
            "--mp-op",
            "close",
            "--out",
            out.to_str().unwrap(),
        ],
        &out,
        "mp-op",
    );
}

#[test]
fn negative_values_are_named_by_their_flags_checks() {
    // A negative value reaches arcmap's check of the flag, whose error says
    // what the value must be, or clap's parse, which names the flag; not
    // clap's "unexpected argument '-1'".
    let out = scratch().join("err-negative");
    let log = room1_log().to_str().unwrap();
    let clap_parse = |flag: &str| format!("invalid value '-4' for '{flag}");
    let mut cases = vec![
        (
            "--resolution",
            "-1",
            "resolution must be a positive number of metres".to_string(),
        ),
        (
            "--grid-padding",
            "-0.5",
            "padding must be a non-negative number of metres".into(),
        ),
        (
            "--dm-window",
            "-3",
            "--dm-window must be a positive length".into(),
        ),
        (
            "--min-crossing-angle",
            "-5",
            "--min-crossing-angle must lie in [0, 90]".into(),
        ),
    ];
    // Counts and sizes.
    for flag in [
        "--threshold",
        "--iterations",
        "--dm-post-passes",
        "--atm-partners",
        "--threads",
        "--max-memory",
    ] {
        cases.push((flag, "-4", clap_parse(flag)));
    }
    for (flag, value, says) in cases {
        let args = [
            "process",
            "-i",
            log,
            "-m",
            "vt",
            flag,
            value,
            "--out",
            out.to_str().unwrap(),
        ];
        fails(&args, &out, &says);
    }
}

/// `arcmap simulate SIM_ARGS -o DIR/NAME`; returns the log's path.
fn simulated_log(dir: &Path, name: &str, sim_args: &[&str]) -> PathBuf {
    std::fs::create_dir_all(dir).unwrap();
    let log = dir.join(name);
    let mut args = vec!["simulate"];
    args.extend_from_slice(sim_args);
    args.extend_from_slice(&["-o", log.to_str().unwrap()]);
    ok(&arcmap(&args));
    log
}

/// `arcmap process -i LOG --out OUT ARGS`; returns the report of its
/// (first) method.
fn process_log(log: &Path, out: &Path, args: &[&str]) -> Value {
    let mut all = vec![
        "process",
        "-i",
        log.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ];
    all.extend_from_slice(args);
    ok(&arcmap(&all));
    report(out)["methods"][0].clone()
}

#[test]
fn dm_window_keeps_the_walls_of_a_floor_that_whole_line_dm_drops_and_is_the_floors_default() {
    let dir = scratch().join("dm-window");
    let log = simulated_log(
        &dir,
        "office1x1-wf.mcap",
        &["--world", "office1x1", "--planner", "wf"],
    );
    let dm = |extra: &[&str], name: &str| {
        let mut args = vec!["-m", "dm", "--resolution", "0.05"];
        args.extend_from_slice(extra);
        process_log(&log, &dir.join(name), &args)
    };
    let whole = dm(&["--dm-window", "line"], "whole");
    let windowed = dm(&["--dm-window", "5"], "windowed");
    // A 50 m floor is longer than twice the sensor's reach: by default,
    // windows of one reach (343.3 m/s x 47 ms / 2).
    let default = dm(&[], "default");
    assert!(whole["params"].get("window_m").is_none());
    assert_eq!(windowed["params"]["window_m"], 5.0);
    let reach = default["params"]["window_m"].as_f64().unwrap();
    assert!((reach - 343.3 * 0.047 / 2.0).abs() < 1e-12, "{default}");
    let found = |m: &Value| m["measures"]["occupied_detection_pct"].as_f64().unwrap();
    // One maximum per 55 m line keeps the first of the floor's walls; one
    // per 5 m keeps those of every room along it, and one per reach most
    // of them (31 %, 85 % and 78 % of this sparse log's true faces; 34 %,
    // 96 % and 92 % with 10^6 echoes at 2 cm, docs/large-worlds.md).
    assert!(found(&whole) < 50.0, "{whole}");
    assert!(found(&windowed) > found(&whole) + 30.0, "{windowed}");
    assert!(found(&default) > found(&whole) + 30.0, "{default}");
    for bad in ["0", "-1", "nan", "inf", "lines"] {
        let run = arcmap(&[
            "process",
            "-m",
            "dm",
            "-i",
            log.to_str().unwrap(),
            &format!("--dm-window={bad}"),
            "--out",
            dir.join("bad").to_str().unwrap(),
        ]);
        assert_eq!(run.status.code(), Some(1), "{bad}");
        let err = String::from_utf8_lossy(&run.stderr);
        assert_eq!(err.lines().count(), 1, "{err}");
        assert!(err.contains("--dm-window"), "{err}");
        assert!(!dir.join("bad").exists());
    }
}

#[test]
fn atm_partners_caps_the_crossings_per_arc_and_zero_takes_every_pair() {
    let dir = scratch().join("atm-partners");
    let log = simulated_log(
        &dir,
        "room1-wf-exact.mcap",
        &["--world", "room1", "--planner", "wf", "--sensor", "exact"],
    );
    let atm = |extra: &[&str], name: &str| {
        let out = dir.join(name);
        let mut args = vec!["-m", "atm"];
        args.extend_from_slice(extra);
        let report = process_log(&log, &out, &args);
        (report, std::fs::read(out.join("atm.png")).unwrap())
    };
    let (default, _) = atm(&[], "default");
    let (all, all_png) = atm(&["--atm-partners", "0"], "all");
    let (one, one_png) = atm(&["--atm-partners", "1"], "one");
    assert_eq!(default["params"]["variant"], "published");
    assert_eq!(default["params"]["max_partners"], 16);
    assert!(all["params"]["max_partners"].is_null(), "{all}");
    assert_eq!(one["params"]["max_partners"], 1);
    // One partner an arc leaves a median of at most two crossings from its
    // own search: the map moves.
    assert_ne!(one_png, all_png);
    // Wall following measures each wall from a few nearby poses: few arcs
    // reach 16 partners, and the capped map stays close to the full one.
    let found = |m: &Value| m["measures"]["occupied_detection_pct"].as_f64().unwrap();
    assert!(
        (found(&default) - found(&all)).abs() < 5.0,
        "{default} {all}"
    );
}
