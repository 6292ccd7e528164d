//! `get`s on the testbed: a query goes to the world (answered at once) and to every live core
//! with a matching queryable; its replies go back to the core that asked (or are kept for an
//! outside asker), and it ends when every replier is done, at its timeout, or at once when the
//! selector is bad or the router is down.

use umr_keyexpr::KeyExpr;
use umr_msgs::SimTime;

use super::{any_intersects, Environment, Testbed};
use crate::{Input, QueryId, RequestId};

/// Who sent a `get`, to route its replies.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Asker {
    Core(usize),
    Outside,
}

pub(super) struct PendingGet {
    asker: Asker,
    request: RequestId,
    remaining: usize,
    pub(super) deadline: SimTime,
    /// Replies for an outside asker.
    replies: Vec<Vec<u8>>,
    done: bool,
}

impl<W: Environment> Testbed<W> {
    /// A `get` from outside: every reply's payload, once all repliers are done (everything is
    /// delivered at once, so this returns right away).
    pub fn ask(&mut self, selector: &str, payload: &[u8]) -> Vec<Vec<u8>> {
        let gid = self.start_get(Asker::Outside, RequestId(0), selector, payload, 10_000);
        self.pump();
        self.gets
            .remove(&gid)
            .map(|g| g.replies)
            .unwrap_or_default()
    }

    pub(super) fn start_get(
        &mut self,
        asker: Asker,
        request: RequestId,
        selector: &str,
        payload: &[u8],
        timeout_ms: u64,
    ) -> u64 {
        let gid = self.next_get;
        self.next_get += 1;
        let mut pg = PendingGet {
            asker,
            request,
            remaining: 0,
            deadline: self.now.plus_secs(timeout_ms as f64 / 1000.0),
            replies: Vec::new(),
            done: false,
        };
        let sel = match KeyExpr::new(selector) {
            Ok(k) if self.router_down_until.is_none() => k,
            // A bad selector, or no router to carry it: it ends unanswered.
            _ => {
                pg.done = true;
                self.gets.insert(gid, pg);
                self.finish_get(gid);
                return gid;
            }
        };
        if any_intersects(&self.world_queryables, &sel) {
            let reply = self.world.on_query(selector, payload);
            self.deliver_reply(&mut pg, selector, reply);
        }
        self.query_cores(gid, &mut pg, &sel, selector, payload);
        let none_left = pg.remaining == 0;
        self.gets.insert(gid, pg);
        if none_left {
            self.finish_get(gid);
        }
        gid
    }

    /// Queues the query for every live core with a queryable matching `sel`.
    fn query_cores(
        &mut self,
        gid: u64,
        pg: &mut PendingGet,
        sel: &KeyExpr,
        selector: &str,
        payload: &[u8],
    ) {
        for j in 0..self.slots.len() {
            if self.slots[j].core.is_none() || !any_intersects(&self.slots[j].queryables, sel) {
                continue;
            }
            let s = &mut self.slots[j];
            s.next_query += 1;
            let qid = QueryId(s.next_query);
            s.queries.insert(qid, gid);
            pg.remaining += 1;
            let input = Input::Query {
                id: qid,
                key: selector.to_string(),
                payload: payload.to_vec(),
            };
            self.queue.push_back((j, input));
        }
    }

    fn deliver_reply(&mut self, pg: &mut PendingGet, key: &str, payload: Vec<u8>) {
        match pg.asker {
            Asker::Outside => pg.replies.push(payload),
            Asker::Core(j) => self.queue.push_back((
                j,
                Input::Reply {
                    request: pg.request,
                    key: key.to_string(),
                    payload,
                },
            )),
        }
    }

    /// Slot `i` answered its query `query`.
    pub(super) fn on_reply(&mut self, i: usize, query: QueryId, key: &str, payload: Vec<u8>) {
        let Some(gid) = self.slots[i].queries.get(&query).copied() else {
            return;
        };
        if let Some(mut pg) = self.gets.remove(&gid) {
            if !pg.done {
                self.deliver_reply(&mut pg, key, payload);
            }
            self.gets.insert(gid, pg);
        }
    }

    /// Slot `i` finished answering its query `query`.
    pub(super) fn on_reply_done(&mut self, i: usize, query: QueryId) {
        let Some(gid) = self.slots[i].queries.remove(&query) else {
            return;
        };
        if let Some(pg) = self.gets.get_mut(&gid) {
            if !pg.done {
                pg.remaining = pg.remaining.saturating_sub(1);
                if pg.remaining == 0 {
                    self.finish_get(gid);
                }
            }
        }
    }

    fn finish_get(&mut self, gid: u64) {
        let Some(pg) = self.gets.get_mut(&gid) else {
            return;
        };
        if pg.done && pg.remaining > 0 {
            return;
        }
        pg.done = true;
        if let Asker::Core(j) = pg.asker {
            let request = pg.request;
            self.queue.push_back((j, Input::RequestDone { request }));
        }
        if pg.asker != Asker::Outside {
            self.gets.remove(&gid);
        }
    }

    /// Ends the pending gets that `which` picks, unanswered by whoever has not answered yet.
    pub(super) fn end_gets(&mut self, which: impl Fn(&PendingGet) -> bool) {
        let ended: Vec<u64> = self
            .gets
            .iter()
            .filter(|(_, g)| !g.done && which(g))
            .map(|(id, _)| *id)
            .collect();
        for gid in ended {
            if let Some(g) = self.gets.get_mut(&gid) {
                g.remaining = 0;
            }
            self.finish_get(gid);
            self.pump();
        }
    }
}
