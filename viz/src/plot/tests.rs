//! The time plot's layout, ranges and drawing, pixel by pixel.

use super::*;
use crate::{BLUE, GREEN, RED};

fn plot<'a>(panels: Vec<Panel<'a>>, marks: Vec<Mark>) -> TimePlot<'a> {
    TimePlot { panels, marks }
}

fn panel<'a>(unit: &'a str, series: Vec<Series<'a>>) -> Panel<'a> {
    Panel {
        unit,
        series,
        include_zero: true,
    }
}

fn series<'a>(name: &'a str, points: &'a [[f64; 2]], rgb: Rgb) -> Series<'a> {
    Series { name, points, rgb }
}

/// One panel in metres with one series, no marks.
fn one_line(s: Series<'_>) -> TimePlot<'_> {
    plot(vec![panel("m", vec![s])], vec![])
}

/// Columns of `c` in `row`.
fn cols_of(r: &Raster, row: usize, c: Rgb) -> Vec<usize> {
    (0..r.size().0)
        .filter(|&x| r.pixel(x, row) == Some(c))
        .collect()
}

#[test]
fn a_constant_series_is_a_horizontal_line_at_its_value_across_the_time_axis() {
    let points = [[0.0, 0.5], [10.0, 0.5]];
    let p = one_line(series("a", &points, RED));
    let r = render(&p, 400, 300).unwrap();
    // Axis 0..0.5 with include_zero: the value 0.5 is the top of the range, the frame's
    // top row; the line is drawn under the frame, just below it.
    let (time, values) = axes(&p).unwrap();
    assert_eq!((time.min, time.max), (0.0, 10.0));
    assert_eq!((values[0].min, values[0].max), (0.0, 0.5));
    let top = HEADER_PX as usize;
    let red = cols_of(&r, top + 1, RED);
    assert!(red.len() > 250, "{} red pixels below the top", red.len());
    assert!(r.count(RED) < 4 * 300, "a line, not a fill");
}

#[test]
fn every_point_lies_inside_its_panel_and_lines_break_at_nan() {
    let a = [
        [0.0, 1.0],
        [1.0, 3.0],
        [2.0, f64::NAN],
        [3.0, 2.0],
        [4.0, 2.5],
    ];
    let b = [[0.0, -1.0], [f64::INFINITY, 5.0], [4.0, 0.2]];
    let p = plot(
        vec![
            panel("m", vec![series("a", &a, RED)]),
            panel("rad", vec![series("b", &b, BLUE)]),
        ],
        vec![Mark {
            t_s: 6.0,
            rgb: GREEN,
        }],
    );
    let (time, values) = axes(&p).unwrap();
    // The mark widens the time axis; the infinite point does not.
    assert!(
        time.min <= 0.0 && time.max >= 6.0 && time.max < 10.0,
        "{time:?}"
    );
    assert!(values[0].min <= 0.0 && values[0].max >= 3.0 && values[0].max < 5.0);
    assert!(values[1].min <= -1.0 && values[1].max >= 0.2 && values[1].max < 1.0);
    let r = render(&p, 600, 500).unwrap();
    assert!(r.count(RED) > 0 && r.count(BLUE) > 0 && r.count(GREEN) > 0);
    let l = layout(&p, 600, 500).unwrap();
    let (top, bottom) = (l.areas[0].top as usize, l.areas[0].bottom as usize);
    let red_in = |t: f64| {
        let col = l.areas[0].col(&l.time, t).round() as usize;
        (top..bottom).any(|y| r.pixel(col, y) == Some(RED))
    };
    // Between t = 1 and 3 the red line is broken at the NaN; elsewhere it runs on.
    assert!(!red_in(2.0) && red_in(0.5) && red_in(3.5));
    // The mark crosses both panels.
    let col = l.areas[1].col(&l.time, 6.0).round() as usize;
    for a in &l.areas {
        let mid = ((a.top + a.bottom) / 2) as usize;
        assert_eq!(r.pixel(col - 1, mid), Some(GREEN));
    }
    // Every red pixel is inside the first panel (give or take the line's width).
    let (w, h) = r.size();
    for y in 0..h {
        for x in 0..w {
            if r.pixel(x, y) == Some(RED) {
                assert!(y + 1 >= top && y <= bottom + 1, "red at row {y}");
            }
        }
    }
}

#[test]
fn empty_or_unplottable_series_are_named_in_the_error() {
    let nan = [[0.0, f64::NAN], [f64::NAN, 1.0]];
    let good = [[0.0, 1.0]];
    let p = plot(
        vec![panel(
            "m",
            vec![series("fine", &good, RED), series("odometry", &nan, BLUE)],
        )],
        vec![],
    );
    let err = render(&p, 400, 300).unwrap_err();
    assert!(err.to_string().contains("odometry"), "{err}");
    let p = one_line(series("none", &[], RED));
    assert!(render(&p, 400, 300)
        .unwrap_err()
        .to_string()
        .contains("none"));
    assert!(render(&plot(vec![panel("rad", vec![])], vec![]), 400, 300).is_err());
    assert!(render(&plot(vec![], vec![]), 400, 300).is_err());
}

#[test]
fn a_picture_too_small_or_a_unit_without_glyphs_is_an_error() {
    let points = [[0.0, 1.0], [1.0, 2.0]];
    let s = vec![series("a", &points, RED)];
    let err = render(&plot(vec![panel("m", s.clone())], vec![]), 60, 40).unwrap_err();
    assert!(err.to_string().contains("60x40"), "{err}");
    let err = render(&plot(vec![panel("Metres", s)], vec![]), 400, 300).unwrap_err();
    assert!(err.to_string().contains("'M'"), "{err}");
}

#[test]
fn tick_labels_are_drawn_in_the_margins() {
    let points = [[0.0, 0.0], [100.0, 40.0]];
    let p = one_line(series("a", &points, RED));
    let r = render(&p, 500, 300).unwrap();
    let (w, h) = r.size();
    let area = &layout(&p, 500, 300).unwrap().areas[0];
    let black = |cols: std::ops::Range<usize>, rows: std::ops::Range<usize>| {
        rows.flat_map(|y| cols.clone().map(move |x| (x, y)))
            .filter(|&(x, y)| r.pixel(x, y) == Some(BLACK))
            .count()
    };
    // Value labels left of the ticks, time labels below them, the unit above the frame.
    let (left, bottom) = (area.left as usize, area.bottom as usize);
    assert!(black(0..left - TICK_PX as usize - 1, 0..h) > 100);
    assert!(black(0..w, bottom + TICK_PX as usize + 2..h) > 100);
    assert!(black(left..w, 0..area.top as usize) > 10);
    // Ticks: 5 pixels out of the frame at each value tick.
    let (_, values) = axes(&p).unwrap();
    assert_eq!(values[0].ticks().len(), 5);
    let tick_rows = (area.top as usize..=bottom)
        .filter(|&y| r.pixel(left - 2, y) == Some(BLACK))
        .count();
    assert_eq!(tick_rows, 5);
}

#[test]
fn a_saved_plot_is_a_png_of_the_asked_size() {
    let points = [[0.0, 0.0], [1.0, 1.0]];
    let p = one_line(series("a", &points, RED));
    let dir = std::env::temp_dir().join(format!("mbot-viz-plot-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("p.png");
    save(&p, 320, 240, &path).unwrap();
    let decoder = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(&path).unwrap()));
    let reader = decoder.read_info().unwrap();
    assert_eq!((reader.info().width, reader.info().height), (320, 240));
    std::fs::remove_dir_all(&dir).unwrap();
}
