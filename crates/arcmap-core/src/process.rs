//! One entry point for the five processors of the thesis (VT, MP, DM, ATM,
//! BU) and the two its journal version adds (PM, TBF), split into the two
//! stages the thesis kept apart when it timed them.
//!
//! 1. [`prepare`] (untimed): checks the echoes, turns them into arcs and
//!    draws the arc map (the [`VoteGrid`]) and, for DM, its sub-maps. The
//!    thesis's scripts (`wall_foll_map`, `wall_foll_b_map`, Appendix C) build
//!    the arc map with `sonarPut5` (and the ATM arc list with `sonarATM2`)
//!    *before* `tic`, so building it is not part of any method's CPU time.
//! 2. [`run`] (timed): one processor on the prepared data. Only the
//!    processing call sits inside the [`Instant`] pair, as only the code
//!    between `tic` and `toc` did in the thesis. The ATM map is dilated with
//!    a 3x3 square *after* timing and before scoring, as `wall_foll_map`
//!    does (`base_atm=double(bwmorph(base_atm,'dilate'))` after `toc`).
//!
//! [`Params::for_scenario`] gives the settings the thesis used for each kind
//! of scenario; see its documentation for the section behind every value.
//!
//! # Example
//!
//! ```
//! use arcmap_core::process::{self, Method, Params};
//! use arcmap_core::world::{Scoring, World};
//! use arcmap_core::{Aabb, Echo, EchoSet, Firing, GridSpec, PairPose, Point2};
//! use arcmap_core::{PlannerKind, Scenario, SensorParams};
//!
//! // A 1 m wall along y = 1, seen by a pair at (0.5, 0.5) looking up (+y)
//! // from six positions along x: each gives one monostatic echo of path 1 m.
//! let world = World {
//!     name: "wall".into(),
//!     bounds: Aabb::new((0.0, 0.0), (1.0, 1.0)),
//!     segments: vec![arcmap_core::Segment::new((0.0, 1.0), (1.0, 1.0))],
//!     solids: vec![],
//!     scoring: Scoring::None,
//! };
//! let sensor = SensorParams::default();
//! let mut poses = Vec::new();
//! let mut echoes = Vec::new();
//! for i in 0..6u32 {
//!     let p = Point2::new(0.4 + 0.04 * i as f64, 0.5);
//!     let bearing = std::f64::consts::FRAC_PI_2;
//!     poses.push(PairPose { id: i, position: p, bearing, time: i as f64 });
//!     echoes.push(Echo {
//!         time: i as f64,
//!         pair_id: i,
//!         firing: Firing::Aa,
//!         transmitter: p,
//!         receiver: p,
//!         pair_position: p,
//!         bearing,
//!         half_beamwidth: sensor.half_beamwidth,
//!         path_length: 1.0, // there and back: the wall is 0.5 m away
//!     });
//! }
//! let set = EchoSet {
//!     scenario: Scenario {
//!         world,
//!         planner: PlannerKind::Given,
//!         sensor,
//!         seed: 0,
//!         arcmap_version: arcmap_core::VERSION.into(),
//!         poses,
//!     },
//!     echoes,
//! };
//! let params = Params::for_scenario(&set.scenario);
//! let spec = GridSpec::around(&set.scenario.world.bounds, 0.2, 0.01)?;
//! let prepared = process::prepare(&set, spec, &params)?;
//! let outcome = process::run(Method::Vt, &prepared, &params)?;
//! // Every cell left has at least 4 votes: only where the arcs overlap.
//! println!("VT kept {} cells", outcome.map.count_occupied());
//! assert!(outcome.map.count_occupied() > 0);
//! assert_eq!(outcome.map.spec(), spec);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

pub use crate::mapper::{DmLayout, DmSettings, Method, Params, UnknownMethod, ACCUMULATORS};

use crate::arc::Arc;
use crate::atm;
use crate::bu;
use crate::budget::{self, BudgetError, MemoryBudget};
use crate::dm::{self, DmTies, Doi, SubMaps};
use crate::echo::{Echo, EchoError, Firing};
use crate::grid::{GridError, GridSpec};
use crate::map::{BinaryMap, ProcessedMap};
use crate::mapper::{Mapper, MapperError};
use crate::mp::{self, MpOp, MpParams};
use crate::pm;
use crate::scenario::{EchoSet, PlannerKind, Scenario};
use crate::tbf;
use crate::votes::{ArcMapError, VoteGrid};
use crate::vt;
use std::borrow::Cow;
use std::time::{Duration, Instant};

/// Which of the thesis's set-ups a scenario is, for its default settings.
fn is_example1(scenario: &Scenario) -> bool {
    scenario.world.name == "example1" || matches!(scenario.planner, PlannerKind::SweepingRows)
}

impl Params {
    /// The settings the thesis used for this kind of scenario.
    ///
    /// Indoors (rooms 1-3, wall following or Voronoi tracing, and any other
    /// world; section 4.1 and `wall_foll_map`):
    /// - VT threshold 4 ("four is found to be the optimal threshold level
    ///   for indoor simulation scenarios", section 4.1; `thres=4`);
    /// - MP: thinning four times (`bwmorph(base2,'thin',4)`);
    /// - DM: the four Cartesian groups, with no post-processing (the room
    ///   scripts superpose the four `maxdisp_dir` results and stop).
    ///
    /// Example 1 of chapter 3 (the sweeping rows before a piecewise-linear
    /// profile; world `example1` or planner `rows`):
    /// - MP: opening once (section 3.2: "opening operation ... is applied
    ///   to the arc map at hand for the two simulation examples");
    /// - VT threshold 4: section 3.3 gives a threshold (5) only for example
    ///   2, whose arc map is far denser (Figure 3.4(b)); for the sparser
    ///   example 1 map we take the indoor value 4, which the thesis found
    ///   optimal for wall-like profiles. This is our choice.
    /// - DM: all echoes in one map scanned along the vertical (section
    ///   3.5: "column-wise for the indoor profile case"), then bridging and
    ///   dilation twice.
    ///
    /// Example 2 (the angular scanner, planner
    /// [`PlannerKind::AngularScanner`]):
    /// - VT threshold 5 (section 3.3, Figure 3.7);
    /// - MP: opening once (section 3.2);
    /// - DM: all echoes in one map scanned radially about the scanner's
    ///   centre (section 3.5), then bridging and dilation twice.
    ///
    /// In every case arcs follow `sonarPut5` ([`ArcOptions::default`](crate::arc::ArcOptions::default)), and
    /// ATM, BU and TBF take their modules' defaults, which document their
    /// own choices; PM has no parameters.
    ///
    /// A log simulated with the thesis's own sensor model
    /// ([`crate::SensorModel::Thesis`], `sonarPut5` ported) is processed as
    /// the thesis processed its simulations, so that `reproduce` runs the
    /// thesis's whole pipeline: its arcs get `sonarPut5`'s drawing clamp
    /// ([`ArcOptions::thesis_clamp`](crate::arc::ArcOptions::thesis_clamp)) at the world's lower-right corner, and
    /// ATM is the thesis's shared-cell variant
    /// ([`AtmVariant::ThesisSharedCells`](atm::AtmVariant::ThesisSharedCells), the method its `sonarATM2`
    /// sketch describes). An exact-model log (and any real data) gets arcs
    /// as they are and the published ATM.
    ///
    /// Beyond the thesis's scale: in a world whose longer side exceeds twice
    /// the sensor's reach ([`SensorParams::reach`](crate::SensorParams::reach),
    /// 8.07 m, so 16.1 m), a Cartesian DM takes its maximum within windows
    /// of one reach along each scan line ([`DmSettings::window`]), not one
    /// per whole line, which keeps one wall of the many a floor has along a
    /// line (34 % of the true faces of the 50 m office floor at 2 cm and
    /// 10^6 echoes, against 92 % in windows of 8.07 m). The thesis's worlds,
    /// 3.6 m to 8 m across, keep the whole line and their maps.
    pub fn for_scenario(scenario: &Scenario) -> Params {
        let mut params = Params::for_scenario_thesis(scenario);
        let reach = scenario.sensor.reach();
        let (size, cartesian) = (
            scenario.world.bounds.max - scenario.world.bounds.min,
            matches!(params.dm.layout, DmLayout::Groups | DmLayout::Single(_)),
        );
        if cartesian && reach > 0.0 && reach.is_finite() && size.x.max(size.y) > 2.0 * reach {
            params.dm.window = Some(reach);
        }
        params
    }

    /// [`Params::for_scenario`] at the thesis's scale: what it says for a
    /// world within twice the sensor's reach.
    fn for_scenario_thesis(scenario: &Scenario) -> Params {
        let thesis_pipeline = matches!(scenario.sensor.model, crate::SensorModel::Thesis(_));
        let mut indoor = Params::default();
        if thesis_pipeline {
            indoor.arcs.thesis_clamp = Some(crate::geometry::Point2::new(
                scenario.world.bounds.max.x,
                scenario.world.bounds.min.y,
            ));
            indoor.atm.variant = atm::AtmVariant::ThesisSharedCells;
        }
        let opening = MpParams {
            op: MpOp::Open,
            iterations: 1,
        };
        if let PlannerKind::AngularScanner { centre } = scenario.planner {
            Params {
                vt_threshold: vt::EXAMPLE2_THRESHOLD,
                mp: opening,
                dm: DmSettings {
                    layout: DmLayout::Radial { centre },
                    post_passes: 2,
                    window: None,
                    ties: DmTies::Order,
                },
                ..indoor
            }
        } else if is_example1(scenario) {
            Params {
                vt_threshold: vt::INDOOR_THRESHOLD,
                mp: opening,
                dm: DmSettings {
                    layout: DmLayout::Single(Doi::Cols),
                    post_passes: 2,
                    window: None,
                    ties: DmTies::Order,
                },
                ..indoor
            }
        } else {
            indoor
        }
    }

    /// The indoor settings for a vote-grid picture (no scenario): VT 4, MP
    /// thinning x4, DM along `doi` with no post-processing.
    pub fn for_votes(doi: Doi) -> Params {
        let mut p = Params::default();
        p.dm.layout = DmLayout::Single(doi);
        p
    }
}

/// Why a set could not be prepared or a method run.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ProcessError {
    /// An echo carries values no processor can use (NaN, a negative or too
    /// short path, ...).
    #[error("echo {index} (pose {pair_id}, firing {firing}) is invalid: {reason}")]
    InvalidEcho {
        /// Position of the echo in the set (0-based).
        index: usize,
        /// Its pose.
        pair_id: u32,
        /// Its firing.
        firing: Firing,
        /// What is wrong.
        reason: EchoError,
    },
    /// The grid cannot be laid out or allocated.
    #[error(transparent)]
    Grid(#[from] GridError),
    /// The arc map could not be drawn.
    #[error(transparent)]
    ArcMap(#[from] ArcMapError),
    /// The mapper refused an echo or its grid.
    #[error(transparent)]
    Mapper(#[from] MapperError),
    /// ATM, BU, PM and TBF need the echoes; a vote grid alone is not enough.
    #[error("{0} needs the echoes themselves (an echo log), not only a vote grid")]
    NeedsEchoes(Method),
    /// The data was prepared without what this method reads (see
    /// [`prepare_for`]).
    #[error("{0} was not among the methods the data was prepared for")]
    NotPrepared(Method),
    /// A run on this grid would take more memory than the budget allows
    /// (see [`run_bytes`]).
    #[error(transparent)]
    Budget(#[from] BudgetError),
}

/// Bytes per cell of the arc maps `prepare` draws: the mapper's votes (u16)
/// and, with [`DmLayout::Groups`], its four direction groups; as much
/// again for the second drawing thread's arrays (see [`ACCUMULATORS`]; the
/// mapper's own arrays are then moved into [`Prepared`]), and a single or
/// radial layout's sub-map, one more copy of the votes.
fn prepare_cell_bytes(params: &Params) -> u64 {
    let votes = std::mem::size_of::<u16>() as u64;
    let dm = match params.dm.layout {
        DmLayout::Groups | DmLayout::AutoGroups => 4 * votes,
        _ => 0,
    };
    let copies = votes
        + match params.dm.layout {
            DmLayout::Groups | DmLayout::AutoGroups => 4 * votes,
            _ => votes,
        };
    votes + dm + copies
}

/// BU at its peak, per cell: p_O and p_E as f64 while they are updated,
/// their f32 maps and the f32 occupancy map (see [`bu::occupancy`]).
const BU_PEAK_CELL_BYTES: u64 = 2 * (8 + 4) + 4;
/// The maps of the seven methods kept for the report: six of one byte a
/// cell and BU's f32.
const MAPS_CELL_BYTES: u64 = 6 + 4;
/// Scoring ([`crate::metrics::GroundTruth`], one map scored at a time):
/// the truth's walls and two regions (a byte each) and, once a map with
/// more than half its cells occupied is scored, the distance to its faces
/// (f64), then a map's occupancy (a byte) and, on grids finer than 5 mm,
/// its distance transform (f64 and the f64 column pass). The faces'
/// transform while it is worked out (a mask and two f64 arrays) is within
/// that.
const SCORING_CELL_BYTES: u64 = 3 + 8 + 1 + 16;
/// A picture being encoded: RGB, and the encoder's output.
const PICTURE_CELL_BYTES: u64 = 3 + 1;

/// An upper bound of the bytes a whole run of every method on `spec` holds,
/// from the arrays it allocates per cell (the arc maps of [`prepare`],
/// BU's state at its peak, the seven maps, scoring and one picture), summed
/// as if all were alive at once. Linear-size state (arcs, ATM's and TBF's
/// bucket indexes, capped at 16 buckets an arc) is not counted.
pub fn run_bytes(spec: &GridSpec, params: &Params) -> u64 {
    let per_cell = prepare_cell_bytes(params)
        + BU_PEAK_CELL_BYTES
        + MAPS_CELL_BYTES
        + SCORING_CELL_BYTES
        + PICTURE_CELL_BYTES;
    budget::cells_bytes(spec.len() as u64, per_cell)
}

/// Refuses a run on `spec` whose [`run_bytes`] exceed `budget`, before any
/// of it is allocated.
pub fn check_budget(
    spec: &GridSpec,
    params: &Params,
    budget: MemoryBudget,
) -> Result<(), ProcessError> {
    budget.check(
        || {
            format!(
                "processing a grid of {} x {} cells of {} m",
                spec.width, spec.height, spec.resolution
            )
        },
        run_bytes(spec, params),
    )?;
    Ok(())
}

/// Everything built before timing starts: the arc map, DM's sub-maps, the
/// arcs and the echoes, all on one grid.
#[derive(Debug, Clone)]
pub struct Prepared {
    /// The grid every map is drawn on.
    pub spec: GridSpec,
    /// The arc map: votes of all arcs.
    pub votes: VoteGrid,
    /// DM's sub-maps, laid out as [`Params::dm`] asked (no grids when DM
    /// was not among the methods prepared for, see [`prepare_for`]).
    pub sub_maps: SubMaps,
    /// The arcs of the echoes (echoes without an arc left out).
    pub arcs: Vec<Arc>,
    /// The echoes (empty for a vote-grid picture, and when BU was not among
    /// the methods prepared for).
    pub echoes: Vec<Echo>,
    /// TBF's range readings of the echoes (see [`crate::tbf::Reading`];
    /// empty when TBF was not among the methods prepared for).
    pub readings: Vec<tbf::Reading>,
    /// Whether the echoes are known (false for [`Prepared::from_votes`]).
    pub has_echoes: bool,
    /// The methods this data was prepared for: [`run`] refuses the others
    /// ([`ProcessError::NotPrepared`]).
    pub methods: Vec<Method>,
}

impl Prepared {
    /// Prepared data from a vote grid alone (a picture made elsewhere):
    /// VT, MP and DM (scanning along `doi`, or radially when the run's
    /// [`DmLayout`] is radial) can run, ATM and BU cannot.
    pub fn from_votes(votes: VoteGrid, doi: Doi) -> Prepared {
        Prepared {
            spec: votes.spec,
            sub_maps: SubMaps::single(votes.clone(), doi),
            votes,
            arcs: Vec::new(),
            echoes: Vec::new(),
            readings: Vec::new(),
            has_echoes: false,
            methods: Method::ALL.to_vec(),
        }
    }
}

/// Checks every echo (see [`Echo::validate`]); the first bad one is named.
pub fn validate_echoes(echoes: &[Echo]) -> Result<(), ProcessError> {
    for (index, e) in echoes.iter().enumerate() {
        e.validate().map_err(|reason| ProcessError::InvalidEcho {
            index,
            pair_id: e.pair_id,
            firing: e.firing,
            reason,
        })?;
    }
    Ok(())
}

/// The untimed stage for every method: [`prepare_for`] with
/// [`Method::ALL`].
///
/// Refuses a grid whose whole run would exceed the process-wide memory
/// budget ([`MemoryBudget::current`], see [`check_budget`]) before
/// allocating anything.
pub fn prepare(set: &EchoSet, spec: GridSpec, params: &Params) -> Result<Prepared, ProcessError> {
    prepare_for(set, spec, params, &Method::ALL)
}

/// The untimed stage for `methods`: validates the echoes, and a
/// [`Mapper`] on the fixed grid `spec` (the thesis's arrays, no BU state:
/// BU is timed in [`run`]) draws the arc map and (for DM) its sub-maps and
/// lists the arcs and TBF's readings. What no method of `methods` reads is
/// left out: DM's direction groups are not drawn, BU's copy of the echoes
/// and TBF's readings not kept.
///
/// The mapper draws a batch on up to [`ACCUMULATORS`] threads (see
/// [`Mapper::add_batch`]); the arrays do not depend on the thread count.
///
/// Refuses a grid whose whole run would exceed the process-wide memory
/// budget ([`MemoryBudget::current`], see [`check_budget`]) before
/// allocating anything.
pub fn prepare_for(
    set: &EchoSet,
    spec: GridSpec,
    params: &Params,
    methods: &[Method],
) -> Result<Prepared, ProcessError> {
    prepare_echoes(Cow::Borrowed(&set.echoes), spec, params, methods)
}

/// [`prepare_for`], taking the echoes, for a caller that needs them no
/// more (`arcmap process`): they become [`Prepared::echoes`] when BU is
/// among `methods`, and are freed as soon as they are drawn otherwise, so
/// that they are held once, not twice (a million echoes take 110 MB).
pub fn prepare_owned(
    echoes: Vec<Echo>,
    spec: GridSpec,
    params: &Params,
    methods: &[Method],
) -> Result<Prepared, ProcessError> {
    prepare_echoes(Cow::Owned(echoes), spec, params, methods)
}

fn prepare_echoes(
    echoes: Cow<'_, [Echo]>,
    spec: GridSpec,
    params: &Params,
    methods: &[Method],
) -> Result<Prepared, ProcessError> {
    check_budget(&spec, params, MemoryBudget::current())?;
    let wants = |m: Method| methods.contains(&m);
    // DM's four direction groups only when DM will read them.
    let mut drawn = params.clone();
    if !wants(Method::Dm) && matches!(params.dm.layout, DmLayout::Groups | DmLayout::AutoGroups) {
        drawn.dm.layout = DmLayout::Single(Doi::Cols);
    }
    let mut mapper = Mapper::for_prepare(spec, drawn, wants(Method::Tbf))?;
    if let Err(error) = mapper.add_batch(&echoes) {
        // The first invalid echo is named as a check of every echo names it;
        // a valid echo without an arc gives the mapper's error.
        validate_echoes(&echoes)?;
        return Err(error.into());
    }
    // Before the mapper's arrays are turned into the prepared ones (a
    // shadowed `Cow` would live to the end of the function).
    let echoes = if wants(Method::Bu) {
        echoes.into_owned()
    } else {
        drop(echoes);
        Vec::new()
    };
    let (votes, sub_maps, arcs, readings) = mapper.into_prepared(wants(Method::Dm))?;
    Ok(Prepared {
        spec,
        votes,
        sub_maps,
        arcs,
        echoes,
        readings,
        has_echoes: true,
        methods: methods.to_vec(),
    })
}

/// The result of one method.
#[derive(Debug, Clone, PartialEq)]
pub struct Outcome {
    /// Which method.
    pub method: Method,
    /// The map as scored (ATM's dilated after timing, as the thesis did):
    /// [`ProcessedMap::Binary`] for VT, MP, DM, ATM, PM and TBF (one byte per cell,
    /// for VT's cost target), [`ProcessedMap::Graded`] for BU.
    pub map: ProcessedMap,
    /// Processing time: only the processing call, as between the thesis's
    /// `tic` and `toc`.
    pub cpu: Duration,
}

/// The timed stage: runs `method` on `prepared`.
pub fn run(method: Method, prepared: &Prepared, params: &Params) -> Result<Outcome, ProcessError> {
    if method.needs_echoes() && !prepared.has_echoes {
        return Err(ProcessError::NeedsEchoes(method));
    }
    if !prepared.methods.contains(&method) {
        return Err(ProcessError::NotPrepared(method));
    }
    // Each processor's own map type is built inside the timing; wrapping it
    // in `ProcessedMap` (a move) happens after `toc`.
    let (map, cpu) = match method {
        Method::Vt => binary(timed(|| {
            vt::threshold(&prepared.votes, params.vt_threshold)
        })),
        Method::Mp => binary(timed(|| mp::process(&prepared.votes, &params.mp))),
        Method::Dm => {
            let dm_params = params.dm.params();
            let (sub, arcs) = (&prepared.sub_maps, &prepared.arcs);
            let (map, cpu) =
                timed(|| dm::directional_maximum_with_arcs(sub, &dm_params, arcs, &params.arcs));
            binary((map?, cpu))
        }
        Method::Atm => {
            // The published variant's index grows with the arcs' extent,
            // not the grid's: checked here, outside the timing.
            if params.atm.variant == atm::AtmVariant::Published {
                MemoryBudget::current().check(
                    || format!("ATM's bucket index of {} arcs", prepared.arcs.len()),
                    atm::index_bytes(&prepared.arcs),
                )?;
            }
            let (map, cpu) =
                timed(|| atm::transversal_median(&prepared.arcs, &prepared.spec, &params.atm));
            // After `toc`, before scoring, as `wall_foll_map` does.
            binary((atm::dilate_for_scoring(&map), cpu))
        }
        Method::Bu => {
            let (map, cpu) = timed(|| bu::occupancy(&prepared.echoes, &prepared.spec, &params.bu));
            (ProcessedMap::Graded(map), cpu)
        }
        Method::Pm => binary(timed(|| pm::mark(&prepared.arcs, &prepared.spec))),
        Method::Tbf => binary(timed(|| {
            tbf::map(&prepared.readings, &prepared.spec, &params.tbf)
        })),
    };
    Ok(Outcome { method, map, cpu })
}

/// A binary processor's timed result as a [`ProcessedMap`].
fn binary((map, cpu): (BinaryMap, Duration)) -> (ProcessedMap, Duration) {
    (ProcessedMap::Binary(map), cpu)
}

/// Runs `f` between two clock readings.
fn timed<T>(f: impl FnOnce() -> T) -> (T, Duration) {
    let start = Instant::now();
    let out = f();
    (out, start.elapsed())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dm::DmMode;
    use crate::echo::PairPose;
    use crate::geometry::Point2;
    use crate::geometry::{Aabb, Segment, Vector2};
    use crate::sensor::SensorParams;
    use crate::world::{Scoring, World};

    /// A 2 x 1.5 m room of four thin walls and a hand-made echo set: the
    /// pair walks a loop 0.4 m from the walls looking at the nearest one, so
    /// every echo is at normal incidence and its path is known exactly.
    fn square_room() -> EchoSet {
        let (w, h) = (2.0, 1.5);
        let world = World {
            name: "square".into(),
            bounds: Aabb::new((0.0, 0.0), (w, h)),
            segments: vec![
                Segment::new((0.0, 0.0), (w, 0.0)),
                Segment::new((w, 0.0), (w, h)),
                Segment::new((w, h), (0.0, h)),
                Segment::new((0.0, h), (0.0, 0.0)),
            ],
            solids: vec![],
            scoring: Scoring::None,
        };
        let sensor = SensorParams::default();
        let half_sep = sensor.separation / 2.0;
        let mut poses = Vec::new();
        let mut echoes = Vec::new();
        let d = 0.4;
        // (position, bearing, distance to the wall looked at)
        let mut stops = Vec::new();
        for k in 0..24 {
            let x = 0.3 + 1.4 * k as f64 / 23.0;
            stops.push((Point2::new(x, d), -std::f64::consts::FRAC_PI_2, d));
            stops.push((Point2::new(x, h - d), std::f64::consts::FRAC_PI_2, d));
        }
        for k in 0..16 {
            let y = 0.3 + 0.9 * k as f64 / 15.0;
            stops.push((Point2::new(d, y), std::f64::consts::PI, d));
            stops.push((Point2::new(w - d, y), 0.0, d));
        }
        for (i, (p, bearing, dist)) in stops.into_iter().enumerate() {
            let id = i as u32;
            let t0 = i as f64;
            poses.push(PairPose {
                id,
                position: p,
                bearing,
                time: t0,
            });
            let across = Vector2::new(-bearing.sin(), bearing.cos()) * half_sep;
            let (a, b) = (p + across, p - across);
            let mono = 2.0 * dist;
            let bi = (sensor.separation.powi(2) + mono * mono).sqrt();
            for (j, (firing, tx, rx, path)) in [
                (Firing::Aa, a, a, mono),
                (Firing::Ab, a, b, bi),
                (Firing::Ba, b, a, bi),
                (Firing::Bb, b, b, mono),
            ]
            .into_iter()
            .enumerate()
            {
                echoes.push(Echo {
                    time: t0 + 0.05 * j as f64,
                    pair_id: id,
                    firing,
                    transmitter: tx,
                    receiver: rx,
                    pair_position: p,
                    bearing,
                    half_beamwidth: sensor.half_beamwidth,
                    path_length: path,
                });
            }
        }
        EchoSet {
            scenario: Scenario {
                world,
                planner: PlannerKind::Given,
                sensor,
                seed: 0,
                arcmap_version: crate::VERSION.into(),
                poses,
            },
            echoes,
        }
    }

    fn spec_of(set: &EchoSet) -> GridSpec {
        GridSpec::around(&set.scenario.world.bounds, 0.3, 0.01).unwrap()
    }

    #[test]
    fn thesis_model_logs_get_the_thesis_drawing_and_atm() {
        let mut set = square_room();
        let exact = Params::for_scenario(&set.scenario);
        assert_eq!(exact.arcs.thesis_clamp, None);
        assert_eq!(exact.atm.variant, atm::AtmVariant::Published);
        set.scenario.sensor.model =
            crate::SensorModel::Thesis(crate::sensor::RasterSensor::default());
        let thesis = Params::for_scenario(&set.scenario);
        assert_eq!(thesis.arcs.thesis_clamp, Some(Point2::new(2.0, 0.0)));
        assert_eq!(thesis.atm.variant, atm::AtmVariant::ThesisSharedCells);
        // Everything else is the same.
        assert_eq!(
            Params {
                arcs: exact.arcs,
                atm: exact.atm,
                ..thesis
            },
            exact
        );
    }

    #[test]
    fn methods_parse_and_print_their_names() {
        for m in Method::ALL {
            assert_eq!(m.name().parse::<Method>(), Ok(m));
            assert_eq!(m.to_string(), m.name());
            assert_eq!(m.name().to_uppercase().parse::<Method>(), Ok(m));
        }
        assert!("xx".parse::<Method>().is_err());
    }

    #[test]
    fn every_method_returns_a_map_on_the_same_grid() {
        let set = square_room();
        let spec = spec_of(&set);
        let params = Params::for_scenario(&set.scenario);
        let prepared = prepare(&set, spec, &params).unwrap();
        assert_eq!(prepared.arcs.len(), set.echoes.len());
        assert!(prepared.votes.max_vote() >= 4);
        for m in Method::ALL {
            let o = run(m, &prepared, &params).unwrap();
            assert_eq!(o.method, m);
            assert_eq!(o.map.spec(), spec, "{m}");
            assert_eq!(o.map.len(), spec.len(), "{m}");
            assert!(o.map.count_occupied() > 0, "{m} gave an empty map");
            assert!(
                o.map
                    .to_f32()
                    .values
                    .iter()
                    .all(|v| (0.0..=1.0).contains(v)),
                "{m} values outside [0, 1]"
            );
        }
    }

    #[test]
    fn vt_is_the_threshold_of_the_prepared_votes() {
        let set = square_room();
        let params = Params::for_scenario(&set.scenario);
        let prepared = prepare(&set, spec_of(&set), &params).unwrap();
        let o = run(Method::Vt, &prepared, &params).unwrap();
        assert_eq!(
            o.map,
            ProcessedMap::Binary(vt::threshold(&prepared.votes, 4))
        );
    }

    #[test]
    fn one_and_two_threads_give_the_same_maps() {
        let set = square_room();
        let spec = spec_of(&set);
        let mut params = Params::for_scenario(&set.scenario);
        let all = |params: &Params, threads: usize| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap()
                .install(|| {
                    let prepared = prepare(&set, spec, params).unwrap();
                    Method::ALL
                        .iter()
                        .map(|&m| run(m, &prepared, params).unwrap().map)
                        .collect::<Vec<_>>()
                })
        };
        for layout in [
            DmLayout::Groups,
            DmLayout::Single(Doi::Cols),
            DmLayout::Radial {
                centre: Point2::new(1.0, 0.75),
            },
        ] {
            params.dm = DmSettings {
                layout,
                post_passes: 2,
                window: None,
                ties: DmTies::Order,
            };
            let one = all(&params, 1);
            let two = all(&params, 2);
            for (m, (a, b)) in Method::ALL.iter().zip(one.iter().zip(&two)) {
                assert!(a == b, "{m} differs between 1 and 2 threads ({layout:?})");
            }
        }
    }

    #[test]
    fn prepared_for_some_methods_gives_their_maps_and_refuses_the_others() {
        let set = square_room();
        let spec = spec_of(&set);
        let mut params = Params::for_scenario(&set.scenario);
        for layout in [DmLayout::Groups, DmLayout::Single(Doi::Rows)] {
            params.dm.layout = layout;
            let all = prepare(&set, spec, &params).unwrap();
            for m in Method::ALL {
                let one = prepare_for(&set, spec, &params, &[m]).unwrap();
                assert_eq!(one.votes, all.votes, "{m}");
                assert_eq!(one.arcs, all.arcs, "{m}");
                assert_eq!(
                    run(m, &one, &params).unwrap().map,
                    run(m, &all, &params).unwrap().map,
                    "{m} ({layout:?})"
                );
                for other in Method::ALL.into_iter().filter(|&o| o != m) {
                    assert_eq!(
                        run(other, &one, &params),
                        Err(ProcessError::NotPrepared(other))
                    );
                }
            }
            // What no method asked for is left out.
            let vt = prepare_for(&set, spec, &params, &[Method::Vt]).unwrap();
            assert!(vt.sub_maps.grids.is_empty() && vt.echoes.is_empty());
            assert!(vt.readings.is_empty());
        }
    }

    #[test]
    fn owned_echoes_prepare_as_borrowed_ones_and_are_kept_only_for_bu() {
        let set = square_room();
        let spec = spec_of(&set);
        let params = Params::for_scenario(&set.scenario);
        for methods in [&Method::ALL[..], &[Method::Vt, Method::Dm], &[Method::Bu]] {
            let borrowed = prepare_for(&set, spec, &params, methods).unwrap();
            let owned = prepare_owned(set.echoes.clone(), spec, &params, methods).unwrap();
            assert_eq!(owned.votes, borrowed.votes);
            assert_eq!(owned.sub_maps, borrowed.sub_maps);
            assert_eq!(owned.arcs, borrowed.arcs);
            assert_eq!(owned.readings, borrowed.readings);
            // BU's echoes are the caller's, moved; no copy otherwise.
            let want = if methods.contains(&Method::Bu) {
                &set.echoes[..]
            } else {
                &[]
            };
            assert_eq!(owned.echoes, want, "{methods:?}");
            assert_eq!(borrowed.echoes, want, "{methods:?}");
            for &m in methods {
                assert_eq!(
                    run(m, &owned, &params).unwrap().map,
                    run(m, &borrowed, &params).unwrap().map,
                    "{m}"
                );
            }
        }
        // A bad echo is named the same way.
        let mut bad = set.echoes.clone();
        bad[3].path_length = -1.0;
        assert!(matches!(
            prepare_owned(bad, spec, &params, &Method::ALL),
            Err(ProcessError::InvalidEcho { index: 3, .. })
        ));
    }

    #[test]
    fn a_bad_echo_is_named() {
        let mut set = square_room();
        set.echoes[7].path_length = f64::NAN;
        let params = Params::for_scenario(&set.scenario);
        match prepare(&set, spec_of(&set), &params) {
            Err(ProcessError::InvalidEcho { index, pair_id, .. }) => {
                assert_eq!(index, 7);
                assert_eq!(pair_id, set.echoes[7].pair_id);
            }
            other => panic!("expected InvalidEcho, got {other:?}"),
        }
        set.echoes[7].path_length = -1.0;
        let err = prepare(&set, spec_of(&set), &params).unwrap_err();
        assert!(err.to_string().contains("echo 7"), "{err}");
    }

    #[test]
    fn a_vote_grid_alone_runs_vt_mp_dm_only_not_the_echo_methods() {
        let set = square_room();
        let params = Params::for_scenario(&set.scenario);
        let full = prepare(&set, spec_of(&set), &params).unwrap();
        let p = Params::for_votes(Doi::Cols);
        let votes_only = Prepared::from_votes(full.votes.clone(), Doi::Cols);
        for m in [Method::Vt, Method::Mp, Method::Dm] {
            let o = run(m, &votes_only, &p).unwrap();
            assert_eq!(o.map.spec(), full.spec);
        }
        // VT and MP depend on the votes only: the same maps as from echoes.
        for m in [Method::Vt, Method::Mp] {
            assert_eq!(
                run(m, &votes_only, &p).unwrap().map,
                run(m, &full, &params).unwrap().map
            );
        }
        for m in [Method::Atm, Method::Bu, Method::Pm, Method::Tbf] {
            assert_eq!(run(m, &votes_only, &p), Err(ProcessError::NeedsEchoes(m)));
        }
    }

    #[test]
    fn too_large_a_grid_is_an_error_not_an_abort() {
        let set = square_room();
        let params = Params::for_scenario(&set.scenario);
        assert!(GridSpec::around(&set.scenario.world.bounds, 2.5, 1e-6).is_err());
        // A spec that passes the layout check but not the allocation limit
        // cannot be built at all: GridSpec::new refuses it.
        let huge = GridSpec::new(Point2::new(0.0, 0.0), 0.01, 1 << 15, 1 << 14);
        assert!(matches!(huge, Err(GridError::TooLarge { .. })));
        let _ = params;
    }

    #[test]
    fn the_budget_bounds_a_run_by_its_cells_and_layout() {
        let spec = GridSpec::new(Point2::new(0.0, 0.0), 0.01, 860, 710).unwrap();
        let groups = Params::default();
        let single = Params::for_votes(Doi::Cols);
        // Linear in cells; DM's four groups (and their copies) cost 16 B a cell.
        assert_eq!(run_bytes(&spec, &groups), 90 * 860 * 710);
        assert_eq!(
            run_bytes(&spec, &groups) - run_bytes(&spec, &single),
            14 * 860 * 710
        );
        let need = run_bytes(&spec, &groups);
        assert!(check_budget(&spec, &groups, MemoryBudget::new(need)).is_ok());
        match check_budget(&spec, &groups, MemoryBudget::new(need - 1)) {
            Err(ProcessError::Budget(BudgetError::OverBudget {
                needed,
                limit,
                what,
            })) => {
                assert_eq!((needed, limit), (need, need - 1));
                assert!(what.contains("860 x 710"), "{what}");
            }
            other => panic!("{other:?}"),
        }
        // The largest grid allowed, under the default budget, is refused.
        let max = GridSpec::new(Point2::new(0.0, 0.0), 0.01, 1 << 14, 1 << 14).unwrap();
        assert!(check_budget(&max, &groups, MemoryBudget::DEFAULT).is_err());
    }

    #[test]
    fn settings_follow_the_thesis_per_scenario() {
        let mut s = square_room().scenario;
        s.planner = PlannerKind::WallFollowing;
        let p = Params::for_scenario(&s);
        assert_eq!(p.vt_threshold, 4);
        assert_eq!((p.mp.op, p.mp.iterations), (MpOp::Thin, 4));
        assert_eq!(p.dm.layout, DmLayout::Groups);
        assert_eq!(p.dm.post_passes, 0);

        s.planner = PlannerKind::SweepingRows;
        let p = Params::for_scenario(&s);
        assert_eq!((p.mp.op, p.mp.iterations), (MpOp::Open, 1));
        assert_eq!(p.dm.layout, DmLayout::Single(Doi::Cols));
        assert_eq!(p.dm.post_passes, 2);

        let centre = Point2::new(4.0, 3.0);
        s.planner = PlannerKind::AngularScanner { centre };
        let p = Params::for_scenario(&s);
        assert_eq!(p.vt_threshold, 5);
        assert_eq!(p.mp.op, MpOp::Open);
        assert_eq!(p.dm.layout, DmLayout::Radial { centre });
        assert_eq!(p.dm.post_passes, 2);
        assert!(matches!(p.dm.params().mode, DmMode::Radial { .. }));
    }

    #[test]
    fn cartesian_dm_takes_windows_of_the_reach_only_beyond_twice_it() {
        let mut s = square_room().scenario;
        let reach = s.sensor.reach();
        assert!((reach - 343.3 * 0.047 / 2.0).abs() < 1e-12);
        let with_side = |s: &mut Scenario, side: f64| {
            s.world.bounds = Aabb::new((0.0, 0.0), (side, 1.0));
            Params::for_scenario(s)
        };
        for planner in [PlannerKind::WallFollowing, PlannerKind::SweepingRows] {
            s.planner = planner;
            // The thesis's largest world is 8 m across.
            assert_eq!(with_side(&mut s, 8.0).dm.window, None);
            assert_eq!(with_side(&mut s, 2.0 * reach).dm.window, None);
            assert_eq!(with_side(&mut s, 2.0 * reach + 0.01).dm.window, Some(reach));
            assert_eq!(with_side(&mut s, 50.0).dm.window, Some(reach));
        }
        // Everything else as at the thesis's scale.
        let (small, large) = (with_side(&mut s, 8.0), with_side(&mut s, 50.0));
        assert_eq!(
            Params {
                dm: DmSettings {
                    window: None,
                    ..large.dm
                },
                ..large
            },
            small
        );
        // A radial scan has no lines to cut.
        s.planner = PlannerKind::AngularScanner {
            centre: Point2::new(1.0, 1.0),
        };
        assert_eq!(with_side(&mut s, 50.0).dm.window, None);
        // A longer recording window reaches further.
        s.planner = PlannerKind::WallFollowing;
        s.sensor.record_length *= 4.0;
        assert_eq!(with_side(&mut s, 50.0).dm.window, None);
    }
}
