//! Progress of long work (sweeps, replays, benchmark rounds, scenario trials), on stderr and
//! only when stderr is a terminal: piped output, `--json` and tests see nothing of it.

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use std::io::IsTerminal;

/// A bar of `len` steps of `unit` ("s", "samples", "runs"), labelled `what`.
pub fn bar(what: &str, len: u64, unit: &str) -> ProgressBar {
    let bar = ProgressBar::with_draw_target(Some(len), target());
    let template =
        format!("{{msg}} [{{bar:30}}] {{pos}}/{{len}} {unit} ({{elapsed}}, eta {{eta}})");
    if let Ok(style) = ProgressStyle::with_template(&template) {
        bar.set_style(style.progress_chars("=> "));
    }
    bar.set_message(what.to_string());
    bar
}

fn target() -> ProgressDrawTarget {
    if std::io::stderr().is_terminal() {
        ProgressDrawTarget::stderr()
    } else {
        ProgressDrawTarget::hidden()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_bar_counts_its_steps_even_when_hidden() {
        let b = bar("sweep", 10, "steps");
        b.inc(3);
        b.inc(4);
        assert_eq!((b.position(), b.length()), (7, Some(10)));
        b.finish_and_clear();
    }
}
