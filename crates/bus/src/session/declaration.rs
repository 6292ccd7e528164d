//! What every declaration (subscriber, liveliness subscriber, queryable, token) shares: an
//! id, a kind and a key expression, an entry in the session's tables (or, on Zenoh, a Zenoh
//! declaration) made as it is declared, and undeclaring when its handle is dropped.

use std::sync::Arc;

use super::state::{lock, Inner, State};
use crate::frame::DeclKind;
use crate::keyexpr::KeyExpr;

#[cfg(feature = "zenoh")]
use super::zenoh_backend;

/// A live declaration; dropping it undeclares it.
pub(super) struct Declaration {
    inner: Arc<Inner>,
    id: u32,
    kind: DeclKind,
    key: KeyExpr,
}

impl Declaration {
    /// Declares on our router: `record` enters the declaration in the session's tables and
    /// the router is told under the same lock, so a reconnect (which re-declares from the
    /// tables) cannot send it twice or miss it.
    pub(super) fn on_router(
        inner: &Arc<Inner>,
        id: u32,
        kind: DeclKind,
        key: KeyExpr,
        history: bool,
        record: impl FnOnce(&mut State),
    ) -> Declaration {
        let mut st = lock(&inner.state);
        record(&mut st);
        inner
            .link
            .send_control(&Inner::declare_msg(id, kind, &key, history));
        drop(st);
        Declaration {
            inner: inner.clone(),
            id,
            kind,
            key,
        }
    }

    /// Holds the Zenoh declaration `decl` for as long as this one lives.
    #[cfg(feature = "zenoh")]
    pub(super) fn on_zenoh(
        inner: &Arc<Inner>,
        id: u32,
        kind: DeclKind,
        key: KeyExpr,
        decl: zenoh_backend::Decl,
    ) -> Declaration {
        lock(&inner.state).zdecls.insert(id, decl);
        Declaration {
            inner: inner.clone(),
            id,
            kind,
            key,
        }
    }

    pub(super) fn key(&self) -> &KeyExpr {
        &self.key
    }
}

impl Drop for Declaration {
    fn drop(&mut self) {
        self.inner.undeclare(self.kind, self.id);
    }
}
