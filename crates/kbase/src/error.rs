//! What can go wrong in the kbase's store (and in hashing a password for it), each error naming
//! the file or the record concerned. It sits below both [`crate::store`] and
//! [`crate::password`], so that neither has to know the other to report a failure.

use std::path::PathBuf;

use umr_msgs::BookingStatus;

/// Everything that can go wrong in the store. Each names the file or the record concerned.
#[derive(Debug, thiserror::Error)]
pub enum StoreError {
    #[error("cannot open kbase `{path}`: {source}")]
    Open {
        path: PathBuf,
        source: rusqlite::Error,
    },
    #[error("`{path}` is not a SQLite database (wrong header); refusing to touch it — point the kbase at another file")]
    NotADatabase { path: PathBuf },
    #[error("`{path}` is a SQLite database of another program ({detail}); refusing to touch it — point the kbase at another file")]
    Foreign { path: PathBuf, detail: String },
    #[error("`{path}` has kbase schema version {found}, newer than this build's {supported}; upgrade umr instead of opening it with this one")]
    TooNew {
        path: PathBuf,
        found: u32,
        supported: u32,
    },
    #[error("kbase `{path}` is damaged: {detail}; nothing was changed — restore it from a backup or run `sqlite3 {path} .recover`", path = path.display())]
    Corrupt { path: PathBuf, detail: String },
    #[error("kbase: {what}: {source}")]
    Sqlite {
        what: String,
        source: rusqlite::Error,
    },
    #[error("kbase: stored {table} row {id} is unreadable: {detail}")]
    BadRow {
        table: &'static str,
        id: i64,
        detail: String,
    },
    #[error("no {what} {id:?}")]
    NotFound { what: &'static str, id: String },
    #[error("booking {id} is {from:?} and cannot become {to:?}")]
    InvalidTransition {
        id: u64,
        from: BookingStatus,
        to: BookingStatus,
    },
    #[error("user {0:?} already exists")]
    UserExists(String),
    #[error("invalid {what}: {detail}")]
    Invalid { what: &'static str, detail: String },
    #[error("password hashing failed: {0}")]
    Hash(String),
}

pub type Result<T, E = StoreError> = std::result::Result<T, E>;
