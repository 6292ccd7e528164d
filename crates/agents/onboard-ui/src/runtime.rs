//! The onboard UI on the bus: the core behind the page's shared state, the page's presses
//! published, the speech spoken.

use std::future::Future;
use std::sync::Arc;

use anyhow::Context;
use serde::{Deserialize, Serialize};
use tracing::{info, warn};
use umr_agent::runtime::{run, ClockMode};
use umr_agent::{Core, Declarations, Input, Output, Outputs};
use umr_bus::{CongestionControl, Session};
use umr_msgs::SimTime;

use crate::core::OnboardUi;
use crate::speech::Speaker;
use crate::web::{self, Shared};

/// Settings of one robot's onboard UI.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OnboardUiConfig {
    pub robot: String,
    /// Where the touch-screen page is served, e.g. `127.0.0.1:7460`.
    pub listen: String,
    /// The speech synthesiser.
    #[serde(default = "d_program")]
    pub speech_program: String,
    /// Speak at all (a silent robot only shows text).
    #[serde(default = "d_true")]
    pub speak: bool,
}

fn d_program() -> String {
    "espeak-ng".into()
}
fn d_true() -> bool {
    true
}

impl OnboardUiConfig {
    pub fn new(robot: &str, listen: &str) -> Self {
        Self {
            robot: robot.into(),
            listen: listen.into(),
            speech_program: d_program(),
            speak: true,
        }
    }
}

/// The core with its side effects: the page is told of changes, texts are spoken.
struct UiAgent {
    robot: String,
    decl: Declarations,
    shared: Arc<Shared>,
    speaker: Speaker,
}

impl Core for UiAgent {
    fn name(&self) -> (&str, &str) {
        ("onboard-ui", &self.robot)
    }
    fn declarations(&self) -> Declarations {
        self.decl.clone()
    }
    fn handle(&mut self, now: SimTime, input: Input, out: &mut Outputs) {
        let speech = self.shared.with_ui(|ui| {
            ui.handle(now, input, out);
            ui.take_speech()
        });
        for text in speech {
            self.speaker.say(&text);
        }
    }
}

/// Runs the onboard UI of `cfg.robot` until `stop`: serves its page on `cfg.listen` and
/// follows `umr/robot/{id}/ui/*` on the bus. Returns the error if the page cannot be served.
pub async fn run_agent(
    cfg: OnboardUiConfig,
    session: Session,
    stop: impl Future<Output = ()>,
) -> anyhow::Result<()> {
    anyhow::ensure!(
        umr_msgs::keys::valid_id(&cfg.robot),
        "onboard UI: robot id `{}` is not a valid key chunk",
        cfg.robot
    );
    let ui = OnboardUi::new(&cfg.robot);
    let decl = ui.declarations();
    let (shared, mut outbox) = Shared::new(ui);
    let listener = tokio::net::TcpListener::bind(&cfg.listen)
        .await
        .with_context(|| {
            format!(
                "onboard UI of {}: cannot listen on {}",
                cfg.robot, cfg.listen
            )
        })?;
    info!(
        "onboard UI of {} at http://{}/",
        cfg.robot,
        listener.local_addr()?
    );
    let app = web::router(shared.clone());
    let server = tokio::spawn(async move { axum::serve(listener, app).await });
    let bus = session.clone();
    let presses = tokio::spawn(async move {
        while let Some(o) = outbox.recv().await {
            if let Output::Publish { key, payload, .. } = o {
                let put = bus.put(key.as_str(), payload);
                if let Err(e) = put.congestion_control(CongestionControl::Block).await {
                    warn!("cannot publish a press on {key}: {e}");
                }
            }
        }
    });
    let speaker = if cfg.speak {
        Speaker::start(&cfg.speech_program, &cfg.robot)
    } else {
        Speaker::silent()
    };
    let agent = UiAgent {
        robot: cfg.robot.clone(),
        decl,
        shared,
        speaker,
    };
    // The UI has no timers: it needs no sim clock, and so works before (or without) a sim.
    let result = run(agent, session, ClockMode::Wall, stop).await;
    server.abort();
    presses.abort();
    result
}
