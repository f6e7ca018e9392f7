//! The `top` screen (ratatui): services, topics, controller (mode, history, error
//! sparklines), plant watchdog and frames.

use super::model::Snapshot;
use ratatui::Frame;
use ratatui::layout::{Constraint, Layout};
use ratatui::style::{Modifier, Style};
use ratatui::text::Line;
use ratatui::widgets::{Block, Paragraph, Row, Sparkline, Table};

fn opt(v: Option<f64>, digits: usize) -> String {
    v.map_or("-".into(), |x| format!("{x:.digits$}"))
}

/// Draws one snapshot.
pub fn draw(f: &mut Frame, s: &Snapshot) {
    let [head, services, topics, controller, sparks] = Layout::vertical([
        Constraint::Length(1),
        Constraint::Length(s.services.len() as u16 + 3),
        Constraint::Length(s.topics.len() as u16 + 3),
        Constraint::Length(5),
        Constraint::Min(4),
    ])
    .areas(f.area());
    let state = if s.run_live { "live" } else { "RUN ENDED" };
    f.render_widget(
        Paragraph::new(Line::from(format!(
            "keepsight top  run {}  {} ({})  {state}  q: quit",
            s.run_id, s.scenario, s.timing
        )))
        .style(Style::new().add_modifier(Modifier::BOLD)),
        head,
    );
    let bold = Style::new().add_modifier(Modifier::BOLD);
    let rows = s.services.iter().map(|r| {
        Row::new(vec![
            r.name.clone(),
            r.pid.map_or("-".into(), |p| p.to_string()),
            r.state.clone(),
            opt(r.cpu_percent, 1),
            r.rss_kib
                .map_or("-".into(), |k| format!("{:.1}", k as f64 / 1024.0)),
            r.restarts.to_string(),
        ])
    });
    f.render_widget(
        Table::new(
            rows,
            [
                Constraint::Length(16),
                Constraint::Length(9),
                Constraint::Length(11),
                Constraint::Length(7),
                Constraint::Length(9),
                Constraint::Length(9),
            ],
        )
        .header(Row::new(["SERVICE", "PID", "STATE", "CPU %", "RSS MiB", "RESTARTS"]).style(bold))
        .block(Block::bordered().title("services")),
        services,
    );
    let rows = s.topics.iter().map(|t| {
        Row::new(vec![
            t.topic.to_owned(),
            opt(t.rate_hz, 1),
            t.hop.to_owned(),
            opt(t.latency_p50_ms, 2),
            opt(t.latency_p99_ms, 2),
        ])
    });
    f.render_widget(
        Table::new(
            rows,
            [
                Constraint::Length(16),
                Constraint::Length(9),
                Constraint::Length(17),
                Constraint::Length(9),
                Constraint::Length(9),
            ],
        )
        .header(Row::new(["TOPIC", "RATE Hz", "HOP", "p50 ms", "p99 ms"]).style(bold))
        .block(Block::bordered().title("topics")),
        topics,
    );
    let c = &s.controller;
    let history: Vec<String> = c
        .mode_history
        .iter()
        .map(|m| format!("{:.1}s {}", m.at_s, m.mode))
        .collect();
    let text = vec![
        Line::from(format!(
            "mode {}  goal reached {}  e_r {} m  e_theta {} deg",
            c.mode.as_deref().unwrap_or("-"),
            c.goal_reached,
            opt(c.e_r_m, 3),
            opt(c.e_theta_rad.map(f64::to_degrees), 2),
        )),
        Line::from(format!("modes: {}", history.join(" -> "))),
        Line::from(format!(
            "plant watchdog {}  frames captured {}  skipped by the estimator {}",
            s.plant_watchdog.as_deref().unwrap_or("-"),
            s.frames.captured,
            s.frames.dropped
        )),
    ];
    f.render_widget(
        Paragraph::new(text).block(Block::bordered().title("controller")),
        controller,
    );
    let [left, right] =
        Layout::horizontal([Constraint::Percentage(50), Constraint::Percentage(50)]).areas(sparks);
    let scaled = |h: &[f64]| -> Vec<u64> { h.iter().map(|x| (x.abs() * 1000.0) as u64).collect() };
    f.render_widget(
        Sparkline::default()
            .block(Block::bordered().title("|e_r|"))
            .data(scaled(&c.e_r_history_m)),
        left,
    );
    f.render_widget(
        Sparkline::default()
            .block(Block::bordered().title("|e_theta|"))
            .data(scaled(&c.e_theta_history_rad)),
        right,
    );
}
