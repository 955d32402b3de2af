//! `arcmap process`: an echo log (or a vote-grid picture) in, maps and a
//! JSON report out.
//!
//! The pipeline is [`arcmap_core::process`]: the arc map is built first
//! (untimed, as the thesis's `tic` comes after `sonarPut5`), then each
//! method runs and is timed alone. Defaults are
//! [`Params::for_scenario`]'s (the thesis's settings for the scenario the log
//! records); flags override them. Nothing is written before every
//! method has run, and the outputs are written as one set
//! ([`crate::output::OutputSet`]): a failed or killed run leaves the
//! previous run's folder or this run's, whole, never a mix. The report's
//! fields are documented in `docs/report.md`.

use crate::output::{OutputSet, SetFile};
use crate::picture;
use anyhow::{bail, Context};
use arcmap_core::atm::AtmVariant;
use arcmap_core::dm::Doi;
use arcmap_core::metrics::{GroundTruth, Measures};
use arcmap_core::mp::MpOp;
use arcmap_core::process::{self, DmLayout, Method, Outcome, Params, Prepared};
use arcmap_core::{Aabb, EchoSet, GridError, GridSpec, Point2, VoteGrid};
use serde::Serialize;
use std::io::IsTerminal;
use std::path::{Path, PathBuf};

/// The version of the `report.json` layout (see `docs/report.md`).
pub const REPORT_SCHEMA_VERSION: u32 = 1;

/// Arguments of `arcmap process`.
#[derive(Debug, clap::Args)]
pub struct ProcessArgs {
    /// Methods to run: vt, mp, dm, atm, bu, pm, tbf, or all (the seven;
    /// comma-separated list allowed, e.g. `vt,dm`).
    #[arg(short, long, default_value = "all")]
    pub method: String,
    /// The echo log (MCAP) or ROS 2 bag to read; `-` for stdin. Default:
    /// stdin when it is not a terminal.
    #[arg(short, long, value_name = "FILE", conflicts_with = "votes")]
    pub input: Option<PathBuf>,
    /// A vote grid as a grayscale PNG (8 or 16 bit, pixel = votes, row 0 on
    /// top) instead of a log; only vt, mp and dm can run on it.
    #[arg(long, value_name = "FILE")]
    pub votes: Option<PathBuf>,
    /// Output folder (created if its parent exists).
    #[arg(short, long, value_name = "DIR")]
    pub out: PathBuf,
    /// VT: keep cells with at least T votes (thesis: 4 indoors, 5 in
    /// example 2).
    #[arg(long, value_name = "T", allow_negative_numbers = true)]
    pub threshold: Option<u16>,
    /// MP: thinning (bwmorph 'thin') or opening with a 3x3 square.
    #[arg(long, value_name = "thin|open")]
    pub mp_op: Option<String>,
    /// MP: number of iterations (thesis: thinning x4 indoors).
    #[arg(long, value_name = "N", allow_negative_numbers = true)]
    pub iterations: Option<u32>,
    /// DM: direction of interest: groups (the four Cartesian sub-maps,
    /// indoors), rows, cols (all echoes in one map, scanned per row / per
    /// column), radial (about the planner's centre, or the grid's centre),
    /// auto (the default's sub-maps, each scanned perpendicular to the
    /// maximum spread of its votes; `arcmap_core::dm::spread_of`).
    #[arg(long, value_name = "rows|cols|groups|radial|auto")]
    pub doi: Option<String>,
    /// DM: passes of bridge + dilate after the maximum (thesis: 0 indoors,
    /// 2 in the chapter 3 examples).
    #[arg(long, value_name = "N", allow_negative_numbers = true)]
    pub dm_post_passes: Option<u32>,
    /// DM at floor scale: the maximum within windows of this many metres
    /// along each scan line (the sensor's reach, a room's size), or `line`
    /// for the thesis's one maximum per whole line, which keeps only the
    /// first wall of a floor's many along a line. Default: windows of the
    /// sensor's reach (the log's recording window; 8.07 m for the default
    /// sensor) in a world longer than twice that, else `line` (every
    /// thesis world).
    #[arg(long, value_name = "M|line", allow_negative_numbers = true)]
    pub dm_window: Option<String>,
    /// DM: equal maxima of a scan line go to the first in scan order (the
    /// thesis's, the default) or by the curvature of their arcs (chapter 5).
    #[arg(long, value_enum)]
    pub dm_ties: Option<crate::DmTiesChoice>,
    /// ATM: published (Choset et al. 2003, transversal intersections) or
    /// thesis (shared cells, per-coordinate median).
    #[arg(long, value_name = "published|thesis")]
    pub atm_variant: Option<String>,
    /// ATM: smallest crossing angle of a transversal intersection, degrees.
    #[arg(long, value_name = "DEG", allow_negative_numbers = true)]
    pub min_crossing_angle: Option<f64>,
    /// ATM: most partners per arc, the most recent earlier arcs that
    /// cross it (default 16, which bounds the work where echoes pile up);
    /// 0 for all of them, as the thesis and `arcmap reproduce` do.
    #[arg(long, value_name = "N", allow_negative_numbers = true)]
    pub atm_partners: Option<usize>,
    /// Padding of the grid around the world's bounds, metres (thesis: 2.5).
    #[arg(long, value_name = "M", default_value_t = GridSpec::THESIS_PADDING, allow_negative_numbers = true)]
    pub grid_padding: f64,
    /// Cell size, metres (thesis: 0.01).
    #[arg(long, value_name = "M", default_value_t = GridSpec::THESIS_RESOLUTION, allow_negative_numbers = true)]
    pub resolution: f64,
    /// Also write each map as a Nav2 map_server pair, `<method>.yaml` +
    /// `<method>.pgm`, into this folder (replaced whole, as --out).
    #[arg(long, value_name = "DIR")]
    pub nav2: Option<PathBuf>,
    /// Also write the maps as nav_msgs/msg/OccupancyGrid on
    /// /arcmap/<method>/map, and the vote grid (scaled to 0..100) on
    /// /arcmap/votes, into this MCAP file (CDR, ros2msg schemas).
    #[arg(long, value_name = "FILE")]
    pub mcap: Option<PathBuf>,
    /// ROS 2 bag input: a sensor_msgs/msg/Range topic to read (repeat for
    /// more). Default: every Range topic.
    #[arg(long = "range-topic", value_name = "TOPIC")]
    pub range_topics: Vec<String>,
    /// ROS 2 bag input: the frame the echoes are placed in. Default: odom if
    /// TF names it, else map.
    #[arg(long, value_name = "FRAME")]
    pub fixed_frame: Option<String>,
}

/// Where the data came from.
enum Input {
    /// An echo log, or a ROS 2 bag imported on the way in.
    Log {
        set: Box<EchoSet>,
        name: String,
        bag_frame: Option<String>,
    },
    /// A vote-grid picture.
    Votes { votes: VoteGrid, name: String },
}

/// Parses `--method`: a name, a comma-separated list, or `all`.
pub fn parse_methods(s: &str) -> anyhow::Result<Vec<Method>> {
    let mut out = Vec::new();
    for part in s.split(',').map(str::trim) {
        if part.eq_ignore_ascii_case("all") {
            out.extend(Method::ALL);
        } else {
            out.push(part.parse::<Method>()?);
        }
    }
    out.sort();
    out.dedup();
    if out.is_empty() {
        bail!("no method given");
    }
    Ok(out)
}

fn read_input(args: &ProcessArgs) -> anyhow::Result<Input> {
    if let Some(path) = &args.votes {
        let bytes =
            std::fs::read(path).with_context(|| format!("cannot read {}", path.display()))?;
        let votes = picture::votes_from_png(&bytes, args.resolution)
            .with_context(|| format!("cannot read vote grid {}", path.display()))?;
        return Ok(Input::Votes {
            votes,
            name: path.display().to_string(),
        });
    }
    let from_stdin = match &args.input {
        Some(p) if p.as_os_str() == "-" => true,
        Some(_) => false,
        None => {
            if std::io::stdin().is_terminal() {
                bail!("no input: give -i FILE (or -i - for stdin), --votes FILE, or pipe an echo log in");
            }
            true
        }
    };
    let path = match &args.input {
        Some(p) if !from_stdin => p.as_path(),
        _ => Path::new("-"),
    };
    // The report names the input as given: `-` for standard input.
    let options = arcmap_ros2::ImportOptions {
        range_topics: args.range_topics.clone(),
        fixed_frame: args.fixed_frame.clone(),
    };
    let log = crate::inspect::read_log(path, &options)?;
    Ok(Input::Log {
        set: Box::new(log.set),
        name: path.display().to_string(),
        bag_frame: log.bag_frame,
    })
}

/// The grid around a log's world; one past the cell limit (a building at
/// the thesis's 1 cm) is refused with the finest cell size of the 1-2-5
/// series that fits, so the error says what to run instead.
fn lay_out_grid(bounds: &Aabb, padding: f64, resolution: f64) -> anyhow::Result<GridSpec> {
    GridSpec::around(bounds, padding, resolution).map_err(|e| {
        let hint = match e {
            GridError::TooLarge { .. } => [
                0.001, 0.002, 0.005, 0.01, 0.02, 0.05, 0.1, 0.2, 0.5, 1.0, 2.0, 5.0, 10.0,
            ]
            .into_iter()
            .filter(|&r| r > resolution)
            .find(|&r| GridSpec::around(bounds, padding, r).is_ok())
            .map(|r| format!("; --resolution {r} or coarser fits")),
            GridError::Invalid(_) => None,
        };
        anyhow::anyhow!("cannot lay out the grid: {e}{}", hint.unwrap_or_default())
    })
}

/// `--doi`; `auto` keeps the current layout's sub-maps (the four groups,
/// or one map) and lets each one's spread give its direction.
fn parse_doi(s: &str, radial_centre: Point2, current: DmLayout) -> anyhow::Result<DmLayout> {
    Ok(match s.to_ascii_lowercase().as_str() {
        "auto" => match current {
            DmLayout::Groups | DmLayout::AutoGroups => DmLayout::AutoGroups,
            _ => DmLayout::AutoSingle,
        },
        "groups" => DmLayout::Groups,
        "rows" => DmLayout::Single(Doi::Rows),
        "cols" | "columns" => DmLayout::Single(Doi::Cols),
        "radial" => DmLayout::Radial {
            centre: radial_centre,
        },
        other => bail!("unknown --doi '{other}' (known: rows, cols, groups, radial, auto)"),
    })
}

/// Applies the flags over the defaults.
fn apply_flags(
    params: &mut Params,
    args: &ProcessArgs,
    radial_centre: Point2,
) -> anyhow::Result<()> {
    if let Some(t) = args.threshold {
        params.vt_threshold = t;
    }
    if let Some(op) = &args.mp_op {
        params.mp.op = match op.to_ascii_lowercase().as_str() {
            "thin" => MpOp::Thin,
            "open" => MpOp::Open,
            other => bail!("unknown --mp-op '{other}' (known: thin, open)"),
        };
    }
    if let Some(n) = args.iterations {
        params.mp.iterations = n;
    }
    if let Some(d) = &args.doi {
        params.dm.layout = parse_doi(d, radial_centre, params.dm.layout)?;
    }
    if let Some(n) = args.dm_post_passes {
        params.dm.post_passes = n;
    }
    if let Some(t) = args.dm_ties {
        params.dm.ties = t.ties();
    }
    if let Some(text) = &args.dm_window {
        params.dm.window = if text.eq_ignore_ascii_case("line") {
            None
        } else {
            match text.parse::<f64>() {
                Ok(m) if m.is_finite() && m > 0.0 => Some(m),
                _ => {
                    bail!("--dm-window must be a positive length in metres or 'line', got '{text}'")
                }
            }
        };
    }
    if let Some(v) = &args.atm_variant {
        params.atm.variant = match v.to_ascii_lowercase().as_str() {
            "published" => AtmVariant::Published,
            "thesis" => AtmVariant::ThesisSharedCells,
            other => bail!("unknown --atm-variant '{other}' (known: published, thesis)"),
        };
    }
    if let Some(k) = args.atm_partners {
        params.atm.max_partners = (k > 0).then_some(k);
    }
    if let Some(deg) = args.min_crossing_angle {
        if !(deg.is_finite() && (0.0..=90.0).contains(&deg)) {
            bail!("--min-crossing-angle must lie in [0, 90] degrees, got {deg:?}");
        }
        params.atm.min_crossing_angle = deg.to_radians();
    }
    Ok(())
}

/// The parameters of one method as they appear in `report.json`.
pub fn method_params_json(method: Method, params: &Params) -> serde_json::Value {
    use serde_json::json;
    match method {
        Method::Vt => json!({ "threshold": params.vt_threshold }),
        Method::Mp => json!({
            "op": match params.mp.op { MpOp::Thin => "thin", MpOp::Open => "open" },
            "iterations": params.mp.iterations,
        }),
        Method::Dm => {
            let mut v = json!({
                "doi": params.dm.layout.name(),
                "post_passes": params.dm.post_passes,
                "ties": params.dm.ties.name(),
            });
            if let DmLayout::Radial { centre } = params.dm.layout {
                v["centre"] = json!([centre.x, centre.y]);
            }
            if let Some(m) = params.dm.window {
                v["window_m"] = json!(m);
            }
            v
        }
        Method::Atm => json!({
            "variant": match params.atm.variant {
                AtmVariant::Published => "published",
                AtmVariant::ThesisSharedCells => "thesis",
            },
            "min_crossing_angle_deg": params.atm.min_crossing_angle.to_degrees(),
            "isolated": match params.atm.isolated {
                arcmap_core::atm::IsolatedArcs::Drop => "drop",
                arcmap_core::atm::IsolatedArcs::Midpoint => "midpoint",
            },
            // null: every pair (the thesis's).
            "max_partners": params.atm.max_partners,
        }),
        Method::Bu => serde_json::to_value(params.bu).unwrap_or(serde_json::Value::Null),
        // One cell per echo: nothing to set.
        Method::Pm => json!({}),
        Method::Tbf => json!({
            "max_baseline_m": params.tbf.max_baseline,
            "min_crossing_angle_deg": params.tbf.min_crossing_angle.to_degrees(),
            "range_tolerance_m": params.tbf.range_tolerance,
            "min_confirmations": params.tbf.min_confirmations,
            "max_partners": params.tbf.max_partners,
        }),
    }
}

/// The scenario part of the report.
#[derive(Debug, Serialize)]
pub struct ScenarioSummary {
    /// World name.
    pub world: String,
    /// Planner short name (`wf`, `vd`, `rows`, `scanner`, `given`).
    pub planner: String,
    /// The planner with its parameters (e.g. the scanner's centre).
    pub planner_detail: arcmap_core::PlannerKind,
    /// Simulation seed.
    pub seed: u64,
    /// The sensor's geometric model (`exact` or `thesis`); its constants
    /// are in `sensor.model`.
    pub sensor_model: &'static str,
    /// Number of pair poses.
    pub poses: usize,
    /// Number of registered echoes.
    pub echoes: usize,
    /// Firings that registered no echo.
    pub missed_firings: usize,
    /// The arcmap version that made the log.
    pub log_arcmap_version: String,
    /// Sensor parameters, SI units.
    pub sensor: arcmap_core::SensorParams,
}

/// One method's entry in the report.
#[derive(Debug, Serialize)]
pub struct MethodReport {
    /// Method short name.
    pub method: &'static str,
    /// Its parameters.
    pub params: serde_json::Value,
    /// Its measures, when the world is known (absent for a picture or a
    /// log without a world, such as an imported ROS 2 bag).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub measures: Option<Measures>,
    /// Processing time, milliseconds (the timed stage only).
    pub cpu_ms: f64,
    /// Occupied cells of the map (value above 0).
    pub occupied_cells: usize,
}

/// The whole `report.json`.
#[derive(Debug, Serialize)]
pub struct Report {
    /// Layout version ([`REPORT_SCHEMA_VERSION`]).
    pub schema_version: u32,
    /// The arcmap version that wrote the report.
    pub arcmap_version: &'static str,
    /// `echo_log`, `ros2_bag` or `votes_png`.
    pub input_kind: &'static str,
    /// The input file (`-` for stdin).
    pub input: String,
    /// The scenario recorded in the log (absent for a picture).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub scenario: Option<ScenarioSummary>,
    /// The grid every map is drawn on.
    pub grid: GridSpec,
    /// How echoes became arcs (absent for a picture).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub arcs: Option<serde_json::Value>,
    /// Largest vote count in the arc map.
    pub max_votes: u16,
    /// One entry per method run, in the order vt, mp, dm, atm, bu, pm, tbf.
    pub methods: Vec<MethodReport>,
    /// What arcmap accepted in the input but a user should know (also
    /// printed on stderr as `arcmap: warning: ...`); empty when none.
    pub warnings: Vec<String>,
    /// Every other file of the output set, by name, with its size and
    /// SHA-256, so that a reader can check that the folder is one whole set.
    pub files: Vec<SetFile>,
}

/// The warning for echoes that repeat an earlier one exactly, printed on
/// stderr now and returned for the report: accepted (a log may hold a
/// reading twice) and processed as given, so each repeat counts again.
fn duplicate_warning(set: &arcmap_core::EchoSet) -> Option<String> {
    let repeats = set.duplicate_echoes();
    let &(earlier, first) = repeats.first()?;
    let text = format!(
        "{} echo(es) repeat an earlier echo exactly (same time, pair, firing and values; first: echo {first} repeats echo {earlier}); processed as given, each counting again",
        repeats.len()
    );
    eprintln!("arcmap: warning: {text}");
    Some(text)
}

/// One method's entry, from its outcome.
pub fn method_report(
    outcome: &Outcome,
    params: &Params,
    truth: Option<&GroundTruth>,
) -> anyhow::Result<MethodReport> {
    let measures = truth
        .map(|t| t.evaluate_processed(&outcome.map))
        .transpose()
        .with_context(|| format!("cannot score {}", outcome.method))?;
    Ok(MethodReport {
        method: outcome.method.name(),
        params: method_params_json(outcome.method, params),
        measures,
        cpu_ms: outcome.cpu.as_secs_f64() * 1e3,
        occupied_cells: outcome.map.count_occupied(),
    })
}

/// Runs `arcmap process`.
pub fn run(args: ProcessArgs) -> anyhow::Result<()> {
    let mut methods = parse_methods(&args.method)?;
    let out_dir = resolved(&crate::output::check_out_dir(&args.out)?);
    if let Some(dir) = &args.nav2 {
        // One set would replace the other: refuse the same folder.
        if resolved(&crate::output::check_out_dir(dir)?) == out_dir {
            bail!("--nav2 and --out name the same folder; give each its own");
        }
    }
    if let Some(file) = &args.mcap {
        crate::output::check_output_path(file)?;
        // A file inside a set's folder would make it a foreign folder.
        let parent = resolved(file.parent().unwrap_or(Path::new(".")));
        let sets = std::iter::once(out_dir.clone()).chain(args.nav2.as_deref().map(resolved));
        if sets.into_iter().any(|d| parent.starts_with(&d)) {
            bail!("--mcap must lie outside the --out and --nav2 folders");
        }
    }
    let input = read_input(&args)?;

    let mut warnings = Vec::new();
    let mut input_kind = "votes_png";
    let mut map_frame = MAP_FRAME.to_string();
    let (prepared, params, set) = match input {
        Input::Log {
            mut set,
            name,
            bag_frame,
        } => {
            input_kind = if bag_frame.is_some() {
                "ros2_bag"
            } else {
                "echo_log"
            };
            if let Some(f) = bag_frame {
                map_frame = f;
            }
            warnings.extend(duplicate_warning(&set));
            let spec = lay_out_grid(
                &set.scenario.world.bounds,
                args.grid_padding,
                args.resolution,
            )?;
            let mut params = Params::for_scenario(&set.scenario);
            let centre = match set.scenario.planner {
                arcmap_core::PlannerKind::AngularScanner { centre } => centre,
                _ => grid_centre(&spec),
            };
            apply_flags(&mut params, &args, centre)?;
            // What the report needs of the echoes, before they go to the
            // mapper: past it only BU reads them (moved into `prepared`).
            let scenario = summary(&set);
            let echoes = std::mem::take(&mut set.echoes);
            let prepared = process::prepare_owned(echoes, spec, &params, &methods)
                .with_context(|| format!("cannot process {name}"))?;
            (prepared, params, Some((set, name, scenario)))
        }
        Input::Votes { votes, name } => {
            let centre = grid_centre(&votes.spec());
            let mut params = Params::for_votes(Doi::Cols);
            apply_flags(&mut params, &args, centre)?;
            if params.dm.layout == DmLayout::Groups {
                bail!("--doi groups needs the echoes' bearings; with --votes use rows, cols or radial");
            }
            let explicit: Vec<Method> = methods
                .iter()
                .copied()
                .filter(|m| m.needs_echoes())
                .collect();
            if !args
                .method
                .split(',')
                .any(|m| m.trim().eq_ignore_ascii_case("all"))
            {
                if let Some(m) = explicit.first() {
                    return Err(process::ProcessError::NeedsEchoes(*m))
                        .with_context(|| format!("cannot run {m} on {name}"));
                }
            }
            // `all` on a picture: the methods a picture allows.
            methods.retain(|m| !m.needs_echoes());
            let doi = match params.dm.layout {
                DmLayout::Single(d) => d,
                _ => Doi::Cols,
            };
            // A picture's run is bounded as `prepare` bounds a log's.
            process::check_budget(
                &votes.spec(),
                &params,
                arcmap_core::budget::MemoryBudget::current(),
            )
            .with_context(|| format!("cannot process {name}"))?;
            let mut prepared = Prepared::from_votes(votes, doi);
            if params.dm.layout == DmLayout::AutoSingle {
                prepared.sub_maps = prepared.sub_maps.with_auto_doi();
            }
            (prepared, params, None)
        }
    };

    let mut outcomes = Vec::with_capacity(methods.len());
    for &m in &methods {
        outcomes.push(process::run(m, &prepared, &params).with_context(|| format!("{m} failed"))?);
    }
    // Past the methods only the grid and the arc map are read: the arcs,
    // BU's echoes, TBF's readings and DM's sub-maps go before the pictures
    // are drawn (at 10^6 echoes the pictures are the run's peak).
    let arc_count = prepared.arcs.len();
    let Prepared {
        spec: grid, votes, ..
    } = prepared;
    let (set, scenario) = match set {
        Some((set, name, summary)) => (Some((set, name)), Some(summary)),
        None => (None, None),
    };

    // A log without a world (an imported bag) has nothing to score against:
    // no measures and no overlays, rather than 0 % of nothing.
    let world = set
        .as_ref()
        .map(|(s, _)| &s.scenario.world)
        .filter(|w| has_truth(w));
    // The truth is worked out once, for every method's score and overlay.
    let truth = world.map(|w| GroundTruth::new(w, &grid));
    let poses: Vec<Point2> = set
        .as_ref()
        .map(|(s, _)| s.scenario.poses.iter().map(|p| p.position).collect())
        .unwrap_or_default();
    let mut pictures = vec![
        ("votes.png".to_string(), Picture::Votes),
        ("votes-view.png".to_string(), Picture::VotesView),
    ];
    for o in &outcomes {
        pictures.push((format!("{}.png", o.method), Picture::Map(o)));
        if truth.is_some() {
            pictures.push((format!("{}-overlay.png", o.method), Picture::Overlay(o)));
        }
    }
    // The scores and the pictures are independent: computed side by side,
    // the pictures on all threads, and written in order after. One score
    // at a time (each is parallel within): on grids finer than 5 mm a
    // score takes a distance transform of its map, 16 bytes a cell.
    // (Building the truth beside the pictures too was no faster on the
    // 1.05 M floor, and held more at once.)
    let (methods, encoded) = rayon::join(
        || {
            outcomes
                .iter()
                .map(|o| method_report(o, &params, truth.as_ref()))
                .collect::<anyhow::Result<Vec<_>>>()
        },
        || {
            use rayon::prelude::*;
            let walls = truth.as_ref().map(GroundTruth::walls);
            pictures
                .par_iter()
                .map(|(_, p)| p.encode(&votes, walls, &poses))
                .collect::<Vec<_>>()
        },
    );
    let mut report = Report {
        schema_version: REPORT_SCHEMA_VERSION,
        arcmap_version: arcmap_core::VERSION,
        input_kind,
        input: set.as_ref().map(|(_, n)| n.clone()).unwrap_or_else(|| {
            args.votes
                .as_ref()
                .map(|p| p.display().to_string())
                .unwrap_or_default()
        }),
        scenario,
        grid,
        arcs: set.as_ref().map(|_| {
            serde_json::json!({
                "bistatic_half_span_deg": params.arcs.bistatic_half_span.map(f64::to_degrees),
                "thesis_clamp": params.arcs.thesis_clamp.map(|c| [c.x, c.y]),
                "count": arc_count,
            })
        }),
        max_votes: votes.votes().iter().copied().max().unwrap_or(0),
        methods: methods?,
        warnings,
        files: Vec::new(),
    };

    // Everything computed: now write, as one set (see `crate::output`).
    let mut out = OutputSet::begin(&args.out)?;
    for ((name, _), png) in pictures.iter().zip(encoded) {
        out.add(name, &png?)?;
    }
    report.files = out.manifest();
    let mut json = serde_json::to_vec_pretty(&report).context("cannot encode the report")?;
    json.push(b'\n');
    // Every output is encoded before the first is committed, so that an
    // encoding error leaves none of them replaced.
    let nav2 = match &args.nav2 {
        Some(dir) => Some((dir, nav2_set(dir, &outcomes)?)),
        None => None,
    };
    let bag = match &args.mcap {
        Some(file) => Some((file, maps_bag(&votes, &outcomes, &map_frame)?)),
        None => None,
    };
    out.commit(&json)?;
    if let Some((dir, (set, manifest))) = nav2 {
        set.commit(&manifest)
            .with_context(|| format!("cannot write the Nav2 maps to '{}'", dir.display()))?;
    }
    if let Some((file, bytes)) = bag {
        crate::output::write_bytes_atomically(file, &bytes)?;
    }
    Ok(())
}

/// One picture of the output set.
enum Picture<'a> {
    /// The vote grid, 16-bit (`votes.png`).
    Votes,
    /// The vote grid for the eye (`votes-view.png`).
    VotesView,
    /// A method's map (`<method>.png`).
    Map(&'a Outcome),
    /// A method's map over the true walls and the poses
    /// (`<method>-overlay.png`).
    Overlay(&'a Outcome),
}

impl Picture<'_> {
    /// The picture as PNG bytes.
    fn encode(
        &self,
        votes: &VoteGrid,
        truth: Option<&[bool]>,
        poses: &[Point2],
    ) -> anyhow::Result<Vec<u8>> {
        match self {
            Picture::Votes => picture::encode_png(&picture::votes_picture(votes)),
            Picture::VotesView => picture::encode_png(&picture::votes_view(votes)),
            Picture::Map(o) => picture::encode_png(&picture::processed_picture(&o.map)),
            Picture::Overlay(o) => {
                picture::encode_png(&picture::processed_overlay(&o.map, truth, poses))
            }
        }
    }
}

/// The frame the maps of `--mcap` are given in for an echo log: arcmap's
/// world frame. A bag given to `-i` gives its fixed frame instead (`odom`
/// by default), where its echoes lie.
const MAP_FRAME: &str = "map";

/// `path` with its folder's symbolic links and `..` resolved (the folder
/// exists: the output checks ran first), to tell whether two outputs
/// collide.
fn resolved(path: &Path) -> PathBuf {
    let parent = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    let parent = std::fs::canonicalize(parent).unwrap_or_else(|_| parent.to_path_buf());
    match path.file_name() {
        Some(name) => parent.join(name),
        None => parent,
    }
}

/// The Nav2 folder: `<method>.yaml` + `<method>.pgm` per map, written into
/// a set whose `report.json` is only the list of its files.
fn nav2_set(dir: &Path, outcomes: &[Outcome]) -> anyhow::Result<(OutputSet, Vec<u8>)> {
    let mut set = OutputSet::begin(dir)?;
    for o in outcomes {
        let image = format!("{}.pgm", o.method);
        let map = arcmap_ros2::export::nav2_map(&o.map, &image);
        set.add(&image, &map.pgm)?;
        set.add(&format!("{}.yaml", o.method), map.yaml.as_bytes())?;
    }
    let mut json = serde_json::to_vec_pretty(&serde_json::json!({ "files": set.manifest() }))
        .context("cannot encode the Nav2 manifest")?;
    json.push(b'\n');
    Ok((set, json))
}

/// The `--mcap` file: each map on `/arcmap/<method>/map`, the vote grid on
/// `/arcmap/votes`, all stamped 0 (a map of the whole log, not of a time).
fn maps_bag(votes: &VoteGrid, outcomes: &[Outcome], frame_id: &str) -> anyhow::Result<Vec<u8>> {
    use arcmap_ros2::export::{map_cells, vote_cells, write_grid, BagWriter, GridMessage};
    let mut bag = BagWriter::new(true)?;
    write_grid(
        &mut bag,
        "/arcmap/votes",
        &GridMessage {
            frame_id,
            stamp_ns: 0,
            spec: votes.spec(),
            cells: vote_cells(votes),
        },
    )?;
    for o in outcomes {
        write_grid(
            &mut bag,
            &format!("/arcmap/{}/map", o.method),
            &GridMessage {
                frame_id,
                stamp_ns: 0,
                spec: o.map.spec(),
                cells: map_cells(&o.map),
            },
        )?;
    }
    Ok(bag.finish()?)
}

/// Whether `world` holds anything to score a map against (an imported ROS 2
/// bag's world is empty: only its bounds are known).
pub fn has_truth(world: &arcmap_core::World) -> bool {
    !(world.segments.is_empty()
        && world.solids.is_empty()
        && matches!(world.scoring, arcmap_core::world::Scoring::None))
}

fn grid_centre(spec: &GridSpec) -> Point2 {
    let e = spec.extent();
    Point2::new((e.min.x + e.max.x) / 2.0, (e.min.y + e.max.y) / 2.0)
}

/// The scenario summary of a log.
pub fn summary(set: &EchoSet) -> ScenarioSummary {
    let s = &set.scenario;
    ScenarioSummary {
        world: s.world.name.clone(),
        planner: s.planner.short_name().to_string(),
        planner_detail: s.planner,
        seed: s.seed,
        sensor_model: s.sensor.model.name(),
        poses: s.poses.len(),
        echoes: set.echoes.len(),
        missed_firings: set.missed_firings(),
        log_arcmap_version: s.arcmap_version.clone(),
        sensor: s.sensor,
    }
}
