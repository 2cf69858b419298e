//! The screen drawn from a model of known values into ratatui's test backend.

use super::map_view::{FREE, OCCUPIED, TARGET};
use super::minimap::tests::grid;
use super::model::tests::stats;
use super::model::{DaemonProcess, Model};
use super::view;
use mbot_runtime::msg::{
    ExplorationState, ExplorationStatus, LocalizationState, LocalizationStatus, Pose2D, TriggerKind,
};
use mbot_runtime::topics;
use ratatui::backend::TestBackend;
use ratatui::Terminal;

const S: u64 = 1_000_000_000;
const MS: u64 = 1_000_000;
const NOW_NS: u64 = 10 * S;
/// Where the topics panel ends and the map panel starts (see the view's widths).
const TOPICS_END: usize = 38;
const MAP_START: usize = 68;

fn known_model() -> Model {
    let mut m = Model::new("bot7", DaemonProcess::Running { pid: 4242 }, 0, 2 * S);
    let mut control = stats("control", 50, 3);
    control.trigger = TriggerKind::FixedRate as u32;
    control.run_p50_ns = 45_100;
    control.run_p99_ns = 80_200;
    control.late_p99_ns = 60_000;
    control.late_max_ns = 123_400;
    let mut slam = stats("slam", 8, 0);
    slam.trigger = TriggerKind::OnMessage as u32;
    slam.total_failures = 2;
    m.executor_stats(&control, NOW_NS - 300 * MS);
    m.executor_stats(&slam, NOW_NS - 300 * MS);
    let scan = topics::ALL.iter().position(|t| t.name == "scan").unwrap();
    // 10 Hz over the last 2 s, polled every 100 ms.
    for i in (0..20).rev() {
        m.topic_samples(scan, 1, NOW_NS - i * 100 * MS);
    }
    let pose = topics::ALL.iter().position(|t| t.name == "pose").unwrap();
    m.topic_samples(pose, 5, 4 * S);
    m.map(&walled_room(), NOW_NS - S);
    m.pose(
        &Pose2D {
            x_m: 1.5,
            y_m: 0.3,
            theta_rad: 0.1,
            ..Default::default()
        },
        4 * S,
    );
    m.localization(
        &LocalizationStatus {
            state: LocalizationState::Converged as u32,
            spread_m: 0.042,
            particles: 500,
            ..Default::default()
        },
        NOW_NS,
    );
    m.exploration(
        &ExplorationStatus {
            state: ExplorationState::ExploringMap as u32,
            frontiers: 6,
            targets: 2,
            target_x_m: 0.5,
            target_y_m: 0.3,
            ..Default::default()
        },
        NOW_NS,
    );
    m
}

/// A 2 m x 1 m room: walls around, free inside (the robot stands in its right half, low).
fn walled_room() -> mbot_maps::Grid {
    let mut room = grid(20, 10, 0.1, -40);
    for y in 0..10 {
        for x in 0..20 {
            if x == 0 || x == 19 || y == 0 || y == 9 {
                room.set(x, y, 90);
            }
        }
    }
    room
}

/// The screen as rows of characters.
fn draw(model: &Model, cols: u16, rows: u16) -> Vec<Vec<char>> {
    let mut terminal = Terminal::new(TestBackend::new(cols, rows)).unwrap();
    terminal
        .draw(|frame| view::render(frame, model, NOW_NS, false))
        .unwrap();
    let buffer = terminal.backend().buffer();
    (0..rows)
        .map(|y| {
            (0..cols)
                .map(|x| buffer[(x, y)].symbol().chars().next().unwrap_or(' '))
                .collect()
        })
        .collect()
}

fn text(row: &[char]) -> String {
    row.iter().collect()
}

/// The words of the first row containing `word`, borders left out.
fn row_words(screen: &[Vec<char>], word: &str) -> Vec<String> {
    let row = screen
        .iter()
        .map(|r| text(r))
        .find(|r| r.split_whitespace().any(|w| w.trim_matches('│') == word))
        .unwrap_or_else(|| panic!("no row with {word}"));
    row.split(['│', ' '])
        .filter(|w| !w.is_empty())
        .map(String::from)
        .collect()
}

#[test]
fn executors_show_their_rate_times_and_misses_as_formatted() {
    let screen = draw(&known_model(), 100, 30);
    assert_eq!(
        row_words(&screen, "control"),
        [
            "control",
            "fixed_rate",
            "50.0",
            "45.1",
            "80.2",
            "60.0",
            "123.4",
            "3",
            "0"
        ]
    );
    let slam = row_words(&screen, "slam");
    assert_eq!(&slam[..3], ["slam", "on_message", "8.0"]);
    assert_eq!(&slam[7..], ["0", "2"]);
    let status = text(&screen[0]);
    assert!(
        status.contains("robot bot7") && status.contains("daemon pid 4242"),
        "{status}"
    );
    assert!(!status.contains("QUIET"), "{status}");
}

#[test]
fn topics_show_their_rates_and_the_quiet_ones() {
    let screen = draw(&known_model(), 100, 30);
    let topic_rows: Vec<String> = screen.iter().map(|r| text(&r[..TOPICS_END])).collect();
    let find = |name: &str| {
        topic_rows
            .iter()
            .find(|r| r.trim_start_matches('│').starts_with(&format!("{name} ")))
            .unwrap_or_else(|| panic!("no {name} row in {topic_rows:#?}"))
            .clone()
    };
    let scan: Vec<_> = find("scan").split_whitespace().map(String::from).collect();
    assert_eq!(scan[1..3], ["10.0", "0.0"], "{scan:?}");
    let pose = find("pose");
    assert!(
        pose.contains(" 0.0 ") && pose.contains("6.0") && pose.contains("quiet"),
        "{pose}"
    );
    let imu = find("imu");
    assert_eq!(
        imu.split_whitespace().filter(|w| *w == "-").count(),
        2,
        "{imu}"
    );
}

#[test]
fn the_pose_and_states_are_shown() {
    let screen = draw(&known_model(), 100, 30);
    let robot: String = screen
        .iter()
        .map(|r| text(&r[TOPICS_END..MAP_START]) + "\n")
        .collect();
    for expected in [
        "x_m            1.500",
        "y_m            0.300",
        "theta_rad      0.100",
        "CONVERGED",
        "spread_m       0.042",
        "EXPLORING_MAP",
        "frontiers          6",
    ] {
        assert!(robot.contains(expected), "{expected} missing in\n{robot}");
    }
    // The pose is 6 s old (over the 2 s window): it is marked.
    assert!(robot.contains("age_s            6.0 quiet"), "{robot}");
}

#[test]
fn the_map_is_drawn_with_the_robot_where_it_is() {
    let screen = draw(&known_model(), 100, 30);
    // The panel's rows 6 to 29, inside its border.
    let map: Vec<&[char]> = screen[7..29]
        .iter()
        .map(|r| &r[MAP_START + 1..r.len() - 1])
        .collect();
    let title = text(&screen[6]);
    assert!(title.contains(" map 20x10 0.10 m ─"), "{title}");
    let (ry, rx) = map
        .iter()
        .enumerate()
        .find_map(|(y, r)| r.iter().position(|&c| c == '>').map(|x| (y, x)))
        .expect("the robot marker");
    let row = map[ry];
    // The room's outer walls, found from the robot's row and column.
    let left = row.iter().position(|&c| c == '#').expect("a wall left");
    let right = row.iter().rposition(|&c| c == '#').expect("a wall right");
    let up = (0..ry).find(|&y| map[y][rx] == '#').expect("a wall above");
    let down = (ry + 1..map.len())
        .rfind(|&y| map[y][rx] == '#')
        .expect("a wall below");
    assert!(
        right - left > 20 && down - up > 4,
        "{left} {right} {up} {down}"
    );
    // The robot three quarters of the way across (1.5 of 2 m) and 0.7 of the way down
    // (0.3 of 1 m, y up): the map is neither mirrored nor upside down. The target is a
    // quarter of the way across, on the robot's row.
    let across = |x: usize| (x - left) as f64 / (right - left) as f64;
    let down_from_top = (ry - up) as f64 / (down - up) as f64;
    assert!((across(rx) - 0.75).abs() < 0.06, "{}", text(row));
    assert!((down_from_top - 0.7).abs() < 0.15, "rows {up} {ry} {down}");
    let target = row.iter().position(|&c| c == TARGET).expect("the target");
    assert!((across(target) - 0.25).abs() < 0.06, "{}", text(row));
    // The walls close the room on every side, free space inside, nothing drawn beyond.
    for (y, r) in map.iter().enumerate() {
        for (x, &c) in r.iter().enumerate() {
            let inside = (left..=right).contains(&x) && (up..=down).contains(&y);
            let edge = x == left || x == right || y == up || y == down;
            if !inside {
                assert_eq!(c, ' ', "drawn outside the room at ({x}, {y})");
            } else if edge {
                assert_eq!(c, OCCUPIED, "a gap in the wall at ({x}, {y})");
            } else if (x, y) != (rx, ry) && (x, y) != (target, ry) {
                assert!(c == FREE || c == OCCUPIED, "{c} at ({x}, {y})");
            }
        }
    }
    // Inside the walls (0.1 m thick, they span up to two columns here), all is free.
    let free = row[left + 3..=right - 3]
        .iter()
        .filter(|&&c| c == FREE)
        .count();
    assert_eq!(free, right - left - 5 - 2, "{}", text(row));
}

#[test]
fn a_daemon_gone_or_quiet_and_a_missing_map_are_told() {
    let mut m = Model::new("bot7", DaemonProcess::Running { pid: 1 }, 0, 2 * S);
    let screen = draw(&m, 100, 30);
    let status = text(&screen[0]);
    assert!(
        status.contains("QUIET: no executor report for 10.0 s"),
        "{status}"
    );
    let all: String = screen.iter().map(|r| text(r) + "\n").collect();
    assert!(
        all.contains("no executor report yet") && all.contains("no map yet"),
        "{all}"
    );
    assert!(all.contains("pose: none yet"), "{all}");
    // An executor that reported 8 s ago, every second before: quiet, and so the daemon.
    m.executor_stats(&stats("control", 50, 0), 2 * S);
    let screen = draw(&m, 100, 30);
    assert!(text(&screen[0]).contains("QUIET: no executor report for 8.0 s"));
    assert_eq!(row_words(&screen, "control").last().unwrap(), "quiet");
    m.executor_stats(&stats("control", 50, 0), NOW_NS - S);
    let screen = draw(&m, 100, 30);
    assert!(!text(&screen[0]).contains("QUIET"));
    assert_eq!(row_words(&screen, "control").last().unwrap(), "0");
    // A map 8 s old: quiet; then a refused one: told why.
    let map_title = |m: &Model| {
        let screen = draw(m, 100, 30);
        screen
            .iter()
            .map(|r| text(r))
            .find(|r| r.contains(" map "))
            .unwrap()
    };
    m.map(&grid(20, 10, 0.1, -40), 2 * S);
    let title = map_title(&m);
    assert!(title.contains(" map 20x10 0.10 m quiet "), "{title}");
    m.map_refused("tile (3, 0) outside".into());
    let title = map_title(&m);
    assert!(title.contains(" map 20x10 0.10 m refused "), "{title}");
    let screen: String = draw(&m, 100, 30).iter().map(|r| text(r) + "\n").collect();
    assert!(screen.contains("refused: tile (3, 0) outside"), "{screen}");
    m.daemon = DaemonProcess::Gone;
    let status = text(&draw(&m, 100, 30)[0]);
    assert!(status.contains("DAEMON GONE"), "{status}");
}

#[test]
fn a_small_terminal_is_drawn_without_panicking() {
    let m = known_model();
    for (cols, rows) in [(1, 1), (20, 5), (40, 12), (300, 80)] {
        let screen = draw(&m, cols, rows);
        assert_eq!(screen.len(), usize::from(rows));
    }
}
