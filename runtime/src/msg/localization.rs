//! How global localization is doing.

use super::{assert_no_padding, describe_fmt, Message};
use iceoryx2::prelude::ZeroCopySend;

/// Global localization's state.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u32)]
pub enum LocalizationState {
    /// The particles are spread over the map: the pose is not known yet.
    Searching = 0,
    /// The particles agree: the pose is tracked.
    Converged = 1,
    /// The scans stopped fitting the tracked pose: searching again.
    Relocalizing = 2,
    /// The particles agree, but other places fit the scans as well: the pose is not known
    /// until the scans tell them apart.
    Ambiguous = 3,
}

impl LocalizationState {
    pub fn from_wire(v: u32) -> Option<Self> {
        match v {
            0 => Some(Self::Searching),
            1 => Some(Self::Converged),
            2 => Some(Self::Relocalizing),
            3 => Some(Self::Ambiguous),
            _ => None,
        }
    }

    pub fn as_str(self) -> &'static str {
        match self {
            Self::Searching => "SEARCHING",
            Self::Converged => "CONVERGED",
            Self::Relocalizing => "RELOCALIZING",
            Self::Ambiguous => "AMBIGUOUS",
        }
    }
}

/// Global localization's state and the particles' spread.
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("mbot::LocalizationStatus")]
pub struct LocalizationStatus {
    pub stamp_ns: u64,
    /// A [`LocalizationState`] as `u32`.
    pub state: u32,
    pub particles: u32,
    /// Spread of the particles' positions (m) and headings (rad).
    pub spread_m: f32,
    pub spread_rad: f32,
    /// Mean log-likelihood of a beam at the estimate.
    pub mean_log_likelihood: f32,
    /// Times the localizer started over after a wrong or lost convergence.
    pub relocalizations: u32,
    /// Beams the scan was scored with.
    pub beams: u32,
    /// Fraction of them that, cast from the estimate, pass through a mapped wall before
    /// their end point: near 0 at the right pose, whatever the map.
    pub wall_crossing_fraction: f32,
    /// The particles' weighted mean (x m, y m, theta rad), converged or not.
    pub mean_pose: [f32; 3],
    /// Particles replaced by random ones at this scan's resampling.
    pub injected: u32,
}
assert_no_padding!(LocalizationStatus, 56);

impl LocalizationStatus {
    pub fn state(&self) -> Option<LocalizationState> {
        LocalizationState::from_wire(self.state)
    }
}

unsafe impl Message for LocalizationStatus {
    fn describe(&self, out: &mut String) {
        describe_fmt(
            out,
            format_args!(
                "t={} state={} particles={} spread_m={:.3} spread_rad={:.3} loglik={:.3} relocalizations={} beams={} crossing={:.3}",
                self.stamp_ns,
                self.state().map_or("?", LocalizationState::as_str),
                self.particles,
                self.spread_m,
                self.spread_rad,
                self.mean_log_likelihood,
                self.relocalizations,
                self.beams,
                self.wall_crossing_fraction
            ),
        );
    }
    fn stamp_ns(&self) -> u64 {
        self.stamp_ns
    }
}
