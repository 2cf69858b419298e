//! The map panel: the reduced map fitted into a widget, one character per region, the robot
//! an arrow pointing where it heads.

use super::minimap::{Cell, MiniMap};
use ratatui::buffer::Buffer;
use ratatui::layout::Rect;
use ratatui::style::{Color, Style};
use ratatui::widgets::Widget;

pub const OCCUPIED: char = '#';
pub const FREE: char = '.';
pub const TARGET: char = '+';

/// Which world rectangle each character of an area shows.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MapLayout {
    x_min_m: f64,
    y_max_m: f64,
    /// World width of a character; its height is twice that, as a terminal cell is about
    /// twice as tall as wide (the map keeps its proportions).
    col_m: f64,
    first_col: u16,
    first_row: u16,
    cols: u16,
    rows: u16,
}

impl MapLayout {
    /// Fits the world rectangle (x_min, y_min, x_max, y_max) into `cols` x `rows`
    /// characters, centred.
    pub fn fit(extent_m: (f64, f64, f64, f64), cols: u16, rows: u16) -> Self {
        let (x0, y0, x1, y1) = extent_m;
        let (w, h) = ((x1 - x0).max(1e-3), (y1 - y0).max(1e-3));
        let (c, r) = (f64::from(cols.max(1)), f64::from(rows.max(1)));
        let col_m = (w / c).max(h / (2.0 * r));
        // Up to rounding: a map of exactly 8 rows must not take 9.
        let used =
            |size_m: f64, cell_m: f64, n: u16| ((size_m / cell_m - 1e-6).ceil() as u16).min(n);
        Self {
            x_min_m: x0,
            y_max_m: y1,
            col_m,
            first_col: (cols - used(w, col_m, cols)) / 2,
            first_row: (rows - used(h, 2.0 * col_m, rows)) / 2,
            cols,
            rows,
        }
    }

    /// The world rectangle (x_min, y_min, x_max, y_max) of character (col, row).
    fn region_m(&self, col: u16, row: u16) -> (f64, f64, f64, f64) {
        let row_m = 2.0 * self.col_m;
        let x = self.x_min_m + (f64::from(col) - f64::from(self.first_col)) * self.col_m;
        let y_top = self.y_max_m - (f64::from(row) - f64::from(self.first_row)) * row_m;
        (x, y_top - row_m, x + self.col_m, y_top)
    }

    /// The character a world point falls in, if inside the area.
    pub fn cell_at(&self, x_m: f64, y_m: f64) -> Option<(u16, u16)> {
        let col = ((x_m - self.x_min_m) / self.col_m).floor() + f64::from(self.first_col);
        let row = ((self.y_max_m - y_m) / (2.0 * self.col_m)).floor() + f64::from(self.first_row);
        let inside = |v: f64, n: u16| v >= 0.0 && v < f64::from(n);
        (inside(col, self.cols) && inside(row, self.rows)).then_some((col as u16, row as u16))
    }
}

/// An arrow for a heading: right, up, left or down, whichever is nearest.
pub fn heading_marker(theta_rad: f64) -> char {
    let quarter = (theta_rad / std::f64::consts::FRAC_PI_2)
        .round()
        .rem_euclid(4.0) as u8;
    ['>', '^', '<', 'v'][usize::from(quarter)]
}

/// The map with the robot (x, y, theta) and the explorer's target (x, y) drawn over it.
pub struct MapWidget<'a> {
    pub map: &'a MiniMap,
    pub robot: Option<(f64, f64, f64)>,
    pub target: Option<(f64, f64)>,
}

impl MapWidget<'_> {
    /// What is shown: the part of the map that is known, and the robot even when off it.
    fn extent_m(&self) -> (f64, f64, f64, f64) {
        let (mut x0, mut y0, mut x1, mut y1) = self.map.known_extent_m();
        if let Some((x, y, _)) = self
            .robot
            .filter(|(x, y, _)| x.is_finite() && y.is_finite())
        {
            let margin_m = self.map.cell_m;
            x0 = x0.min(x - margin_m);
            y0 = y0.min(y - margin_m);
            x1 = x1.max(x + margin_m);
            y1 = y1.max(y + margin_m);
        }
        (x0, y0, x1, y1)
    }
}

impl Widget for MapWidget<'_> {
    fn render(self, area: Rect, buf: &mut Buffer) {
        if area.width == 0 || area.height == 0 {
            return;
        }
        let layout = MapLayout::fit(self.extent_m(), area.width, area.height);
        for row in 0..area.height {
            for col in 0..area.width {
                let (x0, y0, x1, y1) = layout.region_m(col, row);
                let (symbol, style) = match self.map.region(x0, y0, x1, y1) {
                    Cell::Occupied => (OCCUPIED, Style::new().fg(Color::White)),
                    Cell::Free => (FREE, Style::new().fg(Color::DarkGray)),
                    Cell::Unknown => continue,
                };
                buf[(area.x + col, area.y + row)]
                    .set_char(symbol)
                    .set_style(style);
            }
        }
        let mut mark = |x: f64, y: f64, symbol: char, color: Color| {
            if let Some((col, row)) = layout.cell_at(x, y) {
                buf[(area.x + col, area.y + row)]
                    .set_char(symbol)
                    .set_style(Style::new().fg(color));
            }
        };
        if let Some((x, y)) = self.target {
            mark(x, y, TARGET, Color::Cyan);
        }
        if let Some((x, y, theta)) = self.robot {
            mark(x, y, heading_marker(theta), Color::Yellow);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_map_keeps_its_proportions_and_is_centred() {
        // 4 m x 2 m into 40 x 10 characters: 0.1 m a column, 0.2 m a row, all columns used.
        let l = MapLayout::fit((0.0, 0.0, 4.0, 2.0), 40, 10);
        assert_eq!(l.cell_at(0.05, 1.95), Some((0, 0)));
        assert_eq!(l.cell_at(3.95, 0.05), Some((39, 9)));
        assert_eq!(l.cell_at(4.05, 1.0), None);
        // 2 m x 2 m: rows limit, 0.1 m a column, 20 columns, centred from column 10.
        let l = MapLayout::fit((0.0, 0.0, 2.0, 2.0), 40, 10);
        assert_eq!(l.cell_at(0.05, 1.0), Some((10, 5)));
        assert_eq!(l.cell_at(1.95, 1.0), Some((29, 5)));
    }

    #[test]
    fn the_marker_points_where_the_robot_heads() {
        use std::f64::consts::PI;
        assert_eq!(heading_marker(0.0), '>');
        assert_eq!(heading_marker(PI / 2.0), '^');
        assert_eq!(heading_marker(PI), '<');
        assert_eq!(heading_marker(-PI / 2.0), 'v');
        assert_eq!(heading_marker(-0.3), '>');
        assert_eq!(heading_marker(3.0 * PI / 2.0 + 0.2), 'v');
    }
}
