//! The sim as the world of the agents' in-memory testbed ([`umr_agent::testbed`]): it hears
//! the robots' commands and answers its control and camera queries there as it does on the
//! bus; the caller steps it and hands the testbed what it published.

use umr_agent::testbed::Environment;

use crate::agent::{queryables, subscriptions, SimAgent};

impl Environment for SimAgent {
    fn subscriptions(&self) -> Vec<String> {
        subscriptions().to_vec()
    }
    fn queryables(&self) -> Vec<String> {
        queryables().to_vec()
    }
    fn on_sample(&mut self, key: &str, payload: &[u8]) {
        SimAgent::on_sample(self, key, payload);
    }
    fn on_query(&mut self, key: &str, payload: &[u8]) -> Vec<u8> {
        // A refusal is an answer too: its payload says why.
        match SimAgent::on_query(self, key, payload) {
            Ok(b) | Err(b) => b,
        }
    }
}
