//! Settings files: the one TOML loader behind every `from_file` of a settings struct
//! (analysis files, trial settings, comparison tolerances).

use crate::error::{Error, Result, SettingsError};
use std::path::Path;

use serde::de::DeserializeOwned;

/// Reads the TOML file `path` into `T` (serde defaults for anything left out). An unreadable
/// file is [`Error::Io`]; a malformed one or an unknown key is [`SettingsError::Toml`], which names
/// the file and `what` and keeps toml's error (with its position) as its source. Callers
/// validate the result.
pub fn read_toml<T: DeserializeOwned>(path: &Path, what: &'static str) -> Result<T> {
    let text = std::fs::read_to_string(path).map_err(|source| Error::Io {
        path: path.to_path_buf(),
        source,
    })?;
    toml::from_str(&text).map_err(|source| {
        SettingsError::Toml {
            path: path.to_path_buf(),
            what,
            source: Box::new(source),
        }
        .into()
    })
}

/// `Ok` for a finite `value > 0`, else [`SettingsError::Invalid`] naming `field`:
/// `must be positive, got <value>`.
pub fn positive(field: &'static str, value: f64) -> Result<()> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(SettingsError::Invalid {
            field,
            reason: format!("must be positive, got {value}"),
        }
        .into())
    }
}

/// `Ok` for a finite `value >= 0`, else [`SettingsError::Invalid`] naming `field`:
/// `must be non-negative, got <value>`.
pub fn non_negative(field: &'static str, value: f64) -> Result<()> {
    if value.is_finite() && value >= 0.0 {
        Ok(())
    } else {
        Err(SettingsError::Invalid {
            field,
            reason: format!("must be non-negative, got {value}"),
        }
        .into())
    }
}
