//! Values over time: panels stacked on one time axis, each with its own value axis, tick
//! marks, numeric tick labels and unit, one coloured line per series, and vertical marks at
//! moments that matter (a convergence, a kidnapping).
//!
//! Ranges are chosen to include every finite point (and every mark); NaN and infinite points
//! are skipped, and a line breaks where they were, since a line across a gap would claim
//! values that were never measured.

use crate::font::{draw_text, text_width_px, GLYPH_HEIGHT_PX};
use crate::{Axis, Raster, Rgb, VizError, BLACK, WHITE};
use std::path::Path;

/// One line: (t_s, value) points in time order.
#[derive(Debug, Clone, Copy)]
pub struct Series<'a> {
    /// Named in errors; the legend goes in the command's text output.
    pub name: &'a str,
    pub points: &'a [[f64; 2]],
    pub rgb: Rgb,
}

/// One value axis and the series drawn against it.
#[derive(Debug, Clone)]
pub struct Panel<'a> {
    /// Written above the axis, in the font's characters (e.g. "m", "rad").
    pub unit: &'a str,
    pub series: Vec<Series<'a>>,
    /// Errors and counts read best from zero up.
    pub include_zero: bool,
}

/// A vertical line across every panel at `t_s`.
#[derive(Debug, Clone, Copy)]
pub struct Mark {
    pub t_s: f64,
    pub rgb: Rgb,
}

#[derive(Debug, Clone)]
pub struct TimePlot<'a> {
    pub panels: Vec<Panel<'a>>,
    pub marks: Vec<Mark>,
}

const GRID: Rgb = Rgb(228, 228, 228);
const TEXT_SCALE: usize = 2;
const TEXT_HEIGHT_PX: i64 = (GLYPH_HEIGHT_PX * TEXT_SCALE) as i64;
const TICK_PX: i64 = 5;
/// Above each panel: its unit. Below: the time tick labels.
const HEADER_PX: i64 = TEXT_HEIGHT_PX + 8;
const FOOTER_PX: i64 = TICK_PX + TEXT_HEIGHT_PX + 10;
const SIDE_PX: i64 = 24;
const MIN_PANEL_PX: i64 = 30;
const X_TICKS: usize = 8;
const Y_TICKS: usize = 5;
const LINE_PX: i64 = 2;

fn finite(points: &[[f64; 2]]) -> impl Iterator<Item = [f64; 2]> + '_ {
    points
        .iter()
        .copied()
        .filter(|p| p[0].is_finite() && p[1].is_finite())
}

/// The bounds of `values`, or None when there are none.
fn bounds(values: impl Iterator<Item = f64>) -> Option<(f64, f64)> {
    values.fold(None, |b, v| match b {
        None => Some((v, v)),
        Some((lo, hi)) => Some((lo.min(v), hi.max(v))),
    })
}

/// The time axis and each panel's value axis, or why there is nothing to draw.
fn axes(plot: &TimePlot) -> Result<(Axis, Vec<Axis>), VizError> {
    if plot.panels.is_empty() {
        return Err(VizError::EmptySeries("the plot (no panel)".into()));
    }
    let mut values = Vec::new();
    for panel in &plot.panels {
        if panel.series.is_empty() {
            return Err(VizError::EmptySeries(format!("panel {}", panel.unit)));
        }
        for s in &panel.series {
            if finite(s.points).next().is_none() {
                return Err(VizError::EmptySeries(s.name.to_string()));
            }
        }
        let all = || panel.series.iter().flat_map(|s| finite(s.points));
        let (mut lo, mut hi) = bounds(all().map(|p| p[1])).unwrap_or((0.0, 0.0));
        if panel.include_zero {
            (lo, hi) = (lo.min(0.0), hi.max(0.0));
        }
        values.push(Axis::nice(lo, hi, Y_TICKS));
    }
    let times = plot
        .panels
        .iter()
        .flat_map(|p| p.series.iter().flat_map(|s| finite(s.points)))
        .map(|p| p[0])
        .chain(plot.marks.iter().map(|m| m.t_s).filter(|t| t.is_finite()));
    let (t0, t1) = bounds(times).unwrap_or((0.0, 0.0));
    Ok((Axis::nice(t0, t1, X_TICKS), values))
}

/// Where everything goes: the axes, and each panel's plotting area.
struct Layout {
    time: Axis,
    values: Vec<Axis>,
    areas: Vec<Area>,
}

fn layout(plot: &TimePlot, width_px: usize, height_px: usize) -> Result<Layout, VizError> {
    let (time, values) = axes(plot)?;
    let label_px = values
        .iter()
        .flat_map(|a| a.ticks().into_iter().map(|v| a.label(v)))
        .map(|l| text_width_px(&l, TEXT_SCALE))
        .max()
        .unwrap_or(0) as i64;
    let n = plot.panels.len() as i64;
    let (w, h) = (width_px as i64, height_px as i64);
    let left = SIDE_PX + label_px + TICK_PX;
    // The last time label is centred on the right edge of the axis.
    let last_label = text_width_px(&time.label(time.max), TEXT_SCALE) as i64;
    let right = w - SIDE_PX.max(last_label / 2 + 4);
    // Below the last panel: the time axis' unit.
    let panel_px = (h - n * (HEADER_PX + FOOTER_PX) - HEADER_PX) / n;
    if right - left < 4 * MIN_PANEL_PX || panel_px < MIN_PANEL_PX {
        return Err(VizError::TooSmall {
            width: width_px,
            height: height_px,
            what: format!("{n} panels"),
        });
    }
    let areas = (0..n)
        .map(|i| {
            let top = HEADER_PX + i * (HEADER_PX + panel_px + FOOTER_PX);
            Area {
                left,
                right,
                top,
                bottom: top + panel_px,
            }
        })
        .collect();
    Ok(Layout {
        time,
        values,
        areas,
    })
}

/// Renders `plot` into a `width_px` x `height_px` picture: panels top to bottom in order,
/// time in seconds along each.
pub fn render(plot: &TimePlot, width_px: usize, height_px: usize) -> Result<Raster, VizError> {
    let Layout {
        time,
        values,
        areas,
    } = layout(plot, width_px, height_px)?;
    let mut raster = Raster::new(width_px, height_px, WHITE);
    for ((panel, axis), area) in plot.panels.iter().zip(&values).zip(&areas) {
        draw_panel(&mut raster, area, &time, axis, panel, &plot.marks)?;
    }
    let (left, right) = (areas[0].left, areas[0].right);
    let unit_top = height_px as i64 - HEADER_PX + 4;
    let unit_left = (left + right) / 2 - text_width_px("s", TEXT_SCALE) as i64 / 2;
    draw_text(&mut raster, unit_left, unit_top, "s", TEXT_SCALE, BLACK)?;
    Ok(raster)
}

/// [`render`], then written as PNG, atomically.
pub fn save(
    plot: &TimePlot,
    width_px: usize,
    height_px: usize,
    path: &Path,
) -> Result<(), VizError> {
    render(plot, width_px, height_px)?.save_png(path)
}

/// A panel's plotting area in pixels: columns [left, right], rows [top, bottom].
struct Area {
    left: i64,
    right: i64,
    top: i64,
    bottom: i64,
}

impl Area {
    fn col(&self, time: &Axis, t: f64) -> f64 {
        self.left as f64 + time.fraction(t) * (self.right - self.left) as f64
    }

    fn row(&self, axis: &Axis, v: f64) -> f64 {
        self.bottom as f64 - axis.fraction(v) * (self.bottom - self.top) as f64
    }
}

fn draw_panel(
    raster: &mut Raster,
    area: &Area,
    time: &Axis,
    axis: &Axis,
    panel: &Panel,
    marks: &[Mark],
) -> Result<(), VizError> {
    let &Area {
        left,
        right,
        top,
        bottom,
    } = area;
    let half_text = TEXT_HEIGHT_PX / 2;
    for v in axis.ticks() {
        let row = area.row(axis, v).round() as i64;
        raster.fill(left + 1, row, right, row + 1, GRID);
        raster.fill(left - TICK_PX, row, left, row + 1, BLACK);
        let label = axis.label(v);
        let col = left - TICK_PX - 3 - text_width_px(&label, TEXT_SCALE) as i64;
        draw_text(raster, col, row - half_text, &label, TEXT_SCALE, BLACK)?;
    }
    for t in time.ticks() {
        let col = area.col(time, t).round() as i64;
        raster.fill(col, top + 1, col + 1, bottom, GRID);
        raster.fill(col, bottom + 1, col + 1, bottom + 1 + TICK_PX, BLACK);
        let label = time.label(t);
        let label_left = col - text_width_px(&label, TEXT_SCALE) as i64 / 2;
        draw_text(
            raster,
            label_left,
            bottom + TICK_PX + 4,
            &label,
            TEXT_SCALE,
            BLACK,
        )?;
    }
    for s in &panel.series {
        let mut previous: Option<(f64, f64)> = None;
        for p in s.points {
            if !(p[0].is_finite() && p[1].is_finite()) {
                previous = None;
                continue;
            }
            let at = (area.col(time, p[0]), area.row(axis, p[1]));
            raster.line(previous.unwrap_or(at), at, LINE_PX, s.rgb);
            previous = Some(at);
        }
    }
    // Marks over the lines: a moment stands out whatever the values did then.
    for m in marks.iter().filter(|m| m.t_s.is_finite()) {
        let col = area.col(time, m.t_s).round() as i64;
        raster.fill(col - 1, top + 1, col + 1, bottom, m.rgb);
    }
    // The frame last, so lines at the range's ends do not hide it.
    raster.fill(left, top, right + 1, top + 1, BLACK);
    raster.fill(left, bottom, right + 1, bottom + 1, BLACK);
    raster.fill(left, top, left + 1, bottom + 1, BLACK);
    raster.fill(right, top, right + 1, bottom + 1, BLACK);
    draw_text(
        raster,
        left,
        top - HEADER_PX + 2,
        panel.unit,
        TEXT_SCALE,
        BLACK,
    )
}

#[cfg(test)]
mod tests;
