//! (in progress) Rooms 1-3 of `draw_room4`.
use arcmap_core::World;

/// Room `n` (1, 2 or 3) of `draw_room4`, in metres.
pub fn room(n: u8) -> World {
    todo!("room {n}")
}
