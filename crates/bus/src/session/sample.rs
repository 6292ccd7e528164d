//! What a session receives: a [`Sample`] (a value or deletion on a key, from a subscriber or
//! as a reply) and a get's [`Reply`] (a sample, or a [`ReplyError`]).

use bytes::Bytes;

use crate::frame::{CongestionControl, SampleKind};
use crate::keyexpr::KeyExpr;

/// A value (or deletion) received on a key.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Sample {
    pub(crate) key: KeyExpr,
    pub(super) payload: Bytes,
    pub(super) kind: SampleKind,
    pub(super) timestamp_ns: u64,
    pub(super) congestion: CongestionControl,
}

impl Sample {
    pub fn key_expr(&self) -> &KeyExpr {
        &self.key
    }
    pub fn payload(&self) -> &Bytes {
        &self.payload
    }
    pub fn kind(&self) -> SampleKind {
        self.kind
    }
    /// The publisher's wall clock when it published, ns since the Unix epoch (0 if unknown).
    pub fn timestamp_ns(&self) -> u64 {
        self.timestamp_ns
    }
    pub fn congestion_control(&self) -> CongestionControl {
        self.congestion
    }
}

/// An error reply to a get.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ReplyError {
    pub(super) payload: Bytes,
}

impl ReplyError {
    pub fn payload(&self) -> &Bytes {
        &self.payload
    }
}

/// One reply to a get.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Reply {
    pub(super) result: Result<Sample, ReplyError>,
}

impl Reply {
    pub fn result(&self) -> Result<&Sample, &ReplyError> {
        self.result.as_ref()
    }
    pub fn into_result(self) -> Result<Sample, ReplyError> {
        self.result
    }
}
