//! Publishing on the testbed: a sample reaches every live core subscribed to a key that
//! intersects it, the world if it subscribes, and the outside watch — or nobody while the
//! router is down.

use umr_keyexpr::KeyExpr;

use super::{any_intersects, Environment, Testbed};
use crate::Input;

/// The subscribers of one key.
pub(super) struct Route {
    slots: Vec<usize>,
    world: bool,
    watch: bool,
}

impl<W: Environment> Testbed<W> {
    pub(super) fn publish(&mut self, key: &str, payload: &[u8]) {
        if self.router_down_until.is_some() {
            self.dropped_while_down += 1;
            return;
        }
        if !self.routes.contains_key(key) {
            let Ok(k) = KeyExpr::new(key) else {
                let text = format!("publish on a bad key {key:?}");
                self.log.push((self.now, "bus".into(), text));
                return;
            };
            let route = self.route(&k);
            self.routes.insert(key.to_string(), route);
        }
        let route = &self.routes[key];
        for &j in &route.slots {
            if self.slots[j].core.is_some() {
                let input = Input::Message {
                    key: key.to_string(),
                    payload: payload.to_vec(),
                };
                self.queue.push_back((j, input));
            }
        }
        let (world, watch) = (route.world, route.watch);
        if world {
            self.world.on_sample(key, payload);
        }
        if watch {
            self.watched.push((key.to_string(), payload.to_vec()));
        }
    }

    fn route(&self, k: &KeyExpr) -> Route {
        Route {
            slots: (0..self.slots.len())
                .filter(|&j| any_intersects(&self.slots[j].subs, k))
                .collect(),
            world: any_intersects(&self.world_subs, k),
            watch: any_intersects(&self.watch, k),
        }
    }
}
