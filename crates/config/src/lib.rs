//! The system configuration every UMR process reads: which map, which robots (and their docks),
//! where the bus and the web listen, where data is kept, how fast simulated time runs, and how
//! each agent is supervised.
//!
//! A config is TOML (`config/default.toml` is the default). Loading checks everything it can
//! without the map — unknown keys, unknown agents, duplicate or invalid robot ids, bad addresses,
//! a missing map file — and reports every problem at once, each with the file and the item.
//! Checks that need the map (a robot whose dock is not a location of the map) are done by
//! [`SystemConfig::check_against_locations`].

use std::collections::BTreeMap;
use std::net::SocketAddr;
use std::path::{Path, PathBuf};

use serde::Deserialize;

/// Every agent the launcher knows, in start order. `robot` agents run once per robot.
pub const AGENTS: &[(&str, AgentScope)] = &[
    ("kbase", AgentScope::Server),
    ("sim", AgentScope::World),
    ("scheduling", AgentScope::Server),
    ("executing-manager", AgentScope::Server),
    ("navigation", AgentScope::Robot),
    ("onboard-ui", AgentScope::Robot),
    ("behavior-planner", AgentScope::Robot),
    ("robot-manager", AgentScope::Robot),
    ("interface", AgentScope::Server),
];

/// Whether an agent runs once for the system or once per robot.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AgentScope {
    Server,
    World,
    Robot,
}

/// Whether the launcher restarts an agent that exits.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum RestartPolicy {
    Never,
    #[default]
    OnFailure,
    Always,
}

#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SystemConfig {
    /// Where this config was loaded from (relative paths in it are relative to its folder).
    #[serde(skip)]
    pub source: PathBuf,
    pub system: SystemSection,
    #[serde(default)]
    pub bus: BusSection,
    #[serde(default)]
    pub web: WebSection,
    #[serde(default)]
    pub sim: SimSection,
    #[serde(default, rename = "robot")]
    pub robots: Vec<RobotConfig>,
    #[serde(default)]
    pub users: UsersSection,
    /// Per-agent supervision and settings, keyed by agent name.
    #[serde(default)]
    pub agents: BTreeMap<String, AgentSection>,
}

#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SystemSection {
    /// The building map, relative to the config's folder.
    pub map: PathBuf,
    /// Where the KBase and logs live, relative to the config's folder.
    #[serde(default = "default_data_dir")]
    pub data_dir: PathBuf,
    /// Simulated seconds per wall second (0 = as fast as possible).
    #[serde(default = "one")]
    pub rtf: f64,
    /// When simulated time starts, RFC 3339 ("2026-12-14T18:30:00Z"); absent = the wall clock.
    #[serde(default)]
    pub start_time: Option<String>,
    /// The time zone offset of the building from UTC, hours (for "HH:MM" requests and display).
    #[serde(default)]
    pub utc_offset_hours: i32,
}

#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BusSection {
    /// "tcp" (our router) or "zenoh" (needs the `zenoh` feature).
    #[serde(default = "default_backend")]
    pub backend: String,
    /// Where the router listens and every client connects (the "tcp" backend).
    #[serde(default = "default_bus_addr")]
    pub address: String,
    /// The "zenoh" backend's modes and endpoints.
    #[serde(default)]
    pub zenoh: ZenohSection,
}

impl Default for BusSection {
    fn default() -> Self {
        BusSection {
            backend: default_backend(),
            address: default_bus_addr(),
            zenoh: ZenohSection::default(),
        }
    }
}

impl BusSection {
    pub fn is_zenoh(&self) -> bool {
        self.backend == "zenoh"
    }

    /// What every agent's session connects to, as the bus crate reads it (`umr_bus::Config::
    /// connect`, `UMR_BUS`): the router's address, or `zenoh:MODE;connect=...;listen=...`.
    pub fn endpoint(&self) -> String {
        if !self.is_zenoh() {
            return self.address.clone();
        }
        let z = &self.zenoh;
        let mut e = format!("zenoh:{}", z.mode);
        if !z.connect.is_empty() {
            e.push_str(&format!(";connect={}", z.connect.join(",")));
        }
        if !z.listen.is_empty() {
            e.push_str(&format!(";listen={}", z.listen.join(",")));
        }
        e
    }
}

/// `[bus.zenoh]`: how agents join a Zenoh network, and the router `umr launch` runs.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ZenohSection {
    /// Each agent's session: "client" (through a router), "peer" or "router".
    #[serde(default = "default_zenoh_mode")]
    pub mode: String,
    /// Endpoints the agents connect to (`tcp/HOST:PORT`).
    #[serde(default = "default_zenoh_endpoints")]
    pub connect: Vec<String>,
    /// Endpoints the agents listen on (peer or router mode; `tcp/HOST:0` picks a port).
    #[serde(default)]
    pub listen: Vec<String>,
    /// Whether `umr launch` runs a Zenoh router in-process (as `zenohd` would).
    #[serde(default = "yes")]
    pub router: bool,
    /// Where that router listens.
    #[serde(default = "default_zenoh_endpoints")]
    pub router_listen: Vec<String>,
    /// Other routers (other machines) that router connects to.
    #[serde(default)]
    pub router_connect: Vec<String>,
}

impl Default for ZenohSection {
    fn default() -> Self {
        ZenohSection {
            mode: default_zenoh_mode(),
            connect: default_zenoh_endpoints(),
            listen: Vec::new(),
            router: true,
            router_listen: default_zenoh_endpoints(),
            router_connect: Vec::new(),
        }
    }
}

#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WebSection {
    #[serde(default = "default_web_addr")]
    pub listen: String,
    /// Where each robot's onboard touch-screen page is served: this port, then the next ones.
    #[serde(default = "default_onboard_port")]
    pub onboard_base_port: u16,
}

impl Default for WebSection {
    fn default() -> Self {
        WebSection {
            listen: default_web_addr(),
            onboard_base_port: default_onboard_port(),
        }
    }
}

#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SimSection {
    #[serde(default = "one_u64")]
    pub seed: u64,
    /// People walking between random locations.
    #[serde(default)]
    pub people: u32,
    /// Sensor rate, Hz.
    #[serde(default = "ten")]
    pub sensor_hz: f64,
}

impl Default for SimSection {
    fn default() -> Self {
        SimSection {
            seed: 1,
            people: 0,
            sensor_hz: 10.0,
        }
    }
}

#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobotConfig {
    pub id: String,
    /// The robot's home and charging dock: a location name of the map.
    pub dock: String,
    /// Initial battery charge, 0..=1.
    #[serde(default = "one")]
    pub battery: f64,
    /// The share of a new battery's capacity the robot's battery still holds (a worn one: 0.2
    /// holds a fifth, so, as a fraction of its charge, it drains and charges five times as
    /// fast as the sim's battery model and the scheduler's expect). Within 0.01..=1; default 1.
    #[serde(default = "one")]
    pub battery_capacity: f64,
}

/// The smallest `battery_capacity` allowed (a battery holding 1 % of a new one's charge).
pub const MIN_BATTERY_CAPACITY: f64 = 0.01;

/// Checks a robot's `battery_capacity`; the error names the key.
pub fn check_battery_capacity(c: f64) -> Result<(), String> {
    if c.is_finite() && (MIN_BATTERY_CAPACITY..=1.0).contains(&c) {
        Ok(())
    } else {
        Err(format!(
            "battery_capacity must be within {MIN_BATTERY_CAPACITY}..=1 (the share of a new \
             battery's capacity the robot's battery holds), got {c}"
        ))
    }
}

#[derive(Debug, Clone, PartialEq, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct UsersSection {
    /// Demo accounts created at first launch; each one's password is its name.
    #[serde(default)]
    pub demo: Vec<String>,
    /// The admin account created at first launch, with a generated password printed once.
    #[serde(default)]
    pub admin: Option<String>,
}

#[derive(Debug, Clone, PartialEq, Deserialize, Default)]
pub struct AgentSection {
    #[serde(default)]
    pub restart: RestartPolicy,
    /// Don't start this agent (e.g. a real robot runs its own robot-side agents).
    #[serde(default)]
    pub disabled: bool,
    /// The agent's own settings; each agent parses and checks its keys.
    #[serde(flatten)]
    pub settings: toml::Table,
}

fn default_data_dir() -> PathBuf {
    PathBuf::from("../data")
}
fn one() -> f64 {
    1.0
}
fn one_u64() -> u64 {
    1
}
fn ten() -> f64 {
    10.0
}
fn default_backend() -> String {
    "tcp".into()
}
fn default_zenoh_mode() -> String {
    "client".into()
}
fn default_zenoh_endpoints() -> Vec<String> {
    vec!["tcp/127.0.0.1:7447".into()]
}
fn yes() -> bool {
    true
}
fn default_bus_addr() -> String {
    "127.0.0.1:7450".into()
}
fn default_web_addr() -> String {
    "127.0.0.1:8080".into()
}
fn default_onboard_port() -> u16 {
    8090
}

/// Everything wrong with a config, each problem with where it is.
#[derive(Debug, thiserror::Error)]
#[error("{}", .problems.iter().map(|p| format!("{}: {p}", .file.display())).collect::<Vec<_>>().join("\n"))]
pub struct ConfigError {
    pub file: PathBuf,
    pub problems: Vec<String>,
}

impl SystemConfig {
    /// Reads and checks a config file.
    pub fn load(path: &Path) -> Result<SystemConfig, ConfigError> {
        let text = std::fs::read_to_string(path).map_err(|e| ConfigError {
            file: path.to_path_buf(),
            problems: vec![format!("cannot read: {e}")],
        })?;
        Self::parse(&text, path)
    }

    /// Parses and checks config text that came from `path`.
    pub fn parse(text: &str, path: &Path) -> Result<SystemConfig, ConfigError> {
        let mut cfg: SystemConfig = toml::from_str(text).map_err(|e| ConfigError {
            file: path.to_path_buf(),
            problems: vec![e.to_string().trim_end().to_string()],
        })?;
        cfg.source = path.to_path_buf();
        let problems = cfg.problems();
        if problems.is_empty() {
            Ok(cfg)
        } else {
            Err(ConfigError {
                file: path.to_path_buf(),
                problems,
            })
        }
    }

    fn problems(&self) -> Vec<String> {
        let mut p = Vec::new();
        if !(self.system.rtf.is_finite() && self.system.rtf >= 0.0) {
            p.push(format!(
                "system.rtf must be a number >= 0 (0 = as fast as possible), got {}",
                self.system.rtf
            ));
        }
        if !self.map_path().is_file() {
            p.push(format!(
                "system.map: no map file at {}",
                self.map_path().display()
            ));
        }
        if let Some(t) = &self.system.start_time {
            if parse_rfc3339(t).is_none() {
                p.push(format!(
                    "system.start_time: {t:?} is not an RFC 3339 time like 2026-12-14T18:30:00Z"
                ));
            }
        }
        if !(-12..=14).contains(&self.system.utc_offset_hours) {
            p.push(format!(
                "system.utc_offset_hours must be within -12..=14, got {}",
                self.system.utc_offset_hours
            ));
        }
        match self.bus.backend.as_str() {
            "tcp" => {}
            "zenoh" => self.zenoh_problems(&mut p),
            other => p.push(format!(
                "bus.backend must be \"tcp\" or \"zenoh\", got {other:?}"
            )),
        }
        if self.bus.address.parse::<SocketAddr>().is_err() {
            p.push(format!(
                "bus.address: {:?} is not an address like 127.0.0.1:7450",
                self.bus.address
            ));
        }
        if self.web.listen.parse::<SocketAddr>().is_err() {
            p.push(format!(
                "web.listen: {:?} is not an address like 127.0.0.1:8080",
                self.web.listen
            ));
        }
        if !(self.sim.sensor_hz.is_finite()
            && self.sim.sensor_hz > 0.0
            && self.sim.sensor_hz <= 100.0)
        {
            p.push(format!(
                "sim.sensor_hz must be within (0, 100], got {}",
                self.sim.sensor_hz
            ));
        }
        if self.robots.is_empty() {
            p.push("no [[robot]]: the system needs at least one robot".into());
        }
        let mut seen = std::collections::BTreeSet::new();
        for (i, r) in self.robots.iter().enumerate() {
            let at = format!("robot[{i}] ({:?})", r.id);
            if !umr_msgs::keys::valid_id(&r.id) {
                p.push(format!("{at}: id must be 1-64 letters, digits, '-' or '_'"));
            }
            if !seen.insert(r.id.as_str()) {
                p.push(format!("{at}: duplicate robot id"));
            }
            if r.dock.trim().is_empty() {
                p.push(format!("{at}: has no dock"));
            }
            if !(0.0..=1.0).contains(&r.battery) {
                p.push(format!(
                    "{at}: battery must be within 0..=1, got {}",
                    r.battery
                ));
            }
            if let Err(e) = check_battery_capacity(r.battery_capacity) {
                p.push(format!("{at}: {e}"));
            }
        }
        for name in self.users.demo.iter().chain(self.users.admin.iter()) {
            if !umr_msgs::keys::valid_id(name) {
                p.push(format!(
                    "users: {name:?} is not a valid user name (letters, digits, '-', '_')"
                ));
            }
        }
        for name in self.agents.keys() {
            if !AGENTS.iter().any(|(a, _)| a == name) {
                let known: Vec<_> = AGENTS.iter().map(|(a, _)| *a).collect();
                p.push(format!(
                    "agents.{name}: unknown agent (known: {})",
                    known.join(", ")
                ));
            }
        }
        p
    }

    fn zenoh_problems(&self, p: &mut Vec<String>) {
        if !umr_endpoint::ZENOH_BUILT {
            p.push(
                "bus.backend = \"zenoh\", but this umr was built without the `zenoh` feature \
                 (build it with `cargo build --release -p umr-cli --features zenoh`, or set \
                 bus.backend = \"tcp\")"
                    .into(),
            );
        }
        let z = &self.bus.zenoh;
        if umr_endpoint::ZenohMode::parse(&z.mode).is_none() {
            p.push(format!(
                "bus.zenoh.mode must be \"client\", \"peer\" or \"router\", got {:?}",
                z.mode
            ));
        }
        for (field, list) in [
            ("connect", &z.connect),
            ("listen", &z.listen),
            ("router_listen", &z.router_listen),
            ("router_connect", &z.router_connect),
        ] {
            for ep in list {
                if let Err(e) = umr_endpoint::check_zenoh_endpoint(ep) {
                    p.push(format!("bus.zenoh.{field}: {e}"));
                }
            }
        }
        if z.mode == "client" && z.connect.is_empty() {
            p.push("bus.zenoh.connect: a client needs a router endpoint to connect to".into());
        }
        if z.router && z.router_listen.is_empty() {
            p.push(
                "bus.zenoh.router_listen: the launcher's router needs an endpoint to listen on"
                    .into(),
            );
        }
    }

    /// Checks what needs the map: every robot's dock is one of `locations`.
    pub fn check_against_locations<'a>(
        &self,
        locations: impl IntoIterator<Item = &'a str> + Clone,
    ) -> Result<(), ConfigError> {
        let problems: Vec<String> = self
            .robots
            .iter()
            .enumerate()
            .filter(|(_, r)| !locations.clone().into_iter().any(|l| l == r.dock))
            .map(|(i, r)| {
                format!(
                    "robot[{i}] ({:?}): dock {:?} is not a location of the map {}",
                    r.id,
                    r.dock,
                    self.map_path().display()
                )
            })
            .collect();
        if problems.is_empty() {
            Ok(())
        } else {
            Err(ConfigError {
                file: self.source.clone(),
                problems,
            })
        }
    }

    fn base_dir(&self) -> &Path {
        self.source.parent().unwrap_or(Path::new("."))
    }

    /// The map file, resolved against the config's folder.
    pub fn map_path(&self) -> PathBuf {
        self.base_dir().join(&self.system.map)
    }

    /// The data folder, resolved against the config's folder.
    pub fn data_dir(&self) -> PathBuf {
        self.base_dir().join(&self.system.data_dir)
    }

    /// The settings and supervision of one agent (defaults when the config has none).
    pub fn agent(&self, name: &str) -> AgentSection {
        self.agents.get(name).cloned().unwrap_or_default()
    }

    pub fn robot(&self, id: &str) -> Option<&RobotConfig> {
        self.robots.iter().find(|r| r.id == id)
    }

    /// Simulated time at start: the configured one, or `wall_now`.
    pub fn start_time(&self, wall_now: umr_msgs::SimTime) -> umr_msgs::SimTime {
        self.system
            .start_time
            .as_deref()
            .and_then(parse_rfc3339)
            .unwrap_or(wall_now)
    }
}

/// The environment variable that sets `web.onboard_base_port` over the config's. The launcher
/// sets it on every process it starts, so that the onboard screens it picked ports for (and
/// the interface's links to them) agree; [`Overrides::apply`] reads it.
pub const ONBOARD_BASE_ENV: &str = "UMR_ONBOARD_BASE";

/// The onboard screens' base port that `value` (of [`ONBOARD_BASE_ENV`]) names, if set.
fn onboard_base_from(value: Option<&str>) -> Result<Option<u16>, String> {
    match value {
        None => Ok(None),
        Some(v) => match v.trim().parse::<u16>() {
            Ok(port) if port > 0 => Ok(Some(port)),
            _ => Err(format!(
                "{ONBOARD_BASE_ENV} must be a port 1 to 65535 (web.onboard_base_port), got {v:?}"
            )),
        },
    }
}

/// Command-line overrides of a config, so that several systems can run side by side
/// (`umr launch CONFIG --data-dir DIR --web ADDR --bus ADDR --rtf X`). The launcher passes the
/// same overrides to every agent it starts.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Overrides {
    pub data_dir: Option<PathBuf>,
    pub web: Option<String>,
    pub bus: Option<String>,
    pub rtf: Option<f64>,
}

impl Overrides {
    /// Applies the overrides (and [`ONBOARD_BASE_ENV`], when set) and checks the result again.
    /// A relative `data_dir` given on the command line is relative to the current folder, not
    /// to the config's.
    pub fn apply(&self, cfg: &mut SystemConfig) -> Result<(), ConfigError> {
        if let Some(d) = &self.data_dir {
            let abs = if d.is_absolute() {
                d.clone()
            } else {
                std::env::current_dir().unwrap_or_default().join(d)
            };
            cfg.system.data_dir = abs;
        }
        if let Some(w) = &self.web {
            cfg.web.listen = w.clone();
        }
        if let Some(b) = &self.bus {
            cfg.bus.address = b.clone();
            if cfg.bus.is_zenoh() {
                // The launcher's router listens there and the agents connect there.
                let ep = format!("tcp/{b}");
                cfg.bus.zenoh.connect = vec![ep.clone()];
                cfg.bus.zenoh.router_listen = vec![ep];
            }
        }
        if let Some(r) = self.rtf {
            cfg.system.rtf = r;
        }
        let mut problems = cfg.problems();
        match onboard_base_from(std::env::var(ONBOARD_BASE_ENV).ok().as_deref()) {
            Ok(Some(port)) => cfg.web.onboard_base_port = port,
            Ok(None) => {}
            Err(e) => problems.push(e),
        }
        if problems.is_empty() {
            Ok(())
        } else {
            Err(ConfigError {
                file: cfg.source.clone(),
                problems,
            })
        }
    }

    /// The overrides as command-line arguments, for the processes the launcher starts.
    pub fn to_args(&self) -> Vec<String> {
        let mut a = Vec::new();
        if let Some(d) = &self.data_dir {
            a.push("--data-dir".to_string());
            a.push(d.display().to_string());
        }
        if let Some(w) = &self.web {
            a.push("--web".into());
            a.push(w.clone());
        }
        if let Some(b) = &self.bus {
            a.push("--bus".into());
            a.push(b.clone());
        }
        if let Some(r) = self.rtf {
            a.push("--rtf".into());
            a.push(r.to_string());
        }
        a
    }
}

/// Parses `YYYY-MM-DDTHH:MM[:SS[.fff]](Z|±HH:MM)` into ms since the epoch. Plain, so that the
/// config crate needs no date library; the web agent uses a full one.
pub fn parse_rfc3339(s: &str) -> Option<umr_msgs::SimTime> {
    let b = s.as_bytes();
    if b.len() < 17 || b[4] != b'-' || b[7] != b'-' || !(b[10] == b'T' || b[10] == b' ') {
        return None;
    }
    let num = |r: std::ops::Range<usize>| -> Option<i64> {
        let t = s.get(r)?;
        t.bytes()
            .all(|c| c.is_ascii_digit())
            .then(|| t.parse().ok())?
    };
    let (y, mo, d, h, mi) = (
        num(0..4)?,
        num(5..7)?,
        num(8..10)?,
        num(11..13)?,
        num(14..16)?,
    );
    if b[13] != b':' {
        return None;
    }
    let mut i = 16;
    let mut sec = 0i64;
    let mut ms = 0i64;
    if b.get(i) == Some(&b':') {
        sec = num(i + 1..i + 3)?;
        i += 3;
        if b.get(i) == Some(&b'.') {
            let start = i + 1;
            let mut end = start;
            while end < b.len() && b[end].is_ascii_digit() {
                end += 1;
            }
            let frac = s.get(start..end)?;
            if frac.is_empty() {
                return None;
            }
            let three: String = frac.chars().chain("000".chars()).take(3).collect();
            ms = three.parse().ok()?;
            i = end;
        }
    }
    let offset_min = match s.get(i..)? {
        "Z" | "z" => 0,
        tz if tz.len() == 6 && (tz.starts_with('+') || tz.starts_with('-')) => {
            let oh: i64 = tz.get(1..3)?.parse().ok()?;
            let om: i64 = tz.get(4..6)?.parse().ok()?;
            let sign = if tz.starts_with('-') { -1 } else { 1 };
            sign * (oh * 60 + om)
        }
        _ => return None,
    };
    if !(1..=12).contains(&mo) || !(1..=31).contains(&d) || h > 23 || mi > 59 || sec > 60 {
        return None;
    }
    let days = days_from_civil(y, mo, d);
    let secs = days * 86_400 + h * 3600 + mi * 60 + sec - offset_min * 60;
    Some(umr_msgs::SimTime(secs * 1000 + ms))
}

/// Days since 1970-01-01 of a proleptic Gregorian date (H. Hinnant's algorithm).
fn days_from_civil(y: i64, m: i64, d: i64) -> i64 {
    let y = if m <= 2 { y - 1 } else { y };
    let era = if y >= 0 { y } else { y - 399 } / 400;
    let yoe = y - era * 400;
    let mp = (m + 9) % 12;
    let doy = (153 * mp + 2) / 5 + d - 1;
    let doe = yoe * 365 + yoe / 4 - yoe / 100 + doy;
    era * 146_097 + doe - 719_468
}

#[cfg(test)]
mod tests {
    use super::*;

    fn write_map(dir: &Path) {
        std::fs::write(dir.join("m.toml"), "# a map").unwrap();
    }

    const GOOD: &str = r#"
[system]
map = "m.toml"
rtf = 50
start_time = "2026-12-14T18:30:00Z"

[[robot]]
id = "cobot1"
dock = "dock-1"

[[robot]]
id = "cobot2"
dock = "dock-2"

[users]
demo = ["alice", "bob"]
admin = "admin"

[agents.sim]
restart = "always"

[agents.navigation]
blocked_timeout_s = 60
"#;

    #[test]
    fn loads_a_good_config_with_defaults() {
        let dir = tempfile::tempdir().unwrap();
        write_map(dir.path());
        let path = dir.path().join("c.toml");
        let cfg = SystemConfig::parse(GOOD, &path).unwrap();
        assert_eq!(cfg.robots.len(), 2);
        assert_eq!(
            cfg.robots[0].battery_capacity, 1.0,
            "a new battery by default"
        );
        assert_eq!(cfg.bus.address, "127.0.0.1:7450");
        assert_eq!(cfg.web.listen, "127.0.0.1:8080");
        assert_eq!(cfg.agent("sim").restart, RestartPolicy::Always);
        assert_eq!(cfg.agent("kbase").restart, RestartPolicy::OnFailure);
        assert_eq!(
            cfg.agent("navigation").settings.get("blocked_timeout_s"),
            Some(&toml::Value::Integer(60))
        );
        assert_eq!(cfg.map_path(), dir.path().join("m.toml"));
        assert_eq!(cfg.start_time(umr_msgs::SimTime(0)).0, 1_797_273_000_000);
        assert!(cfg.check_against_locations(["dock-1", "dock-2"]).is_ok());
        let err = cfg.check_against_locations(["dock-1"]).unwrap_err();
        assert!(err.to_string().contains("dock \"dock-2\""), "{err}");
    }

    #[test]
    fn reports_every_problem_at_once() {
        let dir = tempfile::tempdir().unwrap();
        let bad = r#"
[system]
map = "missing.toml"
rtf = -1
[bus]
address = "nowhere"
[[robot]]
id = "a/b"
dock = ""
[[robot]]
id = "a/b"
dock = "d"
battery_capacity = 0
[agents.teleporter]
restart = "never"
"#;
        let err = SystemConfig::parse(bad, &dir.path().join("bad.toml")).unwrap_err();
        let text = err.to_string();
        for needle in [
            "system.rtf",
            "no map file",
            "bus.address",
            "id must be",
            "duplicate robot id",
            "has no dock",
            "battery_capacity must be within 0.01..=1",
            "agents.teleporter: unknown agent",
        ] {
            assert!(text.contains(needle), "missing {needle:?} in:\n{text}");
        }
        assert!(text.contains("bad.toml"), "{text}");
    }

    #[test]
    fn unknown_keys_and_bad_types_are_named() {
        let dir = tempfile::tempdir().unwrap();
        write_map(dir.path());
        let err = SystemConfig::parse(
            "[system]\nmap = \"m.toml\"\nrtff = 3\n",
            &dir.path().join("c.toml"),
        )
        .unwrap_err();
        assert!(err.to_string().contains("rtff"), "{err}");
        let err = SystemConfig::parse(
            "[system]\nmap = \"m.toml\"\n[[robot]]\nid = 3\ndock = \"d\"\n",
            &dir.path().join("c.toml"),
        )
        .unwrap_err();
        assert!(err.to_string().contains("id"), "{err}");
    }

    #[test]
    fn overrides_apply_and_are_checked() {
        let dir = tempfile::tempdir().unwrap();
        write_map(dir.path());
        let mut cfg = SystemConfig::parse(GOOD, &dir.path().join("c.toml")).unwrap();
        let o = Overrides {
            data_dir: Some(dir.path().join("d")),
            web: Some("127.0.0.1:9999".into()),
            bus: Some("127.0.0.1:7999".into()),
            rtf: Some(200.0),
        };
        o.apply(&mut cfg).unwrap();
        assert_eq!(cfg.data_dir(), dir.path().join("d"));
        assert_eq!(cfg.web.listen, "127.0.0.1:9999");
        assert_eq!(cfg.bus.address, "127.0.0.1:7999");
        assert_eq!(cfg.system.rtf, 200.0);
        assert_eq!(o.to_args().len(), 8);
        let bad = Overrides {
            bus: Some("nope".into()),
            ..Default::default()
        };
        assert!(bad
            .apply(&mut cfg)
            .unwrap_err()
            .to_string()
            .contains("bus.address"));
    }

    #[test]
    fn the_onboard_base_from_the_environment_is_a_port() {
        assert_eq!(onboard_base_from(None), Ok(None));
        assert_eq!(onboard_base_from(Some("17090")), Ok(Some(17090)));
        for bad in ["0", "70000", "x", ""] {
            let e = onboard_base_from(Some(bad)).unwrap_err();
            assert!(e.contains(ONBOARD_BASE_ENV), "{e}");
        }
    }

    #[test]
    fn zenoh_section_gives_the_agents_endpoint() {
        let dir = tempfile::tempdir().unwrap();
        write_map(dir.path());
        let cfg = SystemConfig::parse(GOOD, &dir.path().join("c.toml")).unwrap();
        assert_eq!(cfg.bus.endpoint(), "127.0.0.1:7450");
        let text = GOOD.replace(
            "[users]",
            "[bus]\nbackend = \"zenoh\"\n[bus.zenoh]\nmode = \"peer\"\n\
             connect = [\"tcp/10.0.0.1:7447\"]\nlisten = [\"tcp/0.0.0.0:0\"]\n[users]",
        );
        match (
            SystemConfig::parse(&text, &dir.path().join("z.toml")),
            umr_endpoint::ZENOH_BUILT,
        ) {
            (Ok(mut cfg), true) => {
                assert_eq!(
                    cfg.bus.endpoint(),
                    "zenoh:peer;connect=tcp/10.0.0.1:7447;listen=tcp/0.0.0.0:0"
                );
                assert!(cfg.bus.zenoh.router);
                assert_eq!(cfg.bus.zenoh.router_listen, ["tcp/127.0.0.1:7447"]);
                // The endpoint string is what the bus crate parses.
                let ep = umr_endpoint::Endpoint::parse(&cfg.bus.endpoint()).unwrap();
                assert!(ep.is_zenoh());
                let o = Overrides {
                    bus: Some("127.0.0.1:17447".into()),
                    ..Default::default()
                };
                o.apply(&mut cfg).unwrap();
                assert_eq!(cfg.bus.zenoh.connect, ["tcp/127.0.0.1:17447"]);
                assert_eq!(cfg.bus.zenoh.router_listen, ["tcp/127.0.0.1:17447"]);
            }
            (Err(e), false) => {
                let text = e.to_string();
                assert!(text.contains("without the `zenoh` feature"), "{text}");
                assert!(text.contains("z.toml"), "{text}");
            }
            (result, built) => panic!("zenoh built: {built}, but parsing gave {result:?}"),
        }
    }

    #[test]
    fn the_shipped_zenoh_config_loads_where_zenoh_is_built() {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config/zenoh.toml");
        match (SystemConfig::load(&path), umr_endpoint::ZENOH_BUILT) {
            (Ok(cfg), true) => {
                assert_eq!(
                    cfg.bus.endpoint(),
                    "zenoh:client;connect=tcp/127.0.0.1:7447"
                );
                assert!(cfg.bus.zenoh.router);
                let default =
                    SystemConfig::load(&path.with_file_name("default.toml")).expect("default");
                // The same system otherwise.
                assert_eq!(cfg.robots, default.robots);
                assert_eq!(cfg.agents, default.agents);
            }
            (Err(e), false) => assert!(e.to_string().contains("`zenoh` feature"), "{e}"),
            (result, built) => panic!("zenoh built: {built}, but loading gave {result:?}"),
        }
    }

    #[test]
    fn bad_zenoh_settings_are_named() {
        let dir = tempfile::tempdir().unwrap();
        write_map(dir.path());
        let text = GOOD.replace(
            "[users]",
            "[bus]\nbackend = \"zenoh\"\n[bus.zenoh]\nmode = \"boss\"\n\
             connect = [\"udp/1.2.3.4:5\"]\nrouter_listen = []\nlisten = [\"tcp/x\"]\n[users]",
        );
        let err = SystemConfig::parse(&text, &dir.path().join("c.toml")).unwrap_err();
        let text = err.to_string();
        for needle in [
            "bus.zenoh.mode must be",
            "bus.zenoh.connect: Zenoh endpoint `udp/1.2.3.4:5`",
            "bus.zenoh.listen: Zenoh endpoint `tcp/x`",
            "bus.zenoh.router_listen",
        ] {
            assert!(text.contains(needle), "missing {needle:?} in:\n{text}");
        }
        let typo = GOOD.replace("[users]", "[bus.zenoh]\nlisten_on = []\n[users]");
        let err = SystemConfig::parse(&typo, &dir.path().join("c.toml")).unwrap_err();
        assert!(err.to_string().contains("listen_on"), "{err}");
    }

    #[test]
    fn rfc3339_parses_and_refuses() {
        assert_eq!(
            parse_rfc3339("1970-01-01T00:00:00Z"),
            Some(umr_msgs::SimTime(0))
        );
        assert_eq!(
            parse_rfc3339("1970-01-01T01:00:00.5+01:00"),
            Some(umr_msgs::SimTime(500))
        );
        assert_eq!(
            parse_rfc3339("2000-03-01T00:00Z"),
            Some(umr_msgs::SimTime(951_868_800_000))
        );
        for bad in [
            "",
            "2026-13-01T00:00:00Z",
            "2026-12-14",
            "2026-12-14T18:30:00",
            "x",
        ] {
            assert_eq!(parse_rfc3339(bad), None, "{bad:?}");
        }
    }
}
