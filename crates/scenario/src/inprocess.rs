//! The in-process mode: every agent core of the system in one process, on the agents' one
//! in-memory testbed ([`umr_agent::testbed`]) under a virtual clock that the sim advances in
//! fixed steps, each core built as `umr agent` builds it ([`umr_system::build_core`]).
//! After each step every message is delivered — each core handles its inputs in a fixed
//! order until nothing is left — before the next step. So a core's answer never lags the
//! world, and a run is the same every time for the same seed. There is no socket and no OS
//! process here. The interface runs too ([`crate::inweb`]): its own backend on the in-memory
//! bus and its own HTTP routes, called as a service, so bookings, cancels, the final View
//! Bookings and the Monitor page's live feed go through the site's API as in a process run.
//! Killing the interface forgets its sessions; killing the router loses every message for as
//! long as a restart takes ([`Testbed::router_outage`]). Only the sim, which is the clock,
//! cannot be killed.

use std::collections::BTreeMap;
use std::path::Path;
use std::sync::{Arc, Mutex};
use std::time::Instant;

use anyhow::Context;
use umr_agent::testbed::Testbed;
use umr_agent::{Core, Input, Outputs};
use umr_msgs::kbase::{KbaseReply, NavLeg};
use umr_msgs::timefmt::format_rfc3339 as fmt;
use umr_msgs::{keys, LaunchCommand, SimTime};

use crate::director::{Action, Director};
use crate::file::Scenario;
use crate::follow::FollowLog;
use crate::http::{Client, Web};
use crate::inweb::{self, Follower, Interface};
use crate::record::{Ending, Watch};
use crate::report::{self, BookResult, Report};

/// The whole system's cores on the in-memory testbed, beside the sim.
pub struct System {
    cfg: umr_config::SystemConfig,
    bed: Testbed<umr_sim::SimAgent>,
    /// How long a killed router is down, simulated seconds.
    pub router_restart_s: f64,
}

/// Builds agent `name`/`instance` from the config, as `umr agent` would; a robot's onboard UI
/// speaks into the log.
fn build_core(
    cfg: &umr_config::SystemConfig,
    building: &umr_map::Building,
    name: &str,
    instance: &str,
) -> anyhow::Result<Box<dyn Core>> {
    if name == "onboard-ui" {
        return Ok(Box::new(Speaking(umr_onboard_ui::OnboardUi::new(instance))));
    }
    umr_system::build_core(cfg, building, name, instance)
}

/// A robot's onboard UI core whose speaker is the agents' log: what the robot says aloud is
/// logged (`says: …`) as the process's speech synthesiser would speak it.
struct Speaking(umr_onboard_ui::OnboardUi);

impl Core for Speaking {
    fn name(&self) -> (&str, &str) {
        self.0.name()
    }

    fn declarations(&self) -> umr_agent::Declarations {
        self.0.declarations()
    }

    fn handle(&mut self, now: SimTime, input: Input, out: &mut Outputs) {
        self.0.handle(now, input, out);
        for text in self.0.take_speech() {
            out.log(tracing::Level::INFO, format!("says: {text}"));
        }
    }
}

/// The cores that run in process, in start order (the sim is the clock; the interface is not a
/// core: [`crate::inweb`] runs it. The onboard UIs' cores run, so what a robot shows and says
/// is handled as on the robot, but nothing serves their pages).
fn agent_list(cfg: &umr_config::SystemConfig) -> Vec<(String, String)> {
    use umr_system::cores::{ROBOT_CORES, SERVER_CORES};
    let mut v: Vec<(String, String)> = SERVER_CORES
        .iter()
        .filter(|a| !cfg.agent(a).disabled)
        .map(|a| (a.to_string(), "main".to_string()))
        .collect();
    for r in &cfg.robots {
        for a in ROBOT_CORES {
            if !cfg.agent(a).disabled {
                v.push((a.to_string(), r.id.clone()));
            }
        }
    }
    v
}

impl System {
    /// The system of `cfg`; `watch` and `watch_live` are the keys and liveliness tokens that
    /// [`System::take_watched`] and [`System::take_liveliness`] return.
    pub fn new(
        cfg: umr_config::SystemConfig,
        watch: &[&str],
        watch_live: &[&str],
    ) -> anyhow::Result<System> {
        let building = umr_system::cores::load_map(&cfg)?;
        let sim = umr_sim::from_system(&cfg, SimTime(0))?;
        let now = sim.world().now();
        let mut bed = Testbed::new(sim, now, watch, watch_live);
        let mut slots = Vec::new();
        for (name, instance) in agent_list(&cfg) {
            let core = build_core(&cfg, &building, &name, &instance)
                .with_context(|| format!("building {name}/{instance}"))?;
            slots.push(bed.add(core));
        }
        bed.start(&slots);
        Ok(System {
            cfg,
            bed,
            router_restart_s: 0.0,
        })
    }

    pub fn now(&self) -> SimTime {
        self.bed.now()
    }

    /// Advances the world by `dt_s` simulated seconds and delivers everything it causes.
    pub fn step(&mut self, dt_s: f64) {
        let mut pubs = Vec::new();
        let sim = self.bed.world_mut();
        sim.advance(dt_s, 0.0, &mut pubs);
        let now = sim.world().now();
        let samples = pubs.into_iter().map(|p| (p.key, p.payload)).collect();
        self.bed.advance(now, samples);
    }

    /// A `get` from outside (the director): every reply's payload.
    pub fn ask(&mut self, selector: &str, payload: &[u8]) -> Vec<Vec<u8>> {
        self.bed.ask(selector, payload)
    }

    /// Publishes from outside (the director) and delivers.
    pub fn put(&mut self, key: &str, payload: &[u8]) {
        self.bed.put(key, payload)
    }

    /// What the director watches that was published since the last call.
    pub fn take_watched(&mut self) -> Vec<(String, Vec<u8>)> {
        self.bed.take_watched()
    }

    /// The watched liveliness tokens that appeared (`true`) or vanished since the last call.
    pub fn take_liveliness(&mut self) -> Vec<(String, bool)> {
        self.bed.take_liveliness()
    }

    /// Whether the router is down.
    pub fn router_down(&self) -> bool {
        self.bed.router_down()
    }

    /// Agent log lines: (time, agent, text).
    pub fn log(&self) -> &[(SimTime, String, String)] {
        &self.bed.log
    }

    /// A launcher command, in process: `kill` drops the core and builds it again from the
    /// config (its state is lost; what it stored in the kbase is not), as a crash and restart
    /// would; `stop` drops it and its liveliness token; `start` builds it again.
    pub fn process(&mut self, cmd: &LaunchCommand) -> String {
        let (label, kill, start) = match cmd {
            LaunchCommand::Kill { process } => (process, true, true),
            LaunchCommand::Stop { process } => (process, true, false),
            LaunchCommand::Start { process } => (process, false, true),
            LaunchCommand::List => return "in process: no launcher to list".into(),
        };
        if label == "router" {
            return self.router_command(kill, start);
        }
        if label == "interface" || label == "sim" {
            return format!("in process the {label} is not a core of the system; nothing done");
        }
        let Some(i) = self.bed.slot_of(label) else {
            return format!("no process {label}");
        };
        if kill {
            self.bed.kill(i);
        }
        if start && !self.bed.is_alive(i) {
            if let Err(e) = self.restart(i) {
                return format!("cannot start {label}: {e:#}");
            }
        }
        format!("{cmd:?} done")
    }

    /// Builds slot `i`'s core again from the config and starts it.
    fn restart(&mut self, i: usize) -> anyhow::Result<()> {
        let (a, inst) = self.bed.name_of(i);
        let (a, inst) = (a.to_string(), inst.to_string());
        let building = umr_system::cores::load_map(&self.cfg)?;
        let core = build_core(&self.cfg, &building, &a, &inst)?;
        let i = self.bed.add(core);
        self.bed.start(&[i]);
        Ok(())
    }

    /// `kill`, `stop` or `start` of the router.
    fn router_command(&mut self, kill: bool, start: bool) -> String {
        match (kill, start) {
            (true, true) => {
                self.bed.router_outage(self.router_restart_s);
                format!(
                    "the router is down for {:.1} s, as long as the launcher takes to \
                     restart it and the agents to reconnect",
                    self.router_restart_s
                )
            }
            (true, false) => {
                self.bed.router_outage(f64::from(u32::MAX));
                "the router is down until started".into()
            }
            _ => {
                if self.bed.router_down() {
                    self.bed.router_back();
                }
                "the router is up".into()
            }
        }
    }
}

/// How long a killed router is gone beyond the launcher's first restart back-off: the agents'
/// sessions retry with a back-off that grows to 1 s (wall seconds, as in a process run).
const RECONNECT_S: f64 = 1.0;

/// Runs a scenario in process; writes the report and pictures into `out` like [`crate::run::run`].
pub fn run(sc: Scenario, out: &Path) -> anyhow::Result<Report> {
    let wall0 = Instant::now();
    std::fs::create_dir_all(out).with_context(|| format!("cannot create {}", out.display()))?;
    let out = out.canonicalize()?;
    let data = out.join("data");
    if data.exists() {
        std::fs::remove_dir_all(&data)?;
    }
    let addr = crate::run::Addresses {
        // Never listened on in process; the config only needs valid addresses.
        backend: crate::run::Backend::Tcp,
        bus: "127.0.0.1:1".into(),
        web: "127.0.0.1:2".into(),
        onboard_base: 3,
    };
    let cfg_path = out.join("config.toml");
    std::fs::write(
        &cfg_path,
        crate::run::derived_config(&sc, sc.rtf, &data, &addr)?,
    )?;
    let cfg = umr_config::SystemConfig::load(&cfg_path).map_err(|e| anyhow::anyhow!("{e}"))?;
    let building = umr_map::load(cfg.map_path()).map_err(|e| anyhow::anyhow!("{e}"))?;
    // The interface's handlers run on this thread, each to its end before the world goes on.
    let rt = tokio::runtime::Builder::new_current_thread()
        .enable_time()
        .build()?;
    let mut watched: Vec<&str> = crate::record::WATCHED.to_vec();
    watched.extend(inweb::FOLLOWED);
    let mut sys = System::new(cfg.clone(), &watched, &inweb::FOLLOWED_LIVE)?;
    sys.router_restart_s = (umr_launch::supervisor::Limits::default()
        .backoff_first
        .as_secs_f64()
        + RECONNECT_S)
        * sc.rtf;
    let sys: inweb::Shared = Arc::new(Mutex::new(sys));
    let mut web = Some(Interface::start(&rt, &sys, &cfg, &building)?);
    let router = |web: &Option<Interface>| web.as_ref().map(|w| w.router.clone());
    let mut client = Client::on(Web::Local(router(&web)));
    for u in &sc.users {
        rt.block_on(client.login(u))?;
    }
    let mut followers: Vec<Follower> = crate::run::followers(&sc)
        .iter()
        .map(|u| Follower::new(u, router(&web)))
        .collect();
    let mut follow_logs: BTreeMap<String, FollowLog> = followers
        .iter()
        .map(|f| (f.user.clone(), FollowLog::new(&f.user)))
        .collect();
    let mut director = Director::new(sc.clone());
    let mut watch = Watch::default();
    watch.truth = (!followers.is_empty()).then(Default::default);
    let mut booked: Vec<Option<BookResult>> = vec![None; sc.bookings.len()];
    let mut ending = Ending::default();
    let ended_why;
    const DT: f64 = 0.05;
    loop {
        let (now, samples, tokens) = {
            let mut s = inweb::lock(&sys);
            s.step(DT);
            (s.now(), s.take_watched(), s.take_liveliness())
        };
        for (key, payload) in samples {
            watch.sample(now, &key, &payload, &mut director);
            if let Some(w) = &web {
                w.on_sample(&rt, &key, &payload);
            }
        }
        if let Some(w) = &web {
            for (token, alive) in tokens {
                w.on_liveliness(&token, alive);
            }
        }
        for f in &mut followers {
            if let Some(log) = follow_logs.get_mut(&f.user) {
                for line in f.poll(&rt, now, log) {
                    watch.log += &format!("{line}\n");
                }
            }
        }
        for action in director.poll(now) {
            let at = fmt(now);
            let line = match action {
                Action::Book(i) => {
                    let b = &sc.bookings[i];
                    let res = rt.block_on(crate::run::book_on_web(&mut client, b, &at));
                    director.booked(now, i, res.booking_id);
                    let line = crate::run::book_line(&at, b, &res);
                    booked[i] = Some(res);
                    line
                }
                Action::Cancel {
                    label,
                    user,
                    booking_id,
                } => rt.block_on(crate::run::cancel_on_web(
                    &mut client,
                    &label,
                    &user,
                    booking_id,
                    &at,
                )),
                Action::Press { robot, press } => {
                    inweb::lock(&sys).put(&keys::robot_ui_press(&robot), &umr_msgs::encode(&press));
                    format!("{at} a person presses {:?} on {robot}", press.button)
                }
                Action::Sim(cmd) => {
                    let r = inweb::lock(&sys).ask(keys::SIM_CONTROL, &umr_msgs::encode(&cmd));
                    format!(
                        "{at} sim {cmd:?}: {}",
                        r.first()
                            .map(|p| String::from_utf8_lossy(p).into_owned())
                            .unwrap_or_default()
                    )
                }
                Action::Process(cmd) if is_interface(&cmd) => {
                    let what = match &cmd {
                        LaunchCommand::Kill { .. } => {
                            drop(web.take());
                            web = Some(Interface::start(&rt, &sys, &cfg, &building)?);
                            "killed and started again: every session is forgotten"
                        }
                        LaunchCommand::Stop { .. } => {
                            web = None;
                            "stopped"
                        }
                        _ => {
                            if web.is_none() {
                                web = Some(Interface::start(&rt, &sys, &cfg, &building)?);
                            }
                            "running"
                        }
                    };
                    client.set_router(router(&web));
                    for f in &mut followers {
                        if let Some(log) = follow_logs.get_mut(&f.user) {
                            f.set_router(router(&web), now, log);
                        }
                    }
                    format!("{at} process: the interface is {what}")
                }
                Action::Process(cmd) => {
                    format!("{at} process: {}", inweb::lock(&sys).process(&cmd))
                }
            };
            watch.log += &format!("{line}\n");
        }
        if let Some(why) = ending.check(now, &sc, &director, &watch) {
            ended_why = why;
            break;
        }
    }
    let end = inweb::lock(&sys).now();
    watch.log += &format!("{} end: {ended_why}\n", fmt(end));
    for (u, l) in &follow_logs {
        std::fs::write(
            out.join(format!("followed-{u}.json")),
            serde_json::to_vec_pretty(l)?,
        )?;
    }

    // Final states as their owners see them on View Bookings (the interface is started again
    // if a scenario left it stopped).
    if web.is_none() {
        web = Some(Interface::start(&rt, &sys, &cfg, &building)?);
        client.set_router(router(&web));
    }
    let (finals, finals_read) = rt.block_on(crate::run::read_finals(&mut client, 1));
    let key = keys::kbase(umr_msgs::kbase::LEGS_LIST);
    let replies = inweb::lock(&sys).ask(&key, b"{}");
    let mut legs: Vec<NavLeg> = match replies
        .first()
        .map(|p| umr_msgs::decode::<KbaseReply<Vec<NavLeg>>>(&key, p))
    {
        Some(Ok(KbaseReply::Ok(l))) => l,
        _ => Vec::new(),
    };
    legs.reverse();
    let mut logs = String::new();
    for (t, who, text) in inweb::lock(&sys).log() {
        logs += &format!("{} {who}: {text}\n", fmt(*t));
    }
    std::fs::write(out.join("agents.log"), logs)?;
    std::fs::write(out.join("events.log"), &watch.log)?;
    let mut report = report::build(report::Inputs {
        scenario: &sc,
        mode: "in-process",
        wall_s: wall0.elapsed().as_secs_f64(),
        booked: &booked,
        finals: &finals,
        finals_read,
        legs: &legs,
        record: &watch.record,
        prompts_seen: director.prompts_seen,
        prompts_answered: director.prompts_answered,
        follows: &follow_logs,
        truth: watch.truth.as_ref(),
    });
    report.ended = ended_why;
    report.rtf = 0.0;
    report.bus = "in-memory".into();
    report.trajectory_data = std::mem::take(&mut watch.record.trajectories)
        .into_iter()
        .collect();
    crate::run::write_outputs(&mut report, &building, &out)?;
    Ok(report)
}

fn is_interface(cmd: &LaunchCommand) -> bool {
    matches!(cmd,
        LaunchCommand::Kill { process } | LaunchCommand::Stop { process } | LaunchCommand::Start { process }
            if process == "interface")
}
