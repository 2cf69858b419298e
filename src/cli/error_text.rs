//! An error as one line for people: the chain of causes joined by ": ", each said once.
//!
//! Error types here and in the crates we use do not agree on whether a message repeats its
//! cause (`cannot read x: No such file or directory`, whose source is that same io error),
//! so anyhow's `{:#}` prints such a cause twice. A cause whose text the message before it
//! already holds adds nothing, and is left out.

/// `e` and its causes, outermost first, each cause once.
pub fn error_text(e: &anyhow::Error) -> String {
    let mut text = String::new();
    let mut previous = String::new();
    for cause in e.chain() {
        let message = cause.to_string();
        if message.is_empty() || previous.contains(&message) {
            continue;
        }
        if !text.is_empty() {
            text.push_str(": ");
        }
        text.push_str(&message);
        previous = message;
    }
    text
}

#[cfg(test)]
mod tests {
    use super::*;
    use anyhow::Context;

    /// Like many error types: the message repeats the source, which it also reports.
    #[derive(Debug)]
    struct ReadError {
        path: String,
        source: std::io::Error,
    }

    impl std::fmt::Display for ReadError {
        fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
            write!(f, "cannot read {}: {}", self.path, self.source)
        }
    }

    impl std::error::Error for ReadError {
        fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
            Some(&self.source)
        }
    }

    fn not_found() -> std::io::Error {
        std::io::Error::from_raw_os_error(libc::ENOENT)
    }

    #[test]
    fn a_cause_the_message_already_says_is_printed_once() {
        let e = anyhow::Error::new(ReadError {
            path: "map.pgm".into(),
            source: not_found(),
        });
        assert_eq!(
            error_text(&e),
            "cannot read map.pgm: No such file or directory (os error 2)"
        );
        // What anyhow alone prints, for the record.
        assert_eq!(
            format!("{e:#}"),
            "cannot read map.pgm: No such file or directory (os error 2): \
             No such file or directory (os error 2)"
        );
    }

    #[test]
    fn distinct_causes_are_all_kept_in_order() {
        let e = Err::<(), _>(not_found())
            .context("loading the world")
            .context("sim explore")
            .unwrap_err();
        assert_eq!(
            error_text(&e),
            "sim explore: loading the world: No such file or directory (os error 2)"
        );
    }
}
