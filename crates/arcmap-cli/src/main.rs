//! The `arcmap` command (in progress).
fn main() {}
