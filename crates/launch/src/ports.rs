//! The ports of a system besides the web's and the bus's: each robot's onboard screen is
//! served on the web's host at `web.onboard_base_port` plus the robot's index.

use umr_config::SystemConfig;

/// The web's host (`127.0.0.1` when `web.listen` has none).
pub fn web_host(cfg: &SystemConfig) -> String {
    cfg.web
        .listen
        .rsplit_once(':')
        .map(|(h, _)| h.to_string())
        .unwrap_or_else(|| "127.0.0.1".into())
}

/// The address of each robot's onboard screen, in the config's robot order.
pub fn onboard_screens(cfg: &SystemConfig) -> Vec<String> {
    let host = web_host(cfg);
    (0..cfg.robots.len())
        .map(|i| format!("{host}:{}", cfg.web.onboard_base_port as usize + i))
        .collect()
}
