//! The shape of every UMR agent: a **core** that takes an [`Input`] and the time and returns
//! [`Output`]s, with no I/O and no clock of its own (quinn-proto's shape). The runtime that
//! wires a core to the bus is another crate (`umr-runtime`): a core crate depends on this
//! contract, never on tokio or the bus.
//!
//! Beside the contract: [`decode`] (bus payloads into messages, bad ones logged),
//! [`settings`] (an agent's `[agents.NAME]` table, one parser for all), [`clock`] (timers in
//! simulated time, and following the sim's clock from wall time passed in), and [`testbed`]
//! (cores wired by an in-memory bus under a virtual clock: the in-process system and tests).
//!
//! Because a core never touches a socket or reads a clock, the same core runs (a) as its own
//! process on the bus and (b) together with every other core in one process under a virtual
//! clock, which is what makes the deterministic system tests possible.

pub mod clock;
pub mod decode;
pub mod settings;
pub mod testbed;

pub use decode::decode_or_log;
pub use settings::{Settings, SettingsError};

use serde::Serialize;
use umr_msgs::{encode, SimTime};

/// Identifies a query a core was asked (so it can answer it, possibly later).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct QueryId(pub u64);

/// Identifies a `get` a core sent (so it can match the replies).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct RequestId(pub u64);

/// What happens to a core.
#[derive(Debug, Clone, PartialEq)]
pub enum Input {
    /// Sent once, before anything else.
    Start,
    /// A sample on a key the core subscribed to.
    Message { key: String, payload: Vec<u8> },
    /// A `get` on a key the core declared a queryable for. Answer with [`Output::Reply`]
    /// (any number) and then [`Output::ReplyDone`].
    Query {
        id: QueryId,
        key: String,
        payload: Vec<u8>,
    },
    /// One reply to a `get` the core sent.
    Reply {
        request: RequestId,
        key: String,
        payload: Vec<u8>,
    },
    /// A `get` the core sent is finished (every replier answered, or it timed out).
    RequestDone { request: RequestId },
    /// A liveliness token matching one of the core's liveliness subscriptions appeared or
    /// vanished.
    Liveliness { key: String, alive: bool },
    /// A timer the core set went off.
    Timer { id: u64 },
    /// The runtime is about to stop the agent.
    Stop,
}

/// How a sample should be delivered to slow subscribers.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Delivery {
    /// Sensor streams: a slow subscriber loses the oldest samples.
    #[default]
    DropOldest,
    /// Commands and events: the publisher waits for room.
    Reliable,
}

/// What a core asks its runtime to do.
#[derive(Debug, Clone, PartialEq)]
pub enum Output {
    Publish {
        key: String,
        payload: Vec<u8>,
        delivery: Delivery,
    },
    Reply {
        query: QueryId,
        key: String,
        payload: Vec<u8>,
    },
    ReplyDone {
        query: QueryId,
    },
    Get {
        request: RequestId,
        selector: String,
        payload: Vec<u8>,
        timeout_ms: u64,
    },
    /// Call back with [`Input::Timer`] at `at` (simulated time). Setting an id again moves it.
    SetTimer {
        id: u64,
        at: SimTime,
    },
    CancelTimer {
        id: u64,
    },
    /// A message for the agent's log.
    Log {
        level: tracing::Level,
        text: String,
    },
}

/// The declarations an agent makes when it starts.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Declarations {
    pub subscriptions: Vec<String>,
    pub queryables: Vec<String>,
    pub liveliness_subscriptions: Vec<String>,
}

/// An agent's logic.
pub trait Core: Send {
    /// The agent's name (`scheduling`, `navigation`, …) and instance (`main`, a robot id).
    fn name(&self) -> (&str, &str);
    /// What the runtime declares on the bus for this core.
    fn declarations(&self) -> Declarations;
    /// Handles one input at time `now`, appending what to do to `out`.
    fn handle(&mut self, now: SimTime, input: Input, out: &mut Outputs);
}

/// A boxed core is a core: a registry hands out `Box<dyn Core>` for any agent by name.
impl<C: Core + ?Sized> Core for Box<C> {
    fn name(&self) -> (&str, &str) {
        (**self).name()
    }
    fn declarations(&self) -> Declarations {
        (**self).declarations()
    }
    fn handle(&mut self, now: SimTime, input: Input, out: &mut Outputs) {
        (**self).handle(now, input, out)
    }
}

/// A list of outputs with helpers for the common cases.
#[derive(Debug, Default, Clone, PartialEq)]
pub struct Outputs(pub Vec<Output>);

impl Outputs {
    pub fn new() -> Self {
        Self::default()
    }
    /// Publishes a message reliably (commands, events, state changes).
    pub fn publish<T: Serialize>(&mut self, key: impl Into<String>, msg: &T) {
        self.0.push(Output::Publish {
            key: key.into(),
            payload: encode(msg),
            delivery: Delivery::Reliable,
        });
    }
    /// Publishes a stream sample that may be dropped for a slow subscriber.
    pub fn publish_lossy<T: Serialize>(&mut self, key: impl Into<String>, msg: &T) {
        self.0.push(Output::Publish {
            key: key.into(),
            payload: encode(msg),
            delivery: Delivery::DropOldest,
        });
    }
    /// Answers a query with one reply and finishes it.
    pub fn reply_once<T: Serialize>(&mut self, query: QueryId, key: impl Into<String>, msg: &T) {
        self.0.push(Output::Reply {
            query,
            key: key.into(),
            payload: encode(msg),
        });
        self.0.push(Output::ReplyDone { query });
    }
    pub fn get<T: Serialize>(
        &mut self,
        request: RequestId,
        selector: impl Into<String>,
        body: &T,
        timeout_ms: u64,
    ) {
        self.0.push(Output::Get {
            request,
            selector: selector.into(),
            payload: encode(body),
            timeout_ms,
        });
    }
    pub fn timer(&mut self, id: u64, at: SimTime) {
        self.0.push(Output::SetTimer { id, at });
    }
    pub fn cancel_timer(&mut self, id: u64) {
        self.0.push(Output::CancelTimer { id });
    }
    pub fn log(&mut self, level: tracing::Level, text: impl Into<String>) {
        self.0.push(Output::Log {
            level,
            text: text.into(),
        });
    }
    pub fn take(&mut self) -> Vec<Output> {
        std::mem::take(&mut self.0)
    }
    pub fn is_empty(&self) -> bool {
        self.0.is_empty()
    }
    /// The messages published on `key`, decoded (for tests of cores).
    pub fn published<T: serde::de::DeserializeOwned>(&self, key: &str) -> Vec<T> {
        self.0
            .iter()
            .filter_map(|o| match o {
                Output::Publish {
                    key: k, payload, ..
                } if k == key => serde_json::from_slice(payload).ok(),
                _ => None,
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn published_decodes_only_the_named_key() {
        let mut out = Outputs::new();
        out.publish("a", &1u32);
        out.publish_lossy("b", &2u32);
        out.publish("a", &3u32);
        assert_eq!(out.published::<u32>("a"), vec![1, 3]);
        assert_eq!(out.published::<u32>("b"), vec![2]);
        assert_eq!(out.take().len(), 3);
        assert!(out.is_empty());
    }

    #[test]
    fn reply_once_finishes_the_query() {
        let mut out = Outputs::new();
        out.reply_once(QueryId(7), "k", &"x");
        assert_eq!(out.0.last(), Some(&Output::ReplyDone { query: QueryId(7) }));
    }
}
