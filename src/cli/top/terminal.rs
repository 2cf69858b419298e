//! The interactive screen: raw mode on the alternate screen, q / Esc / Ctrl-C to quit. The
//! terminal is given back as it was however the monitor ends: on return, on error, and on
//! a panic.

use super::model::Model;
use super::{view, Screen, Wake};
use crossterm::event::{self, Event, KeyCode, KeyEventKind, KeyModifiers};
use ratatui::DefaultTerminal;
use std::time::Duration;

pub struct Interactive {
    terminal: DefaultTerminal,
    // Declared last: dropped after the terminal, restoring the modes it ran in.
    _restore: RestoreOnDrop,
}

/// Leaves raw mode and the alternate screen when dropped.
struct RestoreOnDrop;

impl Drop for RestoreOnDrop {
    fn drop(&mut self) {
        restore();
    }
}

fn restore() {
    // Each step is harmless when its mode was never entered; a failure has nowhere better
    // to go than stderr, once the terminal is back.
    if let Err(e) = ratatui::try_restore() {
        eprintln!("cannot restore the terminal: {e}");
    }
    let _ = crossterm::execute!(std::io::stdout(), crossterm::cursor::Show);
}

impl Interactive {
    pub fn enter() -> anyhow::Result<Self> {
        // Armed before raw mode is entered, so a failure halfway still restores. (try_init
        // also hooks panics to restore before the message is printed, or it would be lost
        // on the alternate screen.)
        let restore = RestoreOnDrop;
        let terminal = ratatui::try_init()?;
        Ok(Self {
            terminal,
            _restore: restore,
        })
    }
}

impl Screen for Interactive {
    fn draw(&mut self, model: &Model, now_ns: u64) -> anyhow::Result<bool> {
        self.terminal
            .draw(|frame| view::render(frame, model, now_ns, true))?;
        Ok(true)
    }

    fn wait(&mut self, timeout: Duration) -> anyhow::Result<Wake> {
        if !event::poll(timeout)? {
            return Ok(Wake::Timeout);
        }
        Ok(match event::read()? {
            Event::Key(key) if key.kind == KeyEventKind::Press => match key.code {
                KeyCode::Char('q') | KeyCode::Esc => Wake::Quit,
                KeyCode::Char('c') if key.modifiers.contains(KeyModifiers::CONTROL) => Wake::Quit,
                _ => Wake::Timeout,
            },
            Event::Resize(..) => Wake::Redraw,
            _ => Wake::Timeout,
        })
    }
}
