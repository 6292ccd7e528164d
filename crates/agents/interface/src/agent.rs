//! `umr agent interface`: the web server on the bus. [`InterfaceConfig::from_system`] reads the
//! system config; [`run_agent`] loads the map, starts the [`BusBackend`] and serves the site
//! until `stop`, holding the liveliness token `umr/alive/interface/main`.

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::time::Duration;

use anyhow::Context as _;
use serde::Deserialize;
use tracing::info;

use crate::bus_backend::BusBackend;
use crate::http::{self, App, WebConfig};
use crate::timefmt::Zone;

/// How long a request to another agent may take before the page says it is unavailable.
pub const DEFAULT_REQUEST_TIMEOUT_MS: u64 = 5_000;

#[derive(Debug, Clone, PartialEq)]
pub struct InterfaceConfig {
    /// Where the site listens, `host:port`.
    pub listen: String,
    /// The building map.
    pub map: PathBuf,
    /// Each robot's onboard screen; `{host}` in a URL is replaced by the host the browser
    /// reached the site at.
    pub onboard_urls: BTreeMap<String, String>,
    pub zone: Zone,
    pub request_timeout: Duration,
    pub secure_cookies: bool,
}

/// `[agents.interface]` in the system config; every key optional.
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct Settings {
    request_timeout_ms: Option<u64>,
    /// Mark cookies Secure (when a TLS proxy serves the site).
    secure_cookies: Option<bool>,
}

impl InterfaceConfig {
    /// The interface as the system config says: `web.listen`, the map, onboard screens at
    /// `web.onboard_base_port` + each robot's index (as the onboard UI serves them), the
    /// building's `utc_offset_hours`, and `[agents.interface]` settings.
    pub fn from_system(cfg: &umr_config::SystemConfig) -> anyhow::Result<InterfaceConfig> {
        let settings: Settings = toml::Value::Table(cfg.agent("interface").settings)
            .try_into()
            .map_err(|e: toml::de::Error| {
                anyhow::anyhow!(
                    "{}: [agents.interface]: {}",
                    cfg.source.display(),
                    e.message()
                )
            })?;
        let mut onboard_urls = BTreeMap::new();
        for (i, r) in cfg.robots.iter().enumerate() {
            let port = usize::from(cfg.web.onboard_base_port) + i;
            anyhow::ensure!(
                port <= usize::from(u16::MAX),
                "web.onboard_base_port + robot index is past port 65535"
            );
            onboard_urls.insert(r.id.clone(), format!("http://{{host}}:{port}/"));
        }
        let timeout_ms = settings
            .request_timeout_ms
            .unwrap_or(DEFAULT_REQUEST_TIMEOUT_MS);
        anyhow::ensure!(
            (1..=600_000).contains(&timeout_ms),
            "[agents.interface] request_timeout_ms must be 1 to 600000, got {timeout_ms}"
        );
        Ok(InterfaceConfig {
            listen: cfg.web.listen.clone(),
            map: cfg.map_path(),
            onboard_urls,
            zone: Zone::hours(cfg.system.utc_offset_hours),
            request_timeout: Duration::from_millis(timeout_ms),
            secure_cookies: settings.secure_cookies.unwrap_or(false),
        })
    }
}

/// Serves the site over the bus until `stop`.
pub async fn run_agent(
    cfg: InterfaceConfig,
    session: umr_bus::Session,
    stop: impl std::future::Future<Output = ()> + Send + 'static,
) -> anyhow::Result<()> {
    let building = umr_map::load(&cfg.map)
        .with_context(|| format!("interface: cannot load the map {}", cfg.map.display()))?;
    let locations = crate::building::locations(&building);
    let floors = crate::building::floor_maps(&building);
    let backend = BusBackend::start(session.clone(), locations, floors, cfg.request_timeout)
        .await
        .context("interface: cannot subscribe on the bus")?;
    let _alive = session
        .liveliness()
        .declare_token(umr_msgs::keys::alive("interface", "main"))
        .await
        .context("interface: cannot declare its liveliness token")?;
    let listener = tokio::net::TcpListener::bind(&cfg.listen)
        .await
        .with_context(|| format!("interface: cannot listen on {}", cfg.listen))?;
    info!("web UI at http://{}/", listener.local_addr()?);
    let app = App::new(
        backend,
        WebConfig {
            onboard_urls: cfg.onboard_urls,
            secure_cookies: cfg.secure_cookies,
            zone: cfg.zone,
        },
    );
    http::serve(listener, app, stop)
        .await
        .context("interface: the web server failed")
}

#[cfg(test)]
mod tests {
    use super::*;

    fn system(extra: &str) -> umr_config::SystemConfig {
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(dir.path().join("office.toml"), crate::building::TEST_MAP).unwrap();
        let text = format!(
            "[system]\nmap = \"office.toml\"\nutc_offset_hours = -5\n\
             [web]\nlisten = \"0.0.0.0:8080\"\nonboard_base_port = 7460\n\
             [[robot]]\nid = \"cobot1\"\ndock = \"dock-1\"\n[[robot]]\nid = \"cobot2\"\ndock = \"dock-2\"\n{extra}"
        );
        let path = dir.path().join("test.toml");
        let cfg = umr_config::SystemConfig::parse(&text, &path).unwrap();
        // The map is checked at parse time; the config keeps only its path.
        drop(dir);
        cfg
    }

    #[test]
    fn config_from_the_system_config() {
        let c = InterfaceConfig::from_system(&system("")).unwrap();
        assert_eq!(c.listen, "0.0.0.0:8080");
        assert!(c.map.ends_with("office.toml"), "{}", c.map.display());
        assert_eq!(c.onboard_urls["cobot1"], "http://{host}:7460/");
        assert_eq!(c.onboard_urls["cobot2"], "http://{host}:7461/");
        assert_eq!(c.zone, Zone::hours(-5));
        assert_eq!(
            c.request_timeout,
            Duration::from_millis(DEFAULT_REQUEST_TIMEOUT_MS)
        );
        assert!(!c.secure_cookies);
        let c = InterfaceConfig::from_system(&system(
            "[agents.interface]\nrequest_timeout_ms = 800\nsecure_cookies = true\n",
        ))
        .unwrap();
        assert_eq!(
            (c.request_timeout, c.secure_cookies),
            (Duration::from_millis(800), true)
        );
    }

    #[test]
    fn bad_settings_are_named() {
        let e =
            InterfaceConfig::from_system(&system("[agents.interface]\nport = 1\n")).unwrap_err();
        assert!(e.to_string().contains("port"), "{e}");
        let e =
            InterfaceConfig::from_system(&system("[agents.interface]\nrequest_timeout_ms = 0\n"))
                .unwrap_err();
        assert!(e.to_string().contains("request_timeout_ms"), "{e}");
    }
}
