//! The battery: drains with the distance driven and with time, charges on a dock. An empty
//! battery stops the base (the world ignores its commands until it charges, which only a
//! dock — or a person pushing it there — can give it).

use crate::config::BatteryConfig;

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Battery {
    /// State of charge, 0..=1.
    pub charge: f64,
    /// Whether it charged during the last step.
    pub charging: bool,
}

impl Battery {
    pub fn new(cfg: &BatteryConfig) -> Self {
        Self {
            charge: cfg.initial.clamp(0.0, 1.0),
            charging: false,
        }
    }

    /// One step of `dt_s` in which the robot drove `driven_m`, on a dock or not.
    pub fn step(&mut self, cfg: &BatteryConfig, dt_s: f64, driven_m: f64, on_dock: bool) {
        let drain = cfg.drain_per_m * driven_m + cfg.drain_per_hour * dt_s / 3600.0;
        let gain = if on_dock {
            cfg.charge_per_hour * dt_s / 3600.0
        } else {
            0.0
        };
        self.charge = (self.charge - drain + gain).clamp(0.0, 1.0);
        self.charging = on_dock;
    }

    pub fn is_empty(&self) -> bool {
        self.charge <= 0.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn drains_with_distance_and_time_and_charges_on_the_dock() {
        let cfg = BatteryConfig::default();
        let mut b = Battery::new(&cfg);
        // One hour parked away from the dock.
        for _ in 0..3600 {
            b.step(&cfg, 1.0, 0.0, false);
        }
        assert!(
            (b.charge - (1.0 - cfg.drain_per_hour)).abs() < 1e-9,
            "{b:?}"
        );
        // 4 km driven.
        b.step(&cfg, 0.0, 4000.0, false);
        assert!((b.charge - (1.0 - cfg.drain_per_hour - 0.4)).abs() < 1e-9);
        // An hour on the dock gains the charge rate less the idle drain.
        let before = b.charge;
        for _ in 0..3600 {
            b.step(&cfg, 1.0, 0.0, true);
        }
        let gained = cfg.charge_per_hour - cfg.drain_per_hour;
        assert!((b.charge - (before + gained)).abs() < 1e-9);
        assert!(b.charging);
        // It never leaves 0..=1.
        b.step(&cfg, 1e9, 0.0, true);
        assert_eq!(b.charge, 1.0);
        b.step(&cfg, 0.0, 1e9, false);
        assert!(b.is_empty());
    }
}
