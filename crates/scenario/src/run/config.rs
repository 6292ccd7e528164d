//! The run's system: which bus it uses, its addresses, and the config the launcher is given
//! (the scenario's, with the run's data folder, ports, clock and batteries).

use std::path::Path;

use anyhow::{bail, Context};

use crate::file::Scenario;

/// The bus the run's system uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Backend {
    /// Our router (`umr bus router`), as a child process of the launcher.
    Tcp,
    /// Zenoh: a Zenoh router inside the launcher's process, every agent (and the runner) a
    /// Zenoh client of it. Needs `umr` built with the `zenoh` feature.
    Zenoh,
}

impl Backend {
    pub fn as_str(self) -> &'static str {
        match self {
            Backend::Tcp => "tcp",
            Backend::Zenoh => "zenoh",
        }
    }

    /// The one a config names (`bus.backend`).
    pub fn of(cfg: &umr_config::SystemConfig) -> Backend {
        if cfg.bus.is_zenoh() {
            Backend::Zenoh
        } else {
            Backend::Tcp
        }
    }

    /// Refuses the Zenoh backend in a binary built without it, saying how to build it.
    pub fn check_built(self) -> anyhow::Result<()> {
        if self == Backend::Zenoh && !umr_bus::ZENOH_BUILT {
            bail!(
                "the Zenoh backend was asked for, but this umr was built without the `zenoh` \
                 feature (build it with `cargo build -p umr-cli --features zenoh`, or run on \
                 the TCP backend: --backend tcp)"
            );
        }
        Ok(())
    }
}

/// The system's addresses for this run.
#[derive(Debug, Clone)]
pub struct Addresses {
    /// The bus's backend.
    pub backend: Backend,
    /// Where the bus router listens, `HOST:PORT`: our router (`bus.address`), or the Zenoh
    /// router the launcher runs (`bus.zenoh.router_listen = ["tcp/HOST:PORT"]`).
    pub bus: String,
    pub web: String,
    pub onboard_base: u16,
}

impl Addresses {
    /// The endpoint the agents' sessions (and the runner's) open, as `umr_bus::Config::connect`
    /// reads it.
    pub fn bus_endpoint(&self) -> String {
        match self.backend {
            Backend::Tcp => self.bus.clone(),
            Backend::Zenoh => format!("zenoh:tcp/{}", self.bus),
        }
    }
}

/// Writes the run's config: the scenario's config with its map path made absolute, and the
/// run's data folder, ports, start time, rtf, seed, people and batteries. The bus is the one of
/// `addr`: on TCP, our router at `addr.bus`; on Zenoh, the launcher's in-process Zenoh router
/// listening at `tcp/{addr.bus}` with every agent a client of it (whatever `[bus.zenoh]` the
/// scenario's config had: a run is one machine, on its own free port).
pub fn derived_config(
    sc: &Scenario,
    rtf: f64,
    data: &Path,
    addr: &Addresses,
) -> anyhow::Result<String> {
    let file = &sc.config;
    let text =
        std::fs::read_to_string(file).with_context(|| format!("cannot read {}", file.display()))?;
    let mut t: toml::Table =
        toml::from_str(&text).with_context(|| format!("{} is not TOML", file.display()))?;
    let mut system = take_section(&mut t, "system", file)?;
    run_system(&mut system, sc, rtf, data);
    t.insert("system".into(), system.into());
    let mut bus = take_section(&mut t, "bus", file)?;
    run_bus(&mut bus, addr);
    t.insert("bus".into(), bus.into());
    let mut web = take_section(&mut t, "web", file)?;
    web.insert("listen".into(), addr.web.clone().into());
    web.insert(
        "onboard_base_port".into(),
        (addr.onboard_base as i64).into(),
    );
    t.insert("web".into(), web.into());
    let mut sim = take_section(&mut t, "sim", file)?;
    if let Some(seed) = sc.seed {
        sim.insert("seed".into(), (seed as i64).into());
    }
    if let Some(p) = sc.people {
        sim.insert("people".into(), (p as i64).into());
    }
    t.insert("sim".into(), sim.into());
    set_batteries(&mut t, sc);
    Ok(format!(
        "# Written by `umr scenario run` for scenario {:?} from {}.\n{}",
        sc.name,
        file.display(),
        toml::to_string(&t)?
    ))
}

/// Section `[name]` of the config `file`, taken out of it to be changed (empty if it has none).
fn take_section(t: &mut toml::Table, name: &str, file: &Path) -> anyhow::Result<toml::Table> {
    match t.remove(name) {
        None => Ok(toml::Table::new()),
        Some(toml::Value::Table(s)) => Ok(s),
        Some(_) => bail!("{}: [{name}] is not a table", file.display()),
    }
}

/// `[system]`: the map where the config's folder says, the run's data folder, start and rate.
fn run_system(system: &mut toml::Table, sc: &Scenario, rtf: f64, data: &Path) {
    let dir = sc.config.parent().unwrap_or(Path::new("."));
    if let Some(toml::Value::String(map)) = system.get("map") {
        let abs = dir.join(map);
        let abs = abs.canonicalize().unwrap_or(abs);
        system.insert("map".into(), abs.display().to_string().into());
    }
    system.insert("data_dir".into(), data.display().to_string().into());
    system.insert(
        "start_time".into(),
        umr_interface::timefmt::format_rfc3339(sc.start).into(),
    );
    system.insert("rtf".into(), rtf.into());
}

/// `[bus]`: the run's backend on the run's port.
fn run_bus(bus: &mut toml::Table, addr: &Addresses) {
    bus.insert("backend".into(), addr.backend.as_str().into());
    match addr.backend {
        Backend::Tcp => {
            bus.insert("address".into(), addr.bus.clone().into());
        }
        Backend::Zenoh => {
            let ep = toml::Value::Array(vec![format!("tcp/{}", addr.bus).into()]);
            let mut z = toml::Table::new();
            z.insert("mode".into(), "client".into());
            z.insert("connect".into(), ep.clone());
            z.insert("listen".into(), toml::Value::Array(Vec::new()));
            z.insert("router".into(), true.into());
            z.insert("router_listen".into(), ep);
            z.insert("router_connect".into(), toml::Value::Array(Vec::new()));
            bus.insert("zenoh".into(), z.into());
        }
    }
}

/// `[[robot]]`: the charge each starts with and the capacity of a worn battery, as the scenario
/// says.
fn set_batteries(t: &mut toml::Table, sc: &Scenario) {
    let Some(toml::Value::Array(robots)) = t.get_mut("robot") else {
        return;
    };
    for r in robots.iter_mut() {
        if let toml::Value::Table(r) = r {
            let id = r
                .get("id")
                .and_then(|v| v.as_str())
                .unwrap_or("")
                .to_string();
            if let Some(b) = sc.robot_battery.get(&id) {
                r.insert("battery".into(), (*b).into());
            }
            if let Some(c) = sc.robot_battery_capacity.get(&id) {
                r.insert("battery_capacity".into(), (*c).into());
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn alice_water() -> Scenario {
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
        crate::load(&root.join("scenarios/alice-water.toml")).expect("alice-water loads")
    }

    fn addresses(backend: Backend) -> Addresses {
        Addresses {
            backend,
            bus: "127.0.0.1:17001".into(),
            web: "127.0.0.1:17002".into(),
            onboard_base: 17010,
        }
    }

    #[test]
    fn the_derived_config_puts_the_bus_on_the_run_s_port() {
        let sc = alice_water();
        let data = Path::new("/tmp/umr-run-test-data");
        let text = derived_config(&sc, 1.0, data, &addresses(Backend::Tcp)).unwrap();
        let cfg = umr_config::SystemConfig::parse(&text, &sc.config).unwrap();
        assert!(!cfg.bus.is_zenoh());
        assert_eq!(cfg.bus.endpoint(), "127.0.0.1:17001");
        assert_eq!(addresses(Backend::Tcp).bus_endpoint(), "127.0.0.1:17001");
        assert_eq!(cfg.web.listen, "127.0.0.1:17002");
        assert_eq!(cfg.web.onboard_base_port, 17010);
    }

    #[test]
    fn on_zenoh_every_agent_is_a_client_of_the_launcher_s_router_on_the_run_s_port() {
        let sc = alice_water();
        let data = Path::new("/tmp/umr-run-test-data");
        let addr = addresses(Backend::Zenoh);
        let text = derived_config(&sc, 1.0, data, &addr).unwrap();
        let t: toml::Table = toml::from_str(&text).unwrap();
        let bus = t["bus"].as_table().unwrap();
        assert_eq!(bus["backend"].as_str(), Some("zenoh"));
        let z = bus["zenoh"].as_table().unwrap();
        assert_eq!(z["mode"].as_str(), Some("client"));
        assert_eq!(z["router"].as_bool(), Some(true));
        for key in ["connect", "router_listen"] {
            assert_eq!(
                z[key].as_array().unwrap(),
                &vec![toml::Value::from("tcp/127.0.0.1:17001")],
                "{key}"
            );
        }
        assert_eq!(addr.bus_endpoint(), "zenoh:tcp/127.0.0.1:17001");
        match (
            umr_config::SystemConfig::parse(&text, &sc.config),
            umr_bus::ZENOH_BUILT,
        ) {
            (Ok(cfg), true) => {
                assert_eq!(
                    cfg.bus.endpoint(),
                    "zenoh:client;connect=tcp/127.0.0.1:17001"
                );
                assert_eq!(cfg.bus.zenoh.router_listen, ["tcp/127.0.0.1:17001"]);
            }
            (Err(e), false) => assert!(e.to_string().contains("`zenoh` feature"), "{e}"),
            (result, built) => panic!("zenoh built: {built}, but parsing gave {result:?}"),
        }
    }

    /// The whole derived config of a scenario that sets batteries, on each backend, pinned (the
    /// repository's folder written ROOT).
    #[test]
    fn the_derived_config_is_pinned() {
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
        let sc = crate::load(&root.join("scenarios/low-battery.toml")).expect("low-battery loads");
        assert!(!sc.robot_battery.is_empty());
        let data = Path::new("/tmp/umr-run-test-data");
        let root = root.canonicalize().unwrap().display().to_string();
        let mut got = String::new();
        for backend in [Backend::Tcp, Backend::Zenoh] {
            let text = derived_config(&sc, 2.5, data, &addresses(backend)).unwrap();
            got += &text.replace(&root, "ROOT");
        }
        let path =
            Path::new(env!("CARGO_MANIFEST_DIR")).join("src/run/testdata/derived-low-battery.toml");
        if std::env::var_os("UMR_PIN_WRITE").is_some() {
            std::fs::create_dir_all(path.parent().unwrap()).unwrap();
            std::fs::write(&path, &got).unwrap();
        }
        let want = std::fs::read_to_string(&path).unwrap();
        assert!(got == want, "the derived config changed; got:\n{got}");
    }

    #[test]
    fn the_zenoh_backend_is_refused_clearly_where_it_is_not_built() {
        assert!(Backend::Tcp.check_built().is_ok());
        match (Backend::Zenoh.check_built(), umr_bus::ZENOH_BUILT) {
            (Ok(()), true) => {}
            (Err(e), false) => {
                let text = e.to_string();
                assert!(text.contains("`zenoh` feature"), "{text}");
                assert!(text.contains("--features zenoh"), "{text}");
            }
            (result, built) => panic!("zenoh built: {built}, but the check gave {result:?}"),
        }
    }
}
