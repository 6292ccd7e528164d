//! Liveliness: tokens that live as long as their session's connection, and the subscribers
//! and gets that watch them (the [`Subscriber`](super::Subscriber) and
//! [`Replies`](super::Replies) of the other kinds, on the token set).

use super::builder::{Builder, Request};
use super::declaration::Declaration;
use super::error::BusError;
use super::get::{GetBuilder, GetRequest};
use super::handle::Session;
use super::subscriber::{SubscriberBuilder, SubscriberRequest};
use crate::frame::DeclKind;
use crate::keyexpr::{IntoKeyExpr, KeyExpr};

#[cfg(feature = "zenoh")]
use super::zenoh_backend;

/// Liveliness: tokens that live as long as their session's connection.
pub struct Liveliness<'a> {
    session: &'a Session,
}

impl Session {
    pub fn liveliness(&self) -> Liveliness<'_> {
        Liveliness { session: self }
    }
}

impl<'a> Liveliness<'a> {
    pub fn declare_token(&self, key: impl IntoKeyExpr) -> TokenBuilder<'a> {
        Builder::new(self.session, key, TokenRequest)
    }
    /// Samples of kind `Put` when a matching token appears, `Delete` when it vanishes.
    pub fn declare_subscriber(&self, key: impl IntoKeyExpr) -> SubscriberBuilder<'a> {
        Builder::new(
            self.session,
            key,
            SubscriberRequest::new(self.session, true),
        )
    }
    /// One reply per matching token alive now.
    pub fn get(&self, key: impl IntoKeyExpr) -> GetBuilder<'a> {
        Builder::new(self.session, key, GetRequest::new(String::new(), true))
    }
}

/// A liveliness token being declared.
pub type TokenBuilder<'a> = Builder<'a, TokenRequest>;

/// A token has no options.
pub struct TokenRequest;

impl Request for TokenRequest {
    type Output = LivelinessToken;
    async fn send(self, session: &Session, key: KeyExpr) -> Result<LivelinessToken, BusError> {
        let inner = &session.inner;
        let id = session.next_id()?;
        let kind = DeclKind::Token;
        #[cfg(feature = "zenoh")]
        if let Some(z) = inner.zenoh() {
            let decl = zenoh_backend::declare_token(z, &key).await?;
            let decl = Declaration::on_zenoh(inner, id, kind, key, decl);
            return Ok(LivelinessToken { decl });
        }
        let token_key = key.clone();
        let decl = Declaration::on_router(inner, id, kind, key, false, |st| {
            st.tokens.insert(id, token_key);
        });
        Ok(LivelinessToken { decl })
    }
}

/// Present on the bus while it lives (and while its session is connected).
pub struct LivelinessToken {
    decl: Declaration,
}

impl LivelinessToken {
    pub fn key_expr(&self) -> &KeyExpr {
        self.decl.key()
    }
}
