//! Untrusted input, end to end, as the `arcmap` command meets it.
//!
//! Each reader of the command as a function of bytes, and the processing
//! `process` gives whatever they accept: the same library calls, in the
//! same order, with the command's defaults. The fuzz targets (`fuzz/`) and
//! the mutation test (`tests/mutation_corpus.rs`) drive these functions, so
//! that a finding in either is a finding in the command.
//!
//! One thing differs from the command on purpose: processing refuses grids
//! of more than a caller's cell limit before drawing anything
//! ([`Processed`] is then `None`), so that a harness running thousands of
//! inputs stays fast and within memory. The command's own bound on memory is
//! its budget, not this.

use anyhow::Context;
use arcmap_core::metrics;
use arcmap_core::process::{self, Method, Params, Prepared};
use arcmap_core::{EchoSet, GridSpec, ProcessedMap, VoteGrid, World};

/// Where a log came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LogKind {
    /// An arcmap echo log.
    EchoLog,
    /// A ROS 2 bag, imported on the way in.
    Ros2Bag,
}

/// Reads a log as `inspect FILE` and `process -i FILE` do: an arcmap echo
/// log, or, when the bytes are well-formed MCAP without arcmap's echo
/// channel, a ROS 2 bag imported with the default options.
pub fn read_log(bytes: &[u8]) -> anyhow::Result<(EchoSet, LogKind)> {
    use arcmap_core::echolog::{read_echo_set, EchoLogError};
    match read_echo_set(bytes) {
        Ok(set) => Ok((set, LogKind::EchoLog)),
        Err(EchoLogError::NotAnEchoLog(_)) => {
            let import = import_bag(bytes)?;
            Ok((import.set, LogKind::Ros2Bag))
        }
        Err(e) => Err(e.into()),
    }
}

/// Imports a ROS 2 bag as `arcmap import BAG` does (default options).
pub fn import_bag(bytes: &[u8]) -> Result<arcmap_ros2::Import, arcmap_ros2::ImportError> {
    arcmap_ros2::import(bytes, "input", &arcmap_ros2::ImportOptions::default())
}

/// Reads a world file as `simulate --world FILE.json` does.
pub fn read_world(bytes: &[u8]) -> Result<World, arcmap_sim::rooms::WorldFileError> {
    arcmap_sim::rooms::parse_world(bytes, "world.json")
}

/// Simulates `world` as `simulate --world FILE.json --seed SEED` does: the
/// world's own planner, the exact sensor model.
pub fn simulate_world(world: &World, seed: u64) -> anyhow::Result<EchoSet> {
    let planner = arcmap_sim::default_planner(world);
    let sensor = arcmap_core::SensorParams::default();
    arcmap_sim::simulate(world, &planner, &sensor, seed).context("cannot simulate")
}

/// Everything processing produced that must not depend on the thread
/// count: the grid, each method's map, and the measures (as text, so that
/// a NaN compares equal to itself).
#[derive(Debug, Clone, PartialEq)]
pub struct Processed {
    /// The grid the maps are drawn on.
    pub spec: GridSpec,
    /// The arc map.
    pub votes: VoteGrid,
    /// Each method's map, in [`Method::ALL`]'s order.
    pub maps: Vec<(Method, ProcessedMap)>,
    /// Each map's measures against the world, when it has truth.
    pub measures: Vec<String>,
}

/// Processes a log as `process -i LOG --method all` does with
/// `resolution` and `padding`: the grid around the world's bounds, the
/// scenario's parameters, every method, the measures and the truth raster
/// when the world has truth. `Ok(None)` when the grid would have more than
/// `max_cells` cells (nothing is allocated then).
pub fn process_log(
    set: &EchoSet,
    resolution: f64,
    padding: f64,
    max_cells: usize,
) -> anyhow::Result<Option<Processed>> {
    let spec = GridSpec::around(&set.scenario.world.bounds, padding, resolution)
        .context("cannot lay out the grid")?;
    if spec.len() > max_cells {
        return Ok(None);
    }
    let params = Params::for_scenario(&set.scenario);
    let prepared = process::prepare(set, spec, &params)?;
    let world = &set.scenario.world;
    let has_truth = !(world.segments.is_empty()
        && world.solids.is_empty()
        && matches!(world.scoring, arcmap_core::world::Scoring::None));
    run_all(&prepared, &params, &Method::ALL, has_truth.then_some(world)).map(Some)
}

/// Processes a vote grid as `process --votes PNG --method all` does: VT, MP
/// and DM with the picture defaults (DM along the columns). `Ok(None)` over
/// `max_cells` cells.
pub fn process_votes(votes: VoteGrid, max_cells: usize) -> anyhow::Result<Option<Processed>> {
    if votes.spec().len() > max_cells {
        return Ok(None);
    }
    let params = Params::for_votes(arcmap_core::dm::Doi::Cols);
    let prepared = Prepared::from_votes(votes, arcmap_core::dm::Doi::Cols);
    let methods: Vec<Method> = Method::ALL
        .into_iter()
        .filter(|m| !m.needs_echoes())
        .collect();
    run_all(&prepared, &params, &methods, None).map(Some)
}

fn run_all(
    prepared: &Prepared,
    params: &Params,
    methods: &[Method],
    world: Option<&World>,
) -> anyhow::Result<Processed> {
    let mut maps = Vec::with_capacity(methods.len());
    let mut measures = Vec::new();
    // As `arcmap process`: one truth for every map's score and overlay.
    let truth = world.map(|w| metrics::GroundTruth::new(w, &prepared.spec));
    for &m in methods {
        let outcome = process::run(m, prepared, params).with_context(|| format!("{m} failed"))?;
        if let Some(t) = &truth {
            measures.push(format!("{:?}", t.evaluate_processed(&outcome.map)?));
        }
        maps.push((m, outcome.map));
    }
    if let Some(t) = &truth {
        measures.push(format!(
            "truth cells {}",
            t.walls().iter().filter(|&&t| t).count()
        ));
    }
    Ok(Processed {
        spec: prepared.spec,
        votes: prepared.votes.clone(),
        maps,
        measures,
    })
}
