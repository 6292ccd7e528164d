//! Shared by the API tests and the browser tests: a small building, a memory backend with
//! three users, the server on a free port of 127.0.0.1, and a tiny HTTP/1.1 client (enough
//! for JSON, forms, cookies and server-sent events; no client crate needed).

#![allow(dead_code)]

use std::net::SocketAddr;
use std::sync::Arc;
use std::time::Duration;

use serde_json::Value;
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::net::TcpStream;
use umr_interface::http::{App, WebConfig};
use umr_interface::memory::MemoryBackend;
use umr_interface::timefmt::parse_rfc3339;
use umr_interface::{FloorMap, LocationInfo};
use umr_msgs::{Pose, RobotState, RobotStatus, SimTime};

pub const NOW: &str = "2026-12-14T18:35:00Z";

pub fn now() -> SimTime {
    parse_rfc3339(NOW).unwrap()
}

fn loc(name: &str, kind: &str, floor: i32, x: f64, y: f64) -> LocationInfo {
    LocationInfo {
        name: name.into(),
        kind: kind.into(),
        floor,
        x,
        y,
    }
}

/// Two floors: 7 with the running example's offices, 8 with one office.
pub fn building() -> (Vec<LocationInfo>, Vec<FloorMap>) {
    let locations = vec![
        loc("7705", "office", 7, 40.0, 8.0),
        loc("7005", "office", 7, 5.0, 8.0),
        loc("7001", "office", 7, 2.0, 2.0),
        loc("kitchen-7", "kitchen", 7, 20.0, 15.0),
        loc("8001", "office", 8, 5.0, 5.0),
    ];
    // Page frame: y down, flip_y = 2·0 + 20 = 20.
    let walls = "<polyline points=\"0,0 50,0 50,20 0,20 0,0\"/><line x1=\"0\" y1=\"10\" x2=\"50\" y2=\"10\"/>";
    let floors = vec![
        FloorMap {
            level: 7,
            name: "Floor 7".into(),
            bounds: [0.0, 0.0, 50.0, 20.0],
            svg_body: walls.into(),
        },
        FloorMap {
            level: 8,
            name: "Floor 8".into(),
            bounds: [0.0, 0.0, 50.0, 20.0],
            svg_body: walls.into(),
        },
    ];
    (locations, floors)
}

pub fn robot_state(robot: &str, x: f64, y: f64, t_ms: i64) -> RobotState {
    RobotState {
        robot: robot.into(),
        stamp: SimTime(now().0 + t_ms),
        floor: 7,
        pose: Pose { x, y, theta: 0.5 },
        battery: 0.82,
        status: RobotStatus::Idle,
        booking_id: None,
        step: None,
        progress: None,
        path: vec![[x, y], [x + 5.0, y]],
    }
}

pub struct Site {
    pub addr: SocketAddr,
    pub backend: Arc<MemoryBackend>,
    stop: Option<tokio::sync::oneshot::Sender<()>>,
}

impl Drop for Site {
    fn drop(&mut self) {
        if let Some(s) = self.stop.take() {
            let _ = s.send(());
        }
    }
}

impl Site {
    pub fn url(&self, path: &str) -> String {
        format!("http://{}{}", self.addr, path)
    }
}

/// The site over a memory backend with users alice, bob (users) and root (admin), and
/// cobot2 idle on floor 7.
pub async fn site() -> Site {
    let (locations, floors) = building();
    let backend = Arc::new(MemoryBackend::new(
        now(),
        locations,
        floors,
        &["cobot1", "cobot2"],
    ));
    backend.add_user("alice", "alice-pass", false);
    backend.add_user("bob", "bob-pass", false);
    backend.add_user("root", "root-pass", true);
    backend.push_state(robot_state("cobot2", 10.0, 5.0, 0));
    let (addr, stop) = serve_backend(backend.clone()).await;
    Site {
        addr,
        backend,
        stop: Some(stop),
    }
}

/// Serves `backend` on a free port of 127.0.0.1 until the sender is used or dropped.
pub async fn serve_backend<B: umr_interface::Backend>(
    backend: Arc<B>,
) -> (SocketAddr, tokio::sync::oneshot::Sender<()>) {
    let app = App::new(
        backend,
        WebConfig {
            onboard_urls: [("cobot2".to_string(), "http://{host}:7461/".to_string())].into(),
            secure_cookies: false,
            zone: Default::default(),
        },
    );
    let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
    let addr = listener.local_addr().unwrap();
    let (tx, rx) = tokio::sync::oneshot::channel::<()>();
    tokio::spawn(async move {
        umr_interface::http::serve(listener, app, async {
            let _ = rx.await;
        })
        .await
        .unwrap();
    });
    (addr, tx)
}

#[derive(Debug)]
pub struct Resp {
    pub status: u16,
    pub headers: Vec<(String, String)>,
    pub body: Vec<u8>,
}

impl Resp {
    pub fn json(&self) -> Value {
        serde_json::from_slice(&self.body)
            .unwrap_or_else(|e| panic!("not JSON ({e}): {}", self.text()))
    }
    pub fn text(&self) -> String {
        String::from_utf8_lossy(&self.body).into_owned()
    }
    pub fn header(&self, name: &str) -> Option<&str> {
        self.headers
            .iter()
            .find(|(k, _)| k.eq_ignore_ascii_case(name))
            .map(|(_, v)| v.as_str())
    }
    pub fn all(&self, name: &str) -> Vec<&str> {
        self.headers
            .iter()
            .filter(|(k, _)| k.eq_ignore_ascii_case(name))
            .map(|(_, v)| v.as_str())
            .collect()
    }
    /// The value a `Set-Cookie` gives cookie `name`, and the whole header.
    pub fn cookie(&self, name: &str) -> Option<(String, String)> {
        self.all("set-cookie").into_iter().find_map(|c| {
            let first = c.split(';').next()?;
            let (k, v) = first.split_once('=')?;
            (k == name).then(|| (v.to_string(), c.to_string()))
        })
    }
}

fn dechunk(mut raw: &[u8]) -> Vec<u8> {
    let mut out = Vec::new();
    while let Some(eol) = raw.windows(2).position(|w| w == b"\r\n") {
        let size =
            usize::from_str_radix(std::str::from_utf8(&raw[..eol]).unwrap().trim(), 16).unwrap();
        raw = &raw[eol + 2..];
        if size == 0 || raw.len() < size {
            break;
        }
        out.extend_from_slice(&raw[..size]);
        raw = &raw[size + 2..];
    }
    out
}

fn head(
    method: &str,
    addr: SocketAddr,
    path: &str,
    headers: &[(&str, &str)],
    body: &[u8],
) -> Vec<u8> {
    let mut req = format!("{method} {path} HTTP/1.1\r\nHost: {addr}\r\nConnection: close\r\n");
    for (k, v) in headers {
        req.push_str(&format!("{k}: {v}\r\n"));
    }
    if !body.is_empty() || matches!(method, "POST" | "PUT" | "DELETE") {
        req.push_str(&format!("Content-Length: {}\r\n", body.len()));
    }
    req.push_str("\r\n");
    let mut bytes = req.into_bytes();
    bytes.extend_from_slice(body);
    bytes
}

fn parse_head(text: &str) -> (u16, Vec<(String, String)>) {
    let mut lines = text.split("\r\n");
    let status = lines
        .next()
        .unwrap()
        .split(' ')
        .nth(1)
        .unwrap()
        .parse()
        .unwrap();
    let headers = lines
        .filter_map(|l| l.split_once(':'))
        .map(|(k, v)| (k.trim().to_string(), v.trim().to_string()))
        .collect();
    (status, headers)
}

/// One request; the whole response (by Content-Length, chunks, or until the server closes:
/// some servers keep the connection open despite `Connection: close`).
pub async fn request(
    addr: SocketAddr,
    method: &str,
    path: &str,
    headers: &[(&str, &str)],
    body: &[u8],
) -> Resp {
    let mut s = TcpStream::connect(addr).await.unwrap();
    s.write_all(&head(method, addr, path, headers, body))
        .await
        .unwrap();
    tokio::time::timeout(Duration::from_secs(60), read_response(&mut s))
        .await
        .unwrap_or_else(|_| panic!("{method} {path}: no response within 60 s"))
}

async fn read_response(s: &mut TcpStream) -> Resp {
    let mut raw = Vec::new();
    let mut buf = vec![0u8; 16384];
    let split = loop {
        if let Some(p) = raw.windows(4).position(|w| w == b"\r\n\r\n") {
            break p;
        }
        let n = s.read(&mut buf).await.unwrap();
        assert!(n > 0, "the connection closed before a response head");
        raw.extend_from_slice(&buf[..n]);
    };
    let (status, headers) = parse_head(std::str::from_utf8(&raw[..split]).unwrap());
    let mut rest = raw.split_off(split + 4);
    let find = |name: &str| {
        headers
            .iter()
            .find(|(k, _)| k.eq_ignore_ascii_case(name))
            .map(|(_, v)| v.clone())
    };
    let chunked = find("transfer-encoding").is_some_and(|v| v.contains("chunked"));
    let length: Option<usize> = find("content-length").and_then(|v| v.parse().ok());
    loop {
        let done = if chunked {
            rest.ends_with(b"0\r\n\r\n")
        } else if let Some(n) = length {
            rest.len() >= n
        } else {
            false
        };
        if done {
            break;
        }
        let n = s.read(&mut buf).await.unwrap();
        if n == 0 {
            break;
        }
        rest.extend_from_slice(&buf[..n]);
    }
    let body = if chunked { dechunk(&rest) } else { rest };
    Resp {
        status,
        headers,
        body,
    }
}

pub async fn get(addr: SocketAddr, path: &str, token: Option<&str>) -> Resp {
    let auth = token.map(|t| format!("Bearer {t}"));
    let h: Vec<(&str, &str)> = auth.iter().map(|a| ("Authorization", a.as_str())).collect();
    request(addr, "GET", path, &h, b"").await
}

pub async fn send_json(
    addr: SocketAddr,
    method: &str,
    path: &str,
    token: Option<&str>,
    body: &Value,
) -> Resp {
    let auth = token.map(|t| format!("Bearer {t}"));
    let mut h: Vec<(&str, &str)> = vec![("Content-Type", "application/json")];
    if let Some(a) = &auth {
        h.push(("Authorization", a));
    }
    request(addr, method, path, &h, body.to_string().as_bytes()).await
}

/// Logs in over the API; the bearer token.
pub async fn login(addr: SocketAddr, user: &str, password: &str) -> String {
    let r = send_json(
        addr,
        "POST",
        "/api/login",
        None,
        &serde_json::json!({"username": user, "password": password}),
    )
    .await;
    assert_eq!(r.status, 200, "{}", r.text());
    r.json()["token"].as_str().unwrap().to_string()
}

/// Server-sent events as they arrive.
pub struct SseReader {
    stream: TcpStream,
    raw: Vec<u8>,
    body: Vec<u8>,
    in_body: bool,
}

impl SseReader {
    pub async fn open(addr: SocketAddr, path: &str, headers: &[(&str, &str)]) -> (u16, SseReader) {
        let mut stream = TcpStream::connect(addr).await.unwrap();
        stream
            .write_all(&head("GET", addr, path, headers, b""))
            .await
            .unwrap();
        let mut r = SseReader {
            stream,
            raw: Vec::new(),
            body: Vec::new(),
            in_body: false,
        };
        let status = loop {
            if let Some(split) = r.raw.windows(4).position(|w| w == b"\r\n\r\n") {
                let (status, _) = parse_head(std::str::from_utf8(&r.raw[..split]).unwrap());
                r.raw.drain(..split + 4);
                r.in_body = true;
                break status;
            }
            assert!(r.fill().await, "the event stream closed before its head");
        };
        (status, r)
    }

    /// Reads more; false when the server closed the stream.
    async fn fill(&mut self) -> bool {
        let mut buf = vec![0u8; 4096];
        let n = self.stream.read(&mut buf).await.unwrap();
        self.raw.extend_from_slice(&buf[..n]);
        n > 0
    }

    /// Moves whole chunks from `raw` into `body`.
    fn dechunk(&mut self) {
        loop {
            let Some(eol) = self.raw.windows(2).position(|w| w == b"\r\n") else {
                return;
            };
            let size =
                usize::from_str_radix(std::str::from_utf8(&self.raw[..eol]).unwrap().trim(), 16)
                    .unwrap();
            if self.raw.len() < eol + 2 + size + 2 {
                return;
            }
            self.body
                .extend_from_slice(&self.raw[eol + 2..eol + 2 + size]);
            self.raw.drain(..eol + 2 + size + 2);
        }
    }

    /// The next event other than keep-alive comments: (event name, data); `None` when none
    /// came within `within` or the stream ended.
    pub async fn next(&mut self, within: Duration) -> Option<(String, String)> {
        tokio::time::timeout(within, async {
            loop {
                self.dechunk();
                if let Some(end) = self.body.windows(2).position(|w| w == b"\n\n") {
                    let block: Vec<u8> = self.body.drain(..end + 2).collect();
                    let text = String::from_utf8(block).unwrap();
                    let mut event = String::from("message");
                    let mut data = String::new();
                    for line in text.lines() {
                        if let Some(v) = line.strip_prefix("event:") {
                            event = v.trim().to_string();
                        } else if let Some(v) = line.strip_prefix("data:") {
                            data.push_str(v.trim_start());
                        }
                    }
                    if !data.is_empty() {
                        return Some((event, data));
                    }
                    continue;
                }
                if !self.fill().await {
                    return None;
                }
            }
        })
        .await
        .ok()
        .flatten()
    }
}
