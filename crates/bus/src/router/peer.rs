//! One connected session as the router sees it: its bounded outgoing queue, how control
//! messages go onto it, and how its connection is ended.

use std::net::SocketAddr;
use std::sync::Mutex;

use tokio::sync::Notify;
use tracing::warn;

use crate::connection::Outgoing;
use crate::frame::Message;
use crate::queue::Queue;

/// One connected session, as the router sees it.
pub(super) struct Peer {
    pub(super) id: u64,
    pub(super) name: String,
    pub(super) addr: SocketAddr,
    pub(super) out: Queue<Outgoing>,
    pub(super) max_frame: usize,
    pub(super) killed: Notify,
    pub(super) kill_reason: Mutex<Option<String>>,
}

impl Peer {
    /// Ends the connection (idempotent; the first reason wins).
    pub(super) fn kill(&self, reason: String) {
        let mut r = self.kill_reason.lock().unwrap_or_else(|p| p.into_inner());
        if r.is_none() {
            *r = Some(reason);
        }
        drop(r);
        self.out.close();
        self.killed.notify_one();
    }

    /// Why the connection ended: the first reason given to [`Peer::kill`] (empty if none).
    pub(super) fn kill_reason(&self) -> String {
        self.kill_reason
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .clone()
            .unwrap_or_default()
    }

    /// Queues a control message; control messages are never dropped.
    pub(super) fn send(&self, msg: &Message) {
        match msg.to_frame(self.max_frame) {
            Ok(frame) => {
                self.out.push_force(Outgoing {
                    frame,
                    express: true,
                });
            }
            Err(e) => warn!("not sending {} to session {}: {e}", msg.name(), self.id),
        }
    }
}
