//! The ports a system listens on: the web's, the bus's, and each robot's onboard screen,
//! served on the web's host at `web.onboard_base_port` plus the robot's index. Two systems side
//! by side must not share any, so a launch given its own web address (`--web`) picks free ports
//! for the screens unless told which (`--onboard-base`, or `UMR_ONBOARD_BASE`); its processes
//! are all told the same through [`umr_config::ONBOARD_BASE_ENV`].

use std::net::TcpListener;

use umr_config::SystemConfig;

/// Where the onboard screens are served.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum OnboardPorts {
    /// As the config says (`web.onboard_base_port`).
    Config,
    /// From this port on.
    From(u16),
    /// On free ports picked at launch.
    Free,
}

impl OnboardPorts {
    /// The choice of a launch: ports named on its command line, else the environment's or
    /// the config's, except that a launch given its own web address picks free ones.
    pub fn of(named: Option<u16>, web_overridden: bool) -> OnboardPorts {
        let in_env = std::env::var_os(umr_config::ONBOARD_BASE_ENV).is_some();
        match named {
            Some(port) => OnboardPorts::From(port),
            None if web_overridden && !in_env => OnboardPorts::Free,
            None => OnboardPorts::Config,
        }
    }
}

/// Sets `web.onboard_base_port` as `choice` says; fails when no free ports are found.
pub fn settle_onboard_ports(cfg: &mut SystemConfig, choice: OnboardPorts) -> anyhow::Result<()> {
    match choice {
        OnboardPorts::Config => {}
        OnboardPorts::From(port) => cfg.web.onboard_base_port = port,
        OnboardPorts::Free => {
            let host = web_host(cfg);
            let taken = fixed_ports(cfg);
            let n = cfg.robots.len().max(1);
            cfg.web.onboard_base_port = free_ports(&host, n, &taken).ok_or_else(|| {
                anyhow::anyhow!("no {n} consecutive free ports on {host} for the onboard screens")
            })?;
        }
    }
    Ok(())
}

/// The ports of the web and the bus, which the onboard screens' must not be.
pub fn fixed_ports(cfg: &SystemConfig) -> Vec<u16> {
    web_and_bus(cfg)
        .iter()
        .filter_map(|(_, addr)| addr.rsplit_once(':')?.1.parse().ok())
        .collect()
}

/// Every fixed address the system listens on, each with the setting that gives it: the web,
/// our router (or the in-process Zenoh router's endpoints), and the onboard screens.
pub fn listening_addresses(cfg: &SystemConfig) -> Vec<(&'static str, String)> {
    let mut ports = web_and_bus(cfg);
    for addr in onboard_screens(cfg) {
        ports.push(("an onboard screen", addr));
    }
    ports
}

/// The web's and the bus's addresses, each with the setting that gives it.
fn web_and_bus(cfg: &SystemConfig) -> Vec<(&'static str, String)> {
    let mut ports = vec![("web.listen", cfg.web.listen.clone())];
    if !cfg.bus.is_zenoh() {
        ports.push(("bus.address", cfg.bus.address.clone()));
    } else if cfg.bus.zenoh.router {
        for ep in &cfg.bus.zenoh.router_listen {
            let addr = ep.trim_start_matches("tcp/");
            // Port 0 is picked by the kernel: nothing to check.
            if !addr.ends_with(":0") {
                ports.push(("bus.zenoh.router_listen", addr.to_string()));
            }
        }
    }
    ports
}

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

/// A port p such that p..p+n are all free on `host` now and none is in `taken`, outside the
/// ephemeral range: a port the kernel hands out for outgoing connections may be taken by one
/// of the agents' connections before the onboard screen that is to listen on it starts.
pub fn free_ports(host: &str, n: usize, taken: &[u16]) -> Option<u16> {
    let (lo, hi) = unassigned_range();
    let span = (hi as u64).saturating_sub(lo as u64 + n as u64).max(1);
    // Launches side by side start their search at different places: the pid and the clock.
    let seed = std::process::id() as u64 * 7919
        + std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map(|d| d.subsec_nanos() as u64)
            .unwrap_or(0);
    (0..200u64)
        .map(|k| (lo as u64 + (seed + k * 104_729) % span) as u16)
        .find(|&base| {
            (0..n as u16).all(|i| {
                let port = base + i;
                !taken.contains(&port) && TcpListener::bind((host, port)).is_ok()
            })
        })
}

/// The ports outside the kernel's ephemeral range, below it when there is room.
pub fn unassigned_range() -> (u16, u16) {
    let ephemeral = std::fs::read_to_string("/proc/sys/net/ipv4/ip_local_port_range")
        .ok()
        .and_then(|s| {
            let mut it = s.split_whitespace().map(|v| v.parse::<u16>().ok());
            Some((it.next()??, it.next()??))
        })
        .unwrap_or((32768, 60999));
    if ephemeral.0 > 12000 {
        (10000, ephemeral.0 - 1)
    } else {
        (ephemeral.1.saturating_add(1).max(1024), 65535)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn named_ports_win_and_an_own_web_address_picks_free_ones() {
        if std::env::var_os(umr_config::ONBOARD_BASE_ENV).is_some() {
            return;
        }
        assert_eq!(OnboardPorts::of(Some(9000), true), OnboardPorts::From(9000));
        assert_eq!(OnboardPorts::of(None, true), OnboardPorts::Free);
        assert_eq!(OnboardPorts::of(None, false), OnboardPorts::Config);
    }

    #[test]
    fn free_ports_are_free_and_avoid_the_taken_ones() {
        let base = free_ports("127.0.0.1", 3, &[]).expect("free ports");
        let (lo, hi) = unassigned_range();
        assert!(lo <= base && base + 2 <= hi, "{base} in {lo}..{hi}");
        for i in 0..3 {
            TcpListener::bind(("127.0.0.1", base + i)).expect("free");
        }
        let taken: Vec<u16> = (lo..=hi).collect();
        assert_eq!(free_ports("127.0.0.1", 1, &taken), None);
    }
}
