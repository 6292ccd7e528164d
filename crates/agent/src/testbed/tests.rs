//! The testbed's routing, gets, timers, liveliness and router outages, with two small cores.

use super::*;
use crate::{Declarations, RequestId};

/// Echoes `t/in` to `t/out` and answers `t/q` with `t/q` plus its count of answers.
struct Echo {
    answered: u64,
}

impl Core for Echo {
    fn name(&self) -> (&str, &str) {
        ("echo", "main")
    }
    fn declarations(&self) -> Declarations {
        Declarations {
            subscriptions: vec!["t/in".into()],
            queryables: vec!["t/q".into()],
            liveliness_subscriptions: vec![],
        }
    }
    fn handle(&mut self, now: SimTime, input: Input, out: &mut Outputs) {
        match input {
            Input::Message { payload, .. } => out.publish("t/out", &(payload, now.0)),
            Input::Query { id, key, .. } => {
                self.answered += 1;
                out.reply_once(id, key, &self.answered);
            }
            _ => {}
        }
    }
}

/// Asks `t/q` at start, sets a timer at 1 s, and reports what it got on `t/seen`; watches
/// the echo's liveliness.
struct Asker;

impl Core for Asker {
    fn name(&self) -> (&str, &str) {
        ("asker", "r1")
    }
    fn declarations(&self) -> Declarations {
        Declarations {
            liveliness_subscriptions: vec!["umr/alive/echo/*".into()],
            ..Declarations::default()
        }
    }
    fn handle(&mut self, _: SimTime, input: Input, out: &mut Outputs) {
        match input {
            Input::Start => {
                out.get(RequestId(1), "t/q", &(), 500);
                out.timer(9, SimTime(1000));
            }
            Input::Reply { payload, .. } => out.publish("t/seen", &("reply", payload)),
            Input::RequestDone { .. } => out.publish("t/seen", &("done", 0)),
            Input::Timer { id } => out.publish("t/seen", &("timer", id)),
            Input::Liveliness { alive, .. } => out.publish("t/seen", &("alive", alive)),
            _ => {}
        }
    }
}

fn bed() -> (Testbed<NoEnvironment>, usize, usize) {
    let mut bed = Testbed::new(NoEnvironment, SimTime(0), &["t/**"], &["umr/alive/**"]);
    let echo = bed.add(Box::new(Echo { answered: 0 }));
    let asker = bed.add(Box::new(Asker));
    bed.start(&[echo, asker]);
    (bed, echo, asker)
}

fn seen(bed: &mut Testbed<NoEnvironment>) -> Vec<serde_json::Value> {
    bed.take_watched()
        .into_iter()
        .filter(|(k, _)| k == "t/seen")
        .map(|(_, p)| serde_json::from_slice(&p).unwrap())
        .collect()
}

#[test]
fn gets_are_answered_and_liveliness_is_told_at_start() {
    let (mut bed, ..) = bed();
    let got = seen(&mut bed);
    assert_eq!(
        got,
        vec![
            serde_json::json!(["reply", [49]]),
            serde_json::json!(["done", 0]),
            // Once when the echo's token comes up, once when the asker's own does (as a
            // liveliness subscriber with history hears every token alive).
            serde_json::json!(["alive", true]),
            serde_json::json!(["alive", true]),
        ]
    );
    assert_eq!(
        bed.take_liveliness(),
        vec![
            ("umr/alive/echo/main".to_string(), true),
            ("umr/alive/asker/r1".to_string(), true)
        ]
    );
}

#[test]
fn samples_reach_subscribers_at_the_time_of_the_world() {
    let (mut bed, ..) = bed();
    bed.take_watched();
    bed.advance(SimTime(250), vec![("t/in".into(), b"7".to_vec())]);
    let out: Vec<_> = bed
        .take_watched()
        .into_iter()
        .filter(|(k, _)| k == "t/out")
        .collect();
    assert_eq!(out, vec![("t/out".to_string(), b"[[55],250]".to_vec())]);
}

#[test]
fn timers_fire_when_time_reaches_them() {
    let (mut bed, ..) = bed();
    seen(&mut bed);
    bed.advance(SimTime(999), vec![]);
    assert!(seen(&mut bed).is_empty());
    bed.advance(SimTime(1000), vec![]);
    assert_eq!(seen(&mut bed), vec![serde_json::json!(["timer", 9])]);
}

#[test]
fn a_killed_core_loses_its_token_and_its_subscriptions() {
    let (mut bed, echo, asker) = bed();
    seen(&mut bed);
    bed.take_liveliness();
    bed.kill(echo);
    assert!(!bed.is_alive(echo) && bed.is_alive(asker));
    assert_eq!(seen(&mut bed), vec![serde_json::json!(["alive", false])]);
    bed.put("t/in", b"1");
    assert!(bed.take_watched().iter().all(|(k, _)| k != "t/out"));
    assert_eq!(bed.slot_of("echo"), Some(echo));
    assert_eq!(bed.slot_of("asker/r1"), Some(asker));
    // Back under the same slot.
    assert_eq!(bed.add(Box::new(Echo { answered: 0 })), echo);
}

#[test]
fn a_router_outage_loses_messages_and_ends_gets() {
    let (mut bed, ..) = bed();
    bed.take_watched();
    bed.router_outage(2.0);
    assert!(bed.router_down());
    bed.put("t/in", b"1");
    assert_eq!(bed.ask("t/q", b"{}"), Vec::<Vec<u8>>::new());
    assert_eq!(bed.dropped_while_down, 1);
    bed.advance(SimTime(2000), vec![]);
    assert!(!bed.router_down());
    // Back: the asker hears the echo alive again.
    assert!(seen(&mut bed).contains(&serde_json::json!(["alive", true])));
    assert_eq!(bed.ask("t/q", b"{}"), vec![b"2".to_vec()]);
}
