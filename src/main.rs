//! `washout`: the command-line application. See README.md for every command.
use clap::{Parser, Subcommand};

#[derive(Parser)]
#[command(
    name = "washout",
    version,
    about = "Motion cueing for 6-DOF hydraulic Stewart platforms"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run one scenario offline and write time series, summary and plots.
    Run(washout::run::RunArgs),
    /// Run the cueing modes over the scenario library and print one comparison table.
    Compare(washout::compare::CompareArgs),
    /// The best perceived-force RMSE any causal washout could reach on each scenario within the
    /// limits (a clairvoyant lower bound), next to the cueing modes' figures.
    Bound(washout::bound_cmd::BoundArgs),
    /// Search the classical washout's parameters over the library (the tuned baseline).
    Tune(washout::tune::TuneArgs),
    /// Time the controller over the scenario library (or Clarabel on exported QPs) and print
    /// the per-tick time distribution and deadline misses.
    Bench(washout::bench::BenchArgs),
    /// Drive a motion base live at a fixed rate (scenario replay or UDP vehicle input).
    Drive(Box<washout::drive::DriveArgs>),
    /// Play a drive in real time over UDP as a vehicle simulator would (WVM1, BeamNG MotionSim
    /// or Live for Speed OutSim), optionally with a WVP1 preview.
    Send(washout::send::SendArgs),
    /// Run an emulated Moog-compatible motion base on a UDP port.
    RigEmulator(washout::emulator_cmd::EmulatorArgs),
    /// The live loop's reliability suite on loopback: a drive onto the emulated base under
    /// hostile input, foreign link traffic, link faults and control-port abuse, with a report.
    Soak(washout::soak::SoakArgs),
    /// Convert a trip of the Driver Behavior Dataset to a vehicle-frame drive (CSV).
    ConvertDbd(washout::convert_cmd::ConvertArgs),
}

fn main() -> std::process::ExitCode {
    let cli = Cli::parse();
    init_tracing();
    let result = match cli.command {
        Command::Run(args) => washout::run::main(args),
        Command::Compare(args) => washout::compare::main(args),
        Command::Bound(args) => washout::bound_cmd::main(args),
        Command::Tune(args) => washout::tune::main(args),
        Command::Bench(args) => washout::bench::main(args),
        Command::Drive(args) => washout::drive::main(*args),
        Command::Send(args) => washout::send::main(args),
        Command::RigEmulator(args) => washout::emulator_cmd::main(args),
        Command::Soak(args) => washout::soak::main(args),
        Command::ConvertDbd(args) => washout::convert_cmd::main(args),
    };
    match result {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            std::process::ExitCode::FAILURE
        }
    }
}

/// Log to stderr, filtered by `RUST_LOG` (default `info`).
fn init_tracing() {
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info"));
    tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .with_ansi(std::io::IsTerminal::is_terminal(&std::io::stderr()))
        .init();
}
