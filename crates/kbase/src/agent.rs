//! The kbase agent: [`KbaseCore`] on the bus. It answers every `umr/kbase/**` query, records
//! the robots' states from `umr/robot/*/state` (sampled), and follows `umr/clock` only to stamp
//! what it stores in sim time; it answers on the wall clock before any sim runs.
//!
//! [`KbaseAgent`] is the [`umr_agent::Core`] (still no I/O beyond the store); [`run_agent_on`] is
//! the thin runtime the launcher calls as `umr agent kbase`.

use std::path::PathBuf;

use serde::Deserialize;
use umr_agent::{Core, Declarations, Input, Output, Outputs};
use umr_msgs::{keys, ClockTick, RobotState, SimTime};
use umr_runtime::{run, ClockMode};

use crate::core::KbaseCore;
use crate::store::{Store, StoreOptions};

/// What the kbase agent needs to run.
#[derive(Debug, Clone, PartialEq)]
pub struct AgentConfig {
    /// The router, `host:port`.
    pub bus: String,
    /// The kbase file.
    pub db: PathBuf,
    pub nominal_speed_mps: f64,
    pub store: StoreOptions,
    /// Accounts made at first launch (see [`Store::ensure_accounts`]).
    pub demo_users: Vec<String>,
    pub admin_user: Option<String>,
}

/// `[agents.kbase]` in the system config; every key optional.
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct Settings {
    /// The kbase file; relative paths are inside the data directory.
    db: Option<PathBuf>,
    nominal_speed_mps: Option<f64>,
    state_sample_ms: Option<i64>,
    state_retention_hours: Option<f64>,
    state_max_rows_per_robot: Option<i64>,
}

impl AgentConfig {
    /// The kbase's config from the system config: its file in the data directory (or
    /// `[agents.kbase] db`), the bus address, the first-launch accounts and the optional
    /// settings `nominal_speed_mps`, `state_sample_ms`, `state_retention_hours`,
    /// `state_max_rows_per_robot`. Every problem is named.
    pub fn from_system(cfg: &umr_config::SystemConfig) -> Result<AgentConfig, String> {
        let table = cfg.agent("kbase").settings;
        let settings: Settings = toml::Value::Table(table)
            .try_into()
            .map_err(|e| format!("{}: [agents.kbase]: {e}", cfg.source.display()))?;
        let data_dir = cfg.data_dir();
        let db = match settings.db {
            Some(p) if p.is_absolute() => p,
            Some(p) => data_dir.join(p),
            None => crate::db_path(&data_dir),
        };
        let defaults = StoreOptions::default();
        let config = AgentConfig {
            bus: cfg.bus.endpoint(),
            db,
            nominal_speed_mps: settings
                .nominal_speed_mps
                .unwrap_or(crate::DEFAULT_NOMINAL_SPEED_MPS),
            store: StoreOptions {
                state_sample_ms: settings.state_sample_ms.unwrap_or(defaults.state_sample_ms),
                state_retention_ms: settings
                    .state_retention_hours
                    .map_or(defaults.state_retention_ms, |h| (h * 3_600_000.0) as i64),
                state_max_rows_per_robot: settings
                    .state_max_rows_per_robot
                    .unwrap_or(defaults.state_max_rows_per_robot),
            },
            demo_users: cfg.users.demo.clone(),
            admin_user: cfg.users.admin.clone(),
        };
        config
            .check()
            .map_err(|e| format!("{}: [agents.kbase]: {e}", cfg.source.display()))?;
        Ok(config)
    }

    fn check(&self) -> Result<(), String> {
        if !(self.nominal_speed_mps.is_finite() && self.nominal_speed_mps > 0.0) {
            return Err(format!(
                "nominal_speed_mps must be positive, got {}",
                self.nominal_speed_mps
            ));
        }
        let s = &self.store;
        if s.state_sample_ms < 0 || s.state_retention_ms <= 0 || s.state_max_rows_per_robot <= 0 {
            return Err("state_sample_ms must be >= 0, state_retention_hours and state_max_rows_per_robot > 0".into());
        }
        Ok(())
    }
}

/// The kbase as an agent core.
pub struct KbaseAgent {
    core: KbaseCore,
    /// The sim's time from its latest clock tick, once one has come.
    sim_now: Option<SimTime>,
    bad_states: u64,
}

impl KbaseAgent {
    pub fn new(core: KbaseCore) -> KbaseAgent {
        KbaseAgent {
            core,
            sim_now: None,
            bad_states: 0,
        }
    }

    pub fn core(&self) -> &KbaseCore {
        &self.core
    }

    fn on_state(&mut self, key: &str, payload: &[u8], out: &mut Outputs) {
        let result = umr_msgs::decode::<RobotState>(key, payload)
            .map_err(|e| e.to_string())
            .and_then(|s| {
                if keys::robot_id_of(key) == Some(s.robot.as_str()) {
                    Ok(s)
                } else {
                    Err(format!("state of robot {:?} published on `{key}`", s.robot))
                }
            })
            .and_then(|s| self.core.on_robot_state(&s).map_err(|e| e.to_string()));
        if let Err(e) = result {
            // A robot that keeps sending garbage must not flood the log.
            self.bad_states += 1;
            if self.bad_states.is_power_of_two() {
                out.log(
                    tracing::Level::WARN,
                    format!("robot state not recorded (#{}): {e}", self.bad_states),
                );
            }
        }
    }
}

impl Core for KbaseAgent {
    fn name(&self) -> (&str, &str) {
        ("kbase", "main")
    }

    fn declarations(&self) -> Declarations {
        Declarations {
            subscriptions: vec![keys::CLOCK.into(), keys::ALL_ROBOT_STATES.into()],
            queryables: vec![format!("{}/**", keys::KBASE_PREFIX)],
            liveliness_subscriptions: vec![],
        }
    }

    fn handle(&mut self, now: SimTime, input: Input, out: &mut Outputs) {
        match input {
            Input::Start => out.log(
                tracing::Level::INFO,
                format!("kbase serving {}", self.core.store().path().display()),
            ),
            Input::Message { key, payload } if key == keys::CLOCK => {
                if let Ok(tick) = umr_msgs::decode::<ClockTick>(&key, &payload) {
                    self.sim_now = Some(tick.now);
                }
            }
            Input::Message { key, payload } => self.on_state(&key, &payload, out),
            Input::Query { id, key, payload } => {
                let reply = self
                    .core
                    .handle_key(&key, &payload, self.sim_now.unwrap_or(now));
                out.0.push(Output::Reply {
                    query: id,
                    key,
                    payload: reply,
                });
                out.0.push(Output::ReplyDone { query: id });
            }
            _ => {}
        }
    }
}

/// Opens the store (making the first-launch accounts) and serves on `session` until `stop`
/// completes. This is `umr agent kbase`.
pub async fn run_agent_on(
    config: AgentConfig,
    session: umr_bus::Session,
    stop: impl std::future::Future<Output = ()>,
) -> anyhow::Result<()> {
    let agent = agent_from_config(&config)?;
    run(agent, session, ClockMode::Wall, stop).await
}

/// Opens (or creates) the store the config names, makes the first-launch accounts, and returns
/// the agent core on it.
pub fn agent_from_config(config: &AgentConfig) -> anyhow::Result<KbaseAgent> {
    config.check().map_err(anyhow::Error::msg)?;
    if let Some(dir) = config.db.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir)
            .map_err(|e| anyhow::anyhow!("cannot create {}: {e}", dir.display()))?;
    }
    let mut store = Store::open_with(&config.db, config.store)?;
    for account in store.ensure_accounts(&config.demo_users, config.admin_user.as_deref())? {
        match &account.generated_password {
            // Shown once, here; only its hash is stored.
            Some(pw) => eprintln!(
                "kbase: created admin account {:?} with password {pw} (change it with `umr user passwd {}`)",
                account.name, account.name
            ),
            None => tracing::info!("created demo account {:?}", account.name),
        }
    }
    Ok(KbaseAgent::new(KbaseCore::new(
        store,
        config.nominal_speed_mps,
    )))
}

#[cfg(test)]
mod tests {
    use super::*;
    use umr_agent::QueryId;

    fn agent() -> (tempfile::TempDir, KbaseAgent) {
        let dir = tempfile::tempdir().unwrap();
        let store = Store::open(dir.path().join("k.sqlite")).unwrap();
        (dir, KbaseAgent::new(KbaseCore::new(store, 0.6)))
    }

    fn state_json(robot: &str, stamp: i64) -> Vec<u8> {
        serde_json::json!({"robot": robot, "stamp": stamp, "floor": 7,
            "pose": {"x": 1.0, "y": 2.0, "theta": 0.0}, "battery": 0.9, "status": "idle",
            "booking_id": null, "step": null, "progress": null})
        .to_string()
        .into_bytes()
    }

    #[test]
    fn queries_are_answered_once_and_stamped_in_sim_time() {
        let (_d, mut a) = agent();
        let mut out = Outputs::new();
        let tick = ClockTick {
            now: SimTime(42_000),
            rtf: 10.0,
            step: 1,
        };
        a.handle(
            SimTime(9_999_999),
            Input::Message {
                key: keys::CLOCK.into(),
                payload: umr_msgs::encode(&tick),
            },
            &mut out,
        );
        let body = serde_json::json!({"user": "ann",
            "spec": {"kind": "goto", "room": "7705"}, "when": "asap",
            "window_start": 0, "window_end": 100000});
        a.handle(
            SimTime(9_999_999),
            Input::Query {
                id: QueryId(3),
                key: keys::kbase("bookings/create"),
                payload: body.to_string().into_bytes(),
            },
            &mut out,
        );
        let outs = out.take();
        assert_eq!(outs.len(), 2, "{outs:?}");
        let Output::Reply { query, payload, .. } = &outs[0] else {
            panic!("{outs:?}")
        };
        assert_eq!(*query, QueryId(3));
        let v: serde_json::Value = serde_json::from_slice(payload).unwrap();
        assert_eq!(v["ok"]["created"], 42_000, "{v}");
        assert_eq!(outs[1], Output::ReplyDone { query: QueryId(3) });
    }

    #[test]
    fn states_are_recorded_and_garbage_is_logged_not_fatal() {
        let (_d, mut a) = agent();
        let mut out = Outputs::new();
        a.handle(
            SimTime(0),
            Input::Message {
                key: keys::robot_state("cobot1"),
                payload: state_json("cobot1", 5),
            },
            &mut out,
        );
        assert!(out.is_empty());
        for (key, payload) in [
            (keys::robot_state("cobot1"), b"{not json".to_vec()),
            // A robot publishing as another robot.
            (keys::robot_state("cobot2"), state_json("cobot1", 9_000)),
        ] {
            a.handle(SimTime(0), Input::Message { key, payload }, &mut out);
        }
        let logs = out.take();
        assert_eq!(logs.len(), 2, "{logs:?}");
        let hist = a
            .core()
            .store()
            .state_history(&umr_msgs::kbase::StateHistory {
                robot: "cobot1".into(),
                since: None,
                until: None,
                limit: None,
            })
            .unwrap();
        assert_eq!(hist.len(), 1);
        assert_eq!(hist[0].stamp, SimTime(5));
    }
}
