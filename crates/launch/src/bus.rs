//! The launcher on the bus: its session, whether a process announced itself alive, and, on
//! the Zenoh backend, the router it runs in-process.

use std::time::Duration;

use umr_config::SystemConfig;

use crate::supervisor::ChildSpec;

/// A session on the system's bus, named after the launcher.
pub async fn open(cfg: &SystemConfig) -> Result<umr_bus::Session, umr_bus::BusError> {
    umr_bus::open(umr_bus::Config::connect(cfg.bus.endpoint()).name("launcher")).await
}

/// The liveliness key process `spec` declares once it is up.
pub fn alive_key(spec: &ChildSpec) -> String {
    umr_msgs::keys::alive(&spec.agent, &spec.instance)
}

/// Whether process `spec`'s liveliness token is on the bus now.
pub async fn is_alive(session: Option<&umr_bus::Session>, spec: &ChildSpec) -> bool {
    let Some(s) = session else { return false };
    let Ok(replies) = s
        .liveliness()
        .get(alive_key(spec).as_str())
        .timeout(Duration::from_millis(500))
        .await
    else {
        return false;
    };
    let mut found = false;
    while let Ok(r) = replies.recv_async().await {
        found |= r.result().is_ok();
    }
    found
}

/// The in-process Zenoh router, when the config has `bus.backend = "zenoh"` and
/// `bus.zenoh.router = true`. (Without the `zenoh` feature the config does not load.)
#[cfg(feature = "zenoh")]
pub async fn start_zenoh_router(
    cfg: &SystemConfig,
) -> anyhow::Result<Option<umr_bus::ZenohRouter>> {
    if !(cfg.bus.is_zenoh() && cfg.bus.zenoh.router) {
        return Ok(None);
    }
    let z = &cfg.bus.zenoh;
    use anyhow::Context;
    let router = umr_bus::ZenohRouter::start(&z.router_listen, &z.router_connect)
        .await
        .with_context(|| format!("{}: bus.zenoh.router_listen", cfg.source.display()))?;
    println!(
        "  up: zenoh router {} on {}",
        router.zid(),
        router.listeners().join(", ")
    );
    Ok(Some(router))
}

/// Without the `zenoh` feature there is no Zenoh router to start.
#[cfg(not(feature = "zenoh"))]
pub async fn start_zenoh_router(cfg: &SystemConfig) -> anyhow::Result<Option<()>> {
    if cfg.bus.is_zenoh() {
        anyhow::bail!(
            "{}: bus.backend = \"zenoh\", but this umr was built without the `zenoh` feature",
            cfg.source.display()
        );
    }
    Ok(None)
}
