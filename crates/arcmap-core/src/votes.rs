//! The dense `u16` vote grid that arcs are drawn into (the thesis's arc map,
//! `sonarPut5`'s `base`): each arc adds one vote to each cell it passes.

use crate::echo::{Echo, EchoError};
use crate::grid::{GridError, GridSpec, MAX_CELLS};

/// Why an arc map could not be built from echoes.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ArcMapError {
    /// The grid cannot be laid out or allocated.
    #[error(transparent)]
    Grid(#[from] GridError),
    /// An echo has no arc (see [`crate::arc::Arc::from_echo`]).
    #[error("echo {index} is invalid: {error}")]
    Echo {
        /// Its position in the input (0-based).
        index: usize,
        /// What is wrong with it.
        error: EchoError,
    },
}

/// Checks every echo, naming the first invalid one.
pub(crate) fn check_echoes(echoes: &[Echo]) -> Result<(), ArcMapError> {
    for (index, e) in echoes.iter().enumerate() {
        e.validate()
            .map_err(|error| ArcMapError::Echo { index, error })?;
    }
    Ok(())
}

/// One vote (saturating) in `votes` at each listed index; indices past
/// the end are ignored.
pub(crate) fn add_votes(votes: &mut [u16], cells: &[usize]) {
    for &i in cells {
        if let Some(v) = votes.get_mut(i) {
            *v = v.saturating_add(1);
        }
    }
}

/// `into[i] += from[i]` for every cell, saturating at `u16::MAX`: votes
/// counted apart and added give the saturated total, as counted together.
pub(crate) fn add_saturating(into: &mut [u16], from: &[u16]) {
    for (t, &f) in into.iter_mut().zip(from) {
        *t = t.saturating_add(f);
    }
}

/// Dense `u16` vote grid: each arc adds one vote to each cell it passes.
///
/// The fields are private so that a grid always has one count per cell of
/// its layout: build one with [`VoteGrid::new`], [`VoteGrid::from_echoes`]
/// or [`VoteGrid::from_votes`] (checked); read it with [`VoteGrid::spec`]
/// and [`VoteGrid::votes`].
#[derive(Debug, Clone, PartialEq)]
pub struct VoteGrid {
    pub(crate) spec: GridSpec,
    /// Row-major, row 0 at the bottom; `spec.len()` of them.
    pub(crate) votes: Vec<u16>,
}

impl VoteGrid {
    /// The layout.
    #[inline]
    pub fn spec(&self) -> GridSpec {
        self.spec
    }

    /// The votes, row-major, row 0 at the bottom: one per cell of
    /// [`VoteGrid::spec`].
    #[inline]
    pub fn votes(&self) -> &[u16] {
        &self.votes
    }

    /// The votes, to change in place (the length stays the layout's).
    #[inline]
    pub fn votes_mut(&mut self) -> &mut [u16] {
        &mut self.votes
    }

    /// An all-zero vote grid. The cells are reserved with `try_reserve`, so a
    /// grid too large for memory is a [`GridError::TooLarge`], not an abort.
    pub fn new(spec: GridSpec) -> Result<VoteGrid, GridError> {
        let mut votes = Vec::new();
        votes
            .try_reserve_exact(spec.len())
            .map_err(|_| GridError::TooLarge {
                width: spec.width,
                height: spec.height,
                limit: MAX_CELLS,
            })?;
        votes.resize(spec.len(), 0);
        Ok(VoteGrid { spec, votes })
    }

    /// Adds one vote (saturating at `u16::MAX`) to every cell `arc` passes,
    /// once per cell (see [`crate::raster`]).
    pub fn add_arc(&mut self, arc: &crate::arc::Arc) {
        SCRATCH.with(|buf| {
            let mut cells = buf.borrow_mut();
            cells.clear();
            crate::raster::rasterize_arc(arc, &self.spec, &mut cells);
            self.add_cells(&cells);
        });
    }

    /// Adds the arc of one echo, as a robot's loop would when the echo
    /// arrives. An echo without an arc (see [`crate::arc::Arc::from_echo`])
    /// adds nothing and is an error, not a silent drop.
    pub fn add_echo(
        &mut self,
        echo: &crate::echo::Echo,
        opts: &crate::arc::ArcOptions,
    ) -> Result<(), crate::echo::EchoError> {
        let arc = crate::arc::Arc::from_echo(echo, opts)?;
        SCRATCH.with(|buf| {
            let mut cells = buf.borrow_mut();
            cells.clear();
            crate::raster::rasterize_arc_with(&arc, &self.spec, opts, &mut cells);
            self.add_cells(&cells);
        });
        Ok(())
    }

    /// Adds one vote to each listed cell index (saturating). Indices outside
    /// the grid are ignored.
    pub fn add_cells(&mut self, cells: &[usize]) {
        add_votes(&mut self.votes, cells);
    }

    /// The vote grid of a whole echo set, built in parallel: arcs are
    /// rasterized on all threads into per-chunk cell lists, which are then
    /// added in order. Saturating `+1` votes commute, so the result is
    /// identical to adding the echoes one at a time with
    /// [`VoteGrid::add_echo`], whatever the thread count. The first invalid
    /// echo is an error (nothing is drawn), as it would be for `add_echo`.
    pub fn from_echoes(
        spec: GridSpec,
        echoes: &[Echo],
        opts: &crate::arc::ArcOptions,
    ) -> Result<VoteGrid, ArcMapError> {
        use rayon::prelude::*;
        check_echoes(echoes)?;
        let mut grid = VoteGrid::new(spec)?;
        if rayon::current_num_threads() == 1 {
            // No one to share with: skip the intermediate cell lists.
            for echo in echoes {
                // Checked above: every echo has its arc.
                let _ = grid.add_echo(echo, opts);
            }
            return Ok(grid);
        }
        // Chunks big enough to amortise task overhead, small enough to
        // balance two to many threads.
        const CHUNK: usize = 64;
        let lists: Vec<Vec<usize>> = echoes
            .par_chunks(CHUNK)
            .map(|chunk| {
                let mut cells = Vec::with_capacity(chunk.len() * 128);
                for echo in chunk {
                    // Checked above: every echo has its arc.
                    if let Ok(arc) = crate::arc::Arc::from_echo(echo, opts) {
                        crate::raster::rasterize_arc_with(&arc, &spec, opts, &mut cells);
                    }
                }
                cells
            })
            .collect();
        for cells in &lists {
            grid.add_cells(cells);
        }
        Ok(grid)
    }

    /// The largest vote count (0 for an empty grid).
    pub fn max_vote(&self) -> u16 {
        self.votes.iter().copied().max().unwrap_or(0)
    }

    /// The votes of cell `(col, row)` (row 0 at the bottom), or `None`
    /// outside the grid.
    #[inline]
    pub fn get(&self, col: usize, row: usize) -> Option<u16> {
        if col < self.spec.width && row < self.spec.height {
            Some(self.votes[row * self.spec.width + col])
        } else {
            None
        }
    }

    /// A vote grid from existing counts (e.g. a 16-bit PNG arc map), checked
    /// against the layout.
    pub fn from_votes(spec: GridSpec, votes: Vec<u16>) -> Result<VoteGrid, GridError> {
        if votes.len() != spec.len() {
            return Err(GridError::Invalid(format!(
                "{} votes for a grid of {} x {} cells",
                votes.len(),
                spec.width,
                spec.height
            )));
        }
        Ok(VoteGrid { spec, votes })
    }

    /// Number of cells with at least one vote.
    pub fn count_nonzero(&self) -> usize {
        self.votes.iter().filter(|&&v| v > 0).count()
    }
}

thread_local! {
    /// Reused cell-index buffer for [`VoteGrid::add_arc`].
    static SCRATCH: std::cell::RefCell<Vec<usize>> = const { std::cell::RefCell::new(Vec::new()) };
}

#[cfg(test)]
mod vote_grid_tests {
    use super::*;
    use crate::arc::{Arc, ArcOptions};
    use crate::echo::Firing;
    use crate::geometry::Point2;

    fn echo(k: usize) -> Echo {
        // Pairs along y = 1 m looking up at a wall near y = 1.8 m.
        let x = 0.5 + 0.005 * k as f64;
        let bearing = std::f64::consts::FRAC_PI_2 + (k as f64 * 0.37).sin() * 0.2;
        let bistatic = k % 4 == 1 || k % 4 == 2;
        let tx = Point2::new(x, 1.0);
        let rx = if bistatic {
            Point2::new(x + 0.09 * bearing.sin(), 1.0 - 0.09 * bearing.cos())
        } else {
            tx
        };
        Echo {
            time: k as f64,
            pair_id: k as u32,
            firing: if bistatic { Firing::Ab } else { Firing::Aa },
            transmitter: tx,
            receiver: rx,
            pair_position: tx,
            bearing,
            half_beamwidth: 12.5_f64.to_radians(),
            path_length: 1.6 + 0.002 * (k % 7) as f64,
        }
    }

    fn spec() -> GridSpec {
        GridSpec::new(Point2::new(0.0, 0.0), 0.01, 300, 200).unwrap()
    }

    #[test]
    fn batch_equals_incremental_with_any_thread_count() {
        let echoes: Vec<Echo> = (0..400).map(echo).collect();
        let opts = ArcOptions::default();
        let mut one = VoteGrid::new(spec()).unwrap();
        for e in &echoes {
            one.add_echo(e, &opts).unwrap();
        }
        assert!(one.max_vote() > 3, "the test echoes should overlap");
        for n in [1, 2, 3] {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(n)
                .build()
                .unwrap();
            let batch = pool.install(|| VoteGrid::from_echoes(spec(), &echoes, &opts).unwrap());
            assert_eq!(batch, one, "{n} threads");
        }
    }

    #[test]
    fn an_arc_votes_once_per_cell_and_saturates() {
        let arc = Arc {
            centre: Point2::new(1.5, 1.0),
            a: 0.5,
            b: 0.5,
            axis: 0.0,
            start: 0.0,
            end: 7.0, // more than a full turn
        };
        let mut g = VoteGrid::new(spec()).unwrap();
        g.add_arc(&arc);
        assert_eq!(g.max_vote(), 1);
        let drawn = g.count_nonzero();
        assert!(drawn > 300);
        g.votes.iter_mut().for_each(|v| {
            if *v > 0 {
                *v = u16::MAX
            }
        });
        g.add_arc(&arc);
        assert_eq!(g.max_vote(), u16::MAX);
        assert_eq!(g.count_nonzero(), drawn);
    }

    #[test]
    fn echoes_without_arc_are_errors_and_add_nothing() {
        let mut e = echo(1);
        e.path_length = 0.05; // shorter than the 9 cm separation
        let mut g = VoteGrid::new(spec()).unwrap();
        let opts = ArcOptions::default();
        assert!(matches!(
            g.add_echo(&e, &opts),
            Err(EchoError::ShorterThanSeparation { .. })
        ));
        e.path_length = f64::NAN;
        assert!(matches!(
            g.add_echo(&e, &opts),
            Err(EchoError::NotFinite { .. })
        ));
        let mut echoes: Vec<Echo> = (0..10).map(echo).collect();
        echoes[6] = e;
        assert!(matches!(
            VoteGrid::from_echoes(spec(), &echoes, &opts),
            Err(ArcMapError::Echo { index: 6, .. })
        ));
        assert_eq!(g.max_vote(), 0);
        assert_eq!(g.get(0, 0), Some(0));
        assert_eq!(g.get(300, 0), None);
    }

    #[test]
    fn from_votes_checks_length() {
        assert!(VoteGrid::from_votes(spec(), vec![0; 10]).is_err());
        assert!(VoteGrid::from_votes(spec(), vec![0; 60000]).is_ok());
    }
}
