//! The pictures every scenario writes: a map with paths drawn on it, and the error over
//! time. The colours are public so that the tests look for the ones drawn.

use crate::error::{Result, ScenarioError};
use mbot_actors::mapping::picture;
use mbot_maps::{map_server, Grid};
use mbot_viz::plot::{Mark, Panel, Series, TimePlot};
use std::path::{Path, PathBuf};

/// Blue for the ground truth, red for an estimate, orange for odometry alone, purple for
/// the course's own SLAM, grey for the particles' mean while still searching, green for a
/// reference path (the colours of `mbot_viz`'s constants).
pub const TRUTH_RGB: [u8; 3] = [40, 80, 220];
pub const ESTIMATE_RGB: [u8; 3] = [220, 40, 40];
pub const ODOMETRY_RGB: [u8; 3] = [240, 150, 20];
pub const COURSE_RGB: [u8; 3] = [140, 60, 190];
pub const SEARCH_RGB: [u8; 3] = [150, 150, 150];
pub const REFERENCE_RGB: [u8; 3] = [30, 160, 60];
/// Marks in time: green when the estimate converged, black when the robot was kidnapped.
pub const CONVERGED_RGB: [u8; 3] = [30, 160, 60];
pub const KIDNAPPED_RGB: [u8; 3] = [0, 0, 0];

/// The longest side a map picture may have, in pixels. A map is drawn 3 pixels a cell,
/// fewer for a map too large for that (down to 1): a 4096-cell map at 3 would be a 450 MB
/// image in memory.
pub const MAX_MAP_PICTURE_PX: usize = 3000;

/// Pixels a cell for a picture of `grid`: 3, or as many as fit in [`MAX_MAP_PICTURE_PX`].
pub fn px_per_cell(grid: &Grid) -> usize {
    let side = grid.width().max(grid.height()).max(1);
    (MAX_MAP_PICTURE_PX / side).clamp(1, 3)
}

/// The size of the error-over-time pictures.
pub const ERROR_PICTURE_PX: (usize, usize) = (900, 600);

/// The files a mapping run wrote, as its report names them: the map's YAML, its picture,
/// and every picture (the map's first).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct MapFiles {
    pub map: String,
    pub picture: String,
    pub pictures: Vec<String>,
}

impl MapFiles {
    pub fn new(yaml: &Path, picture: &Path, others: &[&Path]) -> Self {
        let picture = picture.display().to_string();
        let mut pictures = vec![picture.clone()];
        pictures.extend(others.iter().map(|p| p.display().to_string()));
        Self {
            map: yaml.display().to_string(),
            picture,
            pictures,
        }
    }
}

/// Writes `grid` as PREFIX.yaml + PREFIX.pgm and a picture PREFIX.png with `paths` (points,
/// colour) drawn on it; returns the YAML's and the picture's paths.
pub fn save_map(
    grid: &Grid,
    prefix: &Path,
    paths: &[(&[[f64; 2]], [u8; 3])],
) -> Result<(PathBuf, PathBuf)> {
    let yaml = prefix.with_extension("yaml");
    map_server::save(grid, &yaml)?;
    let png = prefix.with_extension("png");
    save_map_picture(grid, &png, paths)?;
    Ok((yaml, png))
}

/// Writes a picture of `grid`, 3 pixels a cell, with `paths` (points, colour) drawn on it.
pub fn save_map_picture(grid: &Grid, png: &Path, paths: &[(&[[f64; 2]], [u8; 3])]) -> Result<()> {
    let lines: Vec<_> = paths
        .iter()
        .map(|&(points, rgb)| picture::Trajectory { points, rgb })
        .collect();
    let image = picture::render(grid, px_per_cell(grid), &lines);
    mbot_viz::save_rgb_png(png, image.width, image.height, &image.pixels)?;
    Ok(())
}

/// Where the error over time goes beside PREFIX.png: PREFIX-error.png.
pub fn error_picture_path(prefix: &Path) -> PathBuf {
    // PREFIX.png is `with_extension("png")`: the stem is what stays of the name.
    let stem = prefix
        .file_stem()
        .map_or_else(|| "error".into(), |n| n.to_string_lossy().into_owned());
    prefix.with_file_name(format!("{stem}-error.png"))
}

/// One estimate's error over time: rows of [t_s, position error m, heading error rad]; a
/// NaN heading where it has none (a distance from a reference path, say).
pub struct ErrorTrack<'a> {
    pub name: &'a str,
    pub rows: &'a [[f64; 3]],
    pub rgb: [u8; 3],
}

impl<'a> ErrorTrack<'a> {
    pub fn new(name: &'a str, rows: &'a [[f64; 3]], rgb: [u8; 3]) -> Self {
        Self { name, rows, rgb }
    }
}

/// `rows` with a NaN row wherever two are more than 3 times the track's median spacing
/// apart, so the plotted line breaks there: a line across a pause (the truth lost, the
/// localizer not sure) would claim errors that were never measured. Rows at one time (a
/// log's messages stamped in pairs) are not spacings.
fn broken_at_pauses(rows: &[[f64; 3]]) -> Vec<[f64; 3]> {
    let mut spacings: Vec<f64> = rows
        .windows(2)
        .map(|w| w[1][0] - w[0][0])
        .filter(|&dt| dt > 0.0)
        .collect();
    spacings.sort_by(f64::total_cmp);
    let Some(&median) = spacings.get(spacings.len() / 2) else {
        return rows.to_vec();
    };
    let mut out = Vec::with_capacity(rows.len());
    for (i, r) in rows.iter().enumerate() {
        if i > 0 && r[0] - rows[i - 1][0] > 3.0 * median {
            out.push([f64::NAN; 3]);
        }
        out.push(*r);
    }
    out
}

/// One panel's lines: each a track's points (t_s, error) and the track's index.
type Lines = Vec<(Vec<[f64; 2]>, usize)>;

/// The plot's panels: position error (m) above heading error (rad), one line per track with
/// a finite error there; a panel without tracks is left out.
fn panels<'a>(tracks: &'a [ErrorTrack], columns: &'a [Lines; 2]) -> Vec<Panel<'a>> {
    ["m", "rad"]
        .into_iter()
        .zip(columns)
        .filter(|(_, lines)| !lines.is_empty())
        .map(|(unit, lines)| Panel {
            unit,
            series: lines
                .iter()
                .map(|(points, i)| Series {
                    name: tracks[*i].name,
                    points,
                    rgb: tracks[*i].rgb.into(),
                })
                .collect(),
            include_zero: true,
        })
        .collect()
}

/// Writes the position error (m) above the heading error (rad) against time, one line per
/// track (broken where the track pauses), a vertical line at each mark (t_s, colour). Tracks
/// with no finite error are left out of a panel, and a panel without tracks is left out of
/// the picture.
pub fn save_error_plot(path: &Path, tracks: &[ErrorTrack], marks: &[(f64, [u8; 3])]) -> Result<()> {
    let broken: Vec<Vec<[f64; 3]>> = tracks.iter().map(|t| broken_at_pauses(t.rows)).collect();
    let column = |k: usize| -> Lines {
        broken
            .iter()
            .enumerate()
            .map(|(i, rows)| (rows.iter().map(|r| [r[0], r[k]]).collect::<Vec<_>>(), i))
            .filter(|(points, _)| points.iter().any(|p| p[0].is_finite() && p[1].is_finite()))
            .collect()
    };
    let columns = [column(1), column(2)];
    let panels = panels(tracks, &columns);
    if panels.is_empty() {
        return Err(ScenarioError::Missing(format!(
            "{}: no error to plot (no estimate met the ground truth)",
            path.display()
        )));
    }
    let plot = TimePlot {
        panels,
        marks: marks
            .iter()
            .map(|&(t_s, c)| Mark { t_s, rgb: c.into() })
            .collect(),
    };
    let (w, h) = ERROR_PICTURE_PX;
    mbot_viz::plot::save(&plot, w, h, path)?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn maps_are_drawn_3_pixels_a_cell_unless_too_large_for_that() {
        let px = |w, h| px_per_cell(&Grid::new(w, h, 0.05, [0.0; 2]));
        assert_eq!(px(400, 400), 3);
        assert_eq!(px(1000, 10), 3);
        assert_eq!(px(1001, 10), 2);
        assert_eq!(px(10, 1500), 2);
        assert_eq!(px(4096, 4096), 1);
        assert_eq!(px(1, 1), 3);
    }

    #[test]
    fn the_error_picture_sits_beside_the_prefix() {
        assert_eq!(
            error_picture_path(Path::new("out/sim-slam-map")),
            PathBuf::from("out/sim-slam-map-error.png")
        );
        assert_eq!(
            error_picture_path(Path::new("drive-square.png")),
            PathBuf::from("drive-square-error.png")
        );
        assert_eq!(
            error_picture_path(Path::new("/tmp/wheels.toml.png")),
            PathBuf::from("/tmp/wheels.toml-error.png")
        );
    }

    #[test]
    fn error_lines_break_where_the_track_paused() {
        let rows = [
            [0.0, 1.0, 0.1],
            [0.1, 1.0, 0.1],
            [0.1, 1.0, 0.1],
            [0.2, 1.0, 0.1],
            [1.0, 2.0, 0.2],
        ];
        let broken = broken_at_pauses(&rows);
        assert_eq!(broken.len(), 6);
        assert!(broken[4].iter().all(|v| v.is_nan()));
        assert_eq!(broken[5], rows[4]);
        assert_eq!(broken_at_pauses(&rows[..1]), rows[..1]);
    }

    #[test]
    fn an_error_plot_without_any_error_is_refused() {
        let nan = [[0.0, f64::NAN, f64::NAN]];
        let tracks = [ErrorTrack::new("slam", &nan, ESTIMATE_RGB)];
        let path = std::env::temp_dir().join(format!("mbot-no-error-{}.png", std::process::id()));
        let err = save_error_plot(&path, &tracks, &[]).unwrap_err();
        assert!(err.to_string().contains("no error to plot"), "{err}");
        assert!(!path.exists());
    }
}
