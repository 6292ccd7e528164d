//! Typed publish and subscribe for agents: messages of `umr_msgs` in, messages out.
//!
//! A payload that does not decode as the expected message is logged (with the key and what was
//! wrong) and counted, never a panic and never the end of the stream.

use std::marker::PhantomData;
use std::sync::atomic::{AtomicU64, Ordering};

use serde::de::DeserializeOwned;
use serde::Serialize;
use tracing::warn;
use umr_msgs::Validate;

use umr_bus::{
    BusError, CongestionControl, IntoKeyExpr, KeyExpr, RecvError, SampleKind, Session, Subscriber,
};

/// Publishes `msg` as JSON on `key`.
pub async fn put_msg<T: Serialize>(
    session: &Session,
    key: impl IntoKeyExpr,
    msg: &T,
    congestion: CongestionControl,
) -> Result<(), BusError> {
    session
        .put(key, umr_msgs::encode(msg))
        .congestion_control(congestion)
        .await
}

/// A subscriber that yields decoded messages of type `T`.
pub struct TypedSubscriber<T> {
    subscriber: Subscriber,
    malformed: AtomicU64,
    _msg: PhantomData<fn() -> T>,
}

/// A decoded message and where it came from.
#[derive(Debug, Clone, PartialEq)]
pub struct TypedSample<T> {
    pub key: KeyExpr,
    pub timestamp_ns: u64,
    pub msg: T,
}

/// Subscribes to `key`, decoding every sample as a `T`.
pub async fn subscribe<T: DeserializeOwned + Validate>(
    session: &Session,
    key: impl IntoKeyExpr,
) -> Result<TypedSubscriber<T>, BusError> {
    Ok(TypedSubscriber {
        subscriber: session.declare_subscriber(key).await?,
        malformed: AtomicU64::new(0),
        _msg: PhantomData,
    })
}

impl<T: DeserializeOwned + Validate> TypedSubscriber<T> {
    /// The next well-formed message. Malformed payloads are logged, counted and skipped;
    /// deletions are skipped.
    pub async fn recv_async(&self) -> Result<TypedSample<T>, RecvError> {
        loop {
            let sample = self.subscriber.recv_async().await?;
            if sample.kind() == SampleKind::Delete {
                continue;
            }
            match umr_msgs::decode::<T>(sample.key_expr().as_str(), sample.payload()) {
                Ok(msg) => {
                    return Ok(TypedSample {
                        key: sample.key_expr().clone(),
                        timestamp_ns: sample.timestamp_ns(),
                        msg,
                    })
                }
                Err(e) => {
                    self.malformed.fetch_add(1, Ordering::Relaxed);
                    warn!("{e}");
                }
            }
        }
    }

    /// Payloads skipped because they did not decode.
    pub fn malformed(&self) -> u64 {
        self.malformed.load(Ordering::Relaxed)
    }

    /// Samples dropped by the subscriber's queue.
    pub fn dropped(&self) -> u64 {
        self.subscriber.dropped()
    }
}
