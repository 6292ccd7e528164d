//! The touch-screen page of one robot: `GET /` (the page), `GET /screen?after=N` (the screen as
//! JSON, waiting up to 25 s for a version newer than N), `POST /press` (`{"prompt_id", "button"}`;
//! 409 with the reason when the press does not fit the prompt on screen).

use std::sync::{Arc, Mutex};
use std::time::Duration;

use axum::extract::{Query, State};
use axum::http::StatusCode;
use axum::response::{Html, IntoResponse, Response};
use axum::routing::{get, post};
use axum::{Json, Router};
use serde::Deserialize;
use tokio::sync::{mpsc, watch};
use umr_agent::{Output, Outputs};

use crate::core::{OnboardUi, Screen};

/// How long `GET /screen?after=N` waits for a change.
const LONG_POLL: Duration = Duration::from_secs(25);

/// What the page and the agent share.
pub struct Shared {
    pub ui: Mutex<OnboardUi>,
    /// The screen's version, for the waiting pages.
    pub version: watch::Sender<u64>,
    /// Presses to publish on the bus.
    pub outbox: mpsc::UnboundedSender<Output>,
}

impl Shared {
    pub fn new(ui: OnboardUi) -> (Arc<Self>, mpsc::UnboundedReceiver<Output>) {
        let (outbox, rx) = mpsc::unbounded_channel();
        let version = watch::Sender::new(ui.screen().version);
        (
            Arc::new(Self {
                ui: Mutex::new(ui),
                version,
                outbox,
            }),
            rx,
        )
    }

    /// Runs `f` on the UI and tells the waiting pages if the screen changed.
    pub fn with_ui<T>(&self, f: impl FnOnce(&mut OnboardUi) -> T) -> T {
        let mut ui = self.ui.lock().unwrap_or_else(|p| p.into_inner());
        let before = ui.screen().version;
        let result = f(&mut ui);
        let after = ui.screen().version;
        drop(ui);
        if after != before {
            self.version.send_replace(after);
        }
        result
    }

    fn screen(&self) -> Screen {
        self.with_ui(|ui| ui.screen().clone())
    }
}

pub fn router(shared: Arc<Shared>) -> Router {
    Router::new()
        .route("/", get(page))
        .route("/screen", get(screen))
        .route("/press", post(press))
        .with_state(shared)
}

async fn page() -> Html<&'static str> {
    Html(include_str!("page.html"))
}

#[derive(Deserialize)]
struct After {
    after: Option<u64>,
}

async fn screen(State(shared): State<Arc<Shared>>, Query(q): Query<After>) -> Json<Screen> {
    if let Some(after) = q.after {
        let mut rx = shared.version.subscribe();
        let _ = tokio::time::timeout(LONG_POLL, rx.wait_for(|v| *v > after)).await;
    }
    Json(shared.screen())
}

#[derive(Deserialize)]
struct PressBody {
    prompt_id: u64,
    button: String,
}

async fn press(State(shared): State<Arc<Shared>>, Json(body): Json<PressBody>) -> Response {
    let mut out = Outputs::new();
    let result = shared.with_ui(|ui| ui.press(body.prompt_id, &body.button, &mut out));
    match result {
        Ok(()) => {
            for o in out.take() {
                let _ = shared.outbox.send(o);
            }
            Json(serde_json::json!({ "ok": true })).into_response()
        }
        Err(e) => (
            StatusCode::CONFLICT,
            Json(serde_json::json!({ "ok": false, "error": e.to_string() })),
        )
            .into_response(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use tokio::io::{AsyncReadExt, AsyncWriteExt};
    use umr_agent::Core;
    use umr_msgs::{keys, SimTime, UiPress, UiShow};

    /// One HTTP/1.1 request over a fresh connection; returns (status, body).
    async fn http(addr: std::net::SocketAddr, req: String) -> (u16, String) {
        let mut s = tokio::net::TcpStream::connect(addr).await.unwrap();
        s.write_all(req.as_bytes()).await.unwrap();
        let mut buf = Vec::new();
        s.read_to_end(&mut buf).await.unwrap();
        let text = String::from_utf8(buf).unwrap();
        let status = text[9..12].parse().unwrap();
        let body = text.split("\r\n\r\n").nth(1).unwrap_or("").to_string();
        (status, body)
    }

    fn get_req(path: &str) -> String {
        format!("GET {path} HTTP/1.1\r\nHost: x\r\nConnection: close\r\n\r\n")
    }

    fn post_req(path: &str, body: &str) -> String {
        format!(
            "POST {path} HTTP/1.1\r\nHost: x\r\nContent-Type: application/json\r\nContent-Length: {}\r\nConnection: close\r\n\r\n{body}",
            body.len()
        )
    }

    #[tokio::test]
    async fn page_screen_and_presses() {
        let (shared, mut presses) = Shared::new(OnboardUi::new("cobot2"));
        let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
        let addr = listener.local_addr().unwrap();
        let app = router(shared.clone());
        tokio::spawn(async move { axum::serve(listener, app).await });

        let (status, body) = http(addr, get_req("/")).await;
        assert_eq!(status, 200);
        assert!(body.contains("/press"), "the page posts presses");

        // A page waiting for a change is answered when a prompt arrives.
        let waiting = tokio::spawn(http(addr, get_req("/screen?after=0")));
        tokio::time::sleep(Duration::from_millis(50)).await;
        let show = UiShow {
            prompt_id: 3,
            text: "Please place a bottle of water on me to deliver".into(),
            speak: true,
            buttons: vec!["Done".into()],
        };
        shared.with_ui(|ui| {
            let mut out = Outputs::new();
            ui.handle(
                SimTime(0),
                umr_agent::Input::Message {
                    key: keys::robot_ui_show("cobot2"),
                    payload: umr_msgs::encode(&show),
                },
                &mut out,
            );
        });
        let (status, body) = waiting.await.unwrap();
        assert_eq!(status, 200);
        let screen: serde_json::Value = serde_json::from_str(&body).unwrap();
        assert_eq!(screen["text"], show.text);
        assert_eq!(screen["buttons"][0], "Done");
        assert_eq!(screen["version"], 1);

        // A wrong press is refused with its reason; the right one goes to the bus.
        let (status, body) = http(
            addr,
            post_req("/press", r#"{"prompt_id":2,"button":"Done"}"#),
        )
        .await;
        assert_eq!(status, 409);
        assert!(body.contains("no longer on screen"), "{body}");
        let (status, _) = http(addr, post_req("/press", r#"{"prompt_id":"x"}"#)).await;
        assert!((400..500).contains(&status), "{status}");
        let (status, _) = http(
            addr,
            post_req("/press", r#"{"prompt_id":3,"button":"Done"}"#),
        )
        .await;
        assert_eq!(status, 200);
        let Output::Publish { key, payload, .. } = presses.recv().await.unwrap() else {
            panic!("not a publish");
        };
        assert_eq!(key, keys::robot_ui_press("cobot2"));
        let press: UiPress = serde_json::from_slice(&payload).unwrap();
        assert_eq!(
            press,
            UiPress {
                prompt_id: 3,
                button: "Done".into()
            }
        );
        let (_, body) = http(addr, get_req("/screen")).await;
        assert!(body.contains(r#""answered":"Done""#), "{body}");
    }
}
