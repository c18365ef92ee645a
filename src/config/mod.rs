//! Pipeline and scene TOML: serde shapes, semantic checks, errors with file:line:column.

pub mod checks;
pub mod pipeline;
pub mod scene;
pub mod source;

pub use pipeline::Pipeline;
pub use source::{ConfigError, SourceFile};
