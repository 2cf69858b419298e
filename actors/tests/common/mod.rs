//! What the localization tests share: scans ray cast on a grid.

use mbot_actors::localization::Rng;
use mbot_maps::Grid;
use mbot_runtime::geometry::wrap_angle;
use mbot_runtime::msg::LidarScan;

/// Range along a ray into the first occupied cell (Amanatides-Woo traversal, plus 1 mm so
/// the end point lies in that cell); None beyond `max_m` or off the map.
pub fn ray(g: &Grid, x: f64, y: f64, angle: f64, max_m: f64) -> Option<f64> {
    let res = g.resolution_m();
    let (gx, gy) = ((x - g.origin_m()[0]) / res, (y - g.origin_m()[1]) / res);
    let (s, c) = angle.sin_cos();
    let (mut cx, mut cy) = (gx.floor() as i64, gy.floor() as i64);
    let axis = |p: f64, cell: i64, d: f64| {
        if d > 0.0 {
            (1, (cell as f64 + 1.0 - p) / d, 1.0 / d)
        } else if d < 0.0 {
            (-1, (p - cell as f64) / -d, -1.0 / d)
        } else {
            (0, f64::INFINITY, f64::INFINITY)
        }
    };
    let ((sx, mut tx, dx), (sy, mut ty, dy)) = (axis(gx, cx, c), axis(gy, cy, s));
    let mut t = 0.0;
    while t * res <= max_m {
        match g.get(cx, cy) {
            None => return None,
            Some(v) if v > 0 => return Some(t * res + 1e-3),
            _ => {}
        }
        if tx < ty {
            (t, tx, cx) = (tx, tx + dx, cx + sx);
        } else {
            (t, ty, cy) = (ty, ty + dy, cy + sy);
        }
    }
    None
}

/// A 360-beam scan from `pose`: 1 cm range noise, 5 % of beams with no return.
pub fn scan(g: &Grid, pose: [f64; 3], rng: &mut Rng) -> Box<LidarScan> {
    let mut scan = LidarScan::boxed_empty();
    scan.beam_count = 360;
    for i in 0..360 {
        let a = wrap_angle((i as f64).to_radians());
        let r = ray(g, pose[0], pose[1], pose[2] + a, 12.0);
        let dropped = rng.uniform() < 0.05;
        scan.range_m[i] = match r {
            Some(r) if !dropped => (r + 0.01 * rng.normal()) as f32,
            _ => 0.0,
        };
        scan.angle_rad[i] = a as f32;
    }
    scan
}
