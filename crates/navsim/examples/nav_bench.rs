//! The engine of `umr nav bench` without the rest of the `umr` binary (which takes much
//! longer to build in release): `cargo run --release -p umr-navigation --example nav_bench
//! [MAP]` prints the same report as `umr nav bench --json`, with the default tour.

fn main() -> std::process::ExitCode {
    let map = std::env::args()
        .nth(1)
        .unwrap_or_else(|| "maps/office.toml".to_string());
    let building = match umr_map::load(&map) {
        Ok(b) => b,
        Err(e) => {
            eprintln!("error: loading the map {map}: {e}");
            return std::process::ExitCode::FAILURE;
        }
    };
    let opts = umr_navsim::bench::BenchOptions::default();
    match umr_navsim::bench::run(&building, &opts) {
        Ok(r) => {
            println!(
                "{}",
                serde_json::to_string_pretty(&r).expect("a report serialises")
            );
            std::process::ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("error: {e}");
            std::process::ExitCode::FAILURE
        }
    }
}
