//! `umr kbase`: look into the kbase file (travel-time calibration) and measure the store.

use std::process::ExitCode;

use clap::{Args, Subcommand};
use umr_msgs::kbase::{FitLegs, FitMethod};

use super::user::DbArgs;

#[derive(Args)]
pub struct KbaseArgs {
    #[command(flatten)]
    db: DbArgs,
    #[command(subcommand)]
    command: KbaseCommand,
}

#[derive(Subcommand)]
enum KbaseCommand {
    /// Fit each robot's travel time to its recorded navigation legs and show the error.
    Legs {
        /// Only this robot.
        #[arg(long)]
        robot: Option<String>,
        /// The fallback speed for robots with too little history, m/s.
        #[arg(long, default_value_t = umr_kbase::DEFAULT_NOMINAL_SPEED_MPS)]
        nominal_speed: f64,
        /// Also list the most recent N legs.
        #[arg(long, default_value_t = 0)]
        recent: u32,
        /// As JSON.
        #[arg(long)]
        json: bool,
    },
    /// Measure the store: durable booking writes, reads, state recording, fitting, login.
    /// Build with --release for meaningful figures.
    Bench {
        /// Bookings to write.
        #[arg(long, default_value_t = 200)]
        bookings: usize,
        /// Where to put the scratch file (the disk under test).
        #[arg(long, default_value_os_t = std::env::temp_dir())]
        dir: std::path::PathBuf,
    },
}

pub fn run(args: KbaseArgs) -> anyhow::Result<ExitCode> {
    match args.command {
        KbaseCommand::Bench { bookings, dir } => {
            let results = umr_kbase::bench::run(&dir, bookings)?;
            println!(
                "kbase bench: {bookings} bookings, scratch file in {}",
                dir.display()
            );
            println!(
                "{:<46} {:>7} {:>10} {:>10} {:>10}",
                "OPERATION", "N", "p50", "p95", "max"
            );
            for t in results {
                println!(
                    "{:<46} {:>7} {:>10.3?} {:>10.3?} {:>10.3?}",
                    t.what, t.count, t.p50, t.p95, t.max
                );
            }
        }
        KbaseCommand::Legs {
            robot,
            nominal_speed,
            recent,
            json,
        } => {
            if !(nominal_speed.is_finite() && nominal_speed > 0.0) {
                anyhow::bail!("--nominal-speed must be a positive number of m/s");
            }
            let core = umr_kbase::KbaseCore::new(args.db.open(false)?, nominal_speed);
            let fits = core.fits(&FitLegs {
                robot: robot.clone(),
                nominal_speed_mps: Some(nominal_speed),
            })?;
            let legs = if recent > 0 {
                core.store().legs(robot.as_deref(), Some(recent))?
            } else {
                vec![]
            };
            if json {
                println!(
                    "{}",
                    serde_json::to_string_pretty(
                        &serde_json::json!({"fits": fits, "recent": legs})
                    )?
                );
                return Ok(ExitCode::SUCCESS);
            }
            if fits.is_empty() {
                println!("no navigation legs recorded yet: every robot uses the nominal {nominal_speed} m/s");
            }
            for f in &fits {
                let method = match f.method {
                    FitMethod::TheilSen => "Theil–Sen fit",
                    FitMethod::Nominal => "nominal",
                };
                println!(
                    "{}: duration = {:.1} s + distance / {:.3} m/s  ({method}; {} legs, {} fitted, {} outliers)",
                    f.robot, f.intercept_s, f.speed_mps, f.legs_total, f.legs_used, f.outliers
                );
                if f.legs_used > 0 {
                    println!(
                        "  median |error| {:.1} s (nominal model: {:.1} s), inlier RMSE {:.1} s",
                        f.median_abs_error_s, f.nominal_median_abs_error_s, f.inlier_rmse_s
                    );
                }
                if let Some(note) = &f.note {
                    println!("  {note}");
                }
            }
            if !legs.is_empty() {
                println!(
                    "\n{:<12} {:>8} {:>10} {:>10} {:>8}",
                    "ROBOT", "BOOKING", "DIST m", "TIME s", "ARRIVED"
                );
                for l in &legs {
                    println!(
                        "{:<12} {:>8} {:>10.1} {:>10.1} {:>8}",
                        l.robot,
                        l.booking_id.map_or("-".into(), |b| b.to_string()),
                        l.distance_m,
                        l.duration_s,
                        if l.arrived { "yes" } else { "no" }
                    );
                }
            }
        }
    }
    Ok(ExitCode::SUCCESS)
}
