//! What every entry of a scenario file is checked against: the config (its robots and demo
//! accounts), its map, and the scenario's start.

use umr_config::SystemConfig;

use super::times::Clock;

/// What every entry of the file is checked against: the config, its map and robots, and the
/// scenario's start.
pub(super) struct Context<'a> {
    pub(super) cfg: &'a SystemConfig,
    pub(super) building: &'a umr_map::Building,
    pub(super) robots: &'a [String],
    pub(super) clock: Clock<'a>,
}

impl Context<'_> {
    /// A problem unless `user` is one of the config's demo accounts.
    pub(super) fn check_user(&self, what: &str, user: &str, p: &mut Vec<String>) {
        let demo = &self.cfg.users.demo;
        if !demo.iter().any(|u| u == user) {
            p.push(format!(
                "{what}: user {user:?} is not a demo account of the config (demo = [{}]); \
                 scenarios log in as demo accounts",
                demo.join(", ")
            ));
        }
    }

    /// A problem unless `robot` is one of the config's (`what` names the field).
    pub(super) fn check_robot(&self, what: &str, robot: &str, p: &mut Vec<String>) {
        if !self.robots.iter().any(|r| r == robot) {
            p.push(format!("{what}: no robot {robot:?} in the config"));
        }
    }
}
