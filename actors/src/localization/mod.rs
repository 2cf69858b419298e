//! Monte-Carlo localization.
