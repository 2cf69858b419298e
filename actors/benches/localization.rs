//! Placeholder until the localization benchmark is written.
fn main() {}
