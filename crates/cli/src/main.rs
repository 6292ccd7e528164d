//! `umr`: one binary, one subcommand per verb (each in its own module under `cmd/`).

mod cmd;

use std::io::IsTerminal;

use clap::{Parser, Subcommand};

#[derive(Parser)]
#[command(
    name = "umr",
    version,
    about = "Users to Mobile Robots: book, schedule and run office robots"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Scheduling: solve an instance, generate benchmark sets, run the benchmarks.
    Schedule(cmd::schedule::ScheduleArgs),
    /// Run the whole system: the bus router and every agent as its own process, supervised.
    Launch(cmd::launch::LaunchArgs),
    /// What a launcher runs, and which agents the bus sees alive.
    Status(cmd::launch::StatusArgs),
    /// Run one agent in this process (the launcher starts each agent this way).
    Agent(cmd::agent::AgentArgs),
    /// The message bus: run the router; inspect, record and replay traffic; benchmark.
    Bus(cmd::bus::BusArgs),
    /// Web accounts in the kbase: add, passwd, remove, list.
    User(cmd::user::UserArgs),
    /// Look into the kbase: travel-time calibration from recorded legs.
    Kbase(cmd::kbase::KbaseArgs),
    /// Building maps: check, render, route, generate the default map, benchmark.
    Map(cmd::map::MapArgs),
    /// The world simulator: benchmark.
    Sim(cmd::sim::SimArgs),
    /// Navigation: benchmark a robot touring a floor in the sim.
    Nav(cmd::nav::NavArgs),
    /// Scenario scripts: run one against the whole system, or check it.
    Scenario(cmd::scenario::ScenarioArgs),
}

#[tokio::main]
async fn main() -> std::process::ExitCode {
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env()
                .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info")),
        )
        .with_writer(std::io::stderr)
        // Colours on a terminal only: an agent's stderr is its log file.
        .with_ansi(std::io::stderr().is_terminal())
        .init();
    let cli = Cli::parse();
    let result: anyhow::Result<std::process::ExitCode> = match cli.command {
        Command::Schedule(args) => cmd::schedule::run(args),
        Command::Launch(args) => cmd::launch::run(args).await,
        Command::Status(args) => cmd::launch::status(args).await,
        Command::Agent(args) => cmd::agent::run(args).await,
        Command::Bus(args) => cmd::bus::run(args).await,
        Command::User(args) => cmd::user::run(args),
        Command::Kbase(args) => cmd::kbase::run(args),
        Command::Map(args) => cmd::map::run(args),
        Command::Sim(args) => cmd::sim::run(args),
        Command::Nav(args) => cmd::nav::run(args),
        Command::Scenario(args) => cmd::scenario::run(args).await,
    };
    match result {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}
