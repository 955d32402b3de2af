//! Criterion benchmark `scale` (issue 8): the [`Mapper`] on a generated
//! office floor, 50 m x 50 m of 5 m rooms with 1 m doors, at 2 cm cells.
//! Poses on a grid in every room, looking along +-x and +-y with a small
//! deterministic jitter; echoes from arcmap's simulator (exact geometry).
//!
//! Times `process::prepare_for` as `arcmap process -m vt` runs it
//! (`prepare_vt`; the set-up also prints its peak memory), the batch
//! build (`add_batch`, all echoes), each method's map on the
//! built state (its views already refreshed by the set-up: VT's and BU's
//! maps are then a copy), `add` per echo online, and one refresh per method
//! and of the occupancy grid after 1000 more echoes. Set-up prints the echo
//! count, the stored cell bytes, one timed build, and each method's
//! `occupied_detection_pct` (the quality measure) with the time of
//! its first map (the whole view built); after the benchmarks, once, the
//! 1000 echoes added online and each map and the occupancy grid refreshed
//! (the figures at 10^6 echoes, where criterion's samples would each clone
//! the whole mapper). ATM alone: the batch function over
//! all arcs (`atm_batch`) and 1000 arcs inserted one by one into its index
//! (`atm_insert_1000_online`); filter them with `atm`.
//!
//! `cargo bench --bench scale -- --warm-up-time 1 --measurement-time 5`;
//! `ARCMAP_SCALE_POSES=N` poses per room side (default 8: about 10^5 echoes;
//! 29 gives 1,053,815); `ARCMAP_SCALE_WINDOW=M` DM's window in metres;
//! `ARCMAP_SCALE_ATM_CAP=K` ATM's `max_partners` (0: none);
//! `ARCMAP_SCALE_LOG=PATH` also writes the simulated floor as an echo log
//! (for `arcmap process -i PATH`);
//! `ARCMAP_SCALE_ONLY_ATM=1` skips the mappers: the set-up then times one
//! ATM batch, prints the index's memory, how many arcs get a point (with a
//! hash of the points' bits, to compare versions) and its detection on the
//! fixed floor grid, and only the two ATM benchmarks run.

use arcmap_core::atm::{self, AtmIndex};
use arcmap_core::bu::{self, BuParams};
use arcmap_core::mapper::{Mapper, Method, Params};
use arcmap_core::world::{Scoring, World};
use arcmap_core::{metrics, process, Aabb, Echo, GridSpec, PairPose, PlannerKind, Point2, Segment};
use criterion::{criterion_group, criterion_main, BatchSize, Criterion, Throughput};
mod common;

const SIDE: f64 = 50.0;
const ROOM: f64 = 5.0;
const DOOR: f64 = 1.0;

/// The floor: outer walls, and inner walls on every 5 m line with a door in
/// the middle of each room's side.
fn office_floor() -> World {
    let mut segments = vec![
        Segment::new((0.0, 0.0), (SIDE, 0.0)),
        Segment::new((SIDE, 0.0), (SIDE, SIDE)),
        Segment::new((SIDE, SIDE), (0.0, SIDE)),
        Segment::new((0.0, SIDE), (0.0, 0.0)),
    ];
    let rooms = (SIDE / ROOM) as usize;
    let gap = (ROOM - DOOR) / 2.0;
    for i in 1..rooms {
        let line = i as f64 * ROOM;
        for j in 0..rooms {
            let a = j as f64 * ROOM;
            for (s, e) in [(a, a + gap), (a + gap + DOOR, a + ROOM)] {
                segments.push(Segment::new((line, s), (line, e)));
                segments.push(Segment::new((s, line), (e, line)));
            }
        }
    }
    World {
        name: "office-floor".into(),
        bounds: Aabb::new((0.0, 0.0), (SIDE, SIDE)),
        segments,
        solids: vec![],
        scoring: Scoring::None,
    }
}

/// `n` x `n` positions per room, four bearings each.
fn poses(n: usize) -> Vec<PairPose> {
    let rooms = (SIDE / ROOM) as usize;
    let mut out = Vec::new();
    for ry in 0..rooms {
        for rx in 0..rooms {
            for j in 0..n {
                for i in 0..n {
                    let f = |k: usize| 0.6 + (ROOM - 1.2) * k as f64 / (n - 1).max(1) as f64;
                    let p = Point2::new(rx as f64 * ROOM + f(i), ry as f64 * ROOM + f(j));
                    for q in 0..4 {
                        let id = out.len() as u32;
                        let jitter = (id as f64 * 0.37).sin() * 0.15;
                        let bearing = q as f64 * std::f64::consts::FRAC_PI_2 + jitter;
                        out.push(PairPose {
                            id,
                            position: p,
                            bearing,
                            time: id as f64 * 0.2,
                        });
                    }
                }
            }
        }
    }
    out
}

fn params(window: Option<f64>) -> Params {
    let mut p = Params::default();
    p.dm.window = window;
    if let Some(k) = std::env::var("ARCMAP_SCALE_ATM_CAP")
        .ok()
        .and_then(|s| s.parse().ok())
    {
        p.atm.max_partners = Some(k);
    }
    p
}

fn built(echoes: &[Echo], params: Params) -> Mapper {
    let mut m = Mapper::new(0.02, params).unwrap_or_else(|e| panic!("mapper: {e}"));
    m.add_batch(echoes)
        .unwrap_or_else(|e| panic!("simulated echoes: {e}"));
    m
}

/// This process's CPU time so far (all threads), seconds, from
/// `/proc/self/stat` at the usual 100 ticks a second; 0 where there is no
/// procfs. Printed beside wall times, which a shared machine inflates.
fn cpu_seconds() -> f64 {
    let stat = std::fs::read_to_string("/proc/self/stat").unwrap_or_default();
    // Fields after the command name (which may hold spaces): utime and
    // stime are the 12th and 13th.
    let rest = stat.rsplit_once(')').map_or("", |(_, r)| r);
    let ticks: Vec<f64> = rest
        .split_whitespace()
        .skip(11)
        .take(2)
        .filter_map(|t| t.parse().ok())
        .collect();
    ticks.iter().sum::<f64>() / 100.0
}

/// This process's resident memory now, bytes, from `/proc/self/statm` (4
/// KiB pages); 0 where there is no procfs.
fn resident_bytes() -> u64 {
    let statm = std::fs::read_to_string("/proc/self/statm").unwrap_or_default();
    let pages: u64 = statm
        .split_whitespace()
        .nth(1)
        .and_then(|p| p.parse().ok())
        .unwrap_or(0);
    pages * 4096
}

/// This process's peak resident memory since the last
/// [`reset_peak_resident`], bytes (`VmHWM` of `/proc/self/status`); 0
/// where there is no procfs.
fn peak_resident_bytes() -> u64 {
    let status = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
    status
        .lines()
        .find_map(|l| l.strip_prefix("VmHWM:"))
        .and_then(|v| v.trim().trim_end_matches("kB").trim().parse::<u64>().ok())
        .map_or(0, |kib| kib * 1024)
}

/// Resets the peak that [`peak_resident_bytes`] reads to the resident
/// memory now (Linux's `clear_refs` 5); a no-op elsewhere.
fn reset_peak_resident() {
    let _ = std::fs::write("/proc/self/clear_refs", "5");
}

/// Runs `f`, printing its wall and CPU time under `what`.
fn timed<T>(what: &str, f: impl FnOnce() -> T) -> T {
    let (start, cpu) = (std::time::Instant::now(), cpu_seconds());
    let out = f();
    eprintln!(
        "scale: {what}: {:.2?} wall, {:.2} s CPU",
        start.elapsed(),
        cpu_seconds() - cpu
    );
    out
}

fn benches(c: &mut Criterion) {
    let per_side = std::env::var("ARCMAP_SCALE_POSES")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(common::sized(8, 3));
    let world = office_floor();
    let set = arcmap_sim::simulate_poses(
        &world,
        PlannerKind::Given,
        &Default::default(),
        0,
        poses(per_side),
    )
    .unwrap_or_else(|e| panic!("simulate: {e}"));
    if let Some(path) = std::env::var_os("ARCMAP_SCALE_LOG") {
        arcmap_core::echolog::write_echo_set_file(&set, &path)
            .unwrap_or_else(|e| panic!("writing the log: {e}"));
        eprintln!("scale: wrote {} echoes to {path:?}", set.echoes.len());
    }
    // `process::prepare` as `arcmap process -m vt` runs it on the whole
    // set (the first row): the vote grid and the arcs on the
    // floor's fixed grid, with the thesis's settings for a world of walls.
    let floor =
        GridSpec::new(Point2::new(-1.0, -1.0), 0.02, 2600, 2600).unwrap_or_else(|e| panic!("{e}"));
    let prepare_params = process::Params::for_scenario(&set.scenario);
    let prepare = || {
        process::prepare_for(&set, floor, &prepare_params, &[Method::Vt])
            .unwrap_or_else(|e| panic!("prepare: {e}"))
    };
    if std::env::var_os("ARCMAP_SCALE_ONLY_ATM").is_none() {
        let resident = resident_bytes();
        reset_peak_resident();
        let what = format!("process::prepare_for (vt) of {} echoes", set.echoes.len());
        drop(timed(&what, prepare));
        eprintln!(
            "scale: prepare: peak {:.0} MB above the {:.0} MB resident before",
            peak_resident_bytes().saturating_sub(resident) as f64 / 1e6,
            resident as f64 / 1e6
        );
        let mut group = c.benchmark_group("scale");
        group.sample_size(10);
        group.throughput(Throughput::Elements(set.echoes.len() as u64));
        group.bench_function(format!("{}k/prepare_vt", set.echoes.len() / 1000), |b| {
            b.iter(prepare)
        });
        group.finish();
    }
    let echoes = set.echoes;
    let (extra, first) = echoes.split_at(1000);
    // DM's window, metres (ARCMAP_SCALE_WINDOW): by default one room, the
    // farthest a pair's walls are from the line's other walls facing the
    // same way.
    let window = std::env::var("ARCMAP_SCALE_WINDOW")
        .ok()
        .and_then(|s| s.parse().ok())
        .or(Some(ROOM));
    // BU's map as `process` makes it (p_O only, on `floor`): the issue's
    // "BU" row.
    let label = format!("{}k", echoes.len() / 1000);
    if std::env::var_os("ARCMAP_SCALE_ONLY_ATM").is_some() {
        let p = params(window);
        let arcs: Vec<arcmap_core::Arc> = first
            .iter()
            .map(|e| arcmap_core::Arc::from_echo(e, &p.arcs).unwrap_or_else(|e| panic!("{e}")))
            .collect();
        let what = format!(
            "atm batch of {} arcs, cap {:?}",
            arcs.len(),
            p.atm.max_partners
        );
        let mut index = AtmIndex::new(&p.atm);
        let before = resident_bytes();
        timed(&what, || index.insert_batch(&arcs));
        eprintln!(
            "scale: atm: the index holds {:.0} MB on the heap ({:.0} MB more resident memory)",
            index.heap_bytes() as f64 / 1e6,
            resident_bytes().saturating_sub(before) as f64 / 1e6
        );
        let map = atm::dilate_for_scoring(&index.map(&floor));
        // FNV-1a over the points' bits: the same hash before and after a
        // change to the index is the same points, bit for bit.
        let hash = index
            .points()
            .iter()
            .fold(0xcbf2_9ce4_8422_2325_u64, |h, p| {
                let bits = p.map_or([u64::MAX; 2], |p| [p.x.to_bits(), p.y.to_bits()]);
                bits.iter()
                    .fold(h, |h, b| (h ^ b).wrapping_mul(0x0100_0000_01b3))
            });
        eprintln!(
            "scale: atm: {} arcs with a point (hash {hash:016x}), {:.1}% of the true faces detected (floor grid)",
            index.points().iter().flatten().count(),
            metrics::evaluate(&map, &world).occupied_detection_pct
        );
        drop(index);
        atm_benches(c, &label, &arcs, extra, &floor, &p);
        return;
    }
    let what = format!("bu::occupancy of {} echoes on the floor grid", first.len());
    drop(timed(&what, || {
        bu::occupancy(first, &floor, &BuParams::default())
    }));
    // One timed build up front: at 10^6 echoes criterion's ten samples
    // take too long, and this is the number docs/large-worlds.md quotes.
    let what = format!("one add_batch of {} echoes", first.len());
    let mapper = timed(&what, || built(first, params(window)));
    let spec = mapper.spec().unwrap_or_else(|e| panic!("{e}"));
    eprintln!(
        "scale: {} echoes, view {} x {} cells, {} MB of cells stored",
        echoes.len(),
        spec.width,
        spec.height,
        mapper.cell_bytes() / 1_000_000
    );
    let whole = built(first, params(None));
    for (name, m, method) in [
        ("vt", &mapper, Method::Vt),
        ("mp", &mapper, Method::Mp),
        ("dm windowed", &mapper, Method::Dm),
        ("dm whole-line", &whole, Method::Dm),
        ("bu", &mapper, Method::Bu),
        ("atm", &mapper, Method::Atm),
    ] {
        let map =
            timed(&format!("first {name} map"), || m.map(method)).unwrap_or_else(|e| panic!("{e}"));
        let measures = metrics::evaluate_processed(&map, &world);
        eprintln!(
            "scale: {name}: {} cells, {:.1}% of the true faces detected",
            map.count_occupied(),
            measures.occupied_detection_pct
        );
    }
    drop(whole);
    timed("first occupancy grid", || mapper.occupancy_grid()).unwrap_or_else(|e| panic!("{e}"));

    let mut group = c.benchmark_group("scale");
    group.sample_size(10);
    group.throughput(Throughput::Elements(first.len() as u64));
    group.bench_function(format!("{label}/add_batch"), |b| {
        b.iter(|| built(first, params(window)))
    });
    group.throughput(Throughput::Elements(1));
    for method in [Method::Vt, Method::Mp, Method::Dm, Method::Bu, Method::Atm] {
        group.bench_function(format!("{label}/map_{method}"), |b| {
            b.iter(|| mapper.map(method))
        });
    }
    group.throughput(Throughput::Elements(extra.len() as u64));
    group.bench_function(format!("{label}/add_1000_online"), |b| {
        b.iter_batched(
            || mapper.clone(),
            |mut m| {
                for e in extra {
                    m.add(e).unwrap_or_else(|e| panic!("{e}"));
                }
                m
            },
            BatchSize::LargeInput,
        )
    });
    // A refresh alone: the 1000 echoes are added in the set-up, on a clone
    // whose views are up to date (the set-up above asked for every map).
    let after_1000 = || {
        let mut m = mapper.clone();
        m.add_batch(extra).unwrap_or_else(|e| panic!("{e}"));
        m
    };
    group.throughput(Throughput::Elements(1));
    for method in [Method::Vt, Method::Mp, Method::Dm, Method::Bu, Method::Atm] {
        group.bench_function(format!("{label}/refresh_{method}_after_1000"), |b| {
            // The mapper is handed back so that its drop is not timed.
            b.iter_batched(after_1000, |m| (m.map(method), m), BatchSize::LargeInput)
        });
    }
    group.bench_function(format!("{label}/refresh_grid_after_1000"), |b| {
        b.iter_batched(
            after_1000,
            |m| (m.occupancy_grid(), m),
            BatchSize::LargeInput,
        )
    });
    group.finish();
    atm_benches(c, &label, mapper.arcs(), extra, &spec, mapper.params());
    // Once more outside criterion, whose samples would each clone the whole
    // mapper (at 10^6 echoes, a second or more and a gigabyte): the 1000
    // echoes added online, one by one, then every map and the occupancy
    // grid refreshed, each timed once.
    let mut mapper = mapper;
    timed(
        &format!("{} more echoes added one by one", extra.len()),
        || {
            for e in extra {
                mapper.add(e).unwrap_or_else(|e| panic!("{e}"));
            }
        },
    );
    for method in [Method::Vt, Method::Mp, Method::Dm, Method::Bu, Method::Atm] {
        timed(&format!("refresh of the {method} map after them"), || {
            mapper.map(method)
        })
        .unwrap_or_else(|e| panic!("{e}"));
    }
    timed("refresh of the occupancy grid after them", || {
        mapper.occupancy_grid()
    })
    .unwrap_or_else(|e| panic!("{e}"));
}

/// ATM alone on `arcs`: the batch, and `extra`'s arcs inserted one by one.
fn atm_benches(
    c: &mut Criterion,
    label: &str,
    arcs: &[arcmap_core::Arc],
    extra: &[Echo],
    spec: &GridSpec,
    params: &Params,
) {
    let mut group = c.benchmark_group("scale");
    group.sample_size(10);
    let atm_params = params.atm;
    group.throughput(Throughput::Elements(arcs.len() as u64));
    group.bench_function(format!("{label}/atm_batch"), |b| {
        b.iter(|| atm::transversal_median(arcs, spec, &atm_params))
    });
    let extra_arcs: Vec<arcmap_core::Arc> = extra
        .iter()
        .filter_map(|e| arcmap_core::Arc::from_echo(e, &params.arcs).ok())
        .collect();
    let mut index = AtmIndex::new(&atm_params);
    index.insert_batch(arcs);
    group.throughput(Throughput::Elements(extra_arcs.len() as u64));
    group.bench_function(format!("{label}/atm_insert_1000_online"), |b| {
        b.iter_batched(
            || index.clone(),
            |mut ix| {
                for a in &extra_arcs {
                    ix.insert(a);
                }
                ix
            },
            BatchSize::LargeInput,
        )
    });
    group.finish();
}

criterion_group!(scale, benches);
criterion_main!(scale);
