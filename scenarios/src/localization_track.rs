//! Pictures of one localization run, for the log's and the simulator's localization: the map
//! with the true path and the estimate, and the error over time with the moments of
//! convergence marked.

use crate::error::Result;
use crate::evaluation::Trajectory;
use crate::pictures::{self as outputs, ErrorTrack};
use mbot_actors::mapping::picture;
use mbot_maps::Grid;
use std::path::{Path, PathBuf};

/// A pose further than this from the previous one, or later than this, starts a new
/// stretch of line: a relocalization or a kidnapping jumps, and a line across the jump was
/// never driven.
const JUMP_M: f64 = 0.3;
const GAP_S: f64 = 1.0;

/// What a run's pictures show, gathered while it runs.
#[derive(Debug, Default)]
pub struct LocalizationTrack {
    /// The true path, in the map's frame.
    pub truth: Trajectory,
    /// The estimate the localizer stood by (converged).
    pub estimate: Trajectory,
    /// Rows of [t_s, m, rad]: the estimate's error against the truth.
    pub estimate_errors: Vec<[f64; 3]>,
    /// Rows of [t_s, m, rad]: the particles' mean at every scan, converged or still searching.
    pub search_errors: Vec<[f64; 3]>,
    /// Moments to mark (t_s, colour): convergence, kidnapping.
    pub marks: Vec<(f64, [u8; 3])>,
}

/// The positions of `track`, split where it jumped or paused.
fn stretches(track: &Trajectory) -> Vec<Vec<[f64; 2]>> {
    let mut stretches: Vec<Vec<[f64; 2]>> = Vec::new();
    let mut last: Option<(f64, [f64; 3])> = None;
    for (&t, p) in track.t_s.iter().zip(&track.poses) {
        let joins = last.is_some_and(|(lt, lp)| {
            t - lt <= GAP_S && (p[0] - lp[0]).hypot(p[1] - lp[1]) <= JUMP_M
        });
        match stretches.last_mut() {
            Some(s) if joins => s.push([p[0], p[1]]),
            _ => stretches.push(vec![[p[0], p[1]]]),
        }
        last = Some((t, *p));
    }
    stretches
}

impl LocalizationTrack {
    /// Writes PREFIX.png (the map, the truth a blue band, the estimate a red line in it) and,
    /// where the run was scored against a truth, PREFIX-error.png; returns the paths written.
    pub fn save(&self, grid: &Grid, prefix: &Path) -> Result<Vec<PathBuf>> {
        let map_png = prefix.with_extension("png");
        // A localized estimate lies on the truth: drawn alike, one would hide the other.
        let image = picture::render(grid, outputs::px_per_cell(grid), &[]);
        let mut raster =
            mbot_viz::Raster::from_rgb(image.width, image.height, image.pixels.clone())?;
        let px = |p: [f64; 2]| image.to_px(p[0], p[1]);
        for (track, width_px, rgb) in [
            (&self.truth, 7, outputs::TRUTH_RGB),
            (&self.estimate, 3, outputs::ESTIMATE_RGB),
        ] {
            for stretch in stretches(track) {
                raster.line(px(stretch[0]), px(stretch[0]), width_px, rgb.into());
                for pair in stretch.windows(2) {
                    raster.line(px(pair[0]), px(pair[1]), width_px, rgb.into());
                }
            }
        }
        raster.save_png(&map_png)?;
        let mut written = vec![map_png];
        if !(self.estimate_errors.is_empty() && self.search_errors.is_empty()) {
            let error_png = outputs::error_picture_path(prefix);
            outputs::save_error_plot(
                &error_png,
                &[
                    ErrorTrack::new("particle mean", &self.search_errors, outputs::SEARCH_RGB),
                    ErrorTrack::new("estimate", &self.estimate_errors, outputs::ESTIMATE_RGB),
                ],
                &self.marks,
            )?;
            written.push(error_png);
        }
        Ok(written)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paths_break_where_they_jump_or_pause() {
        let mut track = Trajectory::default();
        for (t, x) in [(0.0, 0.0), (0.1, 0.05), (0.2, 2.0), (0.3, 2.05), (5.0, 2.1)] {
            track.push(t, [x, 0.0, 0.0]);
        }
        let lengths: Vec<usize> = stretches(&track).iter().map(Vec::len).collect();
        assert_eq!(lengths, [2, 2, 1]);
    }
}
