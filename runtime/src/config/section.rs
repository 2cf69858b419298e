//! A robot config's sections read by the crates that own them.
//!
//! The runtime reads what several crates share (name, geometry, motor calibration) and keeps
//! every other section as written. The crate that uses a section owns its type and reads it
//! with [`RobotConfig::section`]: unknown keys are refused and every error names the file,
//! line and key, exactly as for the sections the runtime reads itself.

use super::{parse_error, ConfigError, RobotConfig, Validate};
use serde::de::{DeserializeOwned, DeserializeSeed, IgnoredAny, MapAccess, Visitor};
use std::marker::PhantomData;
use std::path::{Path, PathBuf};

/// A section of the robot config, `[NAME]`, with the type that reads it.
pub trait RobotSection: DeserializeOwned + Default + Validate {
    const NAME: &'static str;
}

impl RobotConfig {
    /// Section `T::NAME`, or its defaults when the file has none.
    pub fn section<T: RobotSection>(&self) -> Result<T, ConfigError> {
        Ok(self.section_if_present()?.unwrap_or_default())
    }

    /// Section `T::NAME` when the file has one: for sections whose absence means something
    /// (a platform the robot is not).
    pub fn section_if_present<T: RobotSection>(&self) -> Result<Option<T>, ConfigError> {
        let Some(table) = self.sections.get(T::NAME) else {
            return Ok(None);
        };
        let (path, text) = self.text_of(T::NAME, table);
        let value: T = parse_toml_at(&path, &text, &[T::NAME])?.unwrap_or_default();
        value
            .validate()
            .map_err(|e| ConfigError::invalid_at(&path, &text, T::NAME, e))?;
        Ok(Some(value))
    }

    /// The text the section was read from, so errors name its lines; a section made or
    /// changed in code is written out on its own.
    fn text_of(&self, name: &str, table: &toml::Table) -> (PathBuf, String) {
        if let Some(source) = &self.source {
            let in_file: Option<toml::Table> = parse_toml_at(&source.path, &source.text, &[name])
                .ok()
                .flatten();
            // Compared as text: a NaN, which is never equal to itself, is still the same.
            let same = |t: &toml::Table| toml::to_string(t).ok() == toml::to_string(table).ok();
            if in_file.as_ref().is_some_and(same) {
                return (source.path.clone(), source.text.to_string());
            }
        }
        let mut doc = toml::Table::new();
        doc.insert(name.to_string(), toml::Value::Table(table.clone()));
        let path = PathBuf::from(format!("robot config '{}'", self.name));
        (path, toml::to_string(&doc).unwrap_or_default())
    }
}

/// Deserializes the table at `keys` (from the document's root) of TOML `text`, straight from
/// the text, so an error carries the line of the value it is about; `None` when absent.
pub fn parse_toml_at<T: DeserializeOwned>(
    path: &Path,
    text: &str,
    keys: &[&str],
) -> Result<Option<T>, ConfigError> {
    let found = toml::de::Deserializer::parse(text).and_then(|de| {
        At::<T> {
            keys,
            found: PhantomData,
        }
        .deserialize(de)
    });
    found.map_err(|e| parse_error(path, text, &e))
}

/// A seed that walks down `keys` and deserializes what it finds there as `T`, ignoring
/// everything else.
struct At<'k, T> {
    keys: &'k [&'k str],
    found: PhantomData<T>,
}

impl<'de, T: DeserializeOwned> DeserializeSeed<'de> for At<'_, T> {
    type Value = Option<T>;

    fn deserialize<D: serde::Deserializer<'de>>(self, d: D) -> Result<Option<T>, D::Error> {
        if self.keys.is_empty() {
            return T::deserialize(d).map(Some);
        }
        d.deserialize_map(self)
    }
}

impl<'de, T: DeserializeOwned> Visitor<'de> for At<'_, T> {
    type Value = Option<T>;

    fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
        write!(f, "a table holding `{}`", self.keys.join("."))
    }

    fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<Option<T>, A::Error> {
        let mut found = None;
        while let Some(key) = map.next_key::<String>()? {
            if key == self.keys[0] {
                found = map.next_value_seed(At::<T> {
                    keys: &self.keys[1..],
                    found: PhantomData,
                })?;
            } else {
                map.next_value::<IgnoredAny>()?;
            }
        }
        Ok(found)
    }
}

#[cfg(test)]
mod tests {
    use super::super::Invalid;
    use super::*;
    use serde::Deserialize;

    #[derive(Debug, Default, PartialEq, Deserialize)]
    #[serde(deny_unknown_fields, default)]
    struct Gains {
        kp: f64,
        inner: Inner,
    }

    #[derive(Debug, Default, PartialEq, Deserialize)]
    #[serde(deny_unknown_fields, default)]
    struct Inner {
        tau_s: f64,
    }

    impl Validate for Gains {
        fn validate(&self) -> Result<(), Invalid> {
            super::super::check::non_negative("kp", self.kp)?;
            super::super::check::positive("tau_s", self.inner.tau_s + 1.0)
                .map_err(|e| e.within("inner"))
        }
    }

    impl RobotSection for Gains {
        // A section name the file format knows; the type is this test's own.
        const NAME: &'static str = "motion";
    }

    fn robot(text: &str) -> RobotConfig {
        RobotConfig::parse(Path::new("r.toml"), text).unwrap()
    }

    #[test]
    fn a_section_is_read_by_its_type_with_defaults_when_absent() {
        let r = robot("name = \"m\"\n[motion]\nkp = 2.0\n[motion.inner]\ntau_s = 0.5\n");
        let g: Gains = r.section().unwrap();
        assert_eq!((g.kp, g.inner.tau_s), (2.0, 0.5));
        assert_eq!(
            robot("name = \"m\"").section::<Gains>().unwrap(),
            Gains::default()
        );
        assert_eq!(
            robot("name = \"m\"").section_if_present::<Gains>().unwrap(),
            None
        );
    }

    #[test]
    fn unknown_keys_wrong_types_and_bad_values_name_file_line_and_key() {
        let e = robot("name = \"m\"\n[motion]\nkp = 1.0\nkq = 2.0\n")
            .section::<Gains>()
            .unwrap_err();
        assert_eq!((e.line(), e.key()), (Some(4), Some("kq")));
        let e = robot("name = \"m\"\n[motion.inner]\n\ntau_s = \"slow\"\n")
            .section::<Gains>()
            .unwrap_err();
        assert_eq!((e.line(), e.key()), (Some(4), Some("tau_s")));
        let e = robot("name = \"m\"\n[motion]\n\nkp = nan\n")
            .section::<Gains>()
            .unwrap_err();
        assert_eq!((e.line(), e.key()), (Some(4), Some("motion.kp")));
        assert!(
            e.to_string().starts_with("r.toml:4: key 'motion.kp'"),
            "{e}"
        );
    }

    #[test]
    fn a_section_changed_in_code_is_checked_as_it_is_now() {
        let mut r = robot("name = \"m\"\n[motion]\nkp = 1.0\n");
        r.sections
            .get_mut("motion")
            .unwrap()
            .insert("kp".into(), toml::Value::Float(-1.0));
        let e = r.section::<Gains>().unwrap_err();
        assert_eq!(e.key(), Some("motion.kp"));
        assert!(e.to_string().contains("robot config 'm'"), "{e}");
    }
}
