//! The runner on the system's bus: every watched key in one stream, questions to the sim and
//! the launcher, and the navigation legs the kbase kept.

use std::time::Duration;

use anyhow::Context;
use umr_bus::Session;
use umr_msgs::kbase::{KbaseReply, NavLeg};
use umr_msgs::keys;

use super::config::Addresses;

/// The runner's session on the system's bus.
pub(super) async fn connect(addr: &Addresses) -> anyhow::Result<Session> {
    let endpoint = addr.bus_endpoint();
    umr_bus::open(umr_bus::Config::connect(endpoint.clone()).name("scenario"))
        .await
        .with_context(|| format!("cannot connect to the system's bus at {endpoint}"))
}

/// Every watched key, merged into one stream (each subscriber forwards into the channel); the
/// subscribers' tasks, to end with the run.
pub(super) async fn watch(
    session: &Session,
) -> anyhow::Result<(
    Vec<tokio::task::JoinHandle<()>>,
    tokio::sync::mpsc::Receiver<(String, Vec<u8>)>,
)> {
    let (tx, samples) = tokio::sync::mpsc::channel::<(String, Vec<u8>)>(16_384);
    let mut subscribers = Vec::new();
    for key in crate::record::WATCHED {
        let sub = session.declare_subscriber(key).capacity(8192).await?;
        let tx = tx.clone();
        subscribers.push(tokio::spawn(async move {
            while let Ok(s) = sub.recv_async().await {
                let item = (s.key_expr().as_str().to_string(), s.payload().to_vec());
                if tx.send(item).await.is_err() {
                    break;
                }
            }
        }));
    }
    Ok((subscribers, samples))
}

pub(super) async fn read_legs(session: &Session) -> anyhow::Result<Vec<NavLeg>> {
    let key = keys::kbase(umr_msgs::kbase::LEGS_LIST);
    let replies = session
        .get(&key)
        .payload(serde_json::to_vec(&serde_json::json!({}))?)
        .timeout(Duration::from_secs(10))
        .await?;
    let mut legs = Vec::new();
    while let Ok(r) = replies.recv_async().await {
        if let Ok(s) = r.into_result() {
            let reply: KbaseReply<Vec<NavLeg>> = umr_msgs::decode(&key, s.payload())?;
            legs = reply.into_result()?;
        }
    }
    legs.reverse(); // oldest first
    Ok(legs)
}

/// One `get`; the first reply's payload as text.
pub(super) async fn ask(session: &Session, key: &str, payload: Vec<u8>) -> anyhow::Result<String> {
    let replies = session
        .get(key)
        .payload(payload)
        .timeout(Duration::from_secs(10))
        .await?;
    let mut out = None;
    while let Ok(r) = replies.recv_async().await {
        if out.is_none() {
            out = Some(match r.into_result() {
                Ok(s) => String::from_utf8_lossy(s.payload()).into_owned(),
                Err(e) => format!("error: {}", String::from_utf8_lossy(e.payload())),
            });
        }
    }
    out.ok_or_else(|| anyhow::anyhow!("no answer on {key}"))
}
