//! Pipeline and scene TOML: serde shapes, semantic checks, errors with file:line:column.

pub mod capture;
pub mod changes;
pub mod pipeline;
pub mod scene;
pub mod source;
pub mod suite;
pub mod sweep;

pub use pipeline::Pipeline;
pub use source::{ConfigError, SourceFile};

/// Pipeline and suite names become file and directory names: letters, digits, '-' and '_'.
pub fn is_valid_name(name: &str) -> bool {
    !name.is_empty() && name.chars().all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_')
}
