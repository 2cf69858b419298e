//! The screen of `mbot monitor top`, drawn from a [`Model`] alone.

use super::map_view::MapWidget;
use super::model::{executor_rate_hz, DaemonProcess, Model};
use mbot_runtime::msg::{ExplorationState, LocalizationState};
use ratatui::layout::{Constraint, Layout, Rect};
use ratatui::style::{Color, Modifier, Style};
use ratatui::text::{Line, Span};
use ratatui::widgets::{Block, Paragraph};
use ratatui::Frame;

/// Executors listed at most; more are cut (a schedule rarely has more than a few).
const MAX_EXECUTOR_ROWS: u16 = 8;
const TOPICS_WIDTH: u16 = 38;
const ROBOT_WIDTH: u16 = 30;

const QUIET: Style = Style::new().fg(Color::Yellow);
const GONE: Style = Style::new().fg(Color::Red).add_modifier(Modifier::BOLD);
const HEADER: Style = Style::new().add_modifier(Modifier::BOLD);

/// Draws the whole screen; `interactive` adds the keys that quit.
pub fn render(frame: &mut Frame, model: &Model, now_ns: u64, interactive: bool) {
    let executor_rows = model
        .executors
        .len()
        .clamp(1, usize::from(MAX_EXECUTOR_ROWS)) as u16;
    let [status, executors, rest] = Layout::vertical([
        Constraint::Length(1),
        Constraint::Length(executor_rows + 3),
        Constraint::Min(0),
    ])
    .areas(frame.area());
    let [topics, robot, map] = Layout::horizontal([
        Constraint::Length(TOPICS_WIDTH),
        Constraint::Length(ROBOT_WIDTH),
        Constraint::Min(0),
    ])
    .areas(rest);
    frame.render_widget(status_line(model, now_ns, interactive), status);
    frame.render_widget(executor_table(model, now_ns), executors);
    frame.render_widget(topic_list(model, now_ns), topics);
    frame.render_widget(robot_panel(model, now_ns), robot);
    render_map(frame, model, now_ns, map);
}

fn status_line(model: &Model, now_ns: u64, interactive: bool) -> Line<'static> {
    let watched_s = now_ns.saturating_sub(model.attached_ns) as f64 / 1e9;
    let mut spans = vec![Span::styled(
        format!("mbot top  robot {}  ", model.robot),
        HEADER,
    )];
    match (model.daemon, model.daemon_quiet_s(now_ns)) {
        (DaemonProcess::Gone, _) => {
            spans.push(Span::styled("DAEMON GONE: its process stopped", GONE));
        }
        (DaemonProcess::Running { pid }, Some(quiet_s)) => spans.push(Span::styled(
            format!("daemon pid {pid} QUIET: no executor report for {quiet_s:.1} s"),
            QUIET,
        )),
        (DaemonProcess::Running { pid }, None) => {
            spans.push(Span::raw(format!("daemon pid {pid}")))
        }
    }
    spans.push(Span::raw(format!("  watched {watched_s:.1} s")));
    if interactive {
        spans.push(Span::raw("  q quits"));
    }
    Line::from(spans)
}

fn executor_table(model: &Model, now_ns: u64) -> Paragraph<'static> {
    let us = |ns: u64| ns as f64 / 1e3;
    let mut lines = vec![Line::styled(
        format!(
            "{:<12} {:<10} {:>8} {:>10} {:>10} {:>11} {:>11} {:>7} {:>5}",
            "executor",
            "trigger",
            "rate_hz",
            "run_p50_us",
            "run_p99_us",
            "late_p99_us",
            "late_max_us",
            "missed",
            "fail"
        ),
        HEADER,
    )];
    for seen in model
        .executors
        .values()
        .take(usize::from(MAX_EXECUTOR_ROWS))
    {
        let s = &seen.value;
        let row = format!(
            "{:<12} {:<10} {:>8.1} {:>10.1} {:>10.1} {:>11.1} {:>11.1} {:>7} {:>5}",
            s.name(),
            s.trigger_kind().map_or("?", |t| t.as_str()),
            executor_rate_hz(s),
            us(s.run_p50_ns),
            us(s.run_p99_ns),
            us(s.late_p99_ns),
            us(s.late_max_ns),
            s.total_missed,
            s.total_failures
        );
        lines.push(if model.executor_quiet(seen, now_ns) {
            // How long: the top line says, for the daemon as a whole.
            Line::styled(row + " quiet", QUIET)
        } else {
            Line::raw(row)
        });
    }
    if model.executors.is_empty() {
        lines.push(Line::styled("no executor report yet", QUIET));
    }
    Paragraph::new(lines).block(Block::bordered().title(" executors "))
}

fn topic_list(model: &Model, now_ns: u64) -> Paragraph<'static> {
    let mut lines = vec![Line::styled(
        format!("{:<15} {:>7} {:>6}", "topic", "rate_hz", "last_s"),
        HEADER,
    )];
    for topic in &model.topics {
        let line = match topic.age_s(now_ns) {
            None => Line::raw(format!("{:<15} {:>7} {:>6}", topic.name, "-", "-")),
            Some(age_s) => {
                let rate_hz = topic.rate_hz(now_ns, model.attached_ns, model.window_ns);
                let text = format!("{:<15} {:>7.1} {:>6.1}", topic.name, rate_hz, age_s);
                if topic.is_quiet(now_ns, model.window_ns) {
                    Line::from(vec![
                        Span::styled(text, QUIET),
                        Span::styled(" quiet", QUIET),
                    ])
                } else {
                    Line::raw(text)
                }
            }
        };
        lines.push(line);
    }
    Paragraph::new(lines).block(Block::bordered().title(" topics "))
}

fn robot_panel(model: &Model, now_ns: u64) -> Paragraph<'static> {
    let mut lines = Vec::new();
    let quiet = |age_s: f64| age_s * 1e9 >= model.window_ns as f64;
    match &model.pose {
        Some(seen) => {
            let p = &seen.value;
            lines.push(Line::styled("pose", HEADER));
            lines.push(Line::raw(format!(" x_m        {:>9.3}", p.x_m)));
            lines.push(Line::raw(format!(" y_m        {:>9.3}", p.y_m)));
            lines.push(Line::raw(format!(" theta_rad  {:>9.3}", p.theta_rad)));
            let age_s = seen.age_s(now_ns);
            let age = format!(" age_s      {age_s:>9.1}");
            lines.push(if quiet(age_s) {
                Line::styled(age + " quiet", QUIET)
            } else {
                Line::raw(age)
            });
        }
        None => lines.push(Line::styled("pose: none yet", QUIET)),
    }
    lines.push(Line::raw(""));
    match &model.localization {
        Some(seen) => {
            let s = &seen.value;
            lines.push(Line::styled("localization", HEADER));
            lines.push(state_line(
                s.state().map_or("?", LocalizationState::as_str),
                quiet(seen.age_s(now_ns)),
            ));
            lines.push(Line::raw(format!(" spread_m   {:>9.3}", s.spread_m)));
            lines.push(Line::raw(format!(" particles  {:>9}", s.particles)));
        }
        None => lines.push(Line::raw("localization: -")),
    }
    lines.push(Line::raw(""));
    match &model.exploration {
        Some(seen) => {
            let s = &seen.value;
            lines.push(Line::styled("exploration", HEADER));
            lines.push(state_line(
                s.state().map_or("?", ExplorationState::as_str),
                quiet(seen.age_s(now_ns)),
            ));
            lines.push(Line::raw(format!(" frontiers  {:>9}", s.frontiers)));
            lines.push(Line::raw(format!(" targets    {:>9}", s.targets)));
        }
        None => lines.push(Line::raw("exploration: -")),
    }
    Paragraph::new(lines).block(Block::bordered().title(" robot "))
}

fn state_line(state: &str, quiet: bool) -> Line<'static> {
    if quiet {
        Line::styled(format!(" {state} (quiet)"), QUIET)
    } else {
        Line::raw(format!(" {state}"))
    }
}

fn render_map(frame: &mut Frame, model: &Model, now_ns: u64, area: Rect) {
    let Some(seen) = &model.map else {
        let why = model.map_problem.as_deref().unwrap_or("no map yet");
        let text = Paragraph::new(Line::styled(why.to_string(), QUIET));
        frame.render_widget(text.block(Block::bordered().title(" map ")), area);
        return;
    };
    let m = &seen.value;
    let mut title = format!(
        " map {}x{} {:.2} m ",
        m.source_width, m.source_height, m.source_resolution_m
    );
    if model.map_problem.is_some() {
        title.push_str("refused ");
    } else if seen.age_s(now_ns) * 1e9 >= model.window_ns as f64 {
        title.push_str("quiet ");
    }
    let block = Block::bordered().title(title);
    let mut inner = block.inner(area);
    frame.render_widget(block, area);
    if let Some(why) = &model.map_problem {
        // The last good map stays, below why the newest was refused.
        let [note, rest] =
            Layout::vertical([Constraint::Length(1), Constraint::Min(0)]).areas(inner);
        frame.render_widget(Line::styled(format!("refused: {why}"), QUIET), note);
        inner = rest;
    }
    let robot = model
        .pose
        .as_ref()
        .map(|p| (p.value.x_m, p.value.y_m, p.value.theta_rad));
    let target = model
        .exploration
        .as_ref()
        .filter(|e| {
            matches!(
                e.value.state(),
                Some(ExplorationState::ExploringMap | ExplorationState::ReturningHome)
            )
        })
        .map(|e| (f64::from(e.value.target_x_m), f64::from(e.value.target_y_m)));
    frame.render_widget(
        MapWidget {
            map: m,
            robot,
            target,
        },
        inner,
    );
}
