//! What the explorer is doing.

use super::{assert_no_padding, describe_fmt, Message};
use iceoryx2::prelude::ZeroCopySend;

/// The explorer's state machine.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u32)]
pub enum ExplorationState {
    /// Waiting for a map and a pose.
    Initializing = 0,
    /// Driving to frontiers between known free space and unknown space.
    ExploringMap = 1,
    /// No frontier is left that can be reached: driving back to the start.
    ReturningHome = 2,
    /// Back at the start with the map complete.
    CompletedExploration = 3,
    /// The start cannot be reached, or nothing can be planned.
    FailedExploration = 4,
    /// Back at the start with no frontier left, but SLAM says its map cannot be trusted
    /// (`slam_health`): the map may look complete and be wrong.
    MapNotTrusted = 5,
}

impl ExplorationState {
    pub fn from_wire(v: u32) -> Option<Self> {
        match v {
            0 => Some(Self::Initializing),
            1 => Some(Self::ExploringMap),
            2 => Some(Self::ReturningHome),
            3 => Some(Self::CompletedExploration),
            4 => Some(Self::FailedExploration),
            5 => Some(Self::MapNotTrusted),
            _ => None,
        }
    }

    pub fn as_str(self) -> &'static str {
        match self {
            Self::Initializing => "INITIALIZING",
            Self::ExploringMap => "EXPLORING_MAP",
            Self::ReturningHome => "RETURNING_HOME",
            Self::CompletedExploration => "COMPLETED_EXPLORATION",
            Self::FailedExploration => "FAILED_EXPLORATION",
            Self::MapNotTrusted => "MAP_NOT_TRUSTED",
        }
    }

    /// Whether the explorer is done, for better or worse.
    pub fn is_final(self) -> bool {
        matches!(
            self,
            Self::CompletedExploration | Self::FailedExploration | Self::MapNotTrusted
        )
    }
}

/// The explorer's state and the target it drives to.
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("mbot::ExplorationStatus")]
pub struct ExplorationStatus {
    pub stamp_ns: u64,
    /// An [`ExplorationState`] as `u32`.
    pub state: u32,
    /// Frontiers in the latest map, of the minimum size or more; each is one of the five
    /// below but `too_small`.
    pub frontiers: u32,
    /// Frontiers the robot can still drive to: none when the exploration is complete.
    pub reachable_frontiers: u32,
    /// Borders with unknown space shorter than the explorer's minimum (not in `frontiers`).
    pub too_small_frontiers: u32,
    /// Frontiers none of whose cells the robot may stand in (within its clearance of a
    /// wall).
    pub inside_clearance_frontiers: u32,
    /// Frontiers no path reaches from where the robot is.
    pub unreachable_frontiers: u32,
    /// Frontiers the robot reached and still saw unknown beyond, so nothing more can be
    /// seen from there.
    pub seen_from_there_frontiers: u32,
    /// Frontiers the robot set out for twice and did not reach in the time allowed.
    pub timed_out_frontiers: u32,
    /// Targets chosen so far.
    pub targets: u32,
    pub target_x_m: f32,
    pub target_y_m: f32,
    /// 1 while exploration is paused (`mbot explore stop`, `mbot stop`): the state machine
    /// keeps its state and the robot stands.
    pub paused: u32,
}
assert_no_padding!(ExplorationStatus, 56);

impl ExplorationStatus {
    pub fn state(&self) -> Option<ExplorationState> {
        ExplorationState::from_wire(self.state)
    }

    pub fn is_paused(&self) -> bool {
        self.paused != 0
    }
}

unsafe impl Message for ExplorationStatus {
    fn describe(&self, out: &mut String) {
        describe_fmt(
            out,
            format_args!(
                "t={} state={} paused={} frontiers={} reachable={} too_small={} \
                 inside_clearance={} unreachable={} seen_from_there={} timed_out={} targets={} \
                 target=({:.2}, {:.2})",
                self.stamp_ns,
                self.state().map_or("?", ExplorationState::as_str),
                self.is_paused(),
                self.frontiers,
                self.reachable_frontiers,
                self.too_small_frontiers,
                self.inside_clearance_frontiers,
                self.unreachable_frontiers,
                self.seen_from_there_frontiers,
                self.timed_out_frontiers,
                self.targets,
                self.target_x_m,
                self.target_y_m
            ),
        );
    }
    fn stamp_ns(&self) -> u64 {
        self.stamp_ns
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn states_round_trip_through_the_wire() {
        for v in 0..6 {
            assert_eq!(ExplorationState::from_wire(v).unwrap() as u32, v);
        }
        assert!(ExplorationState::from_wire(6).is_none());
        assert!(ExplorationState::CompletedExploration.is_final());
        assert!(ExplorationState::MapNotTrusted.is_final());
        assert!(!ExplorationState::ReturningHome.is_final());
    }
}
