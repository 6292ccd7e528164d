//! Travel-time calibration: fits `duration_s = intercept_s + distance_m / speed_mps` to a
//! robot's recorded navigation legs.
//!
//! The paper found navigation time roughly linear in distance, with outliers where people or a
//! blocked corridor held the robot up. Those outliers are all on one side (late) and can be
//! huge, so least squares would be dragged up by them; the Theil–Sen estimator (the median of
//! the pairwise slopes, then the median intercept) ignores up to ~29% of arbitrary outliers.
//! Legs that did not arrive, and robots with too little history, fall back to the map's
//! nominal speed. The fit reports its own error, and the nominal model's on the same legs, so
//! `umr kbase legs` can show whether calibration helps.

use umr_msgs::kbase::{FitMethod, NavLeg, TravelFit};

/// Fewer usable legs than this: use the nominal speed.
pub const MIN_LEGS: usize = 5;
/// Pairs of legs closer in distance than this give no slope (it would be noise over ~0).
pub const MIN_PAIR_SPREAD_M: f64 = 0.5;
/// A fitted speed outside this range is not believed.
pub const PLAUSIBLE_SPEED_MPS: (f64, f64) = (0.05, 5.0);
/// Residuals below this never count as outliers, however tight the rest of the fit is.
pub const MIN_OUTLIER_S: f64 = 0.5;

/// Fits one robot's legs (any order). `nominal_speed_mps` must be positive.
pub fn fit_travel_time(robot: &str, legs: &[NavLeg], nominal_speed_mps: f64) -> TravelFit {
    let points: Vec<(f64, f64)> = legs
        .iter()
        .filter(|l| l.arrived && l.distance_m > 0.0)
        .filter(|l| l.distance_m.is_finite() && l.duration_s.is_finite())
        .map(|l| (l.distance_m, l.duration_s))
        .collect();
    let nominal = |note: String| {
        let mut fit = summarise(
            robot,
            FitMethod::Nominal,
            0.0,
            nominal_speed_mps,
            &points,
            nominal_speed_mps,
        );
        fit.legs_total = count(legs.len());
        fit.note = Some(note);
        fit
    };
    if points.len() < MIN_LEGS {
        return nominal(format!(
            "{} usable legs (arrived, distance > 0); at least {MIN_LEGS} are needed",
            points.len()
        ));
    }
    let mut slopes = Vec::with_capacity(points.len() * (points.len() - 1) / 2);
    for (i, &(xi, yi)) in points.iter().enumerate() {
        for &(xj, yj) in &points[i + 1..] {
            let dx = xj - xi;
            if dx.abs() >= MIN_PAIR_SPREAD_M {
                slopes.push((yj - yi) / dx);
            }
        }
    }
    let Some(slope) = median(&mut slopes) else {
        return nominal(format!(
            "the legs' distances are all within {MIN_PAIR_SPREAD_M} m of each other: no slope to fit"
        ));
    };
    if slope <= 0.0 {
        return nominal(format!(
            "fitted time per metre is {slope:.3} s (not positive): the legs do not follow distance"
        ));
    }
    let speed = 1.0 / slope;
    if !(PLAUSIBLE_SPEED_MPS.0..=PLAUSIBLE_SPEED_MPS.1).contains(&speed) {
        return nominal(format!(
            "fitted speed {speed:.3} m/s is outside {:?} m/s",
            PLAUSIBLE_SPEED_MPS
        ));
    }
    let mut intercepts: Vec<f64> = points.iter().map(|&(x, y)| y - slope * x).collect();
    let intercept = median(&mut intercepts).unwrap_or(0.0);
    let mut fit = summarise(
        robot,
        FitMethod::TheilSen,
        intercept,
        speed,
        &points,
        nominal_speed_mps,
    );
    fit.legs_total = count(legs.len());
    fit
}

fn count(n: usize) -> u32 {
    u32::try_from(n).unwrap_or(u32::MAX)
}

/// The error figures of the model (intercept, speed) over `points`.
fn summarise(
    robot: &str,
    method: FitMethod,
    intercept_s: f64,
    speed_mps: f64,
    points: &[(f64, f64)],
    nominal_speed_mps: f64,
) -> TravelFit {
    let residuals: Vec<f64> = points
        .iter()
        .map(|&(x, y)| y - (intercept_s + x / speed_mps))
        .collect();
    let mut abs: Vec<f64> = residuals.iter().map(|r| r.abs()).collect();
    let median_abs_error_s = median(&mut abs).unwrap_or(0.0);
    let mut sorted = residuals.clone();
    let centre = median(&mut sorted).unwrap_or(0.0);
    let mut dev: Vec<f64> = residuals.iter().map(|r| (r - centre).abs()).collect();
    // 1.4826 · MAD estimates the standard deviation of normally distributed residuals.
    let sigma = 1.4826 * median(&mut dev).unwrap_or(0.0);
    let limit = (3.0 * sigma).max(MIN_OUTLIER_S);
    let inliers: Vec<f64> = residuals
        .iter()
        .copied()
        .filter(|r| (r - centre).abs() <= limit)
        .collect();
    let inlier_rmse_s = if inliers.is_empty() {
        0.0
    } else {
        (inliers.iter().map(|r| r * r).sum::<f64>() / inliers.len() as f64).sqrt()
    };
    let mut nominal_abs: Vec<f64> = points
        .iter()
        .map(|&(x, y)| (y - x / nominal_speed_mps).abs())
        .collect();
    TravelFit {
        robot: robot.to_string(),
        method,
        intercept_s,
        speed_mps,
        legs_total: count(points.len()),
        legs_used: count(points.len()),
        outliers: count(residuals.len() - inliers.len()),
        median_abs_error_s,
        inlier_rmse_s,
        nominal_median_abs_error_s: median(&mut nominal_abs).unwrap_or(0.0),
        note: None,
    }
}

/// The median (mean of the middle two for an even count); `None` when empty. Reorders `xs`.
fn median(xs: &mut [f64]) -> Option<f64> {
    let n = xs.len();
    if n == 0 {
        return None;
    }
    let (_, &mut hi, _) = xs.select_nth_unstable_by(n / 2, f64::total_cmp);
    if n % 2 == 1 {
        return Some(hi);
    }
    let lo = xs[..n / 2]
        .iter()
        .copied()
        .fold(f64::NEG_INFINITY, f64::max);
    Some((lo + hi) / 2.0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use umr_msgs::SimTime;

    fn leg(distance_m: f64, duration_s: f64, arrived: bool) -> NavLeg {
        NavLeg {
            robot: "cobot1".into(),
            booking_id: None,
            stamp: SimTime(0),
            distance_m,
            duration_s,
            arrived,
        }
    }

    /// Deterministic noise in [-1, 1) (a small LCG: the test needs no RNG crate).
    struct Noise(u64);
    impl Noise {
        fn next(&mut self) -> f64 {
            self.0 = self
                .0
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((self.0 >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
        }
    }

    /// 0.8 m/s, 4 s overhead, ±1.5 s noise; every fourth leg held up 60–200 s by people.
    fn legs_with_outliers(n: usize) -> (Vec<NavLeg>, usize) {
        let mut noise = Noise(7);
        let mut legs = vec![];
        let mut late = 0;
        for i in 0..n {
            let d = 5.0 + 95.0 * (noise.next() + 1.0) / 2.0;
            let mut t = 4.0 + d / 0.8 + 1.5 * noise.next();
            if i % 4 == 3 {
                t += 60.0 + 70.0 * (noise.next() + 1.0);
                late += 1;
            }
            legs.push(leg(d, t, true));
        }
        (legs, late)
    }

    fn least_squares(legs: &[NavLeg]) -> (f64, f64) {
        let n = legs.len() as f64;
        let mx = legs.iter().map(|l| l.distance_m).sum::<f64>() / n;
        let my = legs.iter().map(|l| l.duration_s).sum::<f64>() / n;
        let sxy: f64 = legs
            .iter()
            .map(|l| (l.distance_m - mx) * (l.duration_s - my))
            .sum();
        let sxx: f64 = legs.iter().map(|l| (l.distance_m - mx).powi(2)).sum();
        let b = sxy / sxx;
        (my - b * mx, 1.0 / b)
    }

    #[test]
    fn recovers_speed_and_overhead_despite_outliers() {
        let (legs, late) = legs_with_outliers(200);
        let fit = fit_travel_time("cobot1", &legs, 1.0);
        assert_eq!(fit.method, FitMethod::TheilSen);
        assert!(
            (fit.speed_mps - 0.8).abs() < 0.8 * 0.03,
            "speed {}",
            fit.speed_mps
        );
        assert!(
            (fit.intercept_s - 4.0).abs() < 1.5,
            "intercept {}",
            fit.intercept_s
        );
        assert_eq!(fit.legs_used, 200);
        assert_eq!(fit.outliers as usize, late, "{fit:?}");
        assert!(fit.inlier_rmse_s < 1.5, "{fit:?}");
        assert!(
            fit.median_abs_error_s < fit.nominal_median_abs_error_s,
            "{fit:?}"
        );
        // Least squares is dragged off by the same outliers: the robust fit is what makes
        // the difference.
        let (_, ols_speed) = least_squares(&legs);
        assert!(
            (ols_speed - 0.8).abs() > 3.0 * (fit.speed_mps - 0.8).abs(),
            "ols {ols_speed}"
        );
        assert!(fit.duration_s(40.0) > 40.0 / 0.8);
        assert!((fit.duration_s(40.0) - (4.0 + 50.0)).abs() < 3.0);
    }

    #[test]
    fn falls_back_to_nominal_without_enough_history() {
        let fit = fit_travel_time("cobot1", &[], 0.7);
        assert_eq!(fit.method, FitMethod::Nominal);
        assert_eq!(fit.speed_mps, 0.7);
        assert_eq!(fit.intercept_s, 0.0);
        assert_eq!(fit.legs_total, 0);
        assert!(fit.note.as_deref().unwrap().contains("0 usable legs"));
        assert!((fit.duration_s(7.0) - 10.0).abs() < 1e-9);

        let few = [
            leg(10.0, 14.0, true),
            leg(20.0, 27.0, true),
            leg(30.0, 40.0, true),
        ];
        let fit = fit_travel_time("cobot1", &few, 0.7);
        assert_eq!(fit.method, FitMethod::Nominal);
        assert_eq!(fit.legs_used, 3);
        assert!(
            fit.median_abs_error_s > 0.0,
            "nominal error is reported: {fit:?}"
        );
    }

    #[test]
    fn legs_that_did_not_arrive_are_not_fitted() {
        let mut legs: Vec<NavLeg> = (1..=10)
            .map(|i| leg(10.0 * i as f64, 2.0 + 10.0 * i as f64 / 0.5, true))
            .collect();
        // Blocked legs: long waits over short distances, which would pull the slope down.
        legs.extend((0..10).map(|_| leg(2.0, 300.0, false)));
        let fit = fit_travel_time("cobot1", &legs, 1.0);
        assert_eq!(fit.method, FitMethod::TheilSen);
        assert_eq!(fit.legs_total, 20);
        assert_eq!(fit.legs_used, 10);
        assert!((fit.speed_mps - 0.5).abs() < 1e-9, "{fit:?}");
        assert!((fit.intercept_s - 2.0).abs() < 1e-9, "{fit:?}");
        assert_eq!(fit.outliers, 0);
    }

    #[test]
    fn unusable_history_falls_back_with_a_reason() {
        let same_distance: Vec<NavLeg> =
            (0..10).map(|i| leg(10.0, 12.0 + i as f64, true)).collect();
        let fit = fit_travel_time("cobot1", &same_distance, 1.0);
        assert_eq!(fit.method, FitMethod::Nominal);
        assert!(fit.note.as_deref().unwrap().contains("no slope"), "{fit:?}");

        let backwards: Vec<NavLeg> = (1..=10)
            .map(|i| leg(10.0 * i as f64, 200.0 - 10.0 * i as f64, true))
            .collect();
        let fit = fit_travel_time("cobot1", &backwards, 1.0);
        assert_eq!(fit.method, FitMethod::Nominal);
        assert!(
            fit.note.as_deref().unwrap().contains("not positive"),
            "{fit:?}"
        );

        let teleporting: Vec<NavLeg> = (1..=10)
            .map(|i| leg(100.0 * i as f64, i as f64, true))
            .collect();
        let fit = fit_travel_time("cobot1", &teleporting, 1.0);
        assert_eq!(fit.method, FitMethod::Nominal);
        assert!(fit.note.as_deref().unwrap().contains("outside"), "{fit:?}");
    }

    #[test]
    fn median_of_odd_even_and_empty() {
        assert_eq!(median(&mut []), None);
        assert_eq!(median(&mut [3.0, 1.0, 2.0]), Some(2.0));
        assert_eq!(median(&mut [4.0, 1.0, 3.0, 2.0]), Some(2.5));
    }
}
