//! The embedding API: a [`Mapper`] that a robot feeds echoes as they arrive
//! and asks for the current map of any of the seven methods (the thesis's
//! VT, MP, DM, ATM, BU and the journal's PM and TBF) at any time.
//!
//! ```
//! use arcmap_core::mapper::{Mapper, Method, Params};
//! use arcmap_core::{Echo, Point2};
//!
//! // 2 cm cells, the thesis's indoor settings; no world, no bounds.
//! let mut mapper = Mapper::new(0.02, Params::default())?;
//! for i in 0..20 {
//!     // A sonar at (x, 0) looking up (+y) at a wall 1 m away.
//!     let at = Point2::new(0.05 * i as f64, 0.0);
//!     let echo = Echo::monostatic(at, std::f64::consts::FRAC_PI_2, 12.5_f64.to_radians(), 1.0)?;
//!     mapper.add(&echo)?;
//! }
//! let vt = mapper.map(Method::Vt)?;
//! assert!(vt.count_occupied() > 0);
//! let grid = mapper.occupancy_grid()?; // -1 unknown, 0..=100 per cent occupied
//! assert!(grid.cells().iter().any(|&c| c == -1) && grid.cells().iter().any(|&c| c >= 50));
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
//!
//! # Storage
//! A mapper made with [`Mapper::new`] stores its arc maps (votes, DM's four
//! direction groups, BU's two probability arrays) in square tiles of
//! [`TILE`] x [`TILE`] cells, allocated where a cell is first written: the
//! robot never states bounds and space no arc or cone reached costs nothing.
//! Cells lie on one fixed lattice of the chosen resolution centred on the
//! world origin, reaching [`Mapper::reach`] cells (2^23) from it in every
//! direction; an echo whose arc or cone would leave it is refused with
//! [`MapperError::OutOfReach`]. Maps are returned on the *dense view*: the
//! smallest tile-aligned [`GridSpec`] covering every tile written so far
//! ([`Mapper::spec`]).
//!
//! A mapper made with [`Mapper::with_grid`] stores one dense array per map
//! on the given grid, as the thesis's fixed arrays did (`zeros(Y+500,
//! X+500)`); arcs leaving the grid are clipped, as before.
//! `process::prepare` is such a mapper without BU's arrays. A batch on a
//! fixed grid draws its arcs straight into the arrays, each of up to
//! [`ACCUMULATORS`] threads adding whole arcs (per-echo records and cell
//! lists had been most of the time and memory at 10^6 echoes).
//!
//! # Incremental state, per method
//! - VT and MP: the vote grid, one vote per cell an arc crosses, updated per
//!   echo; a map is one threshold (VT) or one morphology run (MP) over the
//!   dense view.
//! - DM: its sub-maps (the four direction groups of [`dm::direction_group`],
//!   or the vote grid for a single or radial scan), updated per echo; the
//!   directional maximum runs over the dense view on request.
//! - BU: p_O (section 3.1), updated per echo over the cells of its band
//!   around the arc with the update rule `p := p + q - p q`; a map is a
//!   copy. p_E, the whole cone, is some forty times the cells of p_O and
//!   is read only by [`Mapper::occupancy_grid`]: its cones are queued (about
//!   170 bytes an echo) and applied, in input order, when the grid is next
//!   asked for, so a robot that never asks never pays for them. A batch
//!   updates the tiles in parallel, each tile applying its beams in input
//!   order, so each cell sees the same sequence as echo after echo.
//! - ATM (the published variant): an [`atm::AtmIndex`], brought up to date
//!   when an ATM map is asked for (the one costly state no other map
//!   reads: about 80 s CPU at 0.78 M floor echoes): each arc added since
//!   is intersected with its partners found through the index's fixed
//!   bucket lattice, and the points of the arcs whose crossings changed
//!   are recomputed; a map marks the current points. The index gives the
//!   same points for arcs inserted one by one or in batches of any size, so
//!   when the map is asked for changes nothing. The
//!   thesis's shared-cell variant ([`atm::AtmVariant::ThesisSharedCells`],
//!   the reproduction path) runs over all arcs on request.
//! - PM: the same arcs; a map marks each arc's line-of-sight point.
//! - TBF: each echo's range reading ([`tbf::Reading`]), kept as it arrives;
//!   the triangulation runs over all of them on request.
//!
//! # Refresh: what a map costs
//! Every tile carries the tick of the write clock (one tick per
//! [`Mapper::add`] or [`Mapper::add_batch`]) at which a cell of it last
//! changed. A growing mapper keeps dense views between calls (the votes,
//! DM's four groups, VT's map, BU's p_O as `f32`, the occupancy grid), and
//! a refresh rewrites only the tiles stamped since that view's last
//! refresh: a look at every tile's stamp (one per 4096 cells), the cell
//! function over the changed tiles, and a copy of the view out (a
//! `memcpy` of the view, as the maps are returned by value). A refresh
//! after the view grew (an echo landed beyond it) rebuilds that view once.
//! Per method, on top of that:
//! - VT and BU: nothing more; their views are the maps.
//! - [`Mapper::occupancy_grid`]: the p_E cones queued since its last call
//!   first (the whole cones of those echoes), then as VT.
//! - MP: the morphology over the whole refreshed vote view.
//! - DM: the directional maximum over the whole refreshed group views
//!   (windowed or whole-line scans read every line).
//! - ATM (published): the arcs added since its last map inserted into its
//!   index (their partners' crossings), then the points marked.
//! - ATM (thesis variant), PM and TBF: as above, from all the arcs or
//!   readings.
//!
//! [`Mapper::map`] and [`Mapper::occupancy_grid`] take `&self`: the views,
//! ATM's index and BU's queued cones sit behind [`Mutex`]es, so a mapper
//! can be shared by reference (`Sync`), concurrent refreshes take turns,
//! and a clone copies them. A fixed-grid mapper
//! ([`Mapper::with_grid`]) keeps no views:
//! each map reads its whole arrays.
//!
//! Online equals batch: [`Mapper::add_batch`] gives the same state as
//! [`Mapper::add`] on each echo in turn, whatever the thread count (votes
//! commute; BU's cells see the echoes in input order).
//!
//! # Threads
//! [`Mapper::add_batch`] and the processors use rayon's current pool: run
//! them inside your own `ThreadPool::install` to choose the threads.

use crate::arc::{Arc, ArcOptions};
use crate::atm::{self, AtmParams};
use crate::bu::{self, BuParams, Which};
use crate::dm::{self, direction_group, DmMode, DmParams, Doi, SubMaps};
use crate::echo::{Echo, EchoError};
use crate::geometry::Point2;
use crate::grid::{GridError, GridSpec};
use crate::map::{BinaryMap, Map, ProcessedMap};
use crate::mp::{self, MpOp, MpParams};
use crate::pm;
use crate::tbf::{self, TbfParams};
use crate::votes::VoteGrid;
use crate::vt;
use rayon::prelude::*;
use std::collections::{BTreeSet, HashMap};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Mutex, MutexGuard};

/// One of the seven arc-map processors: the thesis's five and the two the
/// journal version adds (Barshan, IJRR 26(8), 2007).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Method {
    /// Voting and thresholding (section 3.3).
    Vt,
    /// Morphological processing (section 3.2).
    Mp,
    /// Directional maximum (section 3.5).
    Dm,
    /// Arc-transversal median (section 3.4).
    Atm,
    /// Bayesian update of an occupancy grid (section 3.1).
    Bu,
    /// Point marking along the line of sight (the journal's baseline; [`pm`]).
    Pm,
    /// Triangulation-based fusion (Wijk and Christensen 2000; [`tbf`]).
    Tbf,
}

impl Method {
    /// All seven, in the order of `--method all` and of reports: the
    /// thesis's five first, in their old order, then PM and TBF.
    pub const ALL: [Method; 7] = [
        Method::Vt,
        Method::Mp,
        Method::Dm,
        Method::Atm,
        Method::Bu,
        Method::Pm,
        Method::Tbf,
    ];

    /// The thesis's five (the methods of its tables).
    pub const THESIS: [Method; 5] = [Method::Vt, Method::Mp, Method::Dm, Method::Atm, Method::Bu];

    /// The lowercase short name (`"vt"`, `"mp"`, `"dm"`, `"atm"`, `"bu"`,
    /// `"pm"`, `"tbf"`).
    pub fn name(self) -> &'static str {
        match self {
            Method::Vt => "vt",
            Method::Mp => "mp",
            Method::Dm => "dm",
            Method::Atm => "atm",
            Method::Bu => "bu",
            Method::Pm => "pm",
            Method::Tbf => "tbf",
        }
    }

    /// Whether the method needs the echoes themselves, not only the vote
    /// grid (ATM and PM need the arcs, BU and TBF the ranges and bearings).
    pub fn needs_echoes(self) -> bool {
        matches!(self, Method::Atm | Method::Bu | Method::Pm | Method::Tbf)
    }
}

impl std::fmt::Display for Method {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// A method name that is not one of `vt`, `mp`, `dm`, `atm`, `bu`, `pm`,
/// `tbf`.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown method '{0}' (known: vt, mp, dm, atm, bu, pm, tbf)")]
pub struct UnknownMethod(pub String);

impl std::str::FromStr for Method {
    type Err = UnknownMethod;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Method::ALL
            .into_iter()
            .find(|m| m.name().eq_ignore_ascii_case(s))
            .ok_or_else(|| UnknownMethod(s.to_string()))
    }
}

/// How DM's sub-maps are laid out and along which direction each is
/// scanned.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum DmLayout {
    /// The indoor layout of `wall_foll_map`: echoes split into four
    /// sub-maps by `floor(mod(b+45,360)/90)` of the pair's bearing, those
    /// looking along +-x scanned per row, those along +-y per column.
    Groups,
    /// All echoes in one map, scanned along one direction (example 1: the
    /// vertical, i.e. [`Doi::Cols`]; a vote-grid picture: either).
    Single(Doi),
    /// All echoes in one map, scanned along rays from `centre` (example 2's
    /// angular scanner).
    Radial {
        /// Centre of the rays, metres.
        centre: Point2,
    },
    /// The four groups of [`DmLayout::Groups`], each scanned along the
    /// direction its own spread gives ([`dm::spread_of`]: DM without a
    /// given direction, per direction group).
    AutoGroups,
    /// All echoes in one map, scanned along the direction its spread gives
    /// ([`dm::spread_of`]).
    AutoSingle,
}

impl DmLayout {
    /// A short name: `groups`, `rows`, `cols`, `radial`, `auto-groups` or
    /// `auto`.
    pub fn name(&self) -> &'static str {
        match self {
            DmLayout::Groups => "groups",
            DmLayout::Single(Doi::Rows) => "rows",
            DmLayout::Single(Doi::Cols) => "cols",
            DmLayout::Radial { .. } => "radial",
            DmLayout::AutoGroups => "auto-groups",
            DmLayout::AutoSingle => "auto",
        }
    }
}

/// DM's settings: the layout of its sub-maps and its post-processing.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DmSettings {
    /// Sub-maps and scan direction.
    pub layout: DmLayout,
    /// Passes of bwmorph `bridge` then `dilate` after the maximum (0
    /// indoors, 2 in the chapter 3 examples).
    pub post_passes: u32,
    /// Floor scale: the maximum within windows of this many metres along
    /// each scan line (set it to the sensor's reach); `None`, the thesis's
    /// whole-line maximum, in every thesis set-up and in
    /// [`Params::default`]. [`Params::for_scenario`](crate::process::Params::for_scenario)
    /// sets the reach for worlds longer than twice it. See [`dm`]'s docs.
    pub window: Option<f64>,
    /// Ties among a scan line's maxima (`dm::DmTies`; the thesis's order).
    pub ties: dm::DmTies,
}

impl DmSettings {
    /// The processor's own parameters for this layout.
    pub fn params(&self) -> DmParams {
        DmParams {
            mode: match self.layout {
                DmLayout::Radial { centre } => DmMode::Radial { centre },
                _ => DmMode::Cartesian,
            },
            post_passes: self.post_passes,
            window: self.window,
            ties: self.ties,
        }
    }
}

/// Every processor's parameters, and how echoes become arcs.
#[derive(Debug, Clone, PartialEq)]
pub struct Params {
    /// How echoes are turned into arcs (span of the elliptical arcs).
    pub arcs: ArcOptions,
    /// VT: a cell is kept when it has at least this many votes.
    pub vt_threshold: u16,
    /// MP: thinning or opening, and how many times.
    pub mp: MpParams,
    /// DM: sub-map layout and post-processing.
    pub dm: DmSettings,
    /// ATM: variant, transversality threshold, isolated arcs.
    pub atm: AtmParams,
    /// BU: the sensor model of section 3.1.
    pub bu: BuParams,
    /// TBF: baseline, crossing angle, confirmations.
    pub tbf: TbfParams,
}

impl Default for Params {
    /// The thesis's indoor settings (section 4.1 and `wall_foll_map`): VT
    /// threshold 4, MP thinning four times, DM over the four Cartesian
    /// groups with no post-processing, arcs as `sonarPut5` draws them, and
    /// ATM's, BU's and TBF's module defaults. See
    /// [`Params::for_scenario`](crate::process) for the chapter 3 examples.
    fn default() -> Params {
        Params {
            arcs: ArcOptions::default(),
            vt_threshold: vt::INDOOR_THRESHOLD,
            mp: MpParams {
                op: MpOp::Thin,
                iterations: 4,
            },
            dm: DmSettings {
                layout: DmLayout::Groups,
                post_passes: 0,
                window: None,
                ties: dm::DmTies::Order,
            },
            atm: AtmParams::default(),
            bu: BuParams::default(),
            tbf: TbfParams::default(),
        }
    }
}

/// Edge of a storage tile, in cells: 64 x 64 cells (8 KiB of votes), small
/// enough that a wall's tiles hold little empty space, large enough that a
/// tile look-up is rare along an arc.
pub const TILE: usize = 64;

/// Half the side of the growing lattice, in cells.
const REACH: usize = 1 << 23;

/// Why a mapper could not be made, take an echo or give a map.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MapperError {
    /// The resolution is not a length arcmap can use.
    #[error("resolution must be between 1 mm and 10 m, got {0:?}")]
    Resolution(f64),
    /// An echo cannot be processed; `index` is its place in the batch (0
    /// for [`Mapper::add`]). Nothing of the batch was added.
    #[error("echo {index} is invalid: {error}")]
    Echo {
        /// Place in the batch.
        index: usize,
        /// What is wrong.
        error: EchoError,
    },
    /// An echo's arc or cone leaves the lattice of a growing mapper.
    #[error("echo {index} reaches beyond the {limit} m about the origin that the mapper covers")]
    OutOfReach {
        /// Place in the batch.
        index: usize,
        /// The lattice's half-width, metres.
        limit: f64,
    },
    /// The mapper does not keep this method's state.
    #[error("this mapper does not keep {0}'s state")]
    NotKept(Method),
    /// The dense view or a fixed grid cannot be laid out or allocated.
    #[error(transparent)]
    Grid(#[from] GridError),
}

/// Cell storage on the mapper's lattice: one dense array (a fixed grid) or
/// tiles allocated on first write (a growing map).
#[derive(Debug, Clone)]
enum Store<T> {
    Dense(Vec<T>),
    Tiled(HashMap<TileKey, Tile<T>>),
}

/// One tile of a growing map: its cells, row-major, and when a cell of it
/// last changed (the mapper's write clock), for the refresh of the views.
#[derive(Debug, Clone)]
struct Tile<T> {
    stamp: u64,
    cells: Box<[T]>,
}

impl<T: Copy + Default> Tile<T> {
    fn new(stamp: u64) -> Tile<T> {
        Tile {
            stamp,
            cells: vec![T::default(); TILE * TILE].into_boxed_slice(),
        }
    }
}

impl<T: Copy + Default> Store<T> {
    fn new(lattice: &GridSpec, tiled: bool) -> Result<Store<T>, GridError> {
        if tiled {
            return Ok(Store::Tiled(HashMap::new()));
        }
        let mut cells = Vec::new();
        cells
            .try_reserve_exact(lattice.len())
            .map_err(|_| GridError::TooLarge {
                width: lattice.width,
                height: lattice.height,
                limit: crate::grid::MAX_CELLS,
            })?;
        cells.resize(lattice.len(), T::default());
        Ok(Store::Dense(cells))
    }

    /// Applies `f(cell, k)` to each listed `(lattice index, k)`; tiles are
    /// looked up once per run of cells in the same tile, and stamped with
    /// the write clock `stamp`.
    fn update<K: Copy>(
        &mut self,
        lattice: &GridSpec,
        stamp: u64,
        cells: impl IntoIterator<Item = (usize, K)>,
        mut f: impl FnMut(&mut T, K),
    ) {
        match self {
            Store::Dense(values) => {
                for (i, k) in cells {
                    if let Some(v) = values.get_mut(i) {
                        f(v, k);
                    }
                }
            }
            Store::Tiled(tiles) => {
                let w = lattice.width;
                let mut cells = cells.into_iter().peekable();
                while let Some(&(first, _)) = cells.peek() {
                    let key = ((first % w) / TILE, (first / w) / TILE);
                    let tile = tiles.entry(key).or_insert_with(|| Tile::new(stamp));
                    tile.stamp = stamp;
                    let tile = &mut tile.cells;
                    while let Some(&(i, k)) = cells.peek() {
                        let (col, row) = (i % w, i / w);
                        if (col / TILE, row / TILE) != key {
                            break;
                        }
                        f(&mut tile[(row % TILE) * TILE + col % TILE], k);
                        cells.next();
                    }
                }
            }
        }
    }

    /// The whole array of a fixed grid (`None` for tiles).
    fn as_dense(&self) -> Option<&[T]> {
        match self {
            Store::Dense(values) => Some(values),
            Store::Tiled(_) => None,
        }
    }

    /// The whole array of a fixed grid, to write (`None` for tiles).
    fn as_dense_mut(&mut self) -> Option<&mut [T]> {
        match self {
            Store::Dense(values) => Some(values),
            Store::Tiled(_) => None,
        }
    }

    /// The cells of one tile, if allocated.
    fn tile(&self, key: TileKey) -> Option<&[T]> {
        match self {
            Store::Dense(_) => None,
            Store::Tiled(tiles) => tiles.get(&key).map(|t| &t.cells[..]),
        }
    }

    /// The tiles changed after the write clock read `since`.
    fn tiles_since(&self, since: u64) -> impl Iterator<Item = TileKey> + '_ {
        let tiles = match self {
            Store::Dense(_) => None,
            Store::Tiled(tiles) => Some(tiles),
        };
        tiles
            .into_iter()
            .flatten()
            .filter(move |(_, t)| t.stamp > since)
            .map(|(&key, _)| key)
    }

    /// The range of tiles written.
    fn tile_bounds(&self) -> Option<TileBox> {
        match self {
            Store::Dense(_) => None,
            Store::Tiled(tiles) => tiles.keys().map(|&(c, r)| (c, r, c, r)).reduce(union),
        }
    }

    /// Bytes held by the cells.
    fn bytes(&self) -> usize {
        let n = match self {
            Store::Dense(values) => values.len(),
            Store::Tiled(tiles) => tiles.len() * TILE * TILE,
        };
        n * std::mem::size_of::<T>()
    }
}

/// State that `&self` methods bring up to date (the dense views, BU's
/// queued cones, ATM's index), behind a lock so that a mapper can be
/// shared by reference and concurrent callers take turns; a clone copies
/// it.
#[derive(Debug, Default)]
struct Shared<T>(Mutex<T>);

impl<T: Clone> Clone for Shared<T> {
    fn clone(&self) -> Shared<T> {
        Shared(Mutex::new(self.lock().clone()))
    }
}

impl<T> Shared<T> {
    fn new(value: T) -> Shared<T> {
        Shared(Mutex::new(value))
    }

    /// The state as a panic while it was held (a bug) left it: the views
    /// are consistent (a view's clock moves only once it is complete), and
    /// BU's queue is taken before its cones are applied, so such a panic
    /// loses those cones rather than applying them twice.
    fn lock(&self) -> MutexGuard<'_, T> {
        self.0.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// The state, replaced by `fresh()` after a panic while it was held.
    fn lock_or_fresh(&self, fresh: impl FnOnce() -> T) -> MutexGuard<'_, T> {
        self.0.lock().unwrap_or_else(|poisoned| {
            let mut state = poisoned.into_inner();
            *state = fresh();
            self.0.clear_poison();
            state
        })
    }

    fn get_mut(&mut self) -> &mut T {
        self.0.get_mut().unwrap_or_else(|e| e.into_inner())
    }
}

/// One dense view per map a refresh reads.
#[derive(Debug, Clone, Default)]
struct ViewSet {
    votes: View<u16>,
    groups: [View<u16>; 4],
    vt: View<u8>,
    bu: View<f32>,
    grid: View<i8>,
}

/// A dense view of some stores, cell by cell through a function, up to date
/// with the writes up to the clock `stamp`.
#[derive(Debug, Clone, Default)]
struct View<T> {
    stamp: u64,
    /// First lattice cell and layout of `values`.
    layout: Option<((usize, usize), GridSpec)>,
    values: Vec<T>,
}

impl<T: Copy + Default> View<T> {
    /// Brings the view to the clock `now` on the layout `(first, spec)`,
    /// refilling only the tiles of `stores` changed since its last refresh
    /// (all of them when the layout changed), and returns a copy.
    fn refresh<S: Copy + Default>(
        &mut self,
        now: u64,
        first: (usize, usize),
        spec: GridSpec,
        stores: &[&Store<S>],
        fill: &impl Fn(&[&[S]], &mut [T]),
    ) -> Vec<T> {
        if self.layout != Some((first, spec)) {
            // A cell no tile covers is what a tile of zeros gives.
            let zero = [S::default()];
            let mut blank = [T::default()];
            fill(&vec![&zero[..]; stores.len()], &mut blank);
            self.values = vec![blank[0]; spec.len()];
            self.layout = Some((first, spec));
            self.stamp = 0;
        }
        // Sorted: the same order whatever the hash maps' order.
        let dirty: BTreeSet<TileKey> = stores
            .iter()
            .flat_map(|s| s.tiles_since(self.stamp))
            .collect();
        let zero = vec![S::default(); TILE * TILE];
        let mut out = vec![T::default(); TILE * TILE];
        for key in dirty {
            let inputs: Vec<&[S]> = stores
                .iter()
                .map(|s| s.tile(key).unwrap_or(&zero))
                .collect();
            fill(&inputs, &mut out);
            let (vc, vr) = (key.0 * TILE - first.0, key.1 * TILE - first.1);
            for (r, row) in out.chunks_exact(TILE).enumerate() {
                let at = (vr + r) * spec.width + vc;
                self.values[at..at + TILE].copy_from_slice(row);
            }
        }
        self.stamp = now;
        self.values.clone()
    }
}

/// A view's cell function that copies the one store's cells.
fn copy_cells(inputs: &[&[u16]], out: &mut [u16]) {
    out.copy_from_slice(inputs[0]);
}

/// A tile's place on the lattice: column and row of tiles.
type TileKey = (usize, usize);

/// A range of tiles, `(min col, min row, max col, max row)`, inclusive.
type TileBox = (usize, usize, usize, usize);

/// The smallest range of tiles holding both.
fn union(a: TileBox, b: TileBox) -> TileBox {
    (a.0.min(b.0), a.1.min(b.1), a.2.max(b.2), a.3.max(b.3))
}

/// ATM's index, which [`Mapper::map`] brings up to date through `&self`.
#[derive(Debug)]
struct AtmState {
    index: Shared<atm::AtmIndex>,
    params: AtmParams,
}

impl Clone for AtmState {
    fn clone(&self) -> AtmState {
        AtmState {
            index: Shared::new(self.lock().clone()),
            params: self.params,
        }
    }
}

impl AtmState {
    fn new(params: &AtmParams) -> AtmState {
        AtmState {
            index: Shared::new(atm::AtmIndex::new(params)),
            params: *params,
        }
    }

    /// The index. A panic inside an insertion (a bug) may have left it
    /// half-updated: it is then started afresh, and the next call inserts
    /// every arc again.
    fn lock(&self) -> MutexGuard<'_, atm::AtmIndex> {
        self.index
            .lock_or_fresh(|| atm::AtmIndex::new(&self.params))
    }

    /// The index with every arc of `arcs` inserted, in order (the ones it
    /// holds are the first of them).
    fn brought_up_to(&self, arcs: &[Arc]) -> MutexGuard<'_, atm::AtmIndex> {
        let mut index = self.lock();
        let held = index.len();
        if held < arcs.len() {
            index.insert_batch(&arcs[held..]);
        }
        index
    }
}

/// BU's p_E array and the cones not yet applied to it (the occupancy grid
/// is its only reader), which [`Mapper::occupancy_grid`] applies through
/// `&self`.
#[derive(Debug, Clone)]
struct Emptiness {
    state: Shared<EmptyState>,
    /// Tiles of every queued or applied cone's cell box: the tiles the
    /// array has or will have.
    bounds: Option<TileBox>,
}

#[derive(Debug, Clone)]
struct EmptyState {
    store: Store<f64>,
    pending: Vec<bu::Beam>,
}

impl Emptiness {
    fn new(store: Store<f64>) -> Emptiness {
        Emptiness {
            state: Shared::new(EmptyState {
                store,
                pending: Vec::new(),
            }),
            bounds: None,
        }
    }

    fn queue(&mut self, beams: impl Iterator<Item = bu::Beam>, lattice: &GridSpec) {
        let state = self.state.get_mut();
        for beam in beams {
            let (c0, r0, c1, r1) = beam.cell_box(lattice);
            let tiles = (c0 / TILE, r0 / TILE, c1 / TILE, r1 / TILE);
            self.bounds = Some(self.bounds.map_or(tiles, |b| union(b, tiles)));
            state.pending.push(beam);
        }
    }

    /// The array with every queued cone applied, stamped `stamp`.
    fn applied(
        &self,
        lattice: &GridSpec,
        params: &BuParams,
        stamp: u64,
    ) -> MutexGuard<'_, EmptyState> {
        let mut state = self.state.lock();
        if !state.pending.is_empty() {
            let pending = std::mem::take(&mut state.pending);
            apply_beams_to_store(
                &mut state.store,
                &pending,
                lattice,
                params,
                Which::Empty,
                stamp,
            );
        }
        state
    }

    fn bytes(&self) -> usize {
        let state = self.state.lock();
        state.store.bytes() + state.pending.len() * std::mem::size_of::<bu::Beam>()
    }
}

/// Applies `beams` in order to one of BU's arrays, stamping the tiles it
/// changes with `stamp`.
fn apply_beams_to_store(
    store: &mut Store<f64>,
    beams: &[bu::Beam],
    lattice: &GridSpec,
    params: &BuParams,
    which: Which,
    stamp: u64,
) {
    match store {
        // A batch on a fixed grid: BU's own parallel row blocks, worth
        // their start-up only for many beams.
        Store::Dense(values) if beams.len() >= 64 => {
            bu::apply_beams(values, beams, lattice, params, which)
        }
        Store::Dense(values) => {
            let w = lattice.width;
            let mut cells = bu::CellBatch::new();
            for beam in beams {
                bu::beam_factors(beam, lattice, params, which, &mut cells, |col, row, q| {
                    bu::combine(&mut values[row * w + col], q)
                });
            }
        }
        Store::Tiled(tiles) => {
            for block in beams.chunks(BEAM_BLOCK) {
                apply_beams_to_tiles(tiles, stamp, block, lattice, params, which);
            }
        }
    }
}

/// The most threads a fixed grid's batch draws arcs on: each adds into
/// arrays of its own (2 bytes a cell, 8 with DM's groups) but one, which
/// adds into the mapper's; two keep `process::prepare` within the 20 bytes
/// a cell [`crate::process::run_bytes`] counts.
pub const ACCUMULATORS: usize = 2;

/// Arcs handed to a drawing thread at a time.
const DRAW_CHUNK: usize = 256;

/// A placeholder for an echo without an arc (an error is returned then).
fn no_arc() -> Arc {
    Arc {
        centre: Point2::origin(),
        a: 0.0,
        b: 0.0,
        axis: 0.0,
        start: 0.0,
        end: 0.0,
    }
}

/// DM's sub-maps as `layout` lays them out: the four direction groups'
/// grids (`groups`, in group order), or the arc map `votes` scanned one
/// way, the way the map suggests, or radially.
fn arrange_sub_maps(
    spec: GridSpec,
    layout: DmLayout,
    groups: Option<Vec<VoteGrid>>,
    votes: impl FnOnce() -> Result<VoteGrid, MapperError>,
) -> Result<SubMaps, MapperError> {
    Ok(match (groups, layout) {
        (Some(groups), layout) => {
            let grids = groups
                .into_iter()
                .enumerate()
                .map(|(g, grid)| (Doi::of_group(g), grid))
                .collect();
            let sub = SubMaps { spec, grids };
            if layout == DmLayout::AutoGroups {
                sub.with_auto_doi()
            } else {
                sub
            }
        }
        (None, DmLayout::Single(doi)) => SubMaps::single(votes()?, doi),
        (None, DmLayout::AutoSingle) => SubMaps::single(votes()?, Doi::Cols).with_auto_doi(),
        // The radial scan ignores the Cartesian direction.
        (None, _) => SubMaps::single(votes()?, Doi::Cols),
    })
}

/// Beams per round of [`apply_beams_to_tiles`]: bounds the per-tile lists
/// (a few tiles a beam, 4 bytes each).
const BEAM_BLOCK: usize = 1 << 16;

/// Applies `beams` in order to BU's tiled array: tiles in parallel (they are
/// disjoint), each tile's beams in input order, so every cell sees the same
/// sequence of updates as beam after beam would give, with any thread
/// count. A tile is allocated only when a cell of it gets a factor, as a
/// cell-by-cell update would.
fn apply_beams_to_tiles(
    tiles: &mut HashMap<TileKey, Tile<f64>>,
    stamp: u64,
    beams: &[bu::Beam],
    lattice: &GridSpec,
    params: &BuParams,
    which: Which,
) {
    // Each tile's beams, in input order.
    let mut lists: HashMap<(usize, usize), Vec<u32>> = HashMap::new();
    for (i, beam) in beams.iter().enumerate() {
        let (c0, r0, c1, r1) = beam.cell_box(lattice);
        for tr in r0 / TILE..=r1 / TILE {
            for tc in c0 / TILE..=c1 / TILE {
                lists.entry((tc, tr)).or_default().push(i as u32);
            }
        }
    }
    // (tile, its beams, the tile if allocated)
    type Job<'a> = (TileKey, Vec<u32>, Option<&'a mut Tile<f64>>);
    let work = |(key, list, mut tile): Job| {
        let mut fresh: Option<Tile<f64>> = None;
        let first = (key.0 * TILE, key.1 * TILE);
        let mut cells = bu::CellBatch::new();
        for &i in &list {
            let beam = &beams[i as usize];
            bu::window_factors(
                beam,
                lattice,
                params,
                which,
                first,
                TILE,
                &mut cells,
                |k, qs| {
                    let tile = match tile.as_deref_mut() {
                        Some(tile) => tile,
                        None => fresh.get_or_insert_with(|| Tile::new(stamp)),
                    };
                    tile.stamp = stamp;
                    bu::combine_run(&mut tile.cells[k..k + qs.len()], qs)
                },
            );
        }
        fresh.map(|tile| (key, tile))
    };
    let mut jobs: Vec<Job> = tiles
        .iter_mut()
        .filter_map(|(key, tile)| lists.remove(key).map(|list| (*key, list, Some(tile))))
        .collect();
    jobs.extend(lists.into_iter().map(|(key, list)| (key, list, None)));
    // One beam (a robot's `add`) touches a few tiles: not worth the pool.
    let fresh: Vec<(TileKey, Tile<f64>)> = if beams.len() == 1 {
        jobs.into_iter().filter_map(work).collect()
    } else {
        jobs.into_par_iter().filter_map(work).collect()
    };
    tiles.extend(fresh);
}

/// A robot's map builder: echoes in, any method's current map out. See the
/// [module docs](self) for the storage and what each method keeps.
#[derive(Debug, Clone)]
pub struct Mapper {
    params: Params,
    /// The lattice every cell lies on: the fixed grid, or the virtual
    /// growing one (never allocated whole).
    lattice: GridSpec,
    tiled: bool,
    votes: Store<u16>,
    /// DM's direction groups, for [`DmLayout::Groups`].
    groups: Option<[Store<u16>; 4]>,
    /// BU's p_O; `None` when the caller runs BU itself.
    occupied: Option<Store<f64>>,
    /// BU's p_E, its cones applied when the occupancy grid is asked for;
    /// `None` with `occupied`.
    empty: Option<Emptiness>,
    arcs: Vec<Arc>,
    /// ATM's crossings and points, for the published variant: the arcs
    /// are inserted when an ATM map is asked for.
    atm: Option<AtmState>,
    /// TBF's readings, one per echo, in order (`None`: not kept).
    readings: Option<Vec<tbf::Reading>>,
    echo_count: usize,
    /// The write clock: one tick per `add` or `add_batch`; tiles carry the
    /// tick of their last change.
    clock: u64,
    /// A growing mapper's dense views, kept between refreshes.
    views: Shared<ViewSet>,
}

/// Rasterized arcs: their cells (lattice indices, arc after arc) and, per
/// arc, its DM direction group and number of cells.
type CellRuns = (Vec<usize>, Vec<(usize, usize)>);

/// An echo ready to be added: its arc, its direction group and its BU
/// beams (occupancy, emptiness) on the lattice.
struct Ready {
    arc: Arc,
    reading: tbf::Reading,
    group: usize,
    beams: [Option<bu::Beam>; 2],
}

impl Mapper {
    /// A growing mapper with cells of `resolution` metres (the thesis: 0.01;
    /// 1 mm to 10 m accepted): no bounds, tiles allocated where arcs land.
    pub fn new(resolution: f64, params: Params) -> Result<Mapper, MapperError> {
        if !(1e-3..=10.0).contains(&resolution) {
            return Err(MapperError::Resolution(resolution));
        }
        let half = REACH as f64 * resolution;
        // Built directly: the lattice is a coordinate frame, never an array.
        let lattice = GridSpec {
            origin: Point2::new(-half, -half),
            resolution,
            width: 2 * REACH,
            height: 2 * REACH,
        };
        Mapper::on(lattice, true, params, true, true)
    }

    /// A mapper on a fixed grid (the thesis's arrays): one dense array per
    /// map, arcs outside the grid clipped.
    pub fn with_grid(spec: GridSpec, params: Params) -> Result<Mapper, MapperError> {
        Mapper::on(spec, false, params, true, true)
    }

    /// `process::prepare`'s fixed-grid mapper: no BU arrays (its BU runs
    /// from the echoes inside the thesis's timing), and TBF's readings only
    /// with `readings`.
    pub(crate) fn for_prepare(
        spec: GridSpec,
        params: Params,
        readings: bool,
    ) -> Result<Mapper, MapperError> {
        Mapper::on(spec, false, params, false, readings)
    }

    fn on(
        lattice: GridSpec,
        tiled: bool,
        params: Params,
        keep_bu: bool,
        keep_readings: bool,
    ) -> Result<Mapper, MapperError> {
        let groups = match params.dm.layout {
            DmLayout::Groups | DmLayout::AutoGroups => Some([
                Store::new(&lattice, tiled)?,
                Store::new(&lattice, tiled)?,
                Store::new(&lattice, tiled)?,
                Store::new(&lattice, tiled)?,
            ]),
            _ => None,
        };
        // process::prepare's mapper (no BU) times ATM itself from the arcs.
        let atm = (keep_bu && params.atm.variant == atm::AtmVariant::Published)
            .then(|| AtmState::new(&params.atm));
        Ok(Mapper {
            votes: Store::new(&lattice, tiled)?,
            groups,
            occupied: if keep_bu {
                Some(Store::new(&lattice, tiled)?)
            } else {
                None
            },
            empty: if keep_bu {
                Some(Emptiness::new(Store::new(&lattice, tiled)?))
            } else {
                None
            },
            params,
            lattice,
            tiled,
            arcs: Vec::new(),
            atm,
            readings: keep_readings.then(Vec::new),
            echo_count: 0,
            clock: 0,
            views: Shared::default(),
        })
    }

    /// How far a growing mapper reaches from the origin in every direction,
    /// metres (2^23 cells; half the width for a fixed grid).
    pub fn reach(&self) -> f64 {
        self.lattice.width as f64 * self.lattice.resolution / 2.0
    }

    /// The settings.
    pub fn params(&self) -> &Params {
        &self.params
    }

    /// Number of echoes added.
    pub fn len(&self) -> usize {
        self.echo_count
    }

    /// Whether no echo has been added.
    pub fn is_empty(&self) -> bool {
        self.echo_count == 0
    }

    /// The arcs of the echoes added, in order (ATM's input).
    pub fn arcs(&self) -> &[Arc] {
        &self.arcs
    }

    /// Bytes held by the cell stores (votes, DM's groups, BU's arrays) and
    /// by BU's cones waiting for the next occupancy grid.
    pub fn cell_bytes(&self) -> usize {
        let groups: usize = self.groups.iter().flatten().map(Store::bytes).sum();
        let occupied = self.occupied.as_ref().map_or(0, Store::bytes);
        let empty = self.empty.as_ref().map_or(0, Emptiness::bytes);
        self.votes.bytes() + groups + occupied + empty
    }

    /// Checks one echo and works out what it changes, without changing
    /// anything.
    fn ready(&self, index: usize, echo: &Echo) -> Result<Ready, MapperError> {
        let arc = self.checked(index, echo)?;
        let reading = tbf::Reading::of_checked(echo);
        let bu = &self.params.bu;
        // process::prepare's mapper keeps no BU arrays: no beams to work out.
        let beam = |which| {
            self.occupied
                .is_some()
                .then(|| bu::beam_of(echo, &self.lattice, bu, which))
                .flatten()
        };
        Ok(Ready {
            arc,
            reading,
            group: direction_group(echo.bearing),
            beams: [beam(Which::Occupied), beam(Which::Empty)],
        })
    }

    /// The echo's arc, or why it cannot be added (an echo with an arc also
    /// has a TBF reading: the same checks).
    fn checked(&self, index: usize, echo: &Echo) -> Result<Arc, MapperError> {
        let arc = Arc::from_echo(echo, &self.params.arcs)
            .map_err(|error| MapperError::Echo { index, error })?;
        if self.tiled {
            // The arc's ellipse and BU's cone (within range + r_eps of the
            // apex, itself between the foci) inside the lattice, with a cell
            // to spare.
            let ext = self.lattice.extent();
            let margin = arc.a + self.params.bu.range_error.abs() + 2.0 * self.lattice.resolution;
            let inside = |p: Point2| {
                p.x - margin > ext.min.x
                    && p.x + margin < ext.max.x
                    && p.y - margin > ext.min.y
                    && p.y + margin < ext.max.y
            };
            if !(inside(echo.transmitter) && inside(echo.receiver) && margin.is_finite()) {
                return Err(MapperError::OutOfReach {
                    index,
                    limit: self.reach(),
                });
            }
        }
        Ok(arc)
    }

    /// Adds one echo, as a robot's loop does when it arrives: its arc's
    /// votes (and its DM group's), its BU cone, its arc for ATM. An invalid
    /// echo is an error and changes nothing.
    pub fn add(&mut self, echo: &Echo) -> Result<(), MapperError> {
        let ready = self.ready(0, echo)?;
        let mut cells = Vec::new();
        crate::raster::rasterize_arc_with(&ready.arc, &self.lattice, &self.params.arcs, &mut cells);
        self.clock += 1;
        self.add_votes(&cells, &[(ready.group, cells.len())]);
        self.add_beams(&[ready.beams]);
        self.arcs.push(ready.arc);
        if let Some(readings) = &mut self.readings {
            readings.push(ready.reading);
        }
        self.echo_count += 1;
        Ok(())
    }

    /// Adds echoes in order, in parallel where it changes nothing: the same
    /// state as [`Mapper::add`] on each in turn. All are checked first; if
    /// one is invalid, none is added, and the error names the first invalid
    /// one in input order.
    ///
    /// On a fixed grid ([`Mapper::with_grid`]) the arcs are drawn straight
    /// into the arrays: on up to [`ACCUMULATORS`] threads for a large
    /// batch, each adding whole arcs, one into the mapper's arrays and the
    /// others into arrays of their own that are added at the end
    /// (saturating `+1` votes commute, so which thread drew which arc
    /// changes nothing). A growing mapper lists each block's cells in
    /// parallel and adds them to its tiles in order.
    pub fn add_batch(&mut self, echoes: &[Echo]) -> Result<(), MapperError> {
        // Checked first, in parallel; the first bad echo in input order is
        // named, as a check one by one would name it.
        let first_bad = AtomicUsize::new(usize::MAX);
        let arcs: Vec<Arc> = echoes
            .par_iter()
            .enumerate()
            .map(|(index, e)| {
                self.checked(index, e).unwrap_or_else(|_| {
                    first_bad.fetch_min(index, Ordering::Relaxed);
                    no_arc()
                })
            })
            .collect();
        let first_bad = first_bad.into_inner();
        if first_bad != usize::MAX {
            return self.checked(first_bad, &echoes[first_bad]).map(|_| ());
        }
        self.clock += 1;
        let groups: Vec<u8> = if self.groups.is_some() {
            echoes
                .par_iter()
                .map(|e| direction_group(e.bearing) as u8)
                .collect()
        } else {
            Vec::new()
        };
        if self.tiled {
            self.add_arcs_listed(&arcs, &groups);
        } else {
            self.add_arcs_dense(&arcs, &groups);
        }
        if self.occupied.is_some() {
            let (lattice, bu) = (self.lattice, self.params.bu);
            for block in echoes.chunks(BEAM_BLOCK) {
                let beams: Vec<[Option<bu::Beam>; 2]> = block
                    .par_iter()
                    .map(|e| {
                        [Which::Occupied, Which::Empty].map(|w| bu::beam_of(e, &lattice, &bu, w))
                    })
                    .collect();
                self.add_beams(&beams);
            }
        }
        if self.arcs.is_empty() {
            // The first batch's arcs are moved, not copied (50 MB at 10^6
            // echoes, a twentieth of `process::prepare`).
            self.arcs = arcs;
        } else {
            self.arcs.extend(arcs);
        }
        if let Some(readings) = &mut self.readings {
            // Every echo with an arc has a reading (the same checks).
            readings.par_extend(echoes.par_iter().map(tbf::Reading::of_checked));
        }
        self.echo_count += echoes.len();
        Ok(())
    }

    /// A growing mapper's arcs: rasterized in parallel, in blocks so that
    /// the cell lists in flight stay small (the issue measured 528 MB of
    /// them for 1 M echoes when the whole run was listed at once); then
    /// added in order. `groups`: each arc's DM direction group, if kept.
    fn add_arcs_listed(&mut self, arcs: &[Arc], groups: &[u8]) {
        const BLOCK: usize = 8192;
        const CHUNK: usize = 64;
        for (b, block) in arcs.chunks(BLOCK).enumerate() {
            let lists: Vec<CellRuns> = block
                .par_chunks(CHUNK)
                .enumerate()
                .map(|(c, chunk)| {
                    let mut cells = Vec::with_capacity(chunk.len() * 128);
                    let mut runs = Vec::with_capacity(chunk.len());
                    for (k, arc) in chunk.iter().enumerate() {
                        let before = cells.len();
                        crate::raster::rasterize_arc_with(
                            arc,
                            &self.lattice,
                            &self.params.arcs,
                            &mut cells,
                        );
                        let i = b * BLOCK + c * CHUNK + k;
                        let group = groups.get(i).map_or(0, |&g| usize::from(g));
                        runs.push((group, cells.len() - before));
                    }
                    (cells, runs)
                })
                .collect();
            for (cells, runs) in &lists {
                self.add_votes(cells, runs);
            }
        }
    }

    /// A fixed grid's arcs, drawn into its dense arrays (see
    /// [`Mapper::add_batch`]). `groups`: each arc's DM direction group, if
    /// kept.
    fn add_arcs_dense(&mut self, arcs: &[Arc], groups: &[u8]) {
        let (lattice, opts) = (self.lattice, self.params.arcs);
        let next = AtomicUsize::new(0);
        // Draws arcs, a chunk at a time, until none is left: into `votes`
        // and, with groups, into the arc's group array.
        let draw = |mut votes: Option<&mut [u16]>, mut sub: Option<[&mut [u16]; 4]>| {
            let mut cells = Vec::new();
            loop {
                let from = next.fetch_add(DRAW_CHUNK, Ordering::Relaxed);
                if from >= arcs.len() {
                    break;
                }
                for i in from..(from + DRAW_CHUNK).min(arcs.len()) {
                    cells.clear();
                    crate::raster::rasterize_arc_with(&arcs[i], &lattice, &opts, &mut cells);
                    if let Some(votes) = votes.as_deref_mut() {
                        crate::votes::add_votes(votes, &cells);
                    }
                    if let Some(sub) = sub.as_mut() {
                        crate::votes::add_votes(sub[usize::from(groups[i])], &cells);
                    }
                }
            }
        };
        // A second thread's arrays cost a pass over the grid to zero and one
        // to add: worth it when the arcs' cells are of the grid's order.
        let parallel = rayon::current_num_threads() >= 2
            && ACCUMULATORS >= 2
            && arcs.len() >= 2 * DRAW_CHUNK
            && arcs.len() * 128 >= lattice.len();
        let Some(votes) = self.votes.as_dense_mut() else {
            return;
        };
        let mut own: Option<[&mut [u16]; 4]> = match &mut self.groups {
            Some(groups) => {
                let [a, b, c, d] = groups;
                match (
                    a.as_dense_mut(),
                    b.as_dense_mut(),
                    c.as_dense_mut(),
                    d.as_dense_mut(),
                ) {
                    (Some(a), Some(b), Some(c), Some(d)) => Some([a, b, c, d]),
                    _ => return,
                }
            }
            None => None,
        };
        if !parallel {
            draw(Some(votes), own);
            return;
        }
        // The other thread counts each group apart (with groups) or the
        // votes alone; the mapper's votes then take the groups' sum.
        let with_groups = own.is_some();
        let n = lattice.len();
        let ((), theirs) = rayon::join(
            || {
                draw(
                    Some(&mut *votes),
                    own.as_mut().map(|g| g.each_mut().map(|g| &mut **g)),
                )
            },
            || {
                let mut arrays = vec![vec![0u16; n]; if with_groups { 4 } else { 1 }];
                if with_groups {
                    let [a, b, c, d] = &mut arrays[..] else {
                        unreachable!("four arrays")
                    };
                    draw(None, Some([a, b, c, d]));
                } else {
                    draw(Some(&mut arrays[0]), None);
                }
                arrays
            },
        );
        for (g, array) in theirs.iter().enumerate() {
            crate::votes::add_saturating(votes, array);
            if let Some(own) = own.as_mut() {
                crate::votes::add_saturating(own[g], array);
            }
        }
    }

    /// One vote per listed cell, and one in the DM group of each run of
    /// cells (`(group, number of cells)` per arc, in order).
    fn add_votes(&mut self, cells: &[usize], runs: &[(usize, usize)]) {
        let vote = |v: &mut u16, ()| *v = v.saturating_add(1);
        let (lattice, stamp) = (self.lattice, self.clock);
        self.votes
            .update(&lattice, stamp, cells.iter().map(|&i| (i, ())), vote);
        if let Some(groups) = &mut self.groups {
            let mut at = 0;
            for &(g, n) in runs {
                let arc_cells = &cells[at..at + n];
                groups[g].update(&lattice, stamp, arc_cells.iter().map(|&i| (i, ())), vote);
                at += n;
            }
        }
    }

    /// BU: each beam applied over its cone in order to p_O now; p_E's
    /// beams queued for the next occupancy grid, their tiles counted in
    /// the view at once (so the view never depends on when it is asked).
    fn add_beams(&mut self, beams: &[[Option<bu::Beam>; 2]]) {
        let (lattice, stamp, bu) = (self.lattice, self.clock, self.params.bu);
        if let Some(store) = &mut self.occupied {
            let occupied: Vec<bu::Beam> = beams.iter().filter_map(|b| b[0]).collect();
            apply_beams_to_store(store, &occupied, &lattice, &bu, Which::Occupied, stamp);
        }
        if let Some(empty) = &mut self.empty {
            empty.queue(beams.iter().filter_map(|b| b[1]), &lattice);
        }
    }

    /// The dense view's first lattice cell and layout: the fixed grid, or
    /// the smallest tile-aligned window over every tile written (one tile
    /// at the origin before any echo).
    fn view(&self) -> Result<((usize, usize), GridSpec), MapperError> {
        if !self.tiled {
            return Ok(((0, 0), self.lattice));
        }
        let bounds = std::iter::once(&self.votes)
            .chain(self.groups.iter().flatten())
            .map(Store::tile_bounds)
            .chain(self.occupied.iter().map(Store::tile_bounds))
            .chain(self.empty.iter().map(|e| e.bounds))
            .flatten()
            .reduce(union);
        let origin_tile = REACH / TILE;
        let (c0, r0, c1, r1) =
            bounds.unwrap_or((origin_tile, origin_tile, origin_tile, origin_tile));
        let res = self.lattice.resolution;
        let first = (c0 * TILE, r0 * TILE);
        let origin = Point2::new(
            (first.0 as f64 - REACH as f64) * res,
            (first.1 as f64 - REACH as f64) * res,
        );
        let spec = GridSpec::new(origin, res, (c1 - c0 + 1) * TILE, (r1 - r0 + 1) * TILE)?;
        Ok((first, spec))
    }

    /// The grid the maps are returned on: the fixed grid, or the smallest
    /// tile-aligned grid over every tile written (one tile at the origin
    /// before any echo).
    pub fn spec(&self) -> Result<GridSpec, MapperError> {
        Ok(self.view()?.1)
    }

    /// The dense view of `stores` (cells of the same lattice) mapped cell
    /// by cell through `fill` (inputs, one slice per store, to outputs): a
    /// growing mapper refreshes its view `pick` where tiles changed, a fixed
    /// grid maps its arrays whole.
    fn view_of<S: Copy + Default, T: Copy + Default>(
        &self,
        pick: impl FnOnce(&mut ViewSet) -> &mut View<T>,
        stores: &[&Store<S>],
        fill: impl Fn(&[&[S]], &mut [T]),
    ) -> Result<(GridSpec, Vec<T>), MapperError> {
        let (first, spec) = self.view()?;
        let whole: Option<Vec<&[S]>> = stores.iter().map(|s| s.as_dense()).collect();
        if let Some(inputs) = whole {
            let mut out = vec![T::default(); spec.len()];
            fill(&inputs, &mut out);
            return Ok((spec, out));
        }
        let mut views = self.views.lock();
        let values = pick(&mut views).refresh(self.clock, first, spec, stores, &fill);
        Ok((spec, values))
    }

    /// The arc map (every arc's votes) on the dense view.
    pub fn votes(&self) -> Result<VoteGrid, MapperError> {
        let (spec, votes) = self.view_of(|v| &mut v.votes, &[&self.votes], copy_cells)?;
        Ok(VoteGrid::from_votes(spec, votes)?)
    }

    /// DM's sub-maps on the dense view, laid out as [`Params::dm`] asks.
    pub fn sub_maps(&self) -> Result<SubMaps, MapperError> {
        let spec = self.spec()?;
        let groups = match &self.groups {
            Some(groups) => {
                let mut grids = Vec::with_capacity(4);
                for (g, store) in groups.iter().enumerate() {
                    let (_, votes) = self.view_of(|v| &mut v.groups[g], &[store], copy_cells)?;
                    grids.push(VoteGrid::from_votes(spec, votes)?);
                }
                Some(grids)
            }
            None => None,
        };
        arrange_sub_maps(spec, self.params.dm.layout, groups, || self.votes())
    }

    /// A fixed grid's arc map, DM's sub-maps (if `sub_maps`; none
    /// otherwise), arcs and TBF readings (empty if not kept), for
    /// `process::prepare`, which owns them from there: the mapper's arrays
    /// are moved, not copied.
    pub(crate) fn into_prepared(
        self,
        sub_maps: bool,
    ) -> Result<(VoteGrid, SubMaps, Vec<Arc>, Vec<tbf::Reading>), MapperError> {
        let spec = self.lattice;
        let dense = |store: Store<u16>| match store {
            Store::Dense(values) => VoteGrid::from_votes(spec, values),
            // Only `for_prepare` mappers (fixed grids) come here.
            Store::Tiled(_) => Err(GridError::Invalid(
                "a growing mapper has no fixed grid".into(),
            )),
        };
        let layout = self.params.dm.layout;
        let votes = dense(self.votes)?;
        let sub = if sub_maps {
            let groups = match self.groups {
                Some(groups) => Some(groups.into_iter().map(dense).collect::<Result<_, _>>()?),
                None => None,
            };
            arrange_sub_maps(spec, layout, groups, || Ok(votes.clone()))?
        } else {
            SubMaps {
                spec,
                grids: Vec::new(),
            }
        };
        Ok((votes, sub, self.arcs, self.readings.unwrap_or_default()))
    }

    /// BU's occupancy probabilities p_O on the dense view.
    fn occupancy(&self) -> Result<Map<f32>, MapperError> {
        let occupied = self
            .occupied
            .as_ref()
            .ok_or(MapperError::NotKept(Method::Bu))?;
        let (spec, values) = self.view_of(
            |v| &mut v.bu,
            &[occupied],
            |inp, out| {
                for (o, &p) in out.iter_mut().zip(inp[0]) {
                    *o = p as f32;
                }
            },
        )?;
        Ok(Map { spec, values })
    }

    /// VT's map on the dense view.
    fn vt(&self) -> Result<BinaryMap, MapperError> {
        let threshold = self.params.vt_threshold;
        let (spec, values) = self.view_of(
            |v| &mut v.vt,
            &[&self.votes],
            |inp, out| {
                // As vt::threshold.
                for (o, &v) in out.iter_mut().zip(inp[0]) {
                    *o = u8::from(v >= threshold);
                }
            },
        )?;
        Ok(BinaryMap { spec, values })
    }

    /// The current map of `method` on the dense view ([`Mapper::spec`]),
    /// as `process::run` makes it (ATM's map dilated for scoring, as the
    /// thesis did after timing).
    pub fn map(&self, method: Method) -> Result<ProcessedMap, MapperError> {
        let p = &self.params;
        Ok(match method {
            Method::Vt => ProcessedMap::Binary(self.vt()?),
            Method::Mp => ProcessedMap::Binary(mp::process(&self.votes()?, &p.mp)),
            Method::Dm => {
                let (sub, dp) = (self.sub_maps()?, p.dm.params());
                ProcessedMap::Binary(dm::directional_maximum_with_arcs(
                    &sub, &dp, &self.arcs, &p.arcs,
                )?)
            }
            Method::Atm => {
                let spec = self.spec()?;
                let map: BinaryMap = match &self.atm {
                    Some(state) => state.brought_up_to(&self.arcs).map(&spec),
                    None => atm::transversal_median(&self.arcs, &spec, &p.atm),
                };
                ProcessedMap::Binary(atm::dilate_for_scoring(&map))
            }
            Method::Bu => ProcessedMap::Graded(self.occupancy()?),
            Method::Pm => ProcessedMap::Binary(pm::mark(&self.arcs, &self.spec()?)),
            Method::Tbf => {
                let readings = self
                    .readings
                    .as_ref()
                    .ok_or(MapperError::NotKept(Method::Tbf))?;
                ProcessedMap::Binary(tbf::map(readings, &self.spec()?, &p.tbf))
            }
        })
    }

    /// The map as a robot's planner wants it: per cell -1 where no beam has
    /// reached (unknown), else the per cent of occupancy evidence, `100 p_O
    /// / (p_O + p_E)` rounded, from BU's two arrays (section 3.1; the thesis
    /// scores p_O alone, this combination is ours). The ROS
    /// `nav_msgs/OccupancyGrid` convention.
    ///
    /// The first call after new echoes applies their p_E cones (queued by
    /// [`Mapper::add`] and [`Mapper::add_batch`], in input order, so the
    /// values are those of applying them as they came): a robot pays for
    /// the whole cones, BU's dearest part, only when it asks for this grid,
    /// and then in proportion to the echoes since its last call.
    pub fn occupancy_grid(&self) -> Result<OccupancyGrid, MapperError> {
        let (occupied, empty) = match (&self.occupied, &self.empty) {
            (Some(o), Some(e)) => (o, e),
            _ => return Err(MapperError::NotKept(Method::Bu)),
        };
        let empty = empty.applied(&self.lattice, &self.params.bu, self.clock);
        let (spec, cells) = self.view_of(
            |v| &mut v.grid,
            &[occupied, &empty.store],
            |inp, out| {
                for ((c, &o), &e) in out.iter_mut().zip(inp[0]).zip(inp[1]) {
                    *c = if o + e > 0.0 {
                        (100.0 * o / (o + e)).round() as i8
                    } else {
                        OccupancyGrid::UNKNOWN
                    };
                }
            },
        )?;
        Ok(OccupancyGrid { spec, cells })
    }
}

/// An occupancy grid with an explicit unknown state: per cell
/// [`OccupancyGrid::UNKNOWN`] (-1) or 0..=100 per cent occupied, row-major,
/// row 0 at the bottom (the layout of `nav_msgs/OccupancyGrid`).
#[derive(Debug, Clone, PartialEq)]
pub struct OccupancyGrid {
    spec: GridSpec,
    cells: Vec<i8>,
}

impl OccupancyGrid {
    /// A cell no beam has reached.
    pub const UNKNOWN: i8 = -1;

    /// The layout.
    pub fn spec(&self) -> GridSpec {
        self.spec
    }

    /// The cells, row-major, row 0 at the bottom.
    pub fn cells(&self) -> &[i8] {
        &self.cells
    }

    /// The cell `(col, row)`, or `None` outside the grid.
    pub fn get(&self, col: usize, row: usize) -> Option<i8> {
        self.spec.checked_index(col, row).map(|i| self.cells[i])
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::echo::Firing;

    const BEAM: f64 = 0.218;

    /// A pair walking a loop 0.4 m inside a 2 x 1.5 m room with its corner
    /// at `at`, looking at the nearest wall: four firings per stop, paths
    /// at normal incidence.
    fn square_room(at: Point2) -> Vec<Echo> {
        let (w, h, d, sep) = (2.0, 1.5, 0.4, 0.09);
        let mut stops = Vec::new();
        for k in 0..24 {
            let x = 0.3 + 1.4 * k as f64 / 23.0;
            stops.push((Point2::new(x, d), -std::f64::consts::FRAC_PI_2));
            stops.push((Point2::new(x, h - d), std::f64::consts::FRAC_PI_2));
        }
        for k in 0..16 {
            let y = 0.3 + 0.9 * k as f64 / 15.0;
            stops.push((Point2::new(d, y), std::f64::consts::PI));
            stops.push((Point2::new(w - d, y), 0.0));
        }
        let mono = 2.0 * d;
        let bi = (sep * sep + mono * mono).sqrt();
        let mut echoes = Vec::new();
        for (i, (p, bearing)) in stops.into_iter().enumerate() {
            let p = p + at.coords;
            for (firing, path) in [
                (Firing::Aa, mono),
                (Firing::Ab, bi),
                (Firing::Ba, bi),
                (Firing::Bb, mono),
            ] {
                let e = Echo::from_pair(p, bearing, sep, BEAM, firing, path).unwrap();
                echoes.push(e.at_time(i as f64).in_pair(i as u32, p));
            }
        }
        echoes
    }

    fn room_spec() -> GridSpec {
        GridSpec::new(Point2::new(-0.3, -0.3), 0.01, 260, 210).unwrap()
    }

    fn all_maps(m: &Mapper) -> Vec<ProcessedMap> {
        Method::ALL.iter().map(|&k| m.map(k).unwrap()).collect()
    }

    fn pool(threads: usize) -> rayon::ThreadPool {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
    }

    #[test]
    fn a_fixed_grid_draws_a_large_batch_on_two_threads_as_on_one_saturating_alike() {
        // 100,000 echoes of two short arcs on a small grid, two in three
        // on one: its cells saturate, and each of two threads draws part of
        // the batch into arrays of its own. DM's groups too (the echoes face
        // two ways), the other arc's group below saturation.
        let spec = GridSpec::new(Point2::new(-0.3, -0.3), 0.01, 60, 60).unwrap();
        let echoes: Vec<Echo> = (0..100_000)
            .map(|k| {
                let bearing = if k % 3 == 0 {
                    0.0
                } else {
                    std::f64::consts::FRAC_PI_2
                };
                Echo::monostatic(Point2::origin(), bearing, BEAM, 0.2).unwrap()
            })
            .collect();
        let draw = |threads: usize| {
            pool(threads).install(|| {
                let mut m = Mapper::with_grid(spec, Params::default()).unwrap();
                m.add_batch(&echoes[..10]).unwrap();
                m.add_batch(&echoes[10..]).unwrap();
                (m.votes().unwrap(), m.sub_maps().unwrap())
            })
        };
        let (votes, sub) = draw(1);
        assert_eq!(votes.votes().iter().max(), Some(&u16::MAX));
        let right = sub.grids.iter().find(|g| g.0 == Doi::of_group(0)).unwrap();
        assert!(right.1.votes().iter().any(|&v| v > 20_000 && v < u16::MAX));
        assert!(draw(2) == (votes, sub));
    }

    #[test]
    fn online_equals_batch_for_every_method_with_one_and_two_threads() {
        let echoes = square_room(Point2::new(3.0, -7.0));
        let layouts = [
            DmLayout::Groups,
            DmLayout::Single(Doi::Rows),
            DmLayout::Radial {
                centre: Point2::new(4.0, -6.25),
            },
        ];
        for layout in layouts {
            let mut params = Params::default();
            params.dm.layout = layout;
            let growing = || Mapper::new(0.01, params.clone()).unwrap();
            let fixed = || {
                let spec = GridSpec::new(Point2::new(2.7, -7.3), 0.01, 260, 210).unwrap();
                Mapper::with_grid(spec, params.clone()).unwrap()
            };
            for make in [&growing as &(dyn Fn() -> Mapper + Sync), &fixed] {
                let mut online = make();
                for e in &echoes {
                    online.add(e).unwrap();
                }
                let expected = all_maps(&online);
                assert!(expected.iter().all(|m| m.count_occupied() > 0));
                let grid = online.occupancy_grid().unwrap();
                for threads in [1, 2] {
                    let (maps, batch_grid) = pool(threads).install(|| {
                        let mut batch = make();
                        // Two batches: a robot may also add in bursts.
                        batch.add_batch(&echoes[..100]).unwrap();
                        batch.add_batch(&echoes[100..]).unwrap();
                        (all_maps(&batch), batch.occupancy_grid().unwrap())
                    });
                    for (k, (a, b)) in Method::ALL.iter().zip(expected.iter().zip(&maps)) {
                        assert!(a == b, "{k}, {threads} threads, {layout:?}");
                    }
                    assert!(grid == batch_grid, "occupancy grid, {threads} threads");
                }
            }
        }
    }

    #[test]
    fn refreshed_views_equal_a_fresh_mapper_after_every_burst() {
        // The second room lies beyond the first one's tiles: the view grows
        // half-way through.
        let mut echoes = square_room(Point2::new(0.0, 0.0));
        echoes.extend(square_room(Point2::new(3.5, 2.0)));
        let mut m = Mapper::new(0.01, Params::default()).unwrap();
        let mut end = 0;
        for (k, burst) in echoes.chunks(90).enumerate() {
            if k % 2 == 0 {
                m.add_batch(burst).unwrap();
            } else {
                for e in burst {
                    m.add(e).unwrap();
                }
            }
            end += burst.len();
            let mut fresh = Mapper::new(0.01, Params::default()).unwrap();
            fresh.add_batch(&echoes[..end]).unwrap();
            // ATM's index catches up with the arcs added since its last map.
            for method in [Method::Vt, Method::Mp, Method::Dm, Method::Bu, Method::Atm] {
                assert!(
                    m.map(method).unwrap() == fresh.map(method).unwrap(),
                    "{method}, burst {k}"
                );
            }
            assert!(m.votes().unwrap() == fresh.votes().unwrap(), "burst {k}");
            assert!(
                m.occupancy_grid().unwrap() == fresh.occupancy_grid().unwrap(),
                "burst {k}"
            );
            // A clone carries the views along and refreshes on its own.
            assert!(m.clone().map(Method::Vt).unwrap() == fresh.map(Method::Vt).unwrap());
        }
        assert!(m.spec().unwrap().len() > 4 * (TILE * TILE));
    }

    #[test]
    fn queued_cones_are_applied_once_and_the_view_does_not_wait_for_them() {
        let echoes = square_room(Point2::new(0.0, 0.0));
        let (head, tail) = echoes.split_at(echoes.len() / 2);
        let mut asked = Mapper::new(0.01, Params::default()).unwrap();
        asked.add_batch(head).unwrap();
        let early = asked.occupancy_grid().unwrap();
        asked.add_batch(tail).unwrap();
        let mut never = Mapper::new(0.01, Params::default()).unwrap();
        never.add_batch(&echoes).unwrap();
        // The view (hence every map) is the same whether or not p_E's cones
        // were applied, and before and after.
        let spec = never.spec().unwrap();
        assert_eq!(asked.spec().unwrap(), spec);
        let grid = never.occupancy_grid().unwrap();
        assert_eq!(never.spec().unwrap(), spec);
        // Asking twice applies nothing twice.
        assert!(asked.occupancy_grid().unwrap() == grid);
        assert!(asked.occupancy_grid().unwrap() == grid);
        assert!(early != grid);
        assert!(grid.cells().iter().filter(|&&c| c == 0).count() > 1000);
    }

    #[test]
    fn atm_online_is_the_batch_transversal_median_for_both_variants() {
        let echoes = square_room(Point2::new(3.0, -7.0));
        for variant in [
            atm::AtmVariant::Published,
            atm::AtmVariant::ThesisSharedCells,
        ] {
            let mut params = Params::default();
            params.atm.variant = variant;
            let mut online = Mapper::new(0.01, params.clone()).unwrap();
            for e in &echoes {
                online.add(e).unwrap();
            }
            let spec = online.spec().unwrap();
            let batch = atm::transversal_median(online.arcs(), &spec, &params.atm);
            assert!(batch.count_occupied() > 20, "{variant:?}");
            let expected = ProcessedMap::Binary(atm::dilate_for_scoring(&batch));
            assert!(online.map(Method::Atm).unwrap() == expected, "{variant:?}");
            // Each burst's arcs are intersected with the earlier bursts'.
            for threads in [1, 2] {
                let map = pool(threads).install(|| {
                    let mut m = Mapper::new(0.01, params.clone()).unwrap();
                    for part in echoes.chunks(37) {
                        m.add_batch(part).unwrap();
                    }
                    m.map(Method::Atm).unwrap()
                });
                assert!(map == expected, "{variant:?}, {threads} threads");
            }
        }
    }

    #[test]
    fn a_fixed_grid_gives_the_arc_maps_drawn_directly() {
        let echoes = square_room(Point2::new(0.0, 0.0));
        let spec = room_spec();
        let params = Params::default();
        let mut m = Mapper::with_grid(spec, params.clone()).unwrap();
        m.add_batch(&echoes).unwrap();
        let opts = params.arcs;
        assert_eq!(
            m.votes().unwrap(),
            VoteGrid::from_echoes(spec, &echoes, &opts).unwrap()
        );
        let sub = SubMaps::from_echoes(spec, &echoes, &opts).unwrap();
        assert_eq!(m.sub_maps().unwrap(), sub);
        let mut online = SubMaps::from_echoes(spec, &[], &opts).unwrap();
        for e in &echoes {
            online.add_echo(e, &opts).unwrap();
        }
        assert_eq!(online, sub);
        let mut bad = echoes[0];
        bad.bearing = f64::NAN;
        assert!(online.add_echo(&bad, &opts).is_err());
        assert_eq!(online, sub);
        assert_eq!(
            m.map(Method::Bu).unwrap(),
            ProcessedMap::Graded(bu::occupancy(&echoes, &spec, &params.bu))
        );
        let arcs: Vec<Arc> = echoes
            .iter()
            .map(|e| Arc::from_echo(e, &opts).unwrap())
            .collect();
        assert_eq!(m.arcs(), arcs.as_slice());
    }

    #[test]
    fn a_growing_map_covers_rooms_far_apart_and_stores_only_their_tiles() {
        let params = Params::default();
        let mut m = Mapper::new(0.02, params).unwrap();
        let near = square_room(Point2::new(-1.0, -1.0));
        let far = square_room(Point2::new(60.0, 30.0));
        m.add_batch(&near).unwrap();
        let before = m.spec().unwrap();
        m.add_batch(&far).unwrap();
        let spec = m.spec().unwrap();
        assert!(spec.extent().contains(&Point2::new(-1.0, -1.0)));
        assert!(spec.extent().contains(&Point2::new(62.0, 31.5)));
        assert!(spec.len() > 100 * before.len());
        // Tiles only near the two rooms: far less than the dense view.
        assert!(
            m.cell_bytes() * 100 < spec.len() * (2 * 5 + 16),
            "{}",
            m.cell_bytes()
        );
        // Both rooms' walls are in the VT map.
        let vt = m.map(Method::Vt).unwrap().occupied();
        let occupied_near = |x0: f64, y0: f64| {
            (0..spec.height).any(|r| {
                (0..spec.width).any(|c| {
                    let p = spec.cell_centre(c, r);
                    (p.x - x0).abs() < 3.0 && (p.y - y0).abs() < 3.0 && vt[spec.index(c, r)]
                })
            })
        };
        assert!(occupied_near(0.0, 0.0) && occupied_near(61.0, 31.0));
        assert_eq!(m.len(), near.len() + far.len());
    }

    #[test]
    fn invalid_echoes_change_nothing() {
        let mut m = Mapper::new(0.01, Params::default()).unwrap();
        let mut echoes = square_room(Point2::new(0.0, 0.0));
        echoes[5].path_length = f64::NAN;
        assert!(matches!(
            m.add_batch(&echoes),
            Err(MapperError::Echo { index: 5, .. })
        ));
        assert!(m.is_empty() && m.cell_bytes() == 0 && m.arcs().is_empty());
        assert!(matches!(m.add(&echoes[5]), Err(MapperError::Echo { .. })));
        let far = Echo::monostatic(Point2::new(9.0e4, 0.0), 0.0, BEAM, 1.0).unwrap();
        assert!(matches!(m.add(&far), Err(MapperError::OutOfReach { .. })));
        assert!(m.is_empty() && m.cell_bytes() == 0);
        assert!(matches!(
            Mapper::new(0.0, Params::default()),
            Err(MapperError::Resolution(_))
        ));
        assert!(Mapper::new(f64::NAN, Params::default()).is_err());
        // An empty mapper still answers, with an empty map.
        assert_eq!(m.map(Method::Vt).unwrap().count_occupied(), 0);
        // process::prepare's mapper keeps no BU state (nor, unless asked,
        // TBF's readings), and says so.
        let prep = Mapper::for_prepare(room_spec(), Params::default(), false).unwrap();
        assert_eq!(prep.map(Method::Bu), Err(MapperError::NotKept(Method::Bu)));
        assert_eq!(
            prep.map(Method::Tbf),
            Err(MapperError::NotKept(Method::Tbf))
        );
        assert!(prep.occupancy_grid().is_err());
    }

    #[test]
    fn the_occupancy_grid_knows_free_occupied_and_unknown() {
        let mut m = Mapper::new(0.01, Params::default()).unwrap();
        let up = std::f64::consts::FRAC_PI_2;
        for i in 0..30 {
            let at = Point2::new(0.02 * i as f64, 0.0);
            m.add(&Echo::monostatic(at, up, BEAM, 1.0).unwrap())
                .unwrap();
        }
        let g = m.occupancy_grid().unwrap();
        let at = |x: f64, y: f64| {
            let (c, r) = g.spec().cell_of(&Point2::new(x, y)).unwrap();
            g.get(c, r).unwrap()
        };
        assert!(at(0.3, 1.0) >= 90, "the wall: {}", at(0.3, 1.0));
        assert!(
            at(0.3, 0.5) <= 10,
            "between sensor and wall: {}",
            at(0.3, 0.5)
        );
        assert_eq!(at(1.2, 0.1), OccupancyGrid::UNKNOWN, "outside every cone");
        assert_eq!(g.get(g.spec().width, 0), None);
    }

    #[test]
    fn automatic_directions_are_the_thesis_axes_on_a_room() {
        let echoes = square_room(Point2::new(0.0, 0.0));
        let run = |layout: DmLayout| {
            let mut params = Params::default();
            params.dm.layout = layout;
            let mut m = Mapper::with_grid(room_spec(), params).unwrap();
            m.add_batch(&echoes).unwrap();
            let dois: Vec<Doi> = m.sub_maps().unwrap().grids.iter().map(|g| g.0).collect();
            (dois, m.map(Method::Dm).unwrap())
        };
        let (given, dm_given) = run(DmLayout::Groups);
        let (auto, dm_auto) = run(DmLayout::AutoGroups);
        assert_eq!(given, [Doi::Rows, Doi::Cols, Doi::Rows, Doi::Cols]);
        assert_eq!(auto, given);
        assert!(dm_auto == dm_given);
        // All four walls in one map: the room is wider than high, so the
        // votes spread most along x and the scan runs along y.
        let (single, _) = run(DmLayout::AutoSingle);
        assert_eq!(single, [Doi::Cols]);
    }

    #[test]
    fn windowed_dm_keeps_every_wall_along_a_line_that_whole_line_dm_drops() {
        // Two walls facing -x (at x = 1 and x = 6 m), each seen from 0.5 m
        // by pairs looking +x along the same rows: one DM group, one line.
        let mut echoes = Vec::new();
        for (wall, repeats) in [(1.0, 3), (6.0, 1)] {
            for k in 0..40 {
                let at = Point2::new(wall - 0.5, 0.2 + 0.02 * k as f64);
                for _ in 0..repeats {
                    echoes.push(Echo::monostatic(at, 0.0, BEAM, 0.5).unwrap());
                }
            }
        }
        let dm_map = |window: Option<f64>| {
            let mut params = Params::default();
            params.dm.window = window;
            let mut m = Mapper::new(0.01, params).unwrap();
            m.add_batch(&echoes).unwrap();
            let map = m.map(Method::Dm).unwrap();
            let spec = map.spec();
            let occupied = map.occupied();
            // Occupied cells within 2 cm of each wall, over the rows both
            // walls are seen in.
            let near = |x: f64| {
                (0..spec.height)
                    .flat_map(|r| (0..spec.width).map(move |c| (c, r)))
                    .filter(|&(c, r)| {
                        let p = spec.cell_centre(c, r);
                        occupied[spec.index(c, r)]
                            && (p.x - x).abs() < 0.02
                            && (0.35..0.85).contains(&p.y)
                    })
                    .count()
            };
            (near(1.0), near(6.0))
        };
        let (a, b) = dm_map(None);
        assert!(
            a > 30 && b == 0,
            "whole lines keep the stronger wall only: {a}, {b}"
        );
        let (a, b) = dm_map(Some(2.5));
        assert!(a > 30 && b > 30, "2.5 m windows keep both walls: {a}, {b}");
    }
}
