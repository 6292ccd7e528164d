//! Every key expression and message type on the UMR bus, in one place.
//!
//! Agents never format keys by hand: they call the builders in [`keys`]. Payloads are JSON
//! (readable by `umr bus echo` and by the browser); [`encode`] and [`decode`] are the only way
//! in and out, and a payload of the wrong shape is a typed [`MsgError`] naming the key and the
//! problem, never a panic.

pub mod kbase;
pub mod keys;
pub mod launch;
pub mod plan;
pub mod robot;
pub mod scheduling;
pub mod sensors;
pub mod sim;
pub mod task;
pub mod time;
pub mod timefmt;

pub use launch::*;
pub use plan::*;
pub use robot::*;
pub use scheduling::*;
pub use sensors::*;
pub use sim::*;
pub use task::*;
pub use time::*;

use serde::{de::DeserializeOwned, Serialize};

/// A payload that could not be turned into the message its key promises.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum MsgError {
    #[error("payload on `{key}` is not valid UTF-8 JSON: {detail}")]
    NotJson { key: String, detail: String },
    #[error("payload on `{key}` is not a valid {expected}: {detail}")]
    WrongShape {
        key: String,
        expected: &'static str,
        detail: String,
    },
    #[error("message on `{key}` is invalid: {detail}")]
    Invalid { key: String, detail: String },
}

/// Serialises a message to its JSON payload.
pub fn encode<T: Serialize>(msg: &T) -> Vec<u8> {
    // Serialising our own plain-data types cannot fail: no maps with non-string keys, no
    // custom serialisers that error.
    serde_json::to_vec(msg).expect("UMR messages always serialise")
}

/// Parses the payload received on `key` as a `T`, with an error that names the key, the
/// expected type and what was wrong.
pub fn decode<T: DeserializeOwned + Validate>(key: &str, payload: &[u8]) -> Result<T, MsgError> {
    let value: serde_json::Value =
        serde_json::from_slice(payload).map_err(|e| MsgError::NotJson {
            key: key.to_string(),
            detail: e.to_string(),
        })?;
    let msg: T = serde_json::from_value(value).map_err(|e| MsgError::WrongShape {
        key: key.to_string(),
        expected: short_type_name::<T>(),
        detail: e.to_string(),
    })?;
    msg.validate().map_err(|detail| MsgError::Invalid {
        key: key.to_string(),
        detail,
    })?;
    Ok(msg)
}

fn short_type_name<T>() -> &'static str {
    let full = std::any::type_name::<T>();
    full.rsplit("::").next().unwrap_or(full)
}

/// Checks that go beyond the shape: finite numbers, non-empty names, ordered windows.
/// The default accepts everything serde accepted.
pub trait Validate {
    fn validate(&self) -> Result<(), String> {
        Ok(())
    }
}

/// Fails with `what` when `x` is NaN or infinite.
pub fn finite(what: &str, x: f64) -> Result<(), String> {
    if x.is_finite() {
        Ok(())
    } else {
        Err(format!("{what} must be a finite number, got {x}"))
    }
}

impl Validate for serde_json::Value {}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn decode_names_key_and_type_on_wrong_shape() {
        let err = decode::<Pose>("umr/robot/r1/odom", br#"{"x": 1}"#).unwrap_err();
        match err {
            MsgError::WrongShape { key, expected, .. } => {
                assert_eq!(key, "umr/robot/r1/odom");
                assert_eq!(expected, "Pose");
            }
            other => panic!("unexpected {other:?}"),
        }
    }

    #[test]
    fn decode_rejects_garbage() {
        let err = decode::<Pose>("k", b"\xff\x00garbage").unwrap_err();
        assert!(matches!(err, MsgError::NotJson { .. }));
    }
}
