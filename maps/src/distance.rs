//! Exact squared Euclidean distance transform of a grid (Felzenszwalb and Huttenlocher's
//! lower envelope of parabolas, "Distance Transforms of Sampled Functions", 2012): one pass
//! along each column from the sites, then one along each row from the column distances.
//! O(cells), exact, and distances are between cell centres, so a squared distance in cells is
//! an integer (held exactly in an `f32` up to 2^24).
//!
//! Users: the localization's likelihood field (distance of a beam end point to the nearest
//! occupied cell) and the planner (clearance of the robot from obstacles). Both recompute it
//! whenever the map changes, so [`DistanceTransform`] keeps its line buffers between calls
//! and allocates only when it meets a longer side than before.

use crate::Grid;

/// The line buffers of the transform, kept between computations.
#[derive(Debug, Clone, Default)]
pub struct DistanceTransform {
    line_f: Vec<f64>,
    line_d: Vec<f64>,
    hull_v: Vec<usize>,
    hull_z: Vec<f64>,
}

impl DistanceTransform {
    /// Buffers that grow on the first computation.
    pub fn new() -> Self {
        Self::default()
    }

    /// Buffers for grids whose sides are at most `max_side_cells`, so computing on those
    /// never allocates.
    pub fn with_capacity(max_side_cells: usize) -> Self {
        let mut t = Self::new();
        t.reserve(max_side_cells);
        t
    }

    fn reserve(&mut self, side: usize) {
        if self.line_f.len() < side {
            self.line_f.resize(side, 0.0);
            self.line_d.resize(side, 0.0);
            self.hull_v.resize(side, 0);
            self.hull_z.resize(side + 1, 0.0);
        }
    }

    /// `out_sq_cells[i]` = squared distance (cells^2) from the centre of cell `i` (row-major,
    /// `width` cells a row) to the centre of the nearest cell for which `is_site(i)` holds;
    /// infinite when there is none. Panics if `out_sq_cells` does not hold `width * height`
    /// cells.
    pub fn compute(
        &mut self,
        width: usize,
        height: usize,
        is_site: impl Fn(usize) -> bool,
        out_sq_cells: &mut [f32],
    ) {
        assert_eq!(
            out_sq_cells.len(),
            width * height,
            "the output holds one value a cell"
        );
        if width == 0 || height == 0 {
            return;
        }
        self.reserve(width.max(height));
        let Self {
            line_f,
            line_d,
            hull_v,
            hull_z,
        } = self;
        // Pass 1: along each column (y), from the sites.
        for x in 0..width {
            for (y, f) in line_f[..height].iter_mut().enumerate() {
                *f = if is_site(y * width + x) {
                    0.0
                } else {
                    f64::INFINITY
                };
            }
            edt_1d(&line_f[..height], &mut line_d[..height], hull_v, hull_z);
            for (y, &d) in line_d[..height].iter().enumerate() {
                out_sq_cells[y * width + x] = d as f32;
            }
        }
        // Pass 2: along each row (x), from the column distances.
        for row in out_sq_cells.chunks_exact_mut(width) {
            for (f, &d) in line_f.iter_mut().zip(row.iter()) {
                *f = f64::from(d);
            }
            edt_1d(&line_f[..width], &mut line_d[..width], hull_v, hull_z);
            for (d, &e) in row.iter_mut().zip(line_d.iter()) {
                *d = e as f32;
            }
        }
    }

    /// [`Self::compute`] over a grid whose sites are the cells with log-odds above
    /// `site_above` (0 for "occupied", as the course's maps).
    pub fn compute_grid(&mut self, grid: &Grid, site_above: i8, out_sq_cells: &mut [f32]) {
        let cells = grid.cells();
        self.compute(
            grid.width(),
            grid.height(),
            |i| cells[i] > site_above,
            out_sq_cells,
        );
    }
}

/// Squared Euclidean distance transform of one line (Felzenszwalb and Huttenlocher):
/// `d[q] = min_p (q - p)^2 + f[p]`, where `f` is infinite at the points that are no site.
/// `v` holds at least `f.len()` entries, `z` one more.
pub fn edt_1d(f: &[f64], d: &mut [f64], v: &mut [usize], z: &mut [f64]) {
    let n = f.len();
    let mut k = 0usize;
    let mut any = false;
    for q in 0..n {
        if f[q].is_infinite() {
            continue;
        }
        if !any {
            (v[0], z[0], z[1], any) = (q, f64::NEG_INFINITY, f64::INFINITY, true);
            continue;
        }
        let fq = f[q] + (q * q) as f64;
        let s = loop {
            let p = v[k];
            let s = (fq - (f[p] + (p * p) as f64)) / (2 * (q - p)) as f64;
            if s > z[k] {
                break s; // z[0] is -inf, so k never goes below 0
            }
            k -= 1;
        };
        k += 1;
        v[k] = q;
        z[k] = s;
        z[k + 1] = f64::INFINITY;
    }
    if !any {
        d[..n].fill(f64::INFINITY);
        return;
    }
    k = 0;
    for (q, out) in d[..n].iter_mut().enumerate() {
        while z[k + 1] < q as f64 {
            k += 1;
        }
        let p = v[k];
        let dq = q.abs_diff(p) as f64;
        *out = dq * dq + f[p];
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn brute_sq(sites: &[bool], w: usize, x: usize, y: usize) -> f32 {
        sites
            .iter()
            .enumerate()
            .filter(|(_, &s)| s)
            .map(|(i, _)| {
                let (dx, dy) = ((i % w) as f64 - x as f64, (i / w) as f64 - y as f64);
                (dx * dx + dy * dy) as f32
            })
            .fold(f32::INFINITY, f32::min)
    }

    #[test]
    fn the_1d_transform_handles_lines_without_sites() {
        let f = [f64::INFINITY; 5];
        let (mut d, mut v, mut z) = ([0.0; 5], [0; 5], [0.0; 6]);
        edt_1d(&f, &mut d, &mut v, &mut z);
        assert!(d.iter().all(|x| x.is_infinite()));
        let f = [f64::INFINITY, 4.0, f64::INFINITY, f64::INFINITY, 0.0];
        edt_1d(&f, &mut d, &mut v, &mut z);
        assert_eq!(d, [5.0, 4.0, 4.0, 1.0, 0.0]);
    }

    #[test]
    fn grids_without_sites_are_infinitely_far_and_buffers_are_reused() {
        let mut t = DistanceTransform::with_capacity(8);
        let mut out = vec![0.0; 8 * 3];
        t.compute(8, 3, |_| false, &mut out);
        assert!(out.iter().all(|d| d.is_infinite()));
        let g = Grid::from_cells(3, 1, 0.05, [0.0; 2], vec![0, 100, -5]).unwrap();
        let mut out = vec![0.0; 3];
        t.compute_grid(&g, 0, &mut out);
        assert_eq!(out, [1.0, 0.0, 1.0]);
        t.compute_grid(&g, -10, &mut out);
        assert_eq!(out, [0.0; 3]);
    }

    proptest! {
        #![proptest_config(ProptestConfig {
            cases: 256,
            rng_seed: proptest::test_runner::RngSeed::Fixed(0x6564_7431),
            failure_persistence: None,
            ..ProptestConfig::default()
        })]

        #[test]
        fn the_transform_is_exact(
            w in 1usize..24, h in 1usize..24, sites in proptest::collection::vec(any::<u8>(), 576),
            density in 1u8..80,
        ) {
            let sites: Vec<bool> = sites[..w * h].iter().map(|&b| b < density).collect();
            let mut out = vec![0.0; w * h];
            DistanceTransform::new().compute(w, h, |i| sites[i], &mut out);
            for y in 0..h {
                for x in 0..w {
                    prop_assert_eq!(out[y * w + x], brute_sq(&sites, w, x, y));
                }
            }
        }
    }
}
