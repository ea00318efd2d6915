//! Input files in TOML (scenarios, tours): read, and parsed into their
//! strict types, each failure naming the file (and the parser's key and
//! line).

use serde::de::DeserializeOwned;
use std::path::Path;

/// An input file that could not be read or parsed.
#[derive(Debug, thiserror::Error)]
pub enum InputError {
    /// The file could not be read.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// The cause.
        source: std::io::Error,
    },
    /// Not TOML, or a key unknown or of the wrong type.
    #[error("{path}: {message}")]
    Parse {
        /// The file.
        path: String,
        /// The parser's message (names the key and the line).
        message: String,
    },
}

/// The text of `path`.
pub fn read(path: &Path) -> Result<String, InputError> {
    std::fs::read_to_string(path).map_err(|source| InputError::Io { path: path.display().to_string(), source })
}

/// `text` (named `path` in messages) as a `T`.
pub fn parse<T: DeserializeOwned>(text: &str, path: &str) -> Result<T, InputError> {
    toml::from_str(text).map_err(|e| InputError::Parse { path: path.into(), message: e.to_string() })
}
