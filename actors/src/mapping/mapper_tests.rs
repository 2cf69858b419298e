//! The mapper's configs and its arc interpolation.

use super::*;
use std::f64::consts::TAU;

#[test]
fn the_short_arc_crosses_pi_when_that_is_shorter() {
    assert!((shortest_arc(3.0, -3.0) - (TAU - 6.0)).abs() < 1e-12);
    assert!((shortest_arc(-3.0, 3.0) + (TAU - 6.0)).abs() < 1e-12);
    assert!((shortest_arc(0.1, 0.4) - 0.3).abs() < 1e-12);
    let a = TimedPose::new(100, 0.0, 0.0, 3.0);
    let b = TimedPose::new(300, 2.0, -4.0, -3.0);
    let m = a.interpolate(&b, 200);
    assert_eq!((m.x_m, m.y_m), (1.0, -2.0));
    assert!((m.theta_rad - (3.0 + 0.5 * (TAU - 6.0))).abs() < 1e-12);
    // Clamped outside the pair; a pair at one instant gives the first pose.
    assert_eq!(a.interpolate(&b, 50).x_m, 0.0);
    assert_eq!(a.interpolate(&b, 900).x_m, 2.0);
    assert_eq!(a.interpolate(&a, 900).x_m, 0.0);
}

#[test]
fn configs_out_of_range_name_their_key() {
    assert_eq!(MapperConfig::default().validate(), Ok(()));
    let bad = |c: MapperConfig| c.validate().unwrap_err().key;
    let d = MapperConfig::default;
    assert_eq!(
        bad(MapperConfig {
            hit_log_odds: 128,
            ..d()
        }),
        "hit_log_odds"
    );
    assert_eq!(
        bad(MapperConfig {
            max_range_m: 0.1,
            ..d()
        }),
        "max_range_m"
    );
    assert_eq!(
        bad(MapperConfig {
            max_range_clear_m: f64::NAN,
            ..d()
        }),
        "max_range_clear_m"
    );
    assert_eq!(
        bad(MapperConfig {
            height_cells: 0,
            ..d()
        }),
        "height_cells"
    );
    assert_eq!(
        bad(MapperConfig {
            resolution_m: 0.0,
            ..d()
        }),
        "resolution_m"
    );
}
