//! The check a likelihood field cannot make: whether a scan, cast from a pose, passes
//! through the map's walls.
//!
//! The likelihood field scores only where beams end, so a pose whose beams run straight
//! through a wall and happen to end near another one scores as well as the right pose. In
//! a maze that is how a look-alike corridor wins: its walls are where the scan's end points
//! are, though the scan saw far down a corridor that the wrong corridor's map closes off. At
//! the right pose almost no beam crosses a wall (only grazing ones, near their end points,
//! from the pose's error), on any map, so the fraction that do is a test of a pose that does
//! not depend on the map's clutter or the sensor's noise the way a likelihood level does.
//!
//! Each beam is walked from its origin to `margin_m` short of its end point by sphere
//! tracing on the likelihood field's distance transform (steps as long as the clearance
//! allows, at least half a cell), so a scan costs a few thousand cell reads. A beam crosses a
//! wall when it runs at least `min_depth_m` through occupied cells in one stretch and comes
//! out into free space beyond: a beam that clips a wall's corner from an estimate a few
//! centimetres off is inside for less than a cell, and one that grazes the face of the wall
//! it ends on, from an estimate a little turned, goes in and stays in; one that goes through
//! a wall comes out on its far side.

use super::field::{Beams, LikelihoodField};

/// Beams checked, and how many of them cross a wall.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct WallCrossings {
    pub checked: usize,
    pub crossing: usize,
}

impl WallCrossings {
    /// The crossing fraction; 0 when nothing was checked.
    pub fn fraction(&self) -> f64 {
        if self.checked == 0 {
            0.0
        } else {
            self.crossing as f64 / self.checked as f64
        }
    }
}

/// Casts `beams` from `pose` (x m, y m, theta rad: the pose at the first beam) and counts
/// those that run `min_depth_m` or more through occupied cells and out into free space again,
/// more than `margin_m` before their end point. Beams shorter than the margin are not checked; a beam leaving the map
/// crosses nothing from there on.
pub fn wall_crossings(
    field: &LikelihoodField,
    pose: [f64; 3],
    beams: &Beams,
    margin_m: f64,
    min_depth_m: f64,
) -> WallCrossings {
    let res = field.resolution_m();
    let (s, c) = pose[2].sin_cos();
    let to_world = |p: [f32; 2]| {
        let (x, y) = (f64::from(p[0]), f64::from(p[1]));
        [pose[0] + c * x - s * y, pose[1] + s * x + c * y]
    };
    let mut out = WallCrossings::default();
    for (origin, end) in beams.segments() {
        let (o, e) = (to_world(origin), to_world(end));
        let length = (e[0] - o[0]).hypot(e[1] - o[1]);
        // NaN lengths (no end point) are not checked either.
        if length.is_nan() || length <= margin_m {
            continue;
        }
        out.checked += 1;
        let dir = [(e[0] - o[0]) / length, (e[1] - o[1]) / length];
        let stop = length - margin_m;
        let (mut along, mut inside_since) = (0.0, None);
        let step_inside = 0.25 * res;
        while along <= stop {
            let p = [o[0] + dir[0] * along, o[1] + dir[1] * along];
            match field.distance_at_m(p[0], p[1]) {
                None => break,
                Some(0.0) => {
                    inside_since.get_or_insert(along);
                    along += step_inside;
                }
                // Centre-to-centre distance: the point may be half a diagonal from its
                // cell's centre, and the wall's near face half a diagonal from its own.
                Some(d) => {
                    if inside_since.is_some_and(|since| along - since >= min_depth_m) {
                        out.crossing += 1;
                        break;
                    }
                    inside_since = None;
                    along += (d - 1.5 * res).max(0.5 * res);
                }
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::localization::SensorConfig;
    use mbot_maps::Grid;
    use mbot_runtime::msg::LidarScan;

    /// A 4 m x 2 m room at 0.05 m (walls on its border) with a 0.1 m wall across it at
    /// x = 2 m, from y = 0 up to `cross_wall_to_m`.
    fn room_with(cross_wall_to_m: f64) -> LikelihoodField {
        let mut g = Grid::new(80, 40, 0.05, [0.0, 0.0]);
        for cy in 0..40 {
            for cx in 0..80 {
                let border = cx == 0 || cy == 0 || cx == 79 || cy == 39;
                let cross = (cx == 40 || cx == 41) && (cy as f64) < cross_wall_to_m / 0.05;
                g.set(cx, cy, if border || cross { 100 } else { -100 });
            }
        }
        LikelihoodField::from_grid(&SensorConfig::default(), &g).unwrap()
    }

    fn room(with_cross_wall: bool) -> LikelihoodField {
        room_with(if with_cross_wall { 2.0 } else { 0.0 })
    }

    fn scan_along_x(range: f32) -> Beams {
        let mut s = LidarScan::boxed_empty();
        s.beam_count = 3;
        for (i, a) in [-0.05f32, 0.0, 0.05].into_iter().enumerate() {
            s.angle_rad[i] = a;
            s.range_m[i] = range;
        }
        let mut b = Beams::new();
        b.load(&s, &SensorConfig::default());
        b
    }

    #[test]
    fn beams_that_end_at_a_wall_cross_nothing_and_beams_through_one_all_cross() {
        // From x = 0.5 m, 3.4 m along x ends at the far wall (x = 3.95 m).
        let beams = scan_along_x(3.4);
        let open = wall_crossings(&room(false), [0.5, 1.0, 0.0], &beams, 0.2, 0.05);
        assert_eq!(
            open,
            WallCrossings {
                checked: 3,
                crossing: 0
            }
        );
        let closed = wall_crossings(&room(true), [0.5, 1.0, 0.0], &beams, 0.2, 0.05);
        assert_eq!(
            closed,
            WallCrossings {
                checked: 3,
                crossing: 3
            }
        );
        assert_eq!(closed.fraction(), 1.0);
    }

    #[test]
    fn a_wall_within_the_margin_of_the_end_point_does_not_count() {
        // Ending 0.1 m past the cross wall: within the 0.2 m margin of the end point, not
        // within 0.05 m.
        let beams = scan_along_x(1.7);
        let near = wall_crossings(&room(true), [0.5, 1.0, 0.0], &beams, 0.2, 0.05);
        assert_eq!(near.crossing, 0);
        let far = wall_crossings(&room(true), [0.5, 1.0, 0.0], &beams, 0.05, 0.05);
        assert_eq!(far.crossing, 3);
        // Ending inside it: a beam that goes into a wall and stays is one that hit it.
        let into = scan_along_x(1.57);
        assert_eq!(
            wall_crossings(&room(true), [0.5, 1.0, 0.0], &into, 0.0, 0.05).crossing,
            0
        );
        // Beams shorter than the margin are not checked at all.
        let short = wall_crossings(&room(true), [0.5, 1.0, 0.0], &scan_along_x(0.15), 0.2, 0.05);
        assert_eq!(short.checked, 0);
    }

    #[test]
    fn a_beam_that_clips_a_walls_corner_does_not_cross_it() {
        // A stub up to y = 1 m; a beam at 45 degrees enters its left face 1 cm below the top
        // and leaves through the top 1 cm on (1.4 cm inside), then ends on the far wall.
        let field = room_with(1.0);
        let heading = std::f64::consts::FRAC_PI_4;
        let mut s = LidarScan::boxed_empty();
        s.beam_count = 1;
        s.range_m[0] = 2.06;
        let mut beams = Beams::new();
        beams.load(&s, &SensorConfig::default());
        let pose = [1.5, 0.49, heading];
        assert_eq!(wall_crossings(&field, pose, &beams, 0.2, 0.05).crossing, 0);
        // 5 cm lower the same beam cuts 8 cm through the stub's corner: that is crossing.
        let lower = [1.5, 0.44, heading];
        assert_eq!(wall_crossings(&field, lower, &beams, 0.2, 0.05).crossing, 1);
    }
}
