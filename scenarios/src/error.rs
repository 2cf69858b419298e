//! The one error type of the scenarios: what was refused or went wrong, with the reason of
//! the layer below kept as its source (so `{:#}` in the binary prints the whole chain).

/// An error of a layer below, whatever its type.
pub type BoxError = Box<dyn std::error::Error + Send + Sync + 'static>;

#[derive(Debug, thiserror::Error)]
pub enum ScenarioError {
    /// Parameters the scenario cannot run with (a bad route, zero trials, ...).
    #[error("{0}")]
    Invalid(String),
    /// The run ended without what it is scored on (no ground truth, no map, ...).
    #[error("{0}")]
    Missing(String),
    /// A step failed; `what` says which, `source` why.
    #[error("{what}")]
    Failed {
        what: String,
        #[source]
        source: BoxError,
    },
    #[error(transparent)]
    Bus(#[from] mbot_runtime::BusError),
    #[error(transparent)]
    Executor(#[from] mbot_runtime::executor::ExecutorError),
    #[error(transparent)]
    Config(#[from] mbot_runtime::config::ConfigError),
    #[error(transparent)]
    Wire(#[from] mbot_actors::mapping::WireError),
    #[error(transparent)]
    MapFile(#[from] mbot_maps::MapFileError),
    #[error(transparent)]
    Viz(#[from] mbot_viz::VizError),
}

/// `Result` with a [`ScenarioError`].
pub type Result<T, E = ScenarioError> = std::result::Result<T, E>;

/// Says which step failed, as `anyhow::Context` does, for any error and for a missing value.
pub trait Context<T> {
    fn context(self, what: impl Into<String>) -> Result<T>;
    fn with_context<S: Into<String>>(self, what: impl FnOnce() -> S) -> Result<T>;
}

impl<T, E: std::error::Error + Send + Sync + 'static> Context<T> for std::result::Result<T, E> {
    fn context(self, what: impl Into<String>) -> Result<T> {
        self.map_err(|e| ScenarioError::Failed {
            what: what.into(),
            source: Box::new(e),
        })
    }

    fn with_context<S: Into<String>>(self, what: impl FnOnce() -> S) -> Result<T> {
        self.map_err(|e| ScenarioError::Failed {
            what: what().into(),
            source: Box::new(e),
        })
    }
}

impl<T> Context<T> for Option<T> {
    fn context(self, what: impl Into<String>) -> Result<T> {
        self.ok_or_else(|| ScenarioError::Missing(what.into()))
    }

    fn with_context<S: Into<String>>(self, what: impl FnOnce() -> S) -> Result<T> {
        self.ok_or_else(|| ScenarioError::Missing(what().into()))
    }
}

impl From<mbot_runtime::config::Invalid> for ScenarioError {
    fn from(e: mbot_runtime::config::Invalid) -> Self {
        ScenarioError::Invalid(format!("{}: {}", e.key, e.message))
    }
}

/// Refuses parameters: `Err(ScenarioError::Invalid(format!(...)))`.
macro_rules! invalid {
    ($($arg:tt)*) => {
        return Err($crate::ScenarioError::Invalid(format!($($arg)*)))
    };
}
pub(crate) use invalid;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_failed_step_names_itself_and_keeps_its_reason() {
        let io = std::io::Error::other("disk full");
        let err = Err::<(), _>(io).context("writing the map").unwrap_err();
        assert_eq!(err.to_string(), "writing the map");
        let source = std::error::Error::source(&err).map(ToString::to_string);
        assert_eq!(source.as_deref(), Some("disk full"));
        let missing = None::<u8>.context("no ground truth").unwrap_err();
        assert!(matches!(missing, ScenarioError::Missing(m) if m == "no ground truth"));
    }
}
