//! The course's A* test queries (`*_poses.txt`) and its rule for passing one.
//!
//! The file: the count N, then N lines `start_x start_y goal_x goal_y should_exist`
//! (metres; 1 = a path must be found, 0 = none may be). Blank lines are ignored; anything
//! else that does not fit is an error naming the file, the line and the field.
//!
//! The rule, as the course's test applies it: a query passes when a path was found that
//! ends in the goal's cell and keeps the robot radius clear of cells with log-odds > 0 at
//! every pose, and should_exist = 1; or when no path was found (nor one ending elsewhere)
//! and should_exist = 0. A found, safe path for should_exist = 0 fails. The course looked at
//! the path's vertices only; [`path_is_safe`] checks every cell each segment passes through,
//! with the course's per-cell test.

use super::simplify::cells_on_segment;
use mbot_maps::Grid;
use std::path::Path;

/// One test query.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Query {
    pub start: [f64; 2],
    pub goal: [f64; 2],
    pub should_exist: bool,
}

/// What is wrong with a queries file.
#[derive(Debug, thiserror::Error)]
pub enum QueriesError {
    #[error("{file}: {source}")]
    Io {
        file: String,
        #[source]
        source: std::io::Error,
    },
    #[error("{file}:{line}: {field}: {message}")]
    Parse {
        file: String,
        line: usize,
        field: &'static str,
        message: String,
    },
}

const FIELDS: [&str; 5] = ["start_x", "start_y", "goal_x", "goal_y", "should_exist"];

/// Decodes the text of a queries file; `file` names it in errors.
pub fn parse(text: &str, file: &str) -> Result<Vec<Query>, QueriesError> {
    let err = |line, field, message: String| QueriesError::Parse {
        file: file.to_owned(),
        line,
        field,
        message,
    };
    let mut lines = text
        .lines()
        .enumerate()
        .map(|(i, l)| (i + 1, l))
        .filter(|(_, l)| !l.trim().is_empty());
    let last_line = text.lines().count().max(1);
    let Some((line, header)) = lines.next() else {
        return Err(err(1, "count", "the file is empty".into()));
    };
    let mut tokens = header.split_whitespace();
    let token = tokens.next().unwrap_or_default();
    let count: usize = token
        .parse()
        .map_err(|_| err(line, "count", format!("not a query count: '{token}'")))?;
    if let Some(extra) = tokens.next() {
        return Err(err(
            line,
            "count",
            format!("unexpected '{extra}' after the count"),
        ));
    }
    // Never reserve more than the text can hold: a query takes ten bytes at least.
    let mut queries = Vec::with_capacity(count.min(text.len() / 10 + 1));
    for n in 0..count {
        let Some((line, body)) = lines.next() else {
            return Err(err(
                last_line,
                FIELDS[0],
                format!("the file ends after {n} of {count} queries"),
            ));
        };
        let mut values = [0.0; 5];
        let mut tokens = body.split_whitespace();
        for (field, value) in FIELDS.iter().zip(values.iter_mut()) {
            let Some(token) = tokens.next() else {
                return Err(err(line, field, "missing".into()));
            };
            *value = token
                .parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| err(line, field, format!("not a number: '{token}'")))?;
        }
        if let Some(extra) = tokens.next() {
            return Err(err(
                line,
                "should_exist",
                format!("unexpected '{extra}' after it"),
            ));
        }
        let should_exist = match values[4] {
            1.0 => true,
            0.0 => false,
            v => {
                return Err(err(
                    line,
                    "should_exist",
                    format!("must be 0 or 1, not {v}"),
                ))
            }
        };
        queries.push(Query {
            start: [values[0], values[1]],
            goal: [values[2], values[3]],
            should_exist,
        });
    }
    if let Some((line, body)) = lines.next() {
        let shown = body.trim();
        return Err(err(
            line,
            "count",
            format!("more than the {count} queries the count says: '{shown}'"),
        ));
    }
    Ok(queries)
}

/// Reads a queries file.
pub fn load(path: &Path) -> Result<Vec<Query>, QueriesError> {
    let file = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|source| QueriesError::Io {
        file: file.clone(),
        source,
    })?;
    parse(&text, &file)
}

/// The course's per-cell test: no cell with log-odds > 0 within the robot radius of the
/// cell's centre (centre to centre, the radius itself included). Cells off the grid count
/// as unknown, i.e. not occupied, as in the course.
pub fn cell_is_safe(grid: &Grid, cx: i64, cy: i64, robot_radius_m: f64) -> bool {
    let res = grid.resolution_m();
    let reach = (robot_radius_m / res).ceil() as i64;
    for dy in -reach..=reach {
        for dx in -reach..=reach {
            if ((dx * dx + dy * dy) as f64).sqrt() * res > robot_radius_m {
                continue;
            }
            if grid.get(cx + dx, cy + dy).is_some_and(|v| v > 0) {
                return false;
            }
        }
    }
    true
}

/// Whether every point of the path's segments lies in a cell [`cell_is_safe`] accepts: at
/// least two finite points, each segment checked in every cell it passes through.
pub fn path_is_safe(grid: &Grid, robot_radius_m: f64, path: &[[f64; 2]]) -> bool {
    let [ox, oy] = grid.origin_m();
    let res = grid.resolution_m();
    let cells = |p: [f64; 2]| [(p[0] - ox) / res, (p[1] - oy) / res];
    // Beyond the radius around the grid nothing can be unsafe: only that part is walked.
    let margin = (robot_radius_m / res).ceil() + 1.0;
    let lo = [-margin; 2];
    let hi = [grid.width() as f64 + margin, grid.height() as f64 + margin];
    path.len() >= 2
        && path.iter().flatten().all(|v| v.is_finite())
        && path.windows(2).all(|w| {
            clip(cells(w[0]), cells(w[1]), lo, hi).is_none_or(|(a, b)| {
                cells_on_segment(a, b, |x, y| cell_is_safe(grid, x, y, robot_radius_m))
            })
        })
}

/// The part of the segment `a`-`b` inside the box `lo`-`hi` (Liang and Barsky), if any.
fn clip(a: [f64; 2], b: [f64; 2], lo: [f64; 2], hi: [f64; 2]) -> Option<([f64; 2], [f64; 2])> {
    let d = [b[0] - a[0], b[1] - a[1]];
    let (mut t0, mut t1) = (0.0f64, 1.0f64);
    for k in 0..2 {
        for (p, q) in [(-d[k], a[k] - lo[k]), (d[k], hi[k] - a[k])] {
            if p == 0.0 {
                if q < 0.0 {
                    return None;
                }
            } else if p < 0.0 {
                t0 = t0.max(q / p);
            } else {
                t1 = t1.min(q / p);
            }
        }
    }
    let at = |t: f64| [a[0] + t * d[0], a[1] + t * d[1]];
    (t0 <= t1).then(|| {
        (
            if t0 > 0.0 { at(t0) } else { a },
            if t1 < 1.0 { at(t1) } else { b },
        )
    })
}

/// The course's pass rule for one query, given the planner's path (None: no path found).
pub fn query_passes(
    grid: &Grid,
    robot_radius_m: f64,
    query: &Query,
    path: Option<&[[f64; 2]]>,
) -> bool {
    let goal_cell = grid.cell_of(query.goal[0], query.goal[1]);
    let found = path.filter(|p| {
        p.len() >= 2
            && p.last()
                .is_some_and(|end| grid.cell_of(end[0], end[1]) == goal_cell)
    });
    match found {
        Some(p) => query.should_exist && path_is_safe(grid, robot_radius_m, p),
        None => !query.should_exist,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_course_file_parses() {
        let q = parse(
            "4\n0 0 0 1 1\n0 0 0 3 0\n0.5 0 0 0 1\n0 3 0 0 0\n",
            "convex",
        )
        .unwrap();
        assert_eq!(q.len(), 4);
        assert_eq!(q[2].start, [0.5, 0.0]);
        assert!(q[0].should_exist && !q[1].should_exist);
        // A missing final newline and trailing blank lines are fine.
        assert_eq!(parse("1\n-5 -1 -5 -0.05 0", "f").unwrap().len(), 1);
        assert_eq!(parse("1\n\n-5 -1 -5 -0.05 0\n\n\n", "f").unwrap().len(), 1);
    }

    fn error(text: &str) -> (usize, &'static str, String) {
        match parse(text, "q.txt").unwrap_err() {
            e @ QueriesError::Parse { line, field, .. } => (line, field, e.to_string()),
            e => panic!("{e}"),
        }
    }

    #[test]
    fn bad_lines_name_the_file_line_and_field() {
        let (line, field, text) = error("2\n0 0 1 1 1\n0 0 x 1 1\n");
        assert_eq!((line, field), (3, "goal_x"));
        assert!(text.starts_with("q.txt:3: goal_x: "), "{text}");
        // The course's early convex file lacked a should_exist.
        assert_eq!(error("3\n0 0 0 1 1\n0 0 0 3 0\n0.5 0 0 0\n").0, 4);
        assert_eq!(
            error("3\n0 0 0 1 1\n0 0 0 3 0\n0.5 0 0 0\n").1,
            "should_exist"
        );
        assert_eq!(error("1\n0 0 1 1 0.05\n").1, "should_exist");
        assert_eq!(error("1\n0 0 1 1 1 7\n").1, "should_exist");
        assert_eq!(error("1\n0 0 nan 1 1\n").1, "goal_x");
        assert_eq!(error("two\n").1, "count");
        assert_eq!(error("").1, "count");
        assert_eq!(error("1 2\n0 0 1 1 1\n").1, "count");
        let (line, _, text) = error("3\n0 0 1 1 1\n\n0 0 1 1 1\n");
        assert_eq!(line, 4);
        assert!(text.contains("2 of 3"), "{text}");
        let (line, field, _) = error("1\n0 0 1 1 1\n0 0 1 1 1\n");
        assert_eq!((line, field), (3, "count"));
    }

    fn wall_grid() -> Grid {
        // 20 x 10 cells of 0.05 m, a wall along x = 10.
        let mut g = Grid::new(20, 10, 0.05, [0.0, 0.0]);
        g.cells_mut().fill(-20);
        for y in 0..10 {
            g.set(10, y, 100);
        }
        g
    }

    #[test]
    fn the_cell_test_counts_the_radius_itself() {
        let g = wall_grid();
        assert!(
            !cell_is_safe(&g, 8, 5, 0.1),
            "two cells from the wall: at the radius"
        );
        assert!(cell_is_safe(&g, 7, 5, 0.1));
        assert!(!cell_is_safe(&g, 10, 5, 0.1));
        assert!(
            cell_is_safe(&g, -5, 5, 0.1),
            "off the grid nothing is occupied"
        );
    }

    #[test]
    fn the_pass_rule_follows_the_course() {
        let g = wall_grid();
        let q = |goal: [f64; 2], should_exist| Query {
            start: [0.1, 0.25],
            goal,
            should_exist,
        };
        let short: &[[f64; 2]] = &[[0.1, 0.25], [0.3, 0.25]];
        assert!(query_passes(&g, 0.1, &q([0.3, 0.25], true), Some(short)));
        assert!(!query_passes(&g, 0.1, &q([0.3, 0.25], false), Some(short)));
        assert!(query_passes(&g, 0.1, &q([0.3, 0.25], false), None));
        assert!(!query_passes(&g, 0.1, &q([0.3, 0.25], true), None));
        // Ending in another cell is no path found.
        assert!(!query_passes(&g, 0.1, &q([0.2, 0.25], true), Some(short)));
        assert!(query_passes(&g, 0.1, &q([0.2, 0.25], false), Some(short)));
        // One point is no path.
        assert!(!query_passes(
            &g,
            0.1,
            &q([0.1, 0.25], true),
            Some(&short[..1])
        ));
        // Safe vertices on both sides of the wall, but the segment crosses it.
        let across: &[[f64; 2]] = &[[0.1, 0.25], [0.9, 0.25]];
        assert!(!path_is_safe(&g, 0.1, across));
        assert!(!query_passes(&g, 0.1, &q([0.9, 0.25], true), Some(across)));
        // Far off the grid nothing is occupied (the course's rule), and it costs nothing.
        assert!(path_is_safe(&g, 0.1, &[[-1e12, 0.25], [-1e12, 1e12]]));
        assert!(!path_is_safe(&g, 0.1, &[[-1e12, 0.25], [1e12, 0.25]]));
        assert!(!path_is_safe(&g, 0.1, &[[0.1, 0.25], [f64::NAN, 0.25]]));
    }
}
