//! `keepsight top`: a terminal view of a live run, or (`--once --json`) one snapshot.
//!
//! The terminal is restored however `top` ends: `q`/Esc/Ctrl-C, SIGINT, SIGTERM or SIGHUP
//! (latched, then the loop ends and restores), and a panic (ratatui's panic hook restores
//! before the message is printed).

pub mod model;
pub mod view;

use crate::error::LiveError;
use crate::observer::Observer;
use crate::tap::TopicTap;
use keepsight_ipc::signals;
use keepsight_msgs::topics;
use model::{Snapshot, TopModel};
use ratatui::crossterm::event::{self, Event, KeyCode, KeyEventKind, KeyModifiers};
use std::time::{Duration, Instant};

/// How often the subscribers are drained.
const POLL: Duration = Duration::from_millis(20);
/// How often the screen is redrawn.
const REDRAW: Duration = Duration::from_millis(250);

/// Every pipeline topic, subscribed.
pub struct Taps(Vec<TopicTap>);

impl Taps {
    /// Subscribes every topic.
    pub fn open(observer: &Observer) -> Result<Taps, LiveError> {
        topics::all()
            .into_iter()
            .map(|t| TopicTap::open(observer, t.id))
            .collect::<Result<Vec<_>, _>>()
            .map(Taps)
    }

    /// Folds everything queued into `model`.
    pub fn drain_into(&self, model: &mut TopModel) -> Result<(), LiveError> {
        for tap in &self.0 {
            let id = tap.id();
            tap.drain(|v| model.on_message(id, &v))?;
        }
        Ok(())
    }
}

fn snapshot(
    observer: &Observer,
    model: &mut TopModel,
    last: &mut Option<crate::RunInfo>,
) -> Option<Snapshot> {
    let live = observer.run_live();
    if live && let Some(info) = observer.info() {
        *last = Some(info);
    }
    last.as_ref().map(|info| model.snapshot(info, live))
}

/// Watches for `collect` and returns one snapshot.
pub fn once(observer: &Observer, collect: Duration) -> Result<Snapshot, LiveError> {
    let taps = Taps::open(observer)?;
    let mut model = TopModel::default();
    let mut info = None;
    // A first look, so CPU shares have a start.
    let _ = snapshot(observer, &mut model, &mut info);
    let start = Instant::now();
    while start.elapsed() < collect && !signals::stop_requested() {
        taps.drain_into(&mut model)?;
        std::thread::sleep(POLL);
    }
    taps.drain_into(&mut model)?;
    snapshot(observer, &mut model, &mut info)
        .ok_or_else(|| LiveError::Failed("top: the run's info is unreadable".into()))
}

/// Restores the terminal when dropped (any return, including `?`).
struct TerminalGuard;

impl Drop for TerminalGuard {
    fn drop(&mut self) {
        ratatui::restore();
    }
}

/// The interactive view; returns the exit code (0 for `q`, 128 + the signal for a stop
/// signal).
pub fn interactive(observer: &Observer) -> Result<u8, LiveError> {
    let taps = Taps::open(observer)?;
    let mut model = TopModel::default();
    let mut info = None;
    let mut terminal = ratatui::try_init()
        .map_err(|e| LiveError::Failed(format!("top: cannot use the terminal: {e}")))?;
    let _guard = TerminalGuard;
    let mut last_draw: Option<Instant> = None;
    let mut ended = false;
    loop {
        if let Some(sig) = signals::stop_signal() {
            return Ok(signals::exit_code_for(sig));
        }
        if !ended {
            taps.drain_into(&mut model)?;
        }
        if last_draw.is_none_or(|t| t.elapsed() >= REDRAW) {
            last_draw = Some(Instant::now());
            if let Some(s) = snapshot(observer, &mut model, &mut info) {
                ended = !s.run_live;
                terminal
                    .draw(|f| view::draw(f, &s))
                    .map_err(|e| LiveError::Failed(format!("top: {e}")))?;
            }
        }
        if event::poll(POLL).unwrap_or(false)
            && let Ok(Event::Key(k)) = event::read()
            && k.kind == KeyEventKind::Press
        {
            let ctrl_c =
                k.code == KeyCode::Char('c') && k.modifiers.contains(KeyModifiers::CONTROL);
            if matches!(k.code, KeyCode::Char('q') | KeyCode::Esc) || ctrl_c {
                return Ok(0);
            }
        }
    }
}
