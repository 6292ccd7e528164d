//! Checks made before anything starts, so that a launch fails at once and by name rather
//! than with one agent in a restart loop: the map loads, every dock is on it, and every port
//! the system listens on is free.

use std::net::TcpListener;

use umr_config::SystemConfig;

/// Checks the map and the ports of `cfg`.
pub fn preflight(cfg: &SystemConfig) -> anyhow::Result<()> {
    check_map(cfg)?;
    for (what, addr) in crate::ports::listening_addresses(cfg) {
        if let Err(e) = TcpListener::bind(&addr) {
            anyhow::bail!(
                "{}: {what} {addr}: port in use or not bindable ({e}); pass another with \
                 --bus/--web or change the config",
                cfg.source.display()
            );
        }
    }
    Ok(())
}

/// The map loads and has every robot's dock.
fn check_map(cfg: &SystemConfig) -> anyhow::Result<()> {
    let building = umr_map::load(cfg.map_path())
        .map_err(|e| anyhow::anyhow!("{}: system.map: {e}", cfg.source.display()))?;
    let names: Vec<&str> = building.locations().map(|l| l.name.as_str()).collect();
    cfg.check_against_locations(names.iter().copied())?;
    Ok(())
}
