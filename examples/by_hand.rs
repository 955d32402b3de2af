//! Building a world and its echoes by hand, without the simulator: an
//! L-shaped pair of walls, a robot that stops along a line and takes one
//! monostatic range reading per stop (the distance to the wall along its
//! line of sight, as an ideal sonar would give), then every method's map and
//! the thesis's measures against the true walls.
//!
//! ```text
//! cargo run --release --example by_hand
//! ```

use arcmap::core::mapper::{Mapper, Method, Params};
use arcmap::core::metrics;
use arcmap::core::world::{Scoring, World};
use arcmap::core::{Aabb, Echo, Point2, Segment};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    // The world: a wall along y = 2 m and one along x = 3 m.
    let walls = [
        Segment::new((0.0, 2.0), (3.0, 2.0)),
        Segment::new((3.0, 0.0), (3.0, 2.0)),
    ];
    let world = World {
        name: "by-hand".into(),
        bounds: Aabb::new((0.0, 0.0), (3.0, 2.0)),
        segments: walls.to_vec(),
        solids: vec![],
        scoring: Scoring::None,
    };

    // The readings: stops along y = 1 m looking up, then along x = 2 m
    // looking right; the range is the distance to the wall ahead.
    let beam = 12.5_f64.to_radians();
    let mut echoes = Vec::new();
    for k in 0..40 {
        let at = Point2::new(0.3 + 0.05 * k as f64, 1.0);
        echoes.push(Echo::monostatic(
            at,
            std::f64::consts::FRAC_PI_2,
            beam,
            2.0 - at.y,
        )?);
    }
    for k in 0..25 {
        let at = Point2::new(2.0, 0.3 + 0.05 * k as f64);
        echoes.push(Echo::monostatic(at, 0.0, beam, 3.0 - at.x)?);
    }

    let mut mapper = Mapper::new(0.01, Params::default())?;
    mapper.add_batch(&echoes)?;
    println!(
        "{} echoes, map {} x {} cells",
        mapper.len(),
        mapper.spec()?.width,
        mapper.spec()?.height
    );
    for method in Method::ALL {
        let map = mapper.map(method)?;
        let m = metrics::evaluate_processed(&map, &world);
        println!(
            "{method:>3}: {:>5} cells, {:5.1}% of the walls found within 2 cm, cells {:.1} cm off on average",
            map.count_occupied(),
            m.wall_within_2cm_pct,
            m.mean_cell_error_cm.unwrap_or(f64::NAN),
        );
    }
    let grid = mapper.occupancy_grid()?;
    let unknown = grid.cells().iter().filter(|&&c| c < 0).count();
    println!(
        "occupancy grid: {} of {} cells unknown",
        unknown,
        grid.cells().len()
    );
    Ok(())
}
