//! The router's own answers to gets under `@router/`: its sessions, the keys published with
//! their statistics, and how many subscribers a key has (see `docs/bus.md`).

use std::collections::HashMap;
use std::sync::atomic::Ordering;
use std::sync::Arc;

use bytes::Bytes;
use serde_json::json;

use super::peer::Peer;
use super::tables::{PubStats, Shared, Tables};
use crate::frame::Message;
use crate::keyexpr::KeyExpr;

/// The router's own answers, under `@router/`: one reply per admin key that `key` matches.
pub(super) fn admin_replies(
    t: &Tables,
    shared: &Shared,
    querier: &Peer,
    qid: u32,
    key: &KeyExpr,
    parameters: &str,
) {
    let admin = |leaf: &str| KeyExpr::new(&format!("@router/{leaf}")).expect("admin keys valid");
    let reply = |k: KeyExpr, body: serde_json::Value| {
        querier.send(&Message::Reply {
            qid: qid as u64,
            ok: true,
            key: k.to_string(),
            payload: Bytes::from(serde_json::to_vec(&body).expect("json values serialise")),
        });
    };
    let sessions = admin("sessions");
    if sessions.intersects(key) {
        reply(sessions, sessions_body(t));
    }
    let keys = admin("keys");
    if keys.intersects(key) {
        reply(keys, keys_body(t, shared.now_ns()));
    }
    let subscribers = admin("subscribers");
    if subscribers.intersects(key) {
        reply(subscribers, subscribers_body(t, parameters));
    }
}

/// `@router/sessions`: each connected session, with how much it declared and its queue.
fn sessions_body(t: &Tables) -> serde_json::Value {
    let mut list: Vec<_> = t.peers.values().collect();
    list.sort_by_key(|p| p.id);
    let body: Vec<_> = list
        .iter()
        .map(|p| {
            let count =
                |m: &HashMap<(u64, u32), KeyExpr>| m.keys().filter(|(id, _)| *id == p.id).count();
            json!({
                "session": p.id,
                "name": p.name,
                "addr": p.addr.to_string(),
                "subscribers": count(&t.subs),
                "queryables": count(&t.queryables),
                "tokens": count(&t.tokens),
                "queued": p.out.len(),
                "dropped": p.out.dropped(),
            })
        })
        .collect();
    json!(body)
}

/// `@router/keys`: each key published, by name, with its publishers, traffic and
/// subscribers; `now_ns` on the router's clock.
fn keys_body(t: &Tables, now_ns: u64) -> serde_json::Value {
    let mut names: Vec<&String> = t.publications.keys().collect();
    names.sort();
    let body: Vec<_> = names
        .into_iter()
        .map(|name| key_stats(t, name, &t.publications[name], now_ns))
        .collect();
    json!(body)
}

/// One key's entry of `@router/keys`.
fn key_stats(t: &Tables, name: &str, pubs: &[Arc<PubStats>], now_ns: u64) -> serde_json::Value {
    let messages: u64 = pubs
        .iter()
        .map(|s| s.messages.load(Ordering::Relaxed))
        .sum();
    let bytes: u64 = pubs.iter().map(|s| s.bytes.load(Ordering::Relaxed)).sum();
    let rate: f64 = pubs
        .iter()
        .filter(|s| s.alive.load(Ordering::Relaxed))
        .map(|s| s.rate_mhz.load(Ordering::Relaxed) as f64 / 1000.0)
        .sum();
    let last = pubs.iter().map(|s| s.last_ns.load(Ordering::Relaxed)).max();
    let subscribers = KeyExpr::new(name).map_or(0, |k| t.count_subscribers(&k));
    json!({
        "key": name,
        "publishers": pubs.iter().map(|s| json!({
            "name": s.publisher,
            "session": s.session,
            "connected": s.alive.load(Ordering::Relaxed),
            "messages": s.messages.load(Ordering::Relaxed),
        })).collect::<Vec<_>>(),
        "messages": messages,
        "bytes": bytes,
        "rate_hz": rate,
        "last_seen_s_ago": last.map(|l| now_ns.saturating_sub(l) as f64 / 1e9),
        "subscribers": subscribers,
    })
}

/// `@router/subscribers?key=K`: how many subscribers match K (default `**`).
fn subscribers_body(t: &Tables, parameters: &str) -> serde_json::Value {
    let asked = parameters
        .split('&')
        .find_map(|p| p.strip_prefix("key="))
        .unwrap_or("**");
    match KeyExpr::autocanonize(asked) {
        Ok(k) => json!({ "key": k.as_str(), "subscribers": t.count_subscribers(&k) }),
        Err(e) => json!({ "key": asked, "error": e.to_string() }),
    }
}
