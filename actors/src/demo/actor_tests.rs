//! The `twist_pattern` actor: its segments played in a loop from its first tick.

use super::build_twist_pattern as build;
use mbot_runtime::topics;
use mbot_testkit::Harness;

fn command(h: &Harness) -> (f32, f32) {
    let t = h.latest(topics::CMD_VEL).unwrap().unwrap();
    (t.v_mps, t.w_radps)
}

#[test]
fn the_segments_play_in_order_for_their_durations_and_loop() {
    let mut h = Harness::builder("twist_pattern", build)
        .params("segments = [[0.2, 0.0, 1.0], [0.0, 1.5, 0.5]]")
        .start()
        .unwrap();
    h.watch(topics::CMD_VEL).unwrap();
    h.tick().unwrap();
    assert_eq!(command(&h), (0.2, 0.0));
    // 1.2 s into the pattern: the turn.
    h.ticks(60).unwrap();
    assert_eq!(command(&h), (0.0, 1.5));
    // 1.6 s: round again to the first segment.
    h.ticks(20).unwrap();
    assert_eq!(command(&h), (0.2, 0.0));
    assert!(
        h.latest(topics::CMD_VEL).unwrap().is_none(),
        "one command a tick, read above"
    );
    h.tick().unwrap();
    assert_eq!(
        h.latest(topics::CMD_VEL).unwrap().unwrap().stamp_ns,
        h.now_ns()
    );
}

#[test]
fn no_segments_or_a_segment_without_a_duration_is_refused() {
    for params in ["", "segments = []", "segments = [[0.2, 0.0, 0.0]]"] {
        let err = Harness::builder("twist_pattern", build)
            .params(params)
            .build()
            .err()
            .unwrap();
        assert!(
            matches!(
                err.actor_error(),
                Some(mbot_runtime::ActorError::Params { .. })
            ),
            "{params}: {err}"
        );
    }
}
