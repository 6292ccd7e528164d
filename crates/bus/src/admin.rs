//! What the inspection tools ask the bus about itself, on either backend.
//!
//! Our router answers `@router/subscribers?key=K` and `@router/keys` itself. A Zenoh router
//! has its own admin space instead: `@/<zid>/router/subscriber/<keyexpr>` lists each
//! subscribed key expression with its sources (the sessions and routers subscribing), which
//! [`subscriber_count`] reads. Zenoh keeps no per-key message statistics without its `stats`
//! feature, so `umr bus list` samples the traffic itself there (see the CLI).
//!
//! Known Zenoh bug (1.10.2, and upstream's main as of zenoh pull request #2619, still open):
//! a router answers `@/*/router/subscriber/**` holding its routing tables' read lock and takes
//! it again to send each reply; a declaration (a writer) arriving in between deadlocks that
//! router for good. Reading Zenoh subscriber counts while sessions declare or undeclare can
//! therefore wedge the router (docs/bus.md, "Known problems on Zenoh").

use std::time::Duration;

use crate::keyexpr::KeyExpr;
use crate::session::{BusError, Session};

/// Zenoh's admin-space prefix of its routers' subscriber tables.
pub const ZENOH_SUBSCRIBERS: &str = "@/*/router/subscriber/**";

/// The subscriptions intersecting `key` that the bus knows: on our router, the number of
/// subscribers; on Zenoh, the number of (key expression, subscribing session) pairs a router
/// reports (two subscribers of one session on one key expression count once there).
pub async fn subscriber_count(session: &Session, key: &KeyExpr) -> Result<u64, BusError> {
    if !session.is_zenoh() {
        let replies = session
            .get(&format!("@router/subscribers?key={key}"))
            .timeout(Duration::from_secs(2))
            .await?;
        let mut n = 0;
        while let Ok(reply) = replies.recv_async().await {
            if let Ok(sample) = reply.result() {
                let v: serde_json::Value =
                    serde_json::from_slice(sample.payload()).unwrap_or_default();
                n = n.max(v["subscribers"].as_u64().unwrap_or(0));
            }
        }
        return Ok(n);
    }
    let subs = zenoh_subscriptions(session).await?;
    Ok(subs
        .iter()
        .filter(|(k, _)| k.intersects(key))
        .map(|(_, n)| n)
        .sum())
}

/// A Zenoh router's subscriber table: each subscribed key expression and how many sources
/// subscribe to it. With several routers, the one that reports the most subscriptions.
pub async fn zenoh_subscriptions(session: &Session) -> Result<Vec<(KeyExpr, u64)>, BusError> {
    let replies = session
        .get(ZENOH_SUBSCRIBERS)
        .timeout(Duration::from_secs(2))
        .await?;
    // The router's tables may report one key expression more than once (once per routing
    // region): keep the largest count per key expression.
    type Table = std::collections::BTreeMap<String, (KeyExpr, u64)>;
    let mut by_router: std::collections::BTreeMap<String, Table> = Default::default();
    while let Ok(reply) = replies.recv_async().await {
        let Ok(sample) = reply.result() else { continue };
        // @/<zid>/router/subscriber/<keyexpr>
        let mut parts = sample.key_expr().as_str().splitn(5, '/');
        let (Some("@"), Some(zid), Some("router"), Some("subscriber"), Some(key)) = (
            parts.next(),
            parts.next(),
            parts.next(),
            parts.next(),
            parts.next(),
        ) else {
            continue;
        };
        let Ok(key) = KeyExpr::new(key) else { continue };
        let sources: serde_json::Value =
            serde_json::from_slice(sample.payload()).unwrap_or_default();
        // The sources, less the answering router itself (it lists itself among the routers
        // that hold a subscription it propagates).
        let n = ["routers", "peers", "clients"]
            .iter()
            .flat_map(|f| sources[f].as_array().cloned().unwrap_or_default())
            .filter(|z| z.as_str() != Some(zid))
            .count();
        let n = n as u64;
        let entry = by_router
            .entry(zid.to_string())
            .or_default()
            .entry(key.to_string())
            .or_insert((key, 0));
        entry.1 = entry.1.max(n);
    }
    Ok(by_router
        .into_values()
        .max_by_key(|subs| subs.values().map(|(_, n)| n).sum::<u64>())
        .map(|subs| subs.into_values().collect())
        .unwrap_or_default())
}
