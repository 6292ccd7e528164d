//! The onboard UI on the bus: the core behind the page's shared state, the page's presses
//! published, the speech spoken.

use std::future::Future;
use std::sync::Arc;

use anyhow::Context;
use serde::{Deserialize, Serialize};
use tracing::{info, warn};
use umr_agent::{Core, Declarations, Input, Output, Outputs};
use umr_bus::{CongestionControl, Session};
use umr_msgs::SimTime;
use umr_runtime::{run, ClockMode};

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

/// The `[agents.onboard-ui]` settings of the system config.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct Settings {
    speech_program: Option<String>,
    speak: Option<bool>,
}

impl OnboardUiConfig {
    /// Robot `robot`'s UI as the system config says: served on the web host at
    /// `web.onboard_base_port` plus the robot's index in the config (the links the interface
    /// shows), speech from `[agents.onboard-ui]`.
    pub fn from_system(system: &umr_config::SystemConfig, robot: &str) -> anyhow::Result<Self> {
        let index = system
            .robots
            .iter()
            .position(|r| r.id == robot)
            .with_context(|| format!("robot `{robot}` is not in {}", system.source.display()))?;
        let host: std::net::SocketAddr = system
            .web
            .listen
            .parse()
            .with_context(|| format!("web.listen `{}` is not host:port", system.web.listen))?;
        let port = u16::try_from(usize::from(system.web.onboard_base_port) + index)
            .context("web.onboard_base_port + robot index is past port 65535")?;
        let settings: Settings = toml::Value::Table(system.agent("onboard-ui").settings)
            .try_into()
            .map_err(|e: toml::de::Error| {
                anyhow::anyhow!("[agents.onboard-ui]: {}", e.message())
            })?;
        Ok(Self {
            robot: robot.to_string(),
            listen: std::net::SocketAddr::new(host.ip(), port).to_string(),
            speech_program: settings.speech_program.unwrap_or_else(d_program),
            speak: settings.speak.unwrap_or(true),
        })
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

#[cfg(test)]
mod tests {
    use super::*;

    fn system(extra: &str) -> umr_config::SystemConfig {
        let map = concat!(env!("CARGO_MANIFEST_DIR"), "/../../../maps/office.toml");
        let text = format!(
            "[system]\nmap = {map:?}\n[web]\nlisten = \"0.0.0.0:8080\"\nonboard_base_port = 7460\n\
             [[robot]]\nid = \"cobot1\"\ndock = \"dock-1\"\n[[robot]]\nid = \"cobot2\"\ndock = \"dock-2\"\n{extra}"
        );
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("test.toml");
        umr_config::SystemConfig::parse(&text, &path).unwrap()
    }

    #[test]
    fn each_robot_gets_the_next_port_on_the_web_host() {
        let sys = system("[agents.onboard-ui]\nspeak = false\n");
        let c = OnboardUiConfig::from_system(&sys, "cobot2").unwrap();
        assert_eq!(c.listen, "0.0.0.0:7461");
        assert!(!c.speak);
        assert_eq!(c.speech_program, "espeak-ng");
        let err = OnboardUiConfig::from_system(&sys, "cobot9").unwrap_err();
        assert!(err.to_string().contains("cobot9"), "{err}");
        let sys = system("[agents.onboard-ui]\nvoice = \"x\"\n");
        let err = OnboardUiConfig::from_system(&sys, "cobot1").unwrap_err();
        assert!(err.to_string().contains("voice"), "{err}");
    }
}
