//! Placeholder until the mapping benchmark is written.
fn main() {}
