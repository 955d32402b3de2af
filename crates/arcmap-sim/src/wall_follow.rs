//! Wall following (WF), thesis Appendix B and section 4.1, after the MATLAB
//! `wall_foll2` (steps) and `wall_foll_map` (measurement poses).
//!
//! The robot keeps the followed wall on its left (`+y` of its own frame):
//!
//! 1. Sixteen looks, 22.5 degrees apart, from the start; the nearest range
//!    gives the wall's direction.
//! 2. First step: move along that direction until the wall is 60 cm away,
//!    then turn -90 degrees (the wall is now on the left).
//! 3. Until near the start or out of steps, measure `r1` ahead and `r2` to
//!    the left and apply (a) `r2 > 80 cm`: the wall is lost, turn +90 and
//!    move in three recorded steps; (b) else `r1 > 60 cm`: step ahead and
//!    correct sideways by `r2 - 60 cm` toward the wall; (c) else turn -90
//!    (an inner corner), without recording a step.
//!
//! `wall_foll2` works in the pixel frame (y down) with `x += d cosd(b)`,
//! `y -= d sind(b)`: bearings are counter-clockwise in the y-up world frame,
//! so the rules carry over unchanged in metres and radians. Choices where
//! text and code disagree or are silent (each a field of
//! [`WallFollowParams`]):
//!
//! - **Start**: the code's pixel (column 60, row 100), converted with the
//!   rooms' convention (pixel centre at `(c - 0.5, 210.5 - r)` cm):
//!   (0.595, 1.105) m, initial bearing 0.
//! - **Step**: 14 cm, the code's (the text says 15), since the thesis's
//!   figures and measurement counts were made with the code.
//! - **Lost wall**: 20 + 20 + 24 cm, the code's (the text says 3 x 20).
//! - **Stop**: within 20 cm of the start (Euclidean, as the text says "at
//!   20 cm distance"; the code's per-axis box would allow 28 cm) once more
//!   than 10 steps are made, or at the 100-step limit (the code's
//!   `while step_no < 100`; a lost-wall move may record its three steps past
//!   it, as in the code). The code's loop never ends when the robot is
//!   boxed in (rule (c) turns without recording a step): here four turns in
//!   place in a row, a full circle with every way blocked, end it too.
//! - **Ranges** come from [`planner_range`](crate::sonar::planner_range) (nearest hit in the beam, no
//!   noise; see THESIS-NOTES). A look that meets nothing counts as infinitely
//!   far (`sonarPut_d` would return 0, which `wall_foll2` treats as a miss in
//!   the first look only).
//! - The code truncates every move to whole pixels (`fix`); here positions
//!   are continuous.
//! - **Measurement poses**: the steps are interpolated ten to one (each step
//!   plus nine evenly spaced points before the next), linearly, standing in
//!   for MATLAB's `interp` (a low-pass FIR that overshoots at turns). The
//!   pair's bearing is the heading + 90 degrees (`b_array1 = wf(3,:)+90`:
//!   facing the followed wall), interpolated linearly too; headings are kept
//!   unwrapped (accumulated turns, as in the code), so a turn sweeps the
//!   bearing the short way. The last step is a pose as well, so `n` steps
//!   give `10 (n - 1) + 1` poses (MATLAB's `interp` gives `10 n`, the last
//!   nine extrapolated past the final step). `wall_foll_map` then truncates
//!   positions and bearings to whole pixels and degrees (`fix`); here they
//!   stay continuous.
//! - **Time**: pose `i` is measured at `i * 4 * firing_interval` (four
//!   firings per pose).
//! - **Larger worlds** (the thesis follows only its rooms): a world whose
//!   bounds cover more than [`ROOM_AREA`] (100 m²) is followed with
//!   [`WallFollowParams::for_floor`]: 50 cm steps, two poses a step, and a
//!   step cap of one pass along both faces of every wall plus 100, so the
//!   follower can go all the way round and still stops when it never
//!   comes back within 20 cm of the start. The rooms and the examples keep
//!   the thesis's parameters ([`WallFollowParams::for_world`]). On an
//!   office tile the follower goes through the doors of all 32 rooms and
//!   the corridor and back to the start in 2,433 steps. It follows one
//!   connected set of walls: the generated floors' tiles are closed
//!   boxes, so on a floor of several tiles it finishes the first tile.
//! - Ranges go through the world's [`Scene`] (a segment index), with the
//!   same results as over every segment.
//!
//! ```
//! use arcmap_core::SensorParams;
//! use arcmap_sim::{rooms::room, wall_follow};
//! let params = wall_follow::WallFollowParams::default();
//! let steps = wall_follow::steps(&room(1), &SensorParams::default(), &params).unwrap();
//! // Around the room and back to within 20 cm of the start.
//! assert!((steps.last().unwrap().position - params.start).norm() < 0.2);
//! let poses = wall_follow::poses_from_steps(&steps, 10, 0.05);
//! assert_eq!(poses.len(), 10 * (steps.len() - 1) + 1);
//! ```

use crate::sonar::Scene;
use crate::SimError;
use arcmap_core::{PairPose, Point2, SensorParams, Vector2, World};
use std::f64::consts::FRAC_PI_2;

/// Parameters of the wall follower; defaults are the thesis's (see the
/// module doc for the choices).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WallFollowParams {
    /// Start position, metres (thesis pixel (60, 100) = (0.595, 1.105) m).
    pub start: Point2,
    /// Initial bearing of the first look, radians (0).
    pub start_bearing: f64,
    /// Number of initial looks, evenly spread over the circle (16).
    pub initial_looks: u32,
    /// Distance kept to the followed wall, metres (0.60).
    pub stand_off: f64,
    /// Left range above which the wall counts as lost, metres (0.80).
    pub lost_wall: f64,
    /// Range ahead at or below which the robot turns -90 degrees, metres (0.60).
    pub ahead_limit: f64,
    /// Step ahead, metres (0.14, the code's; the text says 0.15).
    pub step: f64,
    /// The moves after a +90 degree turn when the wall is lost, metres, each
    /// recorded as a step (0.20, 0.20, 0.24, the code's; the text 3 x 0.20).
    pub lost_wall_moves: [f64; 3],
    /// Stop when a step is within this distance of the start, metres (0.20).
    pub stop_radius: f64,
    /// ... once more than this many steps are made (10).
    pub min_steps: u32,
    /// Step limit (100): no new decision is taken once this many steps
    /// (counting the first) would be reached.
    pub max_steps: u32,
    /// Measurement poses per step interval (10: the step plus nine between).
    pub interpolation: u32,
    /// How the poses between steps are made (default: linear).
    pub pose_interpolation: PoseInterpolation,
}

/// How [`plan`] turns steps into measurement poses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum PoseInterpolation {
    /// Linear, continuous positions and bearings ([`poses_from_steps`]): the
    /// default, which every documented table was made with.
    #[default]
    Linear,
    /// As `wall_foll_map` does: MATLAB's `interp`, then `fix` to whole
    /// pixels and degrees ([`matlab_poses_from_steps`]). In room 1 it gives
    /// 450 poses (the thesis's code: 10 per step) against linear's 441, and
    /// with the thesis sensor 1754 echoes; its maps score within a few
    /// tenths of a pixel of linear's (see docs/reproduction.md).
    Matlab,
}

impl Default for WallFollowParams {
    fn default() -> Self {
        WallFollowParams {
            start: Point2::new(0.595, 1.105),
            start_bearing: 0.0,
            initial_looks: 16,
            stand_off: 0.60,
            lost_wall: 0.80,
            ahead_limit: 0.60,
            step: 0.14,
            lost_wall_moves: [0.20, 0.20, 0.24],
            stop_radius: 0.20,
            min_steps: 10,
            max_steps: 100,
            interpolation: 10,
            pose_interpolation: PoseInterpolation::Linear,
        }
    }
}

/// Area of the world's bounds (square metres) up to which a world is
/// followed with the thesis's parameters: the rooms' bounds are 7.6 m², the
/// examples' 48 m², an office tile's 2,500 m². The area, not the length of
/// the walls, so that a furnished room is still a room.
pub const ROOM_AREA: f64 = 100.0;

impl WallFollowParams {
    /// The parameters [`crate::plan`] follows `world` with: the thesis's
    /// ([`Default`]) when its bounds cover at most [`ROOM_AREA`], else the
    /// floor's for its walls' total length (see
    /// [`WallFollowParams::for_floor`]).
    pub fn for_world(world: &World) -> WallFollowParams {
        if world.bounds.width() * world.bounds.height() <= ROOM_AREA {
            WallFollowParams::default()
        } else {
            WallFollowParams::for_floor(world.segments.iter().map(|s| s.length()).sum())
        }
    }

    /// Parameters for a world of `walls` metres of walls, larger than a
    /// thesis room (the thesis is silent on them): 50 cm steps (the
    /// thesis's 14 cm would make a 200 m floor's 23 km of wall faces 170,000
    /// steps), two poses per step (a pose every 25 cm, against the rooms'
    /// 1.4 cm), and a step cap of one pass along both faces of every wall
    /// plus the thesis's 100, so that the follower can go round the whole
    /// floor and still stops if it never comes back to the start. Stand-off,
    /// lost-wall rule and the stop-near-start rule stay the thesis's.
    pub fn for_floor(walls: f64) -> WallFollowParams {
        let step = 0.5;
        let passes = (2.0 * walls.max(0.0) / step)
            .ceil()
            .min(u32::MAX as f64 / 2.0) as u32;
        WallFollowParams {
            step,
            interpolation: 2,
            max_steps: passes.saturating_add(100),
            ..WallFollowParams::default()
        }
    }
}

/// Which rule of Appendix B produced a step.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StepKind {
    /// The first step, to the stand-off from the nearest wall.
    First,
    /// Rule (b): a step ahead with the sideways correction.
    Ahead,
    /// Rule (a): one of the three moves after the wall was lost.
    LostWall,
}

/// One step of the wall follower: where the robot stands and its heading
/// (radians, counter-clockwise from +x, unwrapped; the followed wall is at
/// `heading + pi/2`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Step {
    /// Position, metres.
    pub position: Point2,
    /// Heading, radians (accumulated turns, not wrapped).
    pub heading: f64,
    /// The rule that made the step.
    pub kind: StepKind,
}

fn dir(angle: f64) -> Vector2 {
    Vector2::new(angle.cos(), angle.sin())
}

fn check(params: &WallFollowParams) -> Result<(), String> {
    let nums = [
        ("start.x", params.start.x),
        ("start.y", params.start.y),
        ("start_bearing", params.start_bearing),
        ("stand_off", params.stand_off),
        ("lost_wall", params.lost_wall),
        ("ahead_limit", params.ahead_limit),
        ("step", params.step),
        ("stop_radius", params.stop_radius),
    ];
    for (name, v) in nums {
        if !v.is_finite() {
            return Err(format!("{name} is not finite"));
        }
    }
    if params.step <= 0.0 || params.stand_off <= 0.0 {
        return Err("step and stand_off must be positive".into());
    }
    if params.initial_looks == 0 || params.interpolation == 0 {
        return Err("initial_looks and interpolation must be positive".into());
    }
    if params.lost_wall_moves.iter().any(|m| !m.is_finite()) {
        return Err("lost_wall_moves must be finite".into());
    }
    Ok(())
}

/// The wall follower's steps in `world` (thesis `wall_foll2`).
pub fn steps(
    world: &World,
    sensor: &SensorParams,
    params: &WallFollowParams,
) -> Result<Vec<Step>, SimError> {
    let unsupported = |why: String| SimError::Unsupported {
        planner: "wf".into(),
        world: world.name.clone(),
        why,
    };
    check(params).map_err(unsupported)?;
    crate::sonar::validate(sensor)?;
    let scene = Scene::new(&world.segments);
    let range = |p: &Point2, b: f64| scene.planner_range(p, b, sensor).unwrap_or(f64::INFINITY);

    // 1. Initial looks; the first minimum wins (MATLAB's `min`).
    let n = params.initial_looks;
    let mut nearest: Option<(f64, f64)> = None;
    for k in 0..n {
        let b = params.start_bearing + std::f64::consts::TAU * k as f64 / n as f64;
        let r = range(&params.start, b);
        if r.is_finite() && nearest.is_none_or(|(best, _)| r < best) {
            nearest = Some((r, b));
        }
    }
    let (md, wall_dir) =
        nearest.ok_or_else(|| unsupported("no wall is in reach of the start".into()))?;

    // 2. First step.
    let mut pos = params.start + dir(wall_dir) * (md - params.stand_off);
    let mut heading = wall_dir - FRAC_PI_2;
    let mut out = vec![Step {
        position: pos,
        heading,
        kind: StepKind::First,
    }];

    // 3. Follow the wall. `out.len() + 1` is the code's `step_no`. Turns in
    // place record no step, so they are counted apart: after four in a row
    // every direction is blocked and no rule can move the robot again.
    let mut turns_in_place = 0;
    while out.len() + 1 < params.max_steps as usize {
        let ahead = range(&pos, heading);
        let left = range(&pos, heading + FRAC_PI_2);
        if left > params.lost_wall {
            turns_in_place = 0;
            heading += FRAC_PI_2;
            for m in params.lost_wall_moves {
                pos += dir(heading) * m;
                out.push(Step {
                    position: pos,
                    heading,
                    kind: StepKind::LostWall,
                });
            }
        } else if ahead > params.ahead_limit {
            turns_in_place = 0;
            pos += dir(heading) * params.step;
            pos += dir(heading + FRAC_PI_2) * (left - params.stand_off);
            out.push(Step {
                position: pos,
                heading,
                kind: StepKind::Ahead,
            });
        } else {
            heading -= FRAC_PI_2;
            turns_in_place += 1;
            if turns_in_place == 4 {
                break;
            }
        }
        if out.len() + 1 > params.min_steps as usize
            && (pos - params.start).norm() < params.stop_radius
        {
            break;
        }
    }
    Ok(out)
}

/// The measurement poses along `steps`: `interpolation` per step interval
/// (the step itself and the points between, linearly interpolated, bearing
/// included), plus the last step; the pair faces the followed wall
/// (bearing = heading + pi/2). Pose `i` has id `i` and time
/// `i * 4 * firing_interval`.
pub fn poses_from_steps(steps: &[Step], interpolation: u32, firing_interval: f64) -> Vec<PairPose> {
    let m = interpolation.max(1) as usize;
    let mut out = Vec::with_capacity(steps.len().saturating_sub(1) * m + 1);
    let mut push = |p: Point2, heading: f64| {
        let i = out.len();
        out.push(PairPose {
            id: i as u32,
            position: p,
            bearing: heading + FRAC_PI_2,
            time: i as f64 * 4.0 * firing_interval,
        });
    };
    for w in steps.windows(2) {
        let (s0, s1) = (&w[0], &w[1]);
        for j in 0..m {
            let f = j as f64 / m as f64;
            push(
                s0.position + (s1.position - s0.position) * f,
                s0.heading + (s1.heading - s0.heading) * f,
            );
        }
    }
    if let Some(last) = steps.last() {
        push(last.position, last.heading);
    }
    out
}

/// The measurement poses along `steps` as `wall_foll_map` makes them:
/// positions (in the thesis's pixel frame) and bearings (in degrees)
/// interpolated by MATLAB's `interp(.., m)` ([`crate::interp`]), which
/// overshoots at turns, then truncated to whole pixels and degrees (`fix`).
/// `n` steps give `m n` poses; the last `m - 1` lie past the final step, as
/// `interp` extrapolates them. Pixel (c, r) converts back with the rooms'
/// convention, its centre at `((c - 0.5) cm, (210.5 - r) cm)` for a world
/// whose top edge is `top` metres.
pub fn matlab_poses_from_steps(
    steps: &[Step],
    interpolation: u32,
    firing_interval: f64,
    top: f64,
) -> Vec<PairPose> {
    let m = interpolation.max(1) as usize;
    let px: Vec<f64> = steps.iter().map(|s| s.position.x * 100.0 + 0.5).collect();
    let py: Vec<f64> = steps
        .iter()
        .map(|s| (top - s.position.y) * 100.0 + 0.5)
        .collect();
    let pb: Vec<f64> = steps
        .iter()
        .map(|s| (s.heading + FRAC_PI_2).to_degrees())
        .collect();
    let (xs, ys, bs) = (
        crate::interp::interp(&px, m),
        crate::interp::interp(&py, m),
        crate::interp::interp(&pb, m),
    );
    xs.iter()
        .zip(&ys)
        .zip(&bs)
        .enumerate()
        .map(|(i, ((x, y), b))| PairPose {
            id: i as u32,
            position: Point2::new((x.trunc() - 0.5) / 100.0, top - (y.trunc() - 0.5) / 100.0),
            bearing: b.trunc().to_radians(),
            time: i as f64 * 4.0 * firing_interval,
        })
        .collect()
}

/// The wall-following measurement poses in `world` (steps per
/// `wall_foll2`, interpolated per `wall_foll_map`).
pub fn plan(
    world: &World,
    sensor: &SensorParams,
    params: &WallFollowParams,
) -> Result<Vec<PairPose>, SimError> {
    let steps = steps(world, sensor, params)?;
    Ok(match params.pose_interpolation {
        PoseInterpolation::Linear => {
            poses_from_steps(&steps, params.interpolation, sensor.firing_interval)
        }
        PoseInterpolation::Matlab => matlab_poses_from_steps(
            &steps,
            params.interpolation,
            sensor.firing_interval,
            world.bounds.max.y,
        ),
    })
}
