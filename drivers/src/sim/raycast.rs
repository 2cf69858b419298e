//! Grid ray casting: Amanatides and Woo's voxel traversal ("A fast voxel traversal algorithm
//! for ray tracing", Eurographics 1987) in two dimensions.
//!
//! The ray is first clipped to the grid's rectangle, then walks cell by cell, always crossing
//! the nearer of the next vertical and next horizontal cell boundary, so it visits exactly the
//! cells it passes through and costs one comparison and one addition per cell.

use super::world::World;

impl World {
    /// The distance from (x, y) along `angle_rad` (world frame, counter-clockwise from +x) to
    /// the first occupied cell, or `None` if there is none within `max_range_m`. A ray that
    /// starts inside an occupied cell has range 0.
    pub fn cast_ray(&self, x: f64, y: f64, angle_rad: f64, max_range_m: f64) -> Option<f64> {
        if self.cells().is_empty() || max_range_m.is_nan() || max_range_m < 0.0 {
            return None;
        }
        let res = self.resolution_m();
        let (px, py) = self.to_grid(x, y);
        let (dy, dx) = (angle_rad - self.origin()[2]).sin_cos();
        let t_limit = max_range_m / res;
        let (w, h) = (self.width() as f64, self.height() as f64);

        // Clip to the grid rectangle [0, w] x [0, h] (slab method); t is in cells.
        let (mut t_in, mut t_out) = (0.0f64, t_limit);
        for (p, d, size) in [(px, dx, w), (py, dy, h)] {
            if d == 0.0 {
                if p < 0.0 || p >= size {
                    return None;
                }
            } else {
                let (a, b) = ((0.0 - p) / d, (size - p) / d);
                let (near, far) = if a < b { (a, b) } else { (b, a) };
                t_in = t_in.max(near);
                t_out = t_out.min(far);
            }
        }
        if t_in > t_out {
            return None;
        }

        let (wi, hi) = (self.width() as i64, self.height() as i64);
        let mut ix = ((px + t_in * dx).floor() as i64).clamp(0, wi - 1);
        let mut iy = ((py + t_in * dy).floor() as i64).clamp(0, hi - 1);
        let step_x: i64 = if dx > 0.0 { 1 } else { -1 };
        let step_y: i64 = if dy > 0.0 { 1 } else { -1 };
        let next_boundary = |i: i64, p: f64, d: f64| -> f64 {
            if d > 0.0 {
                ((i + 1) as f64 - p) / d
            } else if d < 0.0 {
                (i as f64 - p) / d
            } else {
                f64::INFINITY
            }
        };
        let mut t_max_x = next_boundary(ix, px, dx);
        let mut t_max_y = next_boundary(iy, py, dy);
        let t_delta_x = if dx != 0.0 {
            1.0 / dx.abs()
        } else {
            f64::INFINITY
        };
        let t_delta_y = if dy != 0.0 {
            1.0 / dy.abs()
        } else {
            f64::INFINITY
        };

        let cells = self.cells();
        let width = self.width();
        let mut t = t_in;
        loop {
            if cells[iy as usize * width + ix as usize] {
                return Some(t * res);
            }
            if t_max_x < t_max_y {
                t = t_max_x;
                t_max_x += t_delta_x;
                ix += step_x;
                if ix < 0 || ix >= wi {
                    return None;
                }
            } else {
                t = t_max_y;
                t_max_y += t_delta_y;
                iy += step_y;
                if iy < 0 || iy >= hi {
                    return None;
                }
            }
            if t > t_limit {
                return None;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use core::f64::consts::{FRAC_PI_2, FRAC_PI_4, PI};

    /// 10 x 10 cells of 0.1 m from (0, 0), a wall in column 7 and one in row 2.
    fn walls() -> World {
        let mut cells = vec![false; 100];
        for i in 0..10 {
            cells[i * 10 + 7] = true;
            cells[2 * 10 + i] = true;
        }
        World::new(10, 10, 0.1, [0.0, 0.0, 0.0], cells)
    }

    fn close(a: Option<f64>, b: f64) -> bool {
        a.is_some_and(|a| (a - b).abs() < 1e-9)
    }

    #[test]
    fn axis_rays_stop_at_the_near_face_of_the_first_occupied_cell() {
        let w = walls();
        assert!(close(w.cast_ray(0.35, 0.55, 0.0, 5.0), 0.35));
        assert!(close(w.cast_ray(0.35, 0.55, -FRAC_PI_2, 5.0), 0.25));
        assert_eq!(w.cast_ray(0.35, 0.55, PI, 5.0), None);
        assert_eq!(w.cast_ray(0.35, 0.55, FRAC_PI_2, 5.0), None);
        // Out of range.
        assert_eq!(w.cast_ray(0.35, 0.55, 0.0, 0.3), None);
        // Inside a wall.
        assert!(close(w.cast_ray(0.75, 0.55, 0.0, 5.0), 0.0));
    }

    #[test]
    fn diagonal_rays_and_rays_from_outside_the_grid() {
        let w = walls();
        // From (0.3, 0.5) at 45 degrees: x reaches 0.7 after 0.4 * sqrt(2).
        assert!(close(
            w.cast_ray(0.3, 0.5, FRAC_PI_4, 5.0),
            0.4 * 2f64.sqrt()
        ));
        // From left of the grid along +x, in row 5: enters at x = 0 and hits x = 0.7.
        assert!(close(w.cast_ray(-1.0, 0.55, 0.0, 5.0), 1.7));
        // Missing the grid altogether.
        assert_eq!(w.cast_ray(-1.0, 2.0, 0.0, 5.0), None);
        assert_eq!(World::empty().cast_ray(0.0, 0.0, 0.0, 5.0), None);
    }
}
