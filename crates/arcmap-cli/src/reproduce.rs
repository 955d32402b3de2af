//! `arcmap reproduce`: the thesis's experiment matrix in one command.
//!
//! Runs the eight scenarios of the thesis (examples 1 and 2 of chapter 3;
//! rooms 1-3 with wall following and with Voronoi tracing, chapter 4) with
//! all seven methods (the thesis's five and the journal's PM and TBF) and
//! `--seeds N` seeds each (seeds `0..N`), and writes to `--out DIR`
//! (default `reproduction`):
//!
//! - `tables.md`: Tables 3.1 and 4.1-4.6 in the thesis's shape (its five
//!   methods), each arcmap figure beside the thesis's (mean ± sample
//!   standard deviation over the seeds when N > 1); the seven methods side
//!   by side on every scenario (error, fill ratio, CPU time; the thesis's
//!   figures in brackets for its five, none for PM and TBF); and a table of
//!   measures that do not reward emptiness, for the seven; the seven under
//!   both criteria: the journal's correct detection rates for full and
//!   empty regions per scenario, and per planner's rooms the thesis's MAE
//!   and fill ratio (its figures in brackets) beside the journal's error and
//!   rates and the CPU time, pooled per seed over rooms 1-3; the same
//!   tables are printed on stdout;
//! - `report.json`: one entry per scenario with its name and, per method,
//!   the measures of `arcmap process` (`metrics::Measures` and `cpu_ms`) as
//!   mean, standard deviation and per-seed values, and the thesis's values;
//!   and `files`, every other file with its size and SHA-256;
//! - `<scenario>.png`: a sheet of the world with the pair positions, the
//!   arc map and the seven maps, labelled (seed 0; see [`crate::sheet`]);
//! - `chart-<table>.png`: per table of `tables.md` (linked under it), its
//!   figures as grouped bars, one group per scenario or room, the seeds'
//!   mean with ± one sample standard deviation as whiskers, the thesis's
//!   figure as a paler bar beside arcmap's where it has one (CPU times on a
//!   log axis in ms, the thesis's converted from s); and
//!   `chart-error-vs-cpu.png`, error against CPU time per method and
//!   scenario, the journal's trade-off picture (see [`crate::charts`]).
//!   Charts without CPU times are the same bytes for the same seeds.
//!
//! The files are written as one set ([`output::OutputSet`]), after every
//! run: a failed or killed reproduction leaves the previous folder or the
//! new one, whole.
//!
//! Each scenario's poses are planned once (the planners are deterministic)
//! and simulated once per seed. The runs (scenario x seed) are simulated,
//! prepared, scored and drawn in parallel with rayon, in batches, and
//! collected in order, so every number but CPU time is identical whatever
//! the thread count. The processors themselves run one run at a time, so
//! that each processor's CPU time (`process::run`'s `cpu`, the code between
//! the thesis's `tic` and `toc`) is measured with the machine to itself
//! (but for other programs); it is the wall-clock time of the fastest of
//! three calls, comparable between methods, not a benchmark (see the
//! criterion benches).
//!
//! Progress goes to stderr as one rewritten line when stderr is a terminal,
//! and nothing is written there otherwise.

use crate::thesis_tables::{self, ThesisValues, ALL_METHODS, METHODS, SCENARIOS};
use crate::{charts, output, picture, sheet};
use anyhow::{bail, Context};
use arcmap_core::metrics;
use arcmap_core::process::{self, Method, Params};
use arcmap_core::{EchoSet, GridSpec, PairPose, PlannerKind, SensorParams, World};
use rayon::prelude::*;
use serde::Serialize;
use serde_json::Value;
use std::collections::BTreeMap;
use std::io::{IsTerminal, Write};
use std::path::PathBuf;
use std::sync::atomic::{AtomicUsize, Ordering};

/// Arguments of `arcmap reproduce`.
#[derive(Debug, clap::Args)]
pub struct ReproduceArgs {
    /// Seeds per scenario: the simulation runs with seeds 0..N.
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u64).range(1..=1000), allow_negative_numbers = true)]
    pub seeds: u64,
    /// Output folder for tables.md, report.json and the PNG sheets; created
    /// if missing (its parent must exist).
    #[arg(long, default_value = "reproduction")]
    pub out: PathBuf,
    /// The sensor's geometric model. Default: thesis, the raster model the
    /// thesis's tables were measured with; exact is arcmap's specular
    /// geometry.
    #[arg(long, value_enum, default_value_t = crate::SensorChoice::Thesis)]
    pub sensor: crate::SensorChoice,
    /// DM's rule for equal maxima: order (the thesis's) or curvature
    /// (chapter 5's proposal; see `arcmap_core::dm`).
    #[arg(long, value_enum, default_value_t = crate::DmTiesChoice::Order)]
    pub dm_ties: crate::DmTiesChoice,
}

/// One of the eight scenarios: a built-in world and a planner.
#[derive(Debug, Clone)]
struct ScenarioDef {
    name: &'static str,
    world: World,
    planner: PlannerKind,
    poses: Vec<PairPose>,
}

/// The eight scenarios, planned (poses computed once).
fn scenarios(sensor: &SensorParams) -> anyhow::Result<Vec<ScenarioDef>> {
    SCENARIOS
        .par_iter()
        .map(|&name| {
            let (world_name, planner) = match name.split_once('-') {
                Some((w, "wf")) => (w, Some(PlannerKind::WallFollowing)),
                Some((w, "vd")) => (w, Some(PlannerKind::VoronoiTracing)),
                _ => (name, None),
            };
            let world = arcmap_sim::world_by_name(world_name)?;
            let planner = planner.unwrap_or_else(|| arcmap_sim::default_planner(&world));
            let poses = arcmap_sim::plan(&world, &planner, sensor)
                .with_context(|| format!("cannot plan scenario {name}"))?;
            Ok(ScenarioDef {
                name,
                world,
                planner,
                poses,
            })
        })
        .collect()
}

/// One method's result in one run.
#[derive(Debug, Clone)]
struct MethodRun {
    /// The measures of `arcmap process`, as JSON (so that every numeric
    /// field of `metrics::Measures` is summarised without naming it here).
    measures: serde_json::Map<String, Value>,
}

/// One run: a scenario with one seed.
#[derive(Debug)]
struct Run {
    scenario: usize,
    echoes: usize,
    /// In [`ALL_METHODS`] order.
    methods: Vec<MethodRun>,
    /// The sheet, for seed 0.
    png: Option<Vec<u8>>,
}

/// The `process` method of a thesis table name.
fn method_of(name: &str) -> anyhow::Result<Method> {
    Method::ALL
        .iter()
        .copied()
        .find(|m| m.name().eq_ignore_ascii_case(name))
        .with_context(|| format!("no method {name}"))
}

/// A run simulated and prepared, waiting for its processors.
struct Staged {
    set: EchoSet,
    params: Params,
    prepared: process::Prepared,
}

/// Simulates one run and draws its arc map (the untimed stage).
fn stage(
    def: &ScenarioDef,
    seed: u64,
    sensor: &SensorParams,
    ties: arcmap_core::dm::DmTies,
) -> anyhow::Result<Staged> {
    let set: EchoSet =
        arcmap_sim::simulate_poses(&def.world, def.planner, sensor, seed, def.poses.clone())?;
    let mut params = Params::for_scenario(&set.scenario);
    params.dm.ties = ties;
    // The thesis's ATM intersects every pair of arcs (the rooms' most
    // crossed arc has 105 partners, over the default cap).
    params.atm.max_partners = None;
    // The grid of `arcmap process`: the thesis's 1 cm cells with its 2.5 m
    // of padding round the world.
    let spec = GridSpec::thesis(&def.world.bounds)?;
    let prepared = process::prepare(&set, spec, &params)?;
    Ok(Staged {
        set,
        params,
        prepared,
    })
}

/// Timed calls per processor; the fastest is reported.
const TIMINGS: usize = 3;

/// Runs the seven processors of one staged run, one after the other (the
/// timed stage). Each is called [`TIMINGS`] times and its CPU time is the
/// fastest call's, which filters out interruptions by other programs on
/// the machine; the map is the first call's (the calls are deterministic).
fn process_all(staged: &Staged) -> anyhow::Result<Vec<process::Outcome>> {
    ALL_METHODS
        .iter()
        .map(|name| {
            let method = method_of(name)?;
            let mut outcome = process::run(method, &staged.prepared, &staged.params)?;
            for _ in 1..TIMINGS {
                let again = process::run(method, &staged.prepared, &staged.params)?;
                outcome.cpu = outcome.cpu.min(again.cpu);
            }
            Ok(outcome)
        })
        .collect()
}

/// Scores one run's maps and, for seed 0, draws its sheet.
fn finish(
    def: &ScenarioDef,
    index: usize,
    seed: u64,
    staged: &Staged,
    outcomes: Vec<process::Outcome>,
) -> anyhow::Result<Run> {
    let (set, prepared) = (&staged.set, &staged.prepared);
    let mut methods = Vec::with_capacity(ALL_METHODS.len());
    let mut maps = Vec::with_capacity(ALL_METHODS.len());
    let truth = metrics::GroundTruth::new(&def.world, &prepared.spec);
    for outcome in outcomes {
        let measures = truth.evaluate_processed(&outcome.map)?;
        let mut json = match serde_json::to_value(&measures)? {
            Value::Object(m) => m,
            _ => bail!("measures are not a JSON object"),
        };
        json.insert(
            "cpu_ms".into(),
            serde_json::json!(outcome.cpu.as_secs_f64() * 1e3),
        );
        methods.push(MethodRun { measures: json });
        maps.push(outcome.map);
    }
    let png = if seed == 0 {
        let notes = ALL_METHODS
            .iter()
            .zip(&methods)
            .map(|(name, m)| {
                let num = |k: &str| m.measures.get(k).and_then(Value::as_f64);
                format!(
                    "{name:<3} MAE {:>5} px  fill {:>6}  {:>7.1} ms",
                    num("mae_px").map_or("-".into(), |v| format!("{v:.1}")),
                    num("fill_pct").map_or("-".into(), |v| format!("{v:.1}%")),
                    num("cpu_ms").unwrap_or(f64::NAN)
                )
            })
            .chain([
                String::new(),
                format!("{} poses, {} echoes", def.poses.len(), set.echoes.len()),
            ])
            .collect();
        let input = sheet::SheetInput {
            title: format!(
                "{} - {} in {}, seed 0 (arcmap {})",
                def.name,
                def.planner.short_name(),
                def.world.name,
                arcmap_core::VERSION
            ),
            world: &def.world,
            poses: &def.poses,
            votes: &prepared.votes,
            maps: ALL_METHODS
                .iter()
                .zip(&maps)
                .map(|(n, m)| (n.to_string(), m))
                .collect(),
            notes,
        };
        Some(picture::encode_png(&sheet::render(&input))?)
    } else {
        None
    };
    Ok(Run {
        scenario: index,
        echoes: set.echoes.len(),
        methods,
        png,
    })
}

/// Mean, sample standard deviation and count of some numbers.
#[derive(Debug, Clone, Copy, Serialize)]
struct Stat {
    mean: f64,
    std: f64,
    n: usize,
}

impl Stat {
    fn of(values: &[f64]) -> Option<Stat> {
        if values.is_empty() {
            return None;
        }
        let n = values.len();
        let mean = values.iter().sum::<f64>() / n as f64;
        let std = if n > 1 {
            (values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1) as f64).sqrt()
        } else {
            0.0
        };
        Some(Stat { mean, std, n })
    }
}

/// One method in one scenario of the report.
#[derive(Debug, Serialize)]
struct MethodReport {
    method: &'static str,
    /// Mean, std and count over seeds of every numeric measure (null when
    /// no seed gave a number).
    measures: BTreeMap<String, Option<Stat>>,
    /// The measures of each seed, in seed order.
    per_seed: Vec<serde_json::Map<String, Value>>,
    /// The thesis's values.
    thesis: Option<ThesisValues>,
}

/// One scenario of the report.
#[derive(Debug, Serialize)]
struct ScenarioReport {
    name: &'static str,
    world: String,
    planner: &'static str,
    poses: usize,
    echoes: Stat,
    methods: Vec<MethodReport>,
}

/// The whole report.
#[derive(Debug, Serialize)]
struct Report {
    arcmap_version: &'static str,
    /// The sensor's geometric model (`exact` or `thesis`).
    sensor: &'static str,
    /// DM's rule for equal maxima (`order`, the thesis's, or `curvature`).
    dm_ties: &'static str,
    seeds: Vec<u64>,
    scenarios: Vec<ScenarioReport>,
    /// Every other file of the set with its size and SHA-256.
    files: Vec<output::SetFile>,
}

fn summarise(
    defs: &[ScenarioDef],
    runs: &[Run],
    seeds: u64,
    sensor: &SensorParams,
    ties: arcmap_core::dm::DmTies,
) -> Report {
    let scenarios = defs
        .iter()
        .enumerate()
        .map(|(si, def)| {
            let mine: Vec<&Run> = runs.iter().filter(|r| r.scenario == si).collect();
            let echoes: Vec<f64> = mine.iter().map(|r| r.echoes as f64).collect();
            let methods = ALL_METHODS
                .iter()
                .enumerate()
                .map(|(mi, &method)| {
                    let per_seed: Vec<_> = mine
                        .iter()
                        .map(|r| r.methods[mi].measures.clone())
                        .collect();
                    let mut keys: Vec<&String> = per_seed.iter().flat_map(|m| m.keys()).collect();
                    keys.sort();
                    keys.dedup();
                    let measures = keys
                        .into_iter()
                        .map(|k| {
                            let vals: Vec<f64> =
                                per_seed.iter().filter_map(|m| m.get(k)?.as_f64()).collect();
                            (k.clone(), Stat::of(&vals))
                        })
                        .collect();
                    MethodReport {
                        method,
                        measures,
                        per_seed,
                        thesis: thesis_tables::thesis_values(def.name, method),
                    }
                })
                .collect();
            ScenarioReport {
                name: def.name,
                world: def.world.name.clone(),
                planner: def.planner.short_name(),
                poses: def.poses.len(),
                echoes: Stat::of(&echoes).unwrap_or(Stat {
                    mean: 0.0,
                    std: 0.0,
                    n: 0,
                }),
                methods,
            }
        })
        .collect();
    Report {
        arcmap_version: arcmap_core::VERSION,
        sensor: sensor.model.name(),
        dm_ties: ties.name(),
        seeds: (0..seeds).collect(),
        scenarios,
        files: Vec::new(),
    }
}

/// Which measure a table shows.
#[derive(Clone, Copy)]
enum Measure {
    Mae,
    Fill,
    Cpu,
}

impl Measure {
    fn key(self) -> &'static str {
        match self {
            Measure::Mae => "mae_px",
            Measure::Fill => "fill_pct",
            Measure::Cpu => "cpu_ms",
        }
    }
    fn thesis(self, t: &ThesisValues) -> f64 {
        match self {
            Measure::Mae => t.mae_px,
            Measure::Fill => t.fill_pct,
            Measure::Cpu => t.cpu_s,
        }
    }
    /// The thesis's figure in the unit of arcmap's (CPU: s to ms).
    fn thesis_in_our_unit(self, t: &ThesisValues) -> f64 {
        match self {
            Measure::Cpu => t.cpu_s * 1e3,
            _ => self.thesis(t),
        }
    }
    /// A chart panel's caption and y label.
    fn chart_labels(self) -> (&'static str, &'static str) {
        match self {
            Measure::Mae => ("Mean absolute error (room_suc)", "MAE (pixels)"),
            Measure::Fill => ("Fill ratio", "fill ratio (%)"),
            Measure::Cpu => (
                "CPU time (thesis: MATLAB on a P4; arcmap: this machine)",
                "CPU time (ms)",
            ),
        }
    }
}

/// Tables 4.1-4.6: number, title, planner, measure.
const ROOM_TABLES: [(&str, &str, &str, Measure); 6] = [
    (
        "4.1",
        "Mean absolute error (pixels), indoor simulations with WF",
        "wf",
        Measure::Mae,
    ),
    (
        "4.2",
        "Fill ratio (percent), indoor simulations with WF",
        "wf",
        Measure::Fill,
    ),
    (
        "4.3",
        "CPU time (arcmap ms, thesis s), indoor simulations with WF",
        "wf",
        Measure::Cpu,
    ),
    (
        "4.4",
        "Mean absolute error (pixels), indoor simulations with VD tracing",
        "vd",
        Measure::Mae,
    ),
    (
        "4.5",
        "Fill ratio (percent), indoor simulations with VD tracing",
        "vd",
        Measure::Fill,
    ),
    (
        "4.6",
        "CPU time (arcmap ms, thesis s), indoor simulations with VD tracing",
        "vd",
        Measure::Cpu,
    ),
];

/// `mean ± std (thesis)` for one cell.
fn cell(report: &Report, scenario: &str, method: &str, measure: Measure) -> String {
    let Some(s) = report.scenarios.iter().find(|s| s.name == scenario) else {
        return "?".into();
    };
    let Some(m) = s.methods.iter().find(|m| m.method == method) else {
        return "?".into();
    };
    let ours = match m.measures.get(measure.key()).copied().flatten() {
        Some(st) => {
            let digits = if matches!(measure, Measure::Cpu) && st.mean < 10.0 {
                2
            } else {
                1
            };
            if report.seeds.len() > 1 {
                format!("{:.*} ± {:.*}", digits, st.mean, digits, st.std)
            } else {
                format!("{:.*}", digits, st.mean)
            }
        }
        None => "n/a".into(),
    };
    match &m.thesis {
        Some(t) => format!("{ours} ({})", thesis_number(measure.thesis(t))),
        None => ours,
    }
}

/// A thesis figure as printed: whole numbers with one decimal (`32.0`),
/// others as they are (`0.67`, `7.12`).
fn thesis_number(v: f64) -> String {
    if v.fract() == 0.0 {
        format!("{v:.1}")
    } else {
        format!("{v}")
    }
}

/// The tables of the thesis, as Markdown.
fn tables(report: &Report) -> String {
    let mut md = String::new();
    let seeds = report.seeds.len();
    md.push_str("# arcmap reproduce: the thesis's tables beside arcmap's\n\n");
    md.push_str(&format!(
        "arcmap {}, sensor model `{}`, DM ties by {}, {} seed{} (0..{}). Each cell: arcmap's figure{} (the thesis's in brackets). \
         Mean absolute error in pixels (1 cm cells), fill ratio in percent, CPU time: arcmap \
         in milliseconds (this machine, runs in parallel), the thesis in seconds (MATLAB, P4).\n\n",
        report.arcmap_version,
        report.sensor,
        report.dm_ties,
        seeds,
        if seeds == 1 { "" } else { "s" },
        seeds,
        if seeds > 1 {
            " as mean ± sample standard deviation over the seeds"
        } else {
            ""
        },
    ));
    md.push_str("## Table 3.1: error criteria for the two simulation examples\n\n");
    md.push_str(
        "| method | MAE ex. 1 | MAE ex. 2 | fill ex. 1 | fill ex. 2 | CPU ex. 1 (ms (s)) | CPU ex. 2 (ms (s)) |\n",
    );
    md.push_str("|---|---|---|---|---|---|---|\n");
    for m in METHODS {
        md.push_str(&format!("| {m} "));
        for measure in [Measure::Mae, Measure::Fill, Measure::Cpu] {
            for s in ["example1", "example2"] {
                md.push_str(&format!("| {} ", cell(report, s, m, measure)));
            }
        }
        md.push_str("|\n");
    }
    md.push_str(&chart_link("3.1"));
    md.push_str(
        "\nFirings registered (each pose fires aa, ab, ba and bb; only a first echo is kept):\n\n\
         | scenario | poses | echoes | share of firings |\n|---|---|---|---|\n",
    );
    for sc in &report.scenarios {
        let firings = 4 * sc.poses;
        md.push_str(&format!(
            "| {} | {} | {:.1} | {:.1}% |\n",
            sc.name,
            sc.poses,
            sc.echoes.mean,
            100.0 * sc.echoes.mean / firings.max(1) as f64
        ));
    }
    md.push('\n');
    for (no, title, planner, measure) in ROOM_TABLES {
        md.push_str(&format!("\n## Table {no}: {title}\n\n"));
        md.push_str("| method | room 1 | room 2 | room 3 |\n|---|---|---|---|\n");
        for m in METHODS {
            md.push_str(&format!("| {m} "));
            for room in 1..=3 {
                md.push_str(&format!(
                    "| {} ",
                    cell(report, &format!("room{room}-{planner}"), m, measure)
                ));
            }
            md.push_str("|\n");
        }
        md.push_str(&chart_link(no));
    }
    md.push_str(&seven_methods(report));
    md.push_str(
        "\n## Beyond the thesis: measures that do not reward emptiness\n\n\
         Each cell: mean distance from the map's occupied cells to the true faces (cm) / \
         share of the true faces within 5 cm of an occupied cell (%), means over the seeds.\n\n",
    );
    scenario_header(&mut md);
    for m in ALL_METHODS {
        md.push_str(&format!("| {m} |"));
        for s in SCENARIOS {
            let get = |k: &str| {
                report
                    .scenarios
                    .iter()
                    .find(|x| x.name == s)
                    .and_then(|x| x.methods.iter().find(|y| y.method == m))
                    .and_then(|y| y.measures.get(k).copied().flatten())
                    .map_or("n/a".to_string(), |st| format!("{:.1}", st.mean))
            };
            md.push_str(&format!(
                " {} / {} |",
                get("mean_cell_error_cm"),
                get("wall_within_5cm_pct")
            ));
        }
        md.push('\n');
    }
    md.push_str(&chart_link("beyond"));
    md.push_str(&both_criteria(report));
    md.push_str(&format!(
        "\n## Error against CPU time\n\nThe journal's trade-off, per method and scenario: \
         ![error against CPU time]({SCATTER})\n"
    ));
    md
}

/// The Markdown line that shows a table's chart.
fn chart_link(table: &str) -> String {
    format!("\n![chart of table {table}]({})\n", chart_name(table))
}

/// The header of a table with one column per scenario.
fn scenario_header(md: &mut String) {
    md.push_str("| method |");
    for s in SCENARIOS {
        md.push_str(&format!(" {s} |"));
    }
    md.push_str("\n|---|");
    for _ in SCENARIOS {
        md.push_str("---|");
    }
    md.push('\n');
}

/// The journal's criteria (see `arcmap_core::metrics`): its two correct
/// detection rates, per key, with their table labels.
const JOURNAL_RATES: [(&str, &str); 2] = [
    ("full_correct_detection_pct", "full regions"),
    ("empty_correct_detection_pct", "empty regions"),
];

/// The scenario groups the summaries pool: the three rooms of each planner.
const ROOM_SETS: [(&str, &str); 2] = [("wf", "WF rooms"), ("vd", "VD rooms")];

/// The scenarios of one planner's rooms.
fn rooms_of(planner: &str) -> Vec<String> {
    (1..=3).map(|r| format!("room{r}-{planner}")).collect()
}

/// One measure of one method pooled over `scenarios`: per seed, the mean
/// over the scenarios; then mean and sample standard deviation over the
/// seeds. `None` when a scenario lacks the number for some seed.
fn pooled(report: &Report, scenarios: &[String], method: &str, key: &str) -> Option<Stat> {
    let runs: Vec<&MethodReport> = scenarios
        .iter()
        .map(|s| method_report(report, s, method))
        .collect::<Option<_>>()?;
    let per_seed: Vec<f64> = (0..report.seeds.len())
        .map(|k| {
            let vals: Vec<f64> = runs
                .iter()
                .map(|m| m.per_seed.get(k)?.get(key)?.as_f64())
                .collect::<Option<_>>()?;
            Some(vals.iter().sum::<f64>() / vals.len().max(1) as f64)
        })
        .collect::<Option<_>>()?;
    Stat::of(&per_seed)
}

/// The thesis's figure of `measure` for `method` averaged over `scenarios`
/// (in arcmap's unit), when it has one for each.
fn pooled_thesis(scenarios: &[String], method: &str, measure: Measure) -> Option<f64> {
    let vals: Vec<f64> = scenarios
        .iter()
        .map(|s| thesis_tables::thesis_values(s, method).map(|t| measure.thesis_in_our_unit(&t)))
        .collect::<Option<_>>()?;
    Some(vals.iter().sum::<f64>() / vals.len().max(1) as f64)
}

/// `mean ± std` of a pooled figure, `n/a` without one.
fn stat_text(report: &Report, st: Option<Stat>, digits: usize) -> String {
    match st {
        Some(st) if report.seeds.len() > 1 => {
            format!("{:.*} ± {:.*}", digits, st.mean, digits, st.std)
        }
        Some(st) => format!("{:.*}", digits, st.mean),
        None => "n/a".into(),
    }
}

/// The seven methods under both criteria: the journal's detection rates
/// per scenario, and per planner's rooms the thesis's measures (its
/// figures in brackets) beside the journal's.
fn both_criteria(report: &Report) -> String {
    let mut md = String::from(
        "\n## Beyond the thesis: the seven methods under both criteria\n\n\
         The journal's criteria (Barshan, IJRR 26(8), 2007): correct detection rates for full \
         and empty regions, cell for cell (full: the true walls' surface layer; empty: free \
         cells inside the world; see docs/report.md), and the error from the map's cells to \
         the true faces. Each cell: full % / empty %, means over the seeds.\n\n",
    );
    scenario_header(&mut md);
    for m in ALL_METHODS {
        md.push_str(&format!("| {m} |"));
        for s in SCENARIOS {
            let get = |k: &str| {
                pooled(report, &[s.to_string()], m, k)
                    .map_or("n/a".into(), |st| format!("{:.1}", st.mean))
            };
            md.push_str(&format!(
                " {} / {} |",
                get(JOURNAL_RATES[0].0),
                get(JOURNAL_RATES[1].0)
            ));
        }
        md.push('\n');
    }
    md.push_str(&chart_link("journal"));
    for (planner, label) in ROOM_SETS {
        let rooms = rooms_of(planner);
        md.push_str(&format!(
            "\n### Both criteria, {label} (per seed the mean over rooms 1-3)\n\n\
             | method | MAE (px) | fill (%) | error (cm) | full (%) | empty (%) | CPU (ms (s)) |\n\
             |---|---|---|---|---|---|---|\n"
        ));
        for m in ALL_METHODS {
            let thesis = |measure: Measure, digits: usize| {
                let ours = stat_text(report, pooled(report, &rooms, m, measure.key()), digits);
                // As printed in the thesis's tables: CPU in seconds.
                let unit = if matches!(measure, Measure::Cpu) {
                    1e-3
                } else {
                    1.0
                };
                match pooled_thesis(&rooms, m, measure) {
                    Some(t) => format!("{ours} ({:.*})", digits, t * unit),
                    None => ours,
                }
            };
            let ours = |k: &str| stat_text(report, pooled(report, &rooms, m, k), 1);
            md.push_str(&format!(
                "| {m} | {} | {} | {} | {} | {} | {} |\n",
                thesis(Measure::Mae, 1),
                thesis(Measure::Fill, 1),
                ours("mean_cell_error_cm"),
                ours(JOURNAL_RATES[0].0),
                ours(JOURNAL_RATES[1].0),
                thesis(Measure::Cpu, 2),
            ));
        }
    }
    md.push_str(&chart_link("both"));
    md
}

/// The seven methods of the journal version on every scenario: one table
/// per thesis measure, the thesis's figure in brackets where it has one
/// (its five methods; PM and TBF were not in the thesis).
fn seven_methods(report: &Report) -> String {
    let mut md = String::from(
        "\n## Beyond the thesis: the seven methods of the journal version\n\n\
         The thesis's five and the two the journal adds (Barshan, IJRR 26(8), 2007): \
         point marking along the line of sight (PM) and triangulation-based fusion \
         (TBF, Wijk and Christensen 2000). The thesis's figures in brackets; PM and \
         TBF have none.\n",
    );
    for (title, measure, suffix) in [
        ("Mean absolute error (pixels)", Measure::Mae, "mae"),
        ("Fill ratio (percent)", Measure::Fill, "fill"),
        ("CPU time (arcmap ms, thesis s)", Measure::Cpu, "cpu"),
    ] {
        md.push_str(&format!("\n### {title}\n\n"));
        scenario_header(&mut md);
        for m in ALL_METHODS {
            md.push_str(&format!("| {m} |"));
            for s in SCENARIOS {
                md.push_str(&format!(" {} |", cell(report, s, m, measure)));
            }
            md.push('\n');
        }
        md.push_str(&chart_link(&format!("seven-{suffix}")));
    }
    md
}

/// One method's entry in one scenario of the report.
fn method_report<'a>(report: &'a Report, scenario: &str, method: &str) -> Option<&'a MethodReport> {
    report
        .scenarios
        .iter()
        .find(|s| s.name == scenario)?
        .methods
        .iter()
        .find(|m| m.method == method)
}

/// One panel: `groups` (scenario, label) by `methods`, one measure, the
/// thesis's figure beside arcmap's when `thesis` gives one.
fn panel(
    report: &Report,
    groups: &[(&str, &str)],
    methods: &[&str],
    key: &str,
    (caption, y_label): (&str, &str),
    thesis: Option<Measure>,
) -> charts::Panel {
    let bars = groups
        .iter()
        .map(|(scenario, _)| {
            methods
                .iter()
                .map(|method| {
                    let m = method_report(report, scenario, method)?;
                    let st = m.measures.get(key).copied().flatten()?;
                    Some(charts::Bar {
                        mean: st.mean,
                        std: st.std,
                        thesis: thesis
                            .zip(m.thesis.as_ref())
                            .map(|(t, v)| t.thesis_in_our_unit(v)),
                    })
                })
                .collect()
        })
        .collect();
    charts::Panel {
        caption: caption.into(),
        y_label: y_label.into(),
        log: key == Measure::Cpu.key(),
        groups: groups.iter().map(|g| g.1.to_string()).collect(),
        series: methods.iter().map(|m| m.to_string()).collect(),
        bars,
    }
}

/// A panel of one of the thesis's measures, with its figures.
fn thesis_panel(
    report: &Report,
    groups: &[(&str, &str)],
    methods: &[&str],
    measure: Measure,
) -> charts::Panel {
    panel(
        report,
        groups,
        methods,
        measure.key(),
        measure.chart_labels(),
        Some(measure),
    )
}

/// The rooms of one planner as chart groups.
fn room_groups(planner: &str) -> Vec<(String, String)> {
    (1..=3)
        .map(|r| (format!("room{r}-{planner}"), format!("room {r}")))
        .collect()
}

/// The eight scenarios as chart groups.
fn scenario_groups() -> Vec<(&'static str, &'static str)> {
    SCENARIOS.iter().map(|s| (*s, *s)).collect()
}

/// What each plotted number is: a mean over the seeds, or seed 0's.
fn seeds_note(report: &Report) -> String {
    match report.seeds.len() {
        1 => "seed 0".into(),
        n => format!("mean over {n} seeds"),
    }
}

/// The subtitle of every bar chart: what a bar and its whisker are.
fn chart_note(report: &Report) -> String {
    let n = report.seeds.len();
    if n > 1 {
        format!("solid bars: arcmap, mean over {n} seeds; whiskers: ± 1 sample standard deviation")
    } else {
        "solid bars: arcmap, seed 0".into()
    }
}

/// Every chart of the set, `(file name, PNG)`: one per table of
/// `tables.md` (its file name is linked under the table) and the scatter of
/// error against CPU time.
fn charts(report: &Report) -> anyhow::Result<Vec<(String, Vec<u8>)>> {
    let note = chart_note(report);
    let mut out = Vec::new();
    let mut bar = |name: &str, title: String, panels: Vec<charts::Panel>| -> anyhow::Result<()> {
        let chart = charts::BarChart {
            title,
            subtitle: note.clone(),
            panels,
        };
        out.push((
            name.to_string(),
            charts::bar_chart_png(&chart).with_context(|| format!("chart {name}"))?,
        ));
        Ok(())
    };
    let examples = [("example1", "example 1"), ("example2", "example 2")];
    bar(
        &chart_name("3.1"),
        "Table 3.1: the two simulation examples".into(),
        [Measure::Mae, Measure::Fill, Measure::Cpu]
            .into_iter()
            .map(|m| thesis_panel(report, &examples, &METHODS, m))
            .collect(),
    )?;
    for (no, title, planner, measure) in ROOM_TABLES {
        let groups = room_groups(planner);
        let groups: Vec<(&str, &str)> = groups
            .iter()
            .map(|(a, b)| (a.as_str(), b.as_str()))
            .collect();
        bar(
            &chart_name(no),
            format!("Table {no}: {title}"),
            vec![thesis_panel(report, &groups, &METHODS, measure)],
        )?;
    }
    let all = scenario_groups();
    for (suffix, measure) in [
        ("mae", Measure::Mae),
        ("fill", Measure::Fill),
        ("cpu", Measure::Cpu),
    ] {
        bar(
            &chart_name(&format!("seven-{suffix}")),
            format!("The seven methods: {}", measure.chart_labels().0),
            vec![thesis_panel(report, &all, &ALL_METHODS, measure)],
        )?;
    }
    bar(
        &chart_name("beyond"),
        "Measures that do not reward emptiness".into(),
        vec![
            panel(
                report,
                &all,
                &ALL_METHODS,
                "mean_cell_error_cm",
                (
                    "Mean distance from map cells to the true faces",
                    "error (cm)",
                ),
                None,
            ),
            panel(
                report,
                &all,
                &ALL_METHODS,
                "wall_within_5cm_pct",
                ("True faces within 5 cm of a map cell", "faces found (%)"),
                None,
            ),
        ],
    )?;
    bar(
        &chart_name("journal"),
        "The journal's correct detection rates".into(),
        JOURNAL_RATES
            .iter()
            .map(|(key, label)| {
                let caption = format!("Correct detection rate, {label} (cell for cell)");
                panel(
                    report,
                    &all,
                    &ALL_METHODS,
                    key,
                    (&caption, "correct (%)"),
                    None,
                )
            })
            .collect(),
    )?;
    bar(
        &chart_name("both"),
        "Both criteria, pooled over rooms 1-3 per planner".into(),
        both_panels(report),
    )?;
    out.push((SCATTER.to_string(), scatter(report)?));
    Ok(out)
}

/// The panels of the both-criteria chart: one per column of its tables,
/// one group per planner's rooms.
fn both_panels(report: &Report) -> Vec<charts::Panel> {
    let sets: Vec<(Vec<String>, &str)> = ROOM_SETS
        .iter()
        .map(|(planner, label)| (rooms_of(planner), *label))
        .collect();
    let mut columns: Vec<(&str, (String, String), Option<Measure>)> = Vec::new();
    for m in [Measure::Mae, Measure::Fill] {
        let (c, y) = m.chart_labels();
        columns.push((m.key(), (c.into(), y.into()), Some(m)));
    }
    columns.push((
        "mean_cell_error_cm",
        (
            "Mean distance from map cells to the true faces".into(),
            "error (cm)".into(),
        ),
        None,
    ));
    for (key, label) in JOURNAL_RATES {
        columns.push((
            key,
            (
                format!("Correct detection rate, {label}"),
                "correct (%)".into(),
            ),
            None,
        ));
    }
    let (c, y) = Measure::Cpu.chart_labels();
    columns.push((Measure::Cpu.key(), (c.into(), y.into()), Some(Measure::Cpu)));
    columns
        .into_iter()
        .map(|(key, (caption, y_label), thesis)| charts::Panel {
            caption,
            y_label,
            log: key == Measure::Cpu.key(),
            groups: sets.iter().map(|s| s.1.to_string()).collect(),
            series: ALL_METHODS.iter().map(|m| m.to_string()).collect(),
            bars: sets
                .iter()
                .map(|(rooms, _)| {
                    ALL_METHODS
                        .iter()
                        .map(|m| {
                            let st = pooled(report, rooms, m, key)?;
                            Some(charts::Bar {
                                mean: st.mean,
                                std: st.std,
                                thesis: thesis.and_then(|t| pooled_thesis(rooms, m, t)),
                            })
                        })
                        .collect()
                })
                .collect(),
        })
        .collect()
}

/// The scatter's file name.
const SCATTER: &str = "chart-error-vs-cpu.png";

/// A bar chart's file name.
fn chart_name(table: &str) -> String {
    format!("chart-{table}.png")
}

/// Error against CPU time, one point per method and scenario (the
/// journal's trade-off picture).
fn scatter(report: &Report) -> anyhow::Result<Vec<u8>> {
    let series = |key: &str| -> Vec<charts::ScatterSeries> {
        ALL_METHODS
            .iter()
            .map(|&method| charts::ScatterSeries {
                name: method.into(),
                points: report
                    .scenarios
                    .iter()
                    .filter_map(|s| {
                        let m = s.methods.iter().find(|m| m.method == method)?;
                        let get = |k: &str| m.measures.get(k).copied().flatten().map(|st| st.mean);
                        Some((get("cpu_ms")?, get(key)?))
                    })
                    .collect(),
            })
            .collect()
    };
    let panels = [
        charts::ScatterPanel {
            caption: "Thesis's mean absolute error (room_suc)".into(),
            y_label: "MAE (pixels)".into(),
            series: series("mae_px"),
        },
        charts::ScatterPanel {
            caption: "Mean distance from map cells to the true faces".into(),
            y_label: "error (cm)".into(),
            series: series("mean_cell_error_cm"),
        },
    ];
    charts::scatter_png(
        "Error against CPU time, per method",
        &format!(
            "small dots: one per scenario ({}); large: the method's mean error at the \
             geometric mean of its CPU times",
            seeds_note(report)
        ),
        &panels,
    )
}

/// Runs per batch: staged runs hold their arc maps and DM sub-maps (a few
/// MB each), so memory stays bounded whatever `--seeds`.
const BATCH: usize = 8;

/// Runs `arcmap reproduce`.
pub fn run(args: ReproduceArgs) -> anyhow::Result<()> {
    output::check_out_dir(&args.out)?;
    let sensor = args.sensor.params();
    let defs = scenarios(&sensor)?;
    let jobs: Vec<(usize, u64)> = (0..defs.len())
        .flat_map(|s| (0..args.seeds).map(move |seed| (s, seed)))
        .collect();
    let total = jobs.len();
    let done = AtomicUsize::new(0);
    let progress = std::io::stderr().is_terminal();
    let show = |n: usize| {
        if progress {
            let width = 30;
            let filled = n * width / total.max(1);
            let mut err = std::io::stderr().lock();
            let _ = write!(
                err,
                "\rreproduce [{}{}] {n}/{total} runs",
                "#".repeat(filled),
                " ".repeat(width - filled)
            );
            let _ = err.flush();
        }
    };
    show(0);
    let context = |&(s, seed): &(usize, u64)| format!("scenario {} seed {seed}", defs[s].name);
    let mut runs: Vec<Run> = Vec::with_capacity(total);
    for batch in jobs.chunks(BATCH) {
        // Simulate and draw the arc maps in parallel ...
        let staged: Vec<Staged> = batch
            .par_iter()
            .map(|job| {
                stage(&defs[job.0], job.1, &sensor, args.dm_ties.ties())
                    .with_context(|| context(job))
            })
            .collect::<anyhow::Result<_>>()?;
        // ... time the processors one run at a time, so that each has the
        // machine (and its own rayon parallelism) to itself ...
        let outcomes: Vec<Vec<process::Outcome>> = batch
            .iter()
            .zip(&staged)
            .map(|(job, st)| process_all(st).with_context(|| context(job)))
            .collect::<anyhow::Result<_>>()?;
        // ... and score and draw in parallel again.
        let finished: Vec<Run> = batch
            .par_iter()
            .zip(staged.par_iter())
            .zip(outcomes.into_par_iter())
            .map(|((job, st), out)| {
                let r = finish(&defs[job.0], job.0, job.1, st, out).with_context(|| context(job));
                show(done.fetch_add(1, Ordering::Relaxed) + 1);
                r
            })
            .collect::<anyhow::Result<_>>()?;
        runs.extend(finished);
    }
    if progress {
        eprintln!();
    }
    let mut report = summarise(&defs, &runs, args.seeds, &sensor, args.dm_ties.ties());
    let md = tables(&report);
    // One set, its report written last (see `crate::output`).
    let mut out = output::OutputSet::begin(&args.out)?;
    for r in &runs {
        if let Some(png) = &r.png {
            out.add(&format!("{}.png", defs[r.scenario].name), png)?;
        }
    }
    let charts = charts(&report)?;
    for (name, png) in &charts {
        out.add(name, png)?;
    }
    out.add("tables.md", md.as_bytes())?;
    report.files = out.manifest();
    out.commit(&serde_json::to_vec_pretty(&report)?)?;
    let mut stdout = std::io::stdout().lock();
    stdout.write_all(md.as_bytes())?;
    writeln!(
        stdout,
        "\nwrote tables.md, report.json, {} sheets and {} charts to {}",
        defs.len(),
        charts.len(),
        args.out.display()
    )?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stat_is_mean_and_sample_standard_deviation() {
        let s = Stat::of(&[1.0, 2.0, 3.0, 4.0]).unwrap();
        assert_eq!(s.mean, 2.5);
        assert!((s.std - (5.0f64 / 3.0).sqrt()).abs() < 1e-12);
        assert_eq!(s.n, 4);
        assert_eq!(Stat::of(&[7.0]).unwrap().std, 0.0);
        assert!(Stat::of(&[]).is_none());
    }

    #[test]
    fn thesis_numbers_print_as_in_the_thesis() {
        assert_eq!(thesis_number(32.0), "32.0");
        assert_eq!(thesis_number(0.67), "0.67");
        assert_eq!(thesis_number(3850.8), "3850.8");
    }

    #[test]
    fn every_table_name_is_a_process_method() {
        for m in ALL_METHODS {
            assert_eq!(method_of(m).unwrap().name(), m.to_ascii_lowercase());
        }
    }
}
