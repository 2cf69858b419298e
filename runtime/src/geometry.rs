//! Plane geometry shared by the drivers, the actors, the recorder and the scenarios: one
//! angle wrap and one change of frame, so every crate agrees on what an angle means.
//!
//! Angles are radians, counter-clockwise positive. A wrapped angle lies in (-pi, pi]: pi is
//! kept and -pi becomes pi, so a half turn has one representation. An angle already in range
//! is returned bit for bit, so wrapping twice changes nothing.

use core::f64::consts::{PI, TAU};

/// `a` wrapped to (-pi, pi].
// Offered for inlining across crates: the particle filter wraps every particle's heading on
// every update. (Release builds inline it with or without the hint; the hint keeps it so.)
#[inline]
pub fn wrap_angle(a: f64) -> f64 {
    if a > -PI && a <= PI {
        return a;
    }
    let t = (a + PI).rem_euclid(TAU);
    if t == 0.0 {
        PI
    } else {
        t - PI
    }
}

/// The signed turn from `from_rad` to `to_rad` the short way round, in (-pi, pi].
#[inline]
pub fn shortest_arc(from_rad: f64, to_rad: f64) -> f64 {
    wrap_angle(to_rad - from_rad)
}

/// The pose `p` = [x, y, theta] expressed in the frame of `origin`: a run that started at
/// `origin` starts at zero.
#[inline]
pub fn relative_to(origin: [f64; 3], p: [f64; 3]) -> [f64; 3] {
    let (dx, dy) = (p[0] - origin[0], p[1] - origin[1]);
    let (s, c) = origin[2].sin_cos();
    [
        c * dx + s * dy,
        -s * dx + c * dy,
        wrap_angle(p[2] - origin[2]),
    ]
}

/// The pose `b`, given in the frame of `a`, in `a`'s own frame: the inverse of
/// [`relative_to`] (`compose(o, relative_to(o, p))` is `p`).
#[inline]
pub fn compose(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    let (s, c) = a[2].sin_cos();
    [
        a[0] + c * b[0] - s * b[1],
        a[1] + s * b[0] + c * b[1],
        wrap_angle(a[2] + b[2]),
    ]
}

/// The point of the segment from `a` to `b` nearest `p`: how far along it lies (0 at `a`,
/// 1 at `b`; 0 for a segment of no length) and its distance from `p`.
#[inline]
pub fn project_to_segment(p: [f64; 2], a: [f64; 2], b: [f64; 2]) -> (f64, f64) {
    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
    let len2 = dx * dx + dy * dy;
    let t = if len2 > 0.0 {
        (((p[0] - a[0]) * dx + (p[1] - a[1]) * dy) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (t, (p[0] - (a[0] + t * dx)).hypot(p[1] - (a[1] + t * dy)))
}

/// Distance from `p` to the nearest point of the polyline through `vertices`.
pub fn distance_to_polyline(p: [f64; 2], vertices: &[[f64; 2]]) -> f64 {
    match vertices {
        [] => f64::INFINITY,
        [only] => (p[0] - only[0]).hypot(p[1] - only[1]),
        _ => vertices
            .windows(2)
            .map(|w| project_to_segment(p, w[0], w[1]).1)
            .fold(f64::INFINITY, f64::min),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn distances_to_a_square_are_to_its_nearest_edge() {
        let square = [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0], [0.0, 0.0]];
        assert!((distance_to_polyline([0.5, 0.1], &square) - 0.1).abs() < 1e-12);
        assert!((distance_to_polyline([0.5, 0.5], &square) - 0.5).abs() < 1e-12);
        assert!((distance_to_polyline([1.3, 1.4], &square) - 0.5).abs() < 1e-12);
    }

    #[test]
    fn wrap_keeps_pi_and_maps_minus_pi_to_pi() {
        assert_eq!(wrap_angle(PI), PI);
        assert_eq!(wrap_angle(-PI), PI);
        assert_eq!(wrap_angle(3.0 * PI), PI);
        assert_eq!(wrap_angle(-3.0 * PI), PI);
    }

    #[test]
    fn wrap_returns_an_angle_in_range_unchanged() {
        for a in [
            0.0,
            1e-300,
            -1e-300,
            0.1,
            -0.1,
            3.0,
            -3.0,
            PI - 1e-15,
            -PI + 1e-15,
        ] {
            assert_eq!(wrap_angle(a).to_bits(), a.to_bits(), "{a}");
        }
    }

    #[test]
    fn wrap_lands_in_range_and_keeps_the_direction() {
        for i in -2000..2000 {
            let a = f64::from(i) * 0.0137;
            let w = wrap_angle(a);
            assert!(w > -PI && w <= PI, "{a} -> {w}");
            assert!((w.sin() - a.sin()).abs() < 1e-9 && (w.cos() - a.cos()).abs() < 1e-9);
        }
        assert!((wrap_angle(TAU + 0.5) - 0.5).abs() < 1e-12);
        assert!((wrap_angle(-TAU - 0.5) + 0.5).abs() < 1e-12);
    }

    #[test]
    fn wrap_of_a_non_finite_angle_is_nan() {
        assert!(wrap_angle(f64::NAN).is_nan());
        assert!(wrap_angle(f64::INFINITY).is_nan());
    }

    #[test]
    fn the_shortest_arc_goes_the_short_way_round() {
        assert!((shortest_arc(3.0, -3.0) - (TAU - 6.0)).abs() < 1e-12);
        assert!((shortest_arc(-3.0, 3.0) + (TAU - 6.0)).abs() < 1e-12);
        assert_eq!(shortest_arc(0.0, PI), PI);
        assert_eq!(shortest_arc(0.0, -PI), PI);
    }

    #[test]
    fn relative_to_its_own_origin_is_zero_and_rotates_with_it() {
        let origin = [1.0, 2.0, PI / 2.0];
        assert_eq!(relative_to(origin, origin), [0.0, 0.0, 0.0]);
        // One metre along world +y is one metre straight ahead of a robot facing +y.
        let ahead = relative_to(origin, [1.0, 3.0, PI / 2.0]);
        assert!(
            (ahead[0] - 1.0).abs() < 1e-12 && ahead[1].abs() < 1e-12,
            "{ahead:?}"
        );
        let behind = relative_to([0.0, 0.0, 0.0], [-1.0, 0.0, -PI]);
        assert_eq!(behind, [-1.0, 0.0, PI]);
    }

    #[test]
    fn compose_undoes_relative_to() {
        let origin = [1.0, -2.0, 2.5];
        for p in [[0.0, 0.0, 0.0], [3.0, 1.0, -3.0], [-1.0, 4.0, PI]] {
            let back = compose(origin, relative_to(origin, p));
            for k in 0..2 {
                assert!((back[k] - p[k]).abs() < 1e-12, "{back:?} {p:?}");
            }
            assert!(shortest_arc(back[2], p[2]).abs() < 1e-12);
        }
    }
}
