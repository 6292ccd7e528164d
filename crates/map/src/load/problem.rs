//! What loading reports: one [`Problem`] per thing wrong (where and what), and the
//! [`MapError`] that fails a load.

use std::fmt;

/// How bad a problem is: errors make the map unusable, warnings are worth a look.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Severity {
    Error,
    Warning,
}

/// One problem found in a map file: where it is and what is wrong.
#[derive(Debug, Clone, PartialEq)]
pub struct Problem {
    pub severity: Severity,
    /// The file (or the name given to a string source).
    pub file: String,
    /// The floor's level, when the problem is on a floor.
    pub floor: Option<i32>,
    /// The item: `location "7005"`, `wall #12`, `elevator "A"`, `furniture "7005-desk"`.
    pub item: String,
    pub message: String,
}

impl fmt::Display for Problem {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let sev = match self.severity {
            Severity::Error => "error",
            Severity::Warning => "warning",
        };
        write!(f, "{sev}: {}", self.file)?;
        if let Some(level) = self.floor {
            write!(f, ": floor {level}")?;
        }
        write!(f, ": {}: {}", self.item, self.message)
    }
}

/// Why a map could not be loaded.
#[derive(Debug, thiserror::Error)]
pub enum MapError {
    #[error("cannot read map file {file}: {source}")]
    Io {
        file: String,
        #[source]
        source: std::io::Error,
    },
    #[error("{file} is not a valid map file: {message}")]
    Syntax { file: String, message: String },
    #[error("{file} has {} error(s):\n{}", count_errors(.problems), list(.problems))]
    Invalid {
        file: String,
        problems: Vec<Problem>,
    },
}

pub(super) fn count_errors(problems: &[Problem]) -> usize {
    problems
        .iter()
        .filter(|p| p.severity == Severity::Error)
        .count()
}

fn list(problems: &[Problem]) -> String {
    let lines: Vec<String> = problems.iter().map(|p| format!("  {p}")).collect();
    lines.join("\n")
}
