//! The session's sending side: the outgoing queue its writer task drains, whether a
//! connection is up to drain it, and how control messages are framed onto it. Declarations
//! and the queries a queryable answers send through it; it knows nothing of either.

use std::sync::atomic::{AtomicBool, Ordering};

use tracing::warn;

use crate::connection::Outgoing;
use crate::frame::Message;
use crate::queue::Queue;

pub(super) struct Link {
    pub(super) out: Queue<Outgoing>,
    pub(super) is_connected: AtomicBool,
    pub(super) max_frame: usize,
}

impl Link {
    /// Not connected yet, with room for `out_capacity` frames.
    pub(super) fn new(out_capacity: usize, max_frame: usize) -> Link {
        Link {
            out: Queue::new(out_capacity),
            is_connected: AtomicBool::new(false),
            max_frame,
        }
    }

    pub(super) fn frame(&self, msg: &Message) -> Option<Outgoing> {
        match msg.to_frame(self.max_frame) {
            Ok(frame) => Some(Outgoing {
                frame,
                express: true,
            }),
            Err(e) => {
                warn!("not sending {}: {e}", msg.name());
                None
            }
        }
    }

    /// Queues a control message if connected (the state lock must be held by the caller when
    /// ordering with declarations matters).
    pub(super) fn send_control(&self, msg: &Message) {
        if self.is_connected.load(Ordering::Acquire) {
            if let Some(o) = self.frame(msg) {
                self.out.push_force(o);
            }
        }
    }
}
