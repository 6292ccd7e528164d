//! Runs a scenario against the whole system as separate processes: a fresh data folder and
//! free ports, `umr launch` on a config derived from the scenario's, the timeline driven through
//! the web API (bookings, cancels) and the bus (button presses, sim and launcher commands),
//! everything observed recorded, then the report and its figures written.

mod bus;
mod config;
mod feeds;
mod launcher;
mod outputs;
mod ports;
mod web;

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use anyhow::{bail, Context};
use umr_bus::Session;
use umr_msgs::{keys, SimTime};

pub use config::{derived_config, Addresses, Backend};
pub use outputs::write_outputs;
pub use ports::free_ports;
pub(crate) use web::{book_line, book_on_web, cancel_on_web, followers, read_finals};

use crate::director::{Action, Director};
use crate::file::Scenario;
use crate::http;
use crate::record::{Ending, Watch};
use crate::report::{self, BookResult, Report};
use feeds::Feeds;
use launcher::Launcher;
use ports::free_port;

/// How to run.
#[derive(Debug, Clone)]
pub struct RunOptions {
    /// The `umr` binary (the launcher and every agent).
    pub umr: PathBuf,
    /// Where the run's config, data, logs, report and figures go (emptied of old data).
    pub out: PathBuf,
    /// Overrides the scenario's real-time factor.
    pub rtf: Option<f64>,
    /// Give up after this long (wall); default: the scenario's span at its rtf, × 3, + 3 min.
    pub wall_timeout: Option<Duration>,
    /// The bus backend; default: the scenario config's `bus.backend`.
    pub backend: Option<Backend>,
}

/// Runs the scenario; the report is returned (and written to `OUT/report.json`), with its
/// pictures in OUT. An error means the run itself could not be made (the system did not come
/// up, the launcher died); failed expectations are in the report.
pub async fn run(sc: Scenario, opts: RunOptions) -> anyhow::Result<Report> {
    let wall0 = Instant::now();
    let rtf = opts.rtf.unwrap_or(sc.rtf);
    let cfg = umr_config::SystemConfig::load(&sc.config).map_err(|e| anyhow::anyhow!("{e}"))?;
    let backend = opts.backend.unwrap_or_else(|| Backend::of(&cfg));
    // Before anything is touched.
    backend.check_built()?;
    let (out, data) = fresh_out(&opts.out)?;
    let building = umr_map::load(cfg.map_path()).map_err(|e| anyhow::anyhow!("{e}"))?;
    let addr = Addresses {
        backend,
        bus: format!("127.0.0.1:{}", free_port()?),
        web: format!("127.0.0.1:{}", free_port()?),
        onboard_base: free_ports(sc.robots.len().max(1))?,
    };
    let cfg_path = out.join("config.toml");
    // The system comes up at real time (so that start-up takes little simulated time); the
    // scenario's rate is set once everything is up.
    std::fs::write(&cfg_path, derived_config(&sc, 1.0, &data, &addr)?)?;
    let launcher = Launcher::start(&opts.umr, &cfg_path, out.join("launch.log"))?;
    eprintln!(
        "scenario {}: launching the system (web http://{}/, bus {}, logs {})",
        sc.name,
        addr.web,
        addr.bus_endpoint(),
        data.join("logs").display()
    );
    let mut launcher = launcher.until_up(&data).await?;
    let result = drive(&sc, &opts, rtf, &addr, &out, &mut launcher, wall0).await;
    launcher.stop().await;
    let mut report = result?;
    write_outputs(&mut report, &building, &out)?;
    Ok(report)
}

/// The run's folder (made if need be) and its data folder, emptied of an earlier run's.
fn fresh_out(out: &Path) -> anyhow::Result<(PathBuf, PathBuf)> {
    std::fs::create_dir_all(out).with_context(|| format!("cannot create {}", out.display()))?;
    let out = out.canonicalize()?;
    let data = out.join("data");
    if data.exists() {
        std::fs::remove_dir_all(&data)
            .with_context(|| format!("cannot empty the old data folder {}", data.display()))?;
    }
    Ok((out, data))
}

/// Drives the timeline on the system that is up, until the run is over; the report.
async fn drive(
    sc: &Scenario,
    opts: &RunOptions,
    rtf: f64,
    addr: &Addresses,
    out: &Path,
    launcher: &mut Launcher,
    wall0: Instant,
) -> anyhow::Result<Report> {
    let session = bus::connect(addr).await?;
    let (subscribers, mut samples) = bus::watch(&session).await?;
    // Log in every user who books.
    let mut client = http::Client::new(&addr.web);
    for u in &sc.users {
        client.login(u).await?;
    }
    // The owners of the bookings followed live open the Monitor page's feed, each with a login
    // of their own (as a second browser tab would).
    let feeds = Feeds::open(&addr.web, &followers(sc), rtf);
    let mut watch = Watch::default();
    watch.truth = feeds.open.then(Default::default);
    let set_rtf = umr_msgs::SimCommand::SetRtf { rtf };
    match bus::ask(&session, keys::SIM_CONTROL, umr_msgs::encode(&set_rtf)).await {
        Ok(r) => watch.log += &format!("start: rtf {rtf}: {r}\n"),
        Err(e) => bail!("cannot set the sim's real-time factor to {rtf}: {e}"),
    }
    let span_s = sc.end.secs_since(sc.start);
    let wall_timeout = opts
        .wall_timeout
        .unwrap_or_else(|| Duration::from_secs_f64(span_s / rtf * 3.0 + 180.0));
    let mut run = Drive {
        sc,
        rtf,
        wall0,
        session,
        client,
        director: Director::new(sc.clone()),
        booked: vec![None; sc.bookings.len()],
        watch,
        feeds,
        now: SimTime(0),
        last_clock_wall: Instant::now(),
    };
    let ended_why = run.timeline(&mut samples, launcher, wall_timeout).await?;
    for s in subscribers {
        s.abort();
    }
    run.finish(ended_why, out, addr).await
}

/// A run under way: what it drives the system with, and what it has seen.
struct Drive<'a> {
    sc: &'a Scenario,
    rtf: f64,
    /// When the run began (wall clock).
    wall0: Instant,
    session: Session,
    client: http::Client,
    director: Director,
    /// Per scenario booking, what it got once made.
    booked: Vec<Option<BookResult>>,
    watch: Watch,
    feeds: Feeds,
    /// The sim clock's last tick (0 before the first).
    now: SimTime,
    /// When that tick came (wall clock).
    last_clock_wall: Instant,
}

impl Drive<'_> {
    /// Takes in what the bus and the feeds bring, and carries out the timeline, until the run
    /// is over; why it ended. An error if the launcher exits meanwhile.
    async fn timeline(
        &mut self,
        samples: &mut tokio::sync::mpsc::Receiver<(String, Vec<u8>)>,
        launcher: &mut Launcher,
        wall_timeout: Duration,
    ) -> anyhow::Result<String> {
        let mut ending = Ending::default();
        loop {
            tokio::select! {
                item = samples.recv() => {
                    if let Some((key, payload)) = item {
                        self.on_sample(&key, &payload);
                    }
                }
                m = self.feeds.next(), if self.feeds.open => {
                    self.feeds.on_feed(m, self.now, &mut self.watch.log);
                }
                st = launcher.child.wait() => {
                    bail!("the launcher exited ({st:?}) during the run; its log ends:\n{}",
                        launcher.log_tail());
                }
                _ = tokio::time::sleep(Duration::from_millis(50)) => {}
            }
            if self.now == SimTime(0) {
                continue;
            }
            for action in self.director.poll(self.now) {
                let line = self.execute(action).await;
                eprintln!("  {}", line);
                self.watch.log += &format!("{line}\n");
            }
            if let Some(why) = self.ended(&mut ending, wall_timeout) {
                return Ok(why);
            }
        }
    }

    /// A sample on a watched key.
    fn on_sample(&mut self, key: &str, payload: &[u8]) {
        self.feeds.on_bus(key, payload);
        if let Some(t) = self
            .watch
            .sample(self.now, key, payload, &mut self.director)
        {
            self.now = t;
            self.last_clock_wall = Instant::now();
        }
    }

    /// Why the run ends now, if it does: it is over, or the wall clock's limit came, or the
    /// sim's clock stopped.
    fn ended(&self, ending: &mut Ending, wall_timeout: Duration) -> Option<String> {
        if let Some(why) = ending.check(self.now, self.sc, &self.director, &self.watch) {
            return Some(why);
        }
        if self.wall0.elapsed() > wall_timeout {
            return Some(format!(
                "wall-clock limit {:.0} s reached",
                wall_timeout.as_secs_f64()
            ));
        }
        if self.last_clock_wall.elapsed() > Duration::from_secs(60) {
            return Some("the sim clock stopped for 60 s".into());
        }
        None
    }

    /// Carries out one of the director's actions; its line for the events log.
    async fn execute(&mut self, action: Action) -> String {
        let now = self.now;
        let at = fmt(now);
        match action {
            Action::Book(i) => {
                let b = &self.sc.bookings[i];
                let res = book_on_web(&mut self.client, b, &at).await;
                self.director.booked(now, i, res.booking_id);
                let line = book_line(&at, b, &res);
                self.booked[i] = Some(res);
                line
            }
            Action::Cancel {
                label,
                user,
                booking_id,
            } => cancel_on_web(&mut self.client, &label, &user, booking_id, &at).await,
            Action::Press { robot, press } => {
                let r = self
                    .session
                    .put(keys::robot_ui_press(&robot), umr_msgs::encode(&press))
                    .await;
                format!(
                    "{at} a person presses {:?} on {robot} (prompt {}){}",
                    press.button,
                    press.prompt_id,
                    r.err().map(|e| format!(": {e}")).unwrap_or_default()
                )
            }
            Action::Sim(cmd) => {
                let what = format!("{cmd:?}");
                match bus::ask(&self.session, keys::SIM_CONTROL, umr_msgs::encode(&cmd)).await {
                    Ok(body) => format!("{at} sim {what}: {body}"),
                    Err(e) => format!("{at} sim {what}: {e}"),
                }
            }
            Action::Process(cmd) => {
                let what = format!("{cmd:?}");
                match bus::ask(&self.session, keys::LAUNCH_CONTROL, umr_msgs::encode(&cmd)).await {
                    Ok(body) => format!("{at} launcher {what}: {body}"),
                    Err(e) => format!("{at} launcher {what}: {e}"),
                }
            }
        }
    }

    /// Ends the run: the feeds closed and what each user saw written, the final bookings and
    /// the legs read, the events log written; the report.
    async fn finish(
        mut self,
        ended_why: String,
        out: &Path,
        addr: &Addresses,
    ) -> anyhow::Result<Report> {
        eprintln!(
            "scenario {}: {ended_why} at {}",
            self.sc.name,
            fmt(self.now)
        );
        self.watch.log += &format!("{} end: {ended_why}\n", fmt(self.now));
        let follow_logs = self.feeds.close();
        for (u, l) in &follow_logs {
            std::fs::write(
                out.join(format!("followed-{u}.json")),
                serde_json::to_vec_pretty(l)?,
            )?;
        }
        // The final state of every booking, as their owners see it.
        let (finals, finals_read) = read_finals(&mut self.client, 10).await;
        let legs = bus::read_legs(&self.session).await.unwrap_or_else(|e| {
            eprintln!("scenario: cannot read the navigation legs: {e}");
            Vec::new()
        });
        std::fs::write(out.join("events.log"), &self.watch.log)?;
        self.session.close().await;
        let mut report = report::build(report::Inputs {
            scenario: self.sc,
            mode: "processes",
            wall_s: self.wall0.elapsed().as_secs_f64(),
            booked: &self.booked,
            finals: &finals,
            finals_read,
            legs: &legs,
            record: &self.watch.record,
            prompts_seen: self.director.prompts_seen,
            prompts_answered: self.director.prompts_answered,
            follows: &follow_logs,
            truth: self.watch.truth.as_ref(),
        });
        report.ended = ended_why;
        report.rtf = self.rtf;
        report.bus = addr.backend.as_str().into();
        report.trajectory_data = std::mem::take(&mut self.watch.record.trajectories)
            .into_iter()
            .collect();
        Ok(report)
    }
}

fn fmt(t: SimTime) -> String {
    umr_interface::timefmt::format_rfc3339(t)
}
