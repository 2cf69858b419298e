//! Frames drawn off screen at a fixed size and printed as plain text, for scripts and
//! benchmarks: the same screen, refreshed at the same pace, with no terminal.

use super::model::Model;
use super::{view, FrameSize, Screen, Wake};
use ratatui::backend::TestBackend;
use ratatui::buffer::Buffer;
use ratatui::Terminal;
use std::io::Write;
use std::time::Duration;

pub struct PlainFrames {
    terminal: Terminal<TestBackend>,
    /// Frames still to print; none: until stopped.
    remaining: Option<u64>,
    printed: u64,
    text: String,
}

impl PlainFrames {
    pub fn new(size: FrameSize, frames: Option<u64>) -> Self {
        let terminal = match Terminal::new(TestBackend::new(size.cols, size.rows)) {
            Ok(t) => t,
            Err(never) => match never {},
        };
        Self {
            terminal,
            remaining: frames,
            printed: 0,
            text: String::new(),
        }
    }
}

impl Screen for PlainFrames {
    fn draw(&mut self, model: &Model, now_ns: u64) -> anyhow::Result<bool> {
        if self.remaining == Some(0) {
            return Ok(false);
        }
        if let Err(never) = self
            .terminal
            .draw(|frame| view::render(frame, model, now_ns, false))
        {
            match never {}
        }
        self.text.clear();
        if self.printed > 0 {
            // Frames are separated by a blank line.
            self.text.push('\n');
        }
        buffer_text(self.terminal.backend().buffer(), &mut self.text);
        let mut stdout = std::io::stdout().lock();
        stdout.write_all(self.text.as_bytes())?;
        stdout.flush()?;
        self.printed += 1;
        if let Some(n) = &mut self.remaining {
            *n -= 1;
        }
        Ok(self.remaining != Some(0))
    }

    fn wait(&mut self, timeout: Duration) -> anyhow::Result<Wake> {
        std::thread::sleep(timeout);
        Ok(Wake::Timeout)
    }
}

/// The buffer's characters, one line per row, trailing blanks trimmed.
pub fn buffer_text(buffer: &Buffer, out: &mut String) {
    let area = buffer.area;
    for y in area.top()..area.bottom() {
        let start = out.len();
        for x in area.left()..area.right() {
            out.push_str(buffer[(x, y)].symbol());
        }
        let kept = out[start..].trim_end().len();
        out.truncate(start + kept);
        out.push('\n');
    }
}
