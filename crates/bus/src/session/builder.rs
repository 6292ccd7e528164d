//! The one builder mechanism behind `put`, `delete`, every `declare_*` and `get`: a
//! [`Builder`] holds the session, the key expression (checked when awaited, so a bad key is
//! the await's error, as in the `zenoh` crate) and the options of one kind of request; its
//! option methods live with that kind, and awaiting it hands the checked key to the kind's
//! [`Request::send`].

use std::future::{Future, IntoFuture};
use std::pin::Pin;

use super::error::BusError;
use super::handle::Session;
use crate::keyexpr::{IntoKeyExpr, KeyExpr, KeyExprError};

type BoxFuture<'a, T> = Pin<Box<dyn Future<Output = T> + Send + 'a>>;

/// What awaiting a builder asks of the session: a put, a declaration or a get, with the
/// options it was given.
pub trait Request: Send {
    /// What the await yields: nothing for a put, the declaration's handle, a get's replies.
    type Output;

    /// Carries the request out on `session`, for the (valid) key expression `key`.
    fn send(
        self,
        session: &Session,
        key: KeyExpr,
    ) -> impl Future<Output = Result<Self::Output, BusError>> + Send + '_;
}

/// A request being built: await it to send it.
pub struct Builder<'a, R> {
    session: &'a Session,
    key: Result<KeyExpr, KeyExprError>,
    pub(super) request: R,
}

impl<'a, R: Request> Builder<'a, R> {
    pub(super) fn new(session: &'a Session, key: impl IntoKeyExpr, request: R) -> Self {
        Builder {
            session,
            key: key.into_key_expr(),
            request,
        }
    }
}

impl<'a, R: Request + 'a> IntoFuture for Builder<'a, R> {
    type Output = Result<R::Output, BusError>;
    type IntoFuture = BoxFuture<'a, Self::Output>;
    fn into_future(self) -> Self::IntoFuture {
        Box::pin(async move {
            let key = self.key?;
            self.request.send(self.session, key).await
        })
    }
}
