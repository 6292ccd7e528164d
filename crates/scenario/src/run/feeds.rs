//! The Monitor feeds of the users who follow a booking live: each a task that logs in, reads
//! `/api/events` as the page does (opening it again when it breaks), and passes on what came;
//! and what each user saw, with how late each robot update came after the bus carried it.

use std::collections::{BTreeMap, BTreeSet, HashMap};
use std::time::{Duration, Instant};

use umr_msgs::{RobotState, SimTime};

use crate::follow::{FollowLog, SseParser};
use crate::http;
use crate::record::RobotTopic;

/// What a user's Monitor feed brought.
pub(super) enum Followed {
    Connected {
        user: String,
    },
    Event {
        user: String,
        event: String,
        data: String,
    },
    Broke {
        user: String,
        why: String,
    },
}

/// A user with the Monitor page open: logs in, reads `/api/events` and passes on each event;
/// opens it again (logging in again) when it breaks, as the page's `EventSource` does.
async fn follow(web: String, user: String, tx: tokio::sync::mpsc::Sender<Followed>) {
    loop {
        let mut client = http::Client::new(&web);
        let why = match client.login(&user).await {
            Err(e) => e.to_string(),
            Ok(()) => {
                let token = client.token(&user).unwrap_or_default().to_string();
                let (chunks_tx, mut chunks) = tokio::sync::mpsc::channel::<String>(1024);
                let web2 = web.clone();
                let reader = tokio::spawn(async move {
                    http::stream(&web2, "/api/events", &token, &chunks_tx).await
                });
                let mut parser = SseParser::default();
                let mut connected = false;
                while let Some(chunk) = chunks.recv().await {
                    if !connected {
                        connected = true;
                        let _ = tx.send(Followed::Connected { user: user.clone() }).await;
                    }
                    for (event, data) in parser.push(&chunk) {
                        let ev = Followed::Event {
                            user: user.clone(),
                            event,
                            data,
                        };
                        if tx.send(ev).await.is_err() {
                            reader.abort();
                            return;
                        }
                    }
                }
                match reader.await {
                    Ok(Ok(())) => "the stream ended".to_string(),
                    Ok(Err(e)) => e.to_string(),
                    Err(e) => e.to_string(),
                }
            }
        };
        if tx
            .send(Followed::Broke {
                user: user.clone(),
                why,
            })
            .await
            .is_err()
        {
            return;
        }
        tokio::time::sleep(Duration::from_millis(500)).await;
    }
}

/// The feeds of the run's followers, and what they brought.
pub(super) struct Feeds {
    rx: tokio::sync::mpsc::Receiver<Followed>,
    tasks: Vec<tokio::task::JoinHandle<()>>,
    /// What each user's feed carried, by user.
    pub(super) logs: BTreeMap<String, FollowLog>,
    /// Whether any feed is still read.
    pub(super) open: bool,
    /// When the bus brought each robot state (to tell how late the feed brought it).
    bus_states: HashMap<(String, SimTime), Instant>,
    rtf: f64,
}

impl Feeds {
    /// Opens the Monitor feed of each of `users` on the web at `web`; the sim runs at `rtf`.
    pub(super) fn open(web: &str, users: &BTreeSet<String>, rtf: f64) -> Feeds {
        let (tx, rx) = tokio::sync::mpsc::channel::<Followed>(16_384);
        let mut logs = BTreeMap::new();
        let mut tasks = Vec::new();
        for u in users {
            logs.insert(u.clone(), FollowLog::new(u));
            tasks.push(tokio::spawn(follow(web.to_string(), u.clone(), tx.clone())));
        }
        Feeds {
            rx,
            tasks,
            logs,
            open: !users.is_empty(),
            bus_states: HashMap::new(),
            rtf,
        }
    }

    /// The next thing a feed brought (`None` once every feed has ended).
    pub(super) async fn next(&mut self) -> Option<Followed> {
        self.rx.recv().await
    }

    /// A sample the bus carried: when a robot state came, while feeds are read.
    pub(super) fn on_bus(&mut self, key: &str, payload: &[u8]) {
        if !self.open || !matches!(RobotTopic::of(key), Some((_, RobotTopic::State))) {
            return;
        }
        if let Ok(st) = umr_msgs::decode::<RobotState>(key, payload) {
            if self.bus_states.len() > 50_000 {
                self.bus_states
                    .retain(|_, at| at.elapsed() < Duration::from_secs(60));
            }
            self.bus_states.insert((st.robot, st.stamp), Instant::now());
        }
    }

    /// What a feed brought at `now`, into its user's log (and the run's `log`).
    pub(super) fn on_feed(&mut self, m: Option<Followed>, now: SimTime, log: &mut String) {
        match m {
            Some(Followed::Connected { user }) => {
                if let Some(l) = self.logs.get_mut(&user) {
                    l.connects += 1;
                }
                *log += &format!("{} {user} opens the Monitor feed\n", fmt(now));
            }
            Some(Followed::Event { user, event, data }) => {
                let seen = self
                    .logs
                    .get_mut(&user)
                    .and_then(|l| l.event(now, &event, &data));
                if let Some(s) = seen {
                    // How long after the bus carried it, in simulated seconds.
                    if let Some(at) = self.bus_states.get(&(s.robot.clone(), s.stamp)) {
                        s.late_s = Some(at.elapsed().as_secs_f64() * self.rtf);
                    }
                }
            }
            Some(Followed::Broke { user, why }) => {
                *log += &format!("{} {user}'s Monitor feed: {why}\n", fmt(now));
                if let Some(l) = self.logs.get_mut(&user) {
                    l.errors.push(format!("{}: {why}", fmt(now)));
                }
            }
            None => self.open = false,
        }
    }

    /// Stops every feed; what each user saw.
    pub(super) fn close(self) -> BTreeMap<String, FollowLog> {
        for t in self.tasks {
            t.abort();
        }
        self.logs
    }
}

fn fmt(t: SimTime) -> String {
    umr_interface::timefmt::format_rfc3339(t)
}
