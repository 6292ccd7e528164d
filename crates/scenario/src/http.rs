//! A minimal HTTP/1.1 JSON client for the web API on loopback (hyper, one connection per
//! request): what the scenario runner uses to log in, book, cancel and read bookings exactly as
//! a script or the web pages would. In an in-process run the same requests go to the
//! interface's own routes (an `axum::Router`, called as a service) instead of a socket.

use std::time::Duration;

use http_body_util::{BodyExt, Full};
use hyper::body::Bytes;
use hyper_util::rt::TokioIo;

/// A response: status and JSON body (`Value::Null` when the body is not JSON).
#[derive(Debug, Clone)]
pub struct Response {
    pub status: u16,
    pub body: serde_json::Value,
}

/// Where the web API is.
#[derive(Clone)]
pub enum Web {
    /// The interface process, at `host:port`.
    Tcp(String),
    /// The interface's routes in this process; `None` while it is stopped.
    Local(Option<axum::Router>),
}

/// The address requests from in process seem to come from (the login limiter keys on it).
pub const LOCAL_PEER: std::net::SocketAddr =
    std::net::SocketAddr::new(std::net::IpAddr::V4(std::net::Ipv4Addr::LOCALHOST), 0);

/// An `http::Request` for the interface's routes, as a browser on loopback sends it.
pub fn local_request(
    method: &str,
    path: &str,
    token: Option<&str>,
    accept: Option<&str>,
    body: Option<&serde_json::Value>,
) -> anyhow::Result<axum::http::Request<axum::body::Body>> {
    let mut req = axum::http::Request::builder()
        .method(method)
        .uri(path)
        .header("host", "localhost");
    if let Some(t) = token {
        req = req.header("authorization", format!("Bearer {t}"));
    }
    if let Some(a) = accept {
        req = req.header("accept", a);
    }
    let bytes = match body {
        Some(b) => {
            req = req.header("content-type", "application/json");
            serde_json::to_vec(b)?
        }
        None => Vec::new(),
    };
    let mut req = req.body(axum::body::Body::from(bytes))?;
    req.extensions_mut()
        .insert(axum::extract::ConnectInfo(LOCAL_PEER));
    Ok(req)
}

/// Sends one request to the web API at `web` with an optional Bearer token and JSON body.
pub async fn request(
    web: &Web,
    method: &str,
    path: &str,
    token: Option<&str>,
    body: Option<&serde_json::Value>,
    timeout: Duration,
) -> anyhow::Result<Response> {
    let answer = async {
        match web {
            Web::Tcp(addr) => request_inner(addr, method, path, token, body).await,
            Web::Local(None) => Err(std::io::Error::new(
                std::io::ErrorKind::ConnectionRefused,
                "the interface is stopped",
            )
            .into()),
            Web::Local(Some(router)) => {
                use tower::ServiceExt as _;
                let req = local_request(method, path, token, None, body)?;
                let resp = router.clone().oneshot(req).await?;
                let status = resp.status().as_u16();
                let body = resp.into_body().collect().await?.to_bytes();
                let body = serde_json::from_slice(&body).unwrap_or(serde_json::Value::Null);
                Ok(Response { status, body })
            }
        }
    };
    tokio::time::timeout(timeout, answer)
        .await
        .map_err(|_| anyhow::anyhow!("{method} {path}: no answer within {timeout:?}"))?
}

async fn request_inner(
    addr: &str,
    method: &str,
    path: &str,
    token: Option<&str>,
    body: Option<&serde_json::Value>,
) -> anyhow::Result<Response> {
    let stream = tokio::net::TcpStream::connect(addr).await?;
    let (mut sender, conn) = hyper::client::conn::http1::handshake(TokioIo::new(stream)).await?;
    tokio::spawn(async move {
        let _ = conn.await;
    });
    let mut req = hyper::Request::builder()
        .method(method)
        .uri(path)
        .header("host", addr);
    if let Some(t) = token {
        req = req.header("authorization", format!("Bearer {t}"));
    }
    let bytes = match body {
        Some(b) => {
            req = req.header("content-type", "application/json");
            serde_json::to_vec(b)?
        }
        None => Vec::new(),
    };
    let resp = sender
        .send_request(req.body(Full::new(Bytes::from(bytes)))?)
        .await?;
    let status = resp.status().as_u16();
    let body = resp.into_body().collect().await?.to_bytes();
    let body = serde_json::from_slice(&body).unwrap_or(serde_json::Value::Null);
    Ok(Response { status, body })
}

/// Opens `GET http://{addr}{path}` with the Bearer token, as a stream (the live feed
/// `/api/events`), and sends each piece of its body, as text, into `tx` as it arrives. Returns
/// once the stream ends (`Ok`) or breaks; an answer other than 200 is an error with its status.
pub async fn stream(
    addr: &str,
    path: &str,
    token: &str,
    tx: &tokio::sync::mpsc::Sender<String>,
) -> anyhow::Result<()> {
    let stream = tokio::time::timeout(
        Duration::from_secs(10),
        tokio::net::TcpStream::connect(addr),
    )
    .await
    .map_err(|_| anyhow::anyhow!("GET {path}: cannot connect within 10 s"))??;
    let (mut sender, conn) = hyper::client::conn::http1::handshake(TokioIo::new(stream)).await?;
    tokio::spawn(async move {
        let _ = conn.await;
    });
    let req = hyper::Request::builder()
        .method("GET")
        .uri(path)
        .header("host", addr)
        .header("accept", "text/event-stream")
        .header("authorization", format!("Bearer {token}"))
        .body(Full::new(Bytes::new()))?;
    let resp = tokio::time::timeout(Duration::from_secs(10), sender.send_request(req))
        .await
        .map_err(|_| anyhow::anyhow!("GET {path}: no answer within 10 s"))??;
    let status = resp.status().as_u16();
    let mut body = resp.into_body();
    if status != 200 {
        let text = body
            .collect()
            .await
            .map(|b| b.to_bytes())
            .unwrap_or_default();
        anyhow::bail!(
            "GET {path}: HTTP {status} {}",
            String::from_utf8_lossy(&text)
        );
    }
    // UTF-8 may be cut between two pieces: keep an incomplete tail for the next one.
    let mut pending: Vec<u8> = Vec::new();
    while let Some(frame) = body.frame().await {
        let Ok(data) = frame?.into_data() else {
            continue;
        };
        pending.extend_from_slice(&data);
        let text = take_text(&mut pending);
        if tx.send(text).await.is_err() {
            return Ok(());
        }
    }
    Ok(())
}

/// The text at the front of `pending`, taken out; an incomplete UTF-8 character at its end
/// (cut between two pieces of a stream) stays for the next piece.
pub fn take_text(pending: &mut Vec<u8>) -> String {
    let valid = match std::str::from_utf8(pending) {
        Ok(_) => pending.len(),
        Err(e) => e.valid_up_to(),
    };
    let text = String::from_utf8_lossy(&pending[..valid]).into_owned();
    pending.drain(..valid);
    text
}

/// The web API as the scenario's users: each logs in with their demo password, and logs in
/// again when the interface has forgotten the session (it was restarted).
pub struct Client {
    web: Web,
    tokens: std::collections::BTreeMap<String, String>,
}

impl Client {
    pub fn new(addr: &str) -> Client {
        Client::on(Web::Tcp(addr.to_string()))
    }

    pub fn on(web: Web) -> Client {
        Client {
            web,
            tokens: Default::default(),
        }
    }

    pub fn web(&self) -> &Web {
        &self.web
    }

    /// The interface in process was restarted (its sessions are gone) or stopped.
    pub fn set_router(&mut self, router: Option<axum::Router>) {
        self.web = Web::Local(router);
    }

    /// Over a socket a refused connection is retried (the interface may be restarting); in
    /// process nothing changes while we wait, so once is enough.
    fn tries(&self) -> usize {
        match self.web {
            Web::Tcp(_) => 40,
            Web::Local(_) => 1,
        }
    }

    /// Logs `user` in (password = name), retrying for up to ~20 s while the interface starts.
    pub async fn login(&mut self, user: &str) -> anyhow::Result<()> {
        let mut last = String::new();
        for i in 0..self.tries() {
            if i > 0 {
                tokio::time::sleep(Duration::from_millis(500)).await;
            }
            let r = request(
                &self.web,
                "POST",
                "/api/login",
                None,
                Some(&serde_json::json!({"username": user, "password": user})),
                Duration::from_secs(10),
            )
            .await;
            match r {
                Ok(r) if r.status == 200 => {
                    let token = r.body["token"].as_str().unwrap_or_default().to_string();
                    self.tokens.insert(user.to_string(), token);
                    return Ok(());
                }
                Ok(r) => last = format!("HTTP {} {}", r.status, r.body),
                Err(e) => last = e.to_string(),
            }
        }
        anyhow::bail!("cannot log in as {user}: {last}")
    }

    /// A request as `user`. A connection refused (the interface is restarting) is retried for
    /// up to ~20 s, a 401 after a fresh login once; nothing else is retried (a booking must not
    /// be made twice).
    pub async fn call(
        &mut self,
        user: &str,
        method: &str,
        path: &str,
        body: Option<&serde_json::Value>,
        timeout: Duration,
    ) -> anyhow::Result<Response> {
        let mut relogged = false;
        let mut refused = 0;
        loop {
            let token = self.tokens.get(user).cloned();
            match request(&self.web, method, path, token.as_deref(), body, timeout).await {
                Ok(r) if r.status == 401 && !relogged => {
                    relogged = true;
                    self.login(user).await?;
                }
                Ok(r) => return Ok(r),
                Err(e)
                    if refused + 1 < self.tries()
                        && e.downcast_ref::<std::io::Error>().is_some_and(|io| {
                            io.kind() == std::io::ErrorKind::ConnectionRefused
                        }) =>
                {
                    refused += 1;
                    tokio::time::sleep(Duration::from_millis(500)).await;
                }
                Err(e) => return Err(e),
            }
        }
    }

    /// The session token `user` logged in with.
    pub fn token(&self, user: &str) -> Option<&str> {
        self.tokens.get(user).map(String::as_str)
    }

    pub fn users(&self) -> Vec<String> {
        self.tokens.keys().cloned().collect()
    }
}
