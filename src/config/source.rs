//! Config text with its path, so every error can point at file:line:column.

use std::ops::Range;
use std::path::{Path, PathBuf};

/// A config error located in its source: `path:line:column: message`, plus the offending
/// line for the terminal.
#[derive(Debug, Clone, thiserror::Error)]
#[error("{}{}: {message}", path.display(), location.map(|(l, c)| format!(":{l}:{c}")).unwrap_or_default())]
pub struct ConfigError {
    pub path: PathBuf,
    /// 1-based line and column.
    pub location: Option<(usize, usize)>,
    pub message: String,
    /// The source line and a caret under the column, when located.
    pub snippet: Option<String>,
}

#[derive(Debug, Clone)]
pub struct SourceFile {
    pub path: PathBuf,
    pub text: String,
}

impl SourceFile {
    pub fn read(path: &Path) -> Result<Self, ConfigError> {
        let text = std::fs::read_to_string(path).map_err(|e| ConfigError {
            path: path.to_owned(),
            location: None,
            message: format!("cannot read the file: {e}"),
            snippet: None,
        })?;
        Ok(SourceFile { path: path.to_owned(), text })
    }

    /// An error at a byte span of this file (None: the whole file).
    pub fn error(&self, span: Option<Range<usize>>, message: impl Into<String>) -> ConfigError {
        let location = span.map(|s| self.line_column(s.start));
        let snippet = location.map(|(line, column)| {
            // Shown as printable text (a tab as `\t`), the caret under the same character.
            let text = self.text.lines().nth(line - 1).unwrap_or("");
            let before: String = text.chars().take(column - 1).collect();
            let caret = crate::text::printable(&before).chars().count();
            format!("{line:>5} | {}\n      | {}^", crate::text::printable(text), " ".repeat(caret))
        });
        ConfigError { path: self.path.clone(), location, message: message.into(), snippet }
    }

    /// Parses TOML into `T`, turning syntax and type errors into located errors. A key an
    /// earlier wespr had is refused with what it became ([`super::changes`]), not as unknown.
    pub fn parse<T: serde::de::DeserializeOwned>(&self) -> Result<T, ConfigError> {
        toml::from_str(&self.text).map_err(|e| match super::changes::first_in(&self.text) {
            Some((change, span)) => self.error(Some(span), change.message()),
            None => self.error(e.span(), e.message().trim().to_owned()),
        })
    }

    fn line_column(&self, offset: usize) -> (usize, usize) {
        let before = &self.text[..offset.min(self.text.len())];
        let line = before.matches('\n').count() + 1;
        let column = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
        (line, column)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spans_map_to_one_based_line_and_column() {
        let src = SourceFile { path: "a.toml".into(), text: "x = 1\ny = 22\n".into() };
        let err = src.error(Some(10..12), "bad");
        assert_eq!(err.location, Some((2, 5)));
        assert_eq!(err.to_string(), "a.toml:2:5: bad");
        assert_eq!(err.snippet.unwrap(), "    2 | y = 22\n      |     ^");
        // A tab before the column is shown as `\t`, and the caret stays under the value.
        let src = SourceFile { path: "a.toml".into(), text: "x =\t1x\n".into() };
        assert_eq!(src.error(Some(5..6), "bad").snippet.unwrap(), "    1 | x =\\t1x\n      |       ^");
    }
}
