//! `mbot bench ...`: measurements, printed as text or one JSON object.

pub mod latency;
