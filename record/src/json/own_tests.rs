//! The recorder's own messages as JSON: arrays cut to their valid length, names as strings.

use super::*;

#[test]
fn arrays_are_cut_to_their_valid_length_and_names_are_strings() {
    let mut path = Path {
        stamp_ns: 1,
        pose_count: 2,
        flags: 0,
        poses: [[0.0; 3]; MAX_PATH_POSES],
        clearance_m: [f32::INFINITY; MAX_PATH_POSES],
    };
    path.poses[1] = [1.0, 2.0, 0.5];
    let j = path.to_json();
    assert_eq!(j["poses"], json!([[0.0, 0.0, 0.0], [1.0, 2.0, 0.5]]));

    let mut event = RuntimeEvent {
        stamp_ns: 5,
        kind: RuntimeEventKind::Collision as u32,
        _reserved: 0,
        executor: [0; 32],
        actor: [0; 32],
        detail: [0; 192],
    };
    write_name(&mut event.actor, "driver_read");
    let j = event.to_json();
    assert_eq!(j["kind"], "collision");
    assert_eq!(j["actor"], "driver_read");
    assert_eq!(j["timestamp"]["nsec"], 5);
    event.kind = 99;
    assert_eq!(event.to_json()["kind"], 99);
}
