//! User-facing errors of the host, each naming the file and the fix.

use std::path::{Path, PathBuf};

/// A scenario that cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum ScenarioError {
    /// The file could not be read.
    #[error("cannot read scenario {}: {source}", file.display())]
    Read {
        /// The file.
        file: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// RON syntax or type error, with its position.
    #[error("{}:{line}:{col}: {message}\n{excerpt}", file.display())]
    Parse {
        /// The file.
        file: PathBuf,
        /// 1-based line.
        line: usize,
        /// 1-based column.
        col: usize,
        /// What is wrong.
        message: String,
        /// The offending line with a caret.
        excerpt: String,
    },
    /// Parsed, but inconsistent.
    #[error("{}: {message}", file.display())]
    Invalid {
        /// The file.
        file: PathBuf,
        /// What is wrong.
        message: String,
    },
}

impl ScenarioError {
    /// A problem at byte `offset` of `text`, positioned like a parse error.
    pub fn at(file: &Path, text: &str, offset: usize, message: String) -> ScenarioError {
        let offset = offset.min(text.len());
        let before = text.get(..offset).unwrap_or("");
        let line = before.matches('\n').count() + 1;
        let col = before
            .rsplit_once('\n')
            .map_or(before, |(_, l)| l)
            .chars()
            .count()
            + 1;
        let src = text.lines().nth(line - 1).unwrap_or("");
        ScenarioError::Parse {
            file: file.to_path_buf(),
            line,
            col,
            message,
            excerpt: excerpt(line, col, src),
        }
    }

    /// Converts a RON error into a positioned message.
    pub fn from_ron(file: &Path, text: &str, e: ron::error::SpannedError) -> ScenarioError {
        let (line, col) = (e.span.start.line.max(1), e.span.start.col.max(1));
        let src = text.lines().nth(line - 1).unwrap_or("");
        let excerpt = excerpt(line, col, src);
        let message = rlrt_core::diagnose::improve_serde_message(&e.code.to_string());
        ScenarioError::Parse {
            file: file.to_path_buf(),
            line,
            col,
            message,
            excerpt,
        }
    }
}

/// The line `src` (number `line`) with a caret under column `col`.
fn excerpt(line: usize, col: usize, src: &str) -> String {
    format!(
        "  {line:>4} | {src}\n       | {}^",
        " ".repeat(col.saturating_sub(1))
    )
}
