//! The battery: drains with the distance driven and with time, charges on a dock. An empty
//! battery stops the base (the world ignores its commands until it charges, which only a
//! dock — or a person pushing it there — can give it).
//!
//! A worn battery holds only a share of a new one's capacity (`capacity`, 1 when new). The
//! same driving and electronics take the same energy, and the dock gives the same energy, so
//! as a fraction of what the worn battery holds every drain and the charging go 1/capacity
//! times as fast.

use crate::config::BatteryConfig;

/// The smallest capacity a battery may have (it holds 1 % of a new one's charge).
pub const MIN_CAPACITY: f64 = 0.01;

/// Checks a worn battery's `capacity` (the share of a new one's it holds); the error names
/// the key the system configuration gives it by.
pub fn check_capacity(c: f64) -> Result<(), String> {
    if c.is_finite() && (MIN_CAPACITY..=1.0).contains(&c) {
        Ok(())
    } else {
        Err(format!(
            "battery_capacity must be within {MIN_CAPACITY}..=1 (the share of a new \
             battery's capacity the robot's battery holds), got {c}"
        ))
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Battery {
    /// State of charge, 0..=1.
    pub charge: f64,
    /// Whether it charged during the last step.
    pub charging: bool,
    /// The share of a new battery's capacity it holds, within (0, 1].
    pub capacity: f64,
}

impl Battery {
    pub fn new(cfg: &BatteryConfig) -> Self {
        Self {
            charge: cfg.initial.clamp(0.0, 1.0),
            charging: false,
            capacity: 1.0,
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
        self.charge = (self.charge + (gain - drain) / self.capacity).clamp(0.0, 1.0);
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

    #[test]
    fn a_worn_battery_drains_and_charges_faster_by_its_lost_capacity() {
        let cfg = BatteryConfig::default();
        let mut new = Battery::new(&cfg);
        let mut worn = Battery {
            capacity: 0.25,
            ..Battery::new(&cfg)
        };
        // 500 m in ten minutes.
        for _ in 0..600 {
            new.step(&cfg, 1.0, 500.0 / 600.0, false);
            worn.step(&cfg, 1.0, 500.0 / 600.0, false);
        }
        let used = 1.0 - new.charge;
        assert!(
            (used - (0.05 + cfg.drain_per_hour / 6.0)).abs() < 1e-9,
            "{used}"
        );
        assert!(((1.0 - worn.charge) - 4.0 * used).abs() < 1e-9, "{worn:?}");
        // Ten minutes on the dock give it four times the fraction too.
        let (n0, w0) = (new.charge, worn.charge);
        for _ in 0..600 {
            new.step(&cfg, 1.0, 0.0, true);
            worn.step(&cfg, 1.0, 0.0, true);
        }
        assert!(((worn.charge - w0) - 4.0 * (new.charge - n0)).abs() < 1e-9);
    }

    #[test]
    fn a_capacity_outside_a_hundredth_to_one_is_refused_by_its_key() {
        assert_eq!(check_capacity(1.0), Ok(()));
        assert_eq!(check_capacity(MIN_CAPACITY), Ok(()));
        for bad in [0.0, 0.005, 1.5, f64::NAN] {
            assert_eq!(
                check_capacity(bad),
                Err(format!(
                    "battery_capacity must be within 0.01..=1 (the share of a new battery's \
                     capacity the robot's battery holds), got {bad}"
                ))
            );
        }
    }
}
