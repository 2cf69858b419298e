//! The one shape of a refused value, and the range checks every config and params type
//! writes its rules with.
//!
//! A type says what it accepts by implementing [`Validate`]; a refusal is an [`Invalid`]
//! naming the key (dotted inside the type, `left.slope_fwd`) and the reason. Whoever read
//! the file turns it into an error with the file and line ([`super::ConfigError::Invalid`],
//! or an actor's parameter error), so the rules themselves know nothing of files.

/// A value a config or params type cannot use: which key, and why.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("key '{key}': {message}")]
pub struct Invalid {
    pub key: String,
    pub message: String,
}

impl Invalid {
    pub fn new(key: impl Into<String>, message: impl Into<String>) -> Self {
        Self {
            key: key.into(),
            message: message.into(),
        }
    }

    /// The same refusal seen from the table that holds this one as `prefix`.
    pub fn within(self, prefix: &str) -> Self {
        Self {
            key: format!("{prefix}.{}", self.key),
            ..self
        }
    }
}

/// What a config or params type accepts beyond its types: ranges, orderings, limits.
pub trait Validate {
    fn validate(&self) -> Result<(), Invalid>;
}

/// `v` is a finite number.
pub fn finite(key: &str, v: f64) -> Result<(), Invalid> {
    if v.is_finite() {
        Ok(())
    } else {
        Err(Invalid::new(
            key,
            format!("must be a finite number, got {v}"),
        ))
    }
}

/// `v` is a finite number above zero.
pub fn positive(key: &str, v: f64) -> Result<(), Invalid> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(Invalid::new(
            key,
            format!("must be a positive number, got {v}"),
        ))
    }
}

/// `v` is a finite number, zero or more.
pub fn non_negative(key: &str, v: f64) -> Result<(), Invalid> {
    if v.is_finite() && v >= 0.0 {
        Ok(())
    } else {
        Err(Invalid::new(key, format!("must be 0 or more, got {v}")))
    }
}

/// `v` lies in `[lo, hi]`.
pub fn within(key: &str, v: f64, lo: f64, hi: f64) -> Result<(), Invalid> {
    if v.is_finite() && (lo..=hi).contains(&v) {
        Ok(())
    } else {
        Err(Invalid::new(
            key,
            format!("must be between {lo} and {hi}, got {v}"),
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn range_checks_refuse_nan_infinity_and_out_of_range_with_the_key() {
        assert!(finite("a", 1.0).is_ok() && positive("a", 1e-9).is_ok());
        assert!(non_negative("a", 0.0).is_ok() && within("a", 1.0, 0.0, 1.0).is_ok());
        for (check, v) in [
            (finite as fn(&str, f64) -> Result<(), Invalid>, f64::NAN),
            (finite, f64::INFINITY),
            (positive, 0.0),
            (positive, f64::NAN),
            (non_negative, -1e-9),
            (non_negative, f64::NEG_INFINITY),
        ] {
            assert_eq!(check("k", v).unwrap_err().key, "k", "{v}");
        }
        let e = within("duty", 1.5, 0.0, 1.0).unwrap_err();
        assert_eq!(
            e.to_string(),
            "key 'duty': must be between 0 and 1, got 1.5"
        );
        assert!(within("duty", f64::NAN, 0.0, 1.0).is_err());
    }

    #[test]
    fn a_nested_refusal_names_the_whole_key() {
        let e = positive("slope_fwd", -1.0).unwrap_err().within("left");
        assert_eq!(e.key, "left.slope_fwd");
    }
}
