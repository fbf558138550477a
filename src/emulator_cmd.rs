//! `washout rig-emulator`: an emulated Moog 6DOF2000E-compatible motion base on a UDP port
//! (the [`Emulator`] of washout-rig), until Ctrl-C/SIGTERM or for a set duration.
//!
//! Serves one host at a time by default (the sender of the first valid frame; see
//! [`Emulator`] and `--any-host`, `--release-host-s`).
//!
//! Prints `listening on ADDR` (the bound address, useful with port 0) on stdout at start, and
//! at exit one `key value` line per counter plus the extreme cylinder displacements observed
//! (sampled every millisecond by a monitor thread) and the final state.
use std::io::Write;
use std::net::SocketAddr;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use washout_kinematics::Platform;
use washout_rig::{Actuator, Emulator, EmulatorConfig};

use crate::run::AppError;
use washout_live::timing::{deadline_after, seconds_option, MAX_OPTION_S};

/// Arguments of `washout rig-emulator`.
#[derive(Debug, Clone, clap::Args)]
pub struct EmulatorArgs {
    /// UDP address to listen on (port 0: any free port, printed at start).
    #[arg(long, default_value = "127.0.0.1:7001")]
    pub listen: SocketAddr,
    /// Platform file (TOML); default: the embedded IFV base.
    #[arg(long)]
    pub platform: Option<PathBuf>,
    /// Accept datagrams only from this address (others are ignored and counted).
    #[arg(long)]
    pub allowed_peer: Option<SocketAddr>,
    /// Serve any sender, like a base without a peer check (default: the sender, address and
    /// port, of the first valid frame is bound; frames from any other are ignored, counted as
    /// `foreign_host` and logged).
    #[arg(long, conflicts_with_all = ["allowed_peer", "release_host_s"])]
    pub any_host: bool,
    /// Release the bound host once it has sent nothing for this long while the base is neither
    /// engaging nor engaged (parked, parking or faulted); the next valid frame binds its
    /// sender, s (default: the first host stays bound until the emulator exits).
    #[arg(long)]
    pub release_host_s: Option<f64>,
    /// Stop after this long, s (default: until Ctrl-C/SIGTERM).
    #[arg(long)]
    pub duration_s: Option<f64>,
    /// Host stream silent for longer than this while engaged latches a WATCHDOG fault, ms.
    #[arg(long, default_value_t = 500)]
    pub watchdog_ms: u64,
}

/// `washout rig-emulator`.
pub fn main(args: EmulatorArgs) -> Result<(), AppError> {
    let duration = args
        .duration_s
        .map(|d| seconds_option("--duration-s", d, MAX_OPTION_S))
        .transpose()?;
    if args.watchdog_ms == 0 || args.watchdog_ms > 60_000 {
        return Err(format!(
            "--watchdog-ms {}: must lie in 1..=60000 ms",
            args.watchdog_ms
        )
        .into());
    }
    let release_host_after = args
        .release_host_s
        .map(|s| seconds_option("--release-host-s", s, MAX_OPTION_S))
        .transpose()?;
    let platform = match &args.platform {
        Some(p) => Platform::from_file(p)?,
        None => Platform::default_ifv(),
    };
    let config = EmulatorConfig {
        allowed_peer: args.allowed_peer,
        bind_first_host: !args.any_host,
        release_host_after,
        watchdog_timeout: Duration::from_millis(args.watchdog_ms),
        ..EmulatorConfig::default()
    };
    let mut emulator = Emulator::bind(args.listen, &platform, config)?;
    let stop = Arc::new(AtomicBool::new(false));
    {
        let stop = Arc::clone(&stop);
        ctrlc::set_handler(move || stop.store(true, Ordering::Relaxed))
            .map_err(|e| format!("cannot install the Ctrl-C/SIGTERM handler: {e}"))?;
    }
    let deadline = duration
        .map(|d| deadline_after(Instant::now(), d, "--duration-s"))
        .transpose()?;
    // Monitor: extreme displacements, and the duration.
    let handle = emulator.handle();
    let monitor = {
        let stop = Arc::clone(&stop);
        std::thread::spawn(move || {
            let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
            while !stop.load(Ordering::Relaxed) {
                let s = handle.snapshot();
                for v in s.displacement.iter() {
                    lo = lo.min(*v);
                    hi = hi.max(*v);
                }
                if deadline.is_some_and(|d| Instant::now() >= d) {
                    stop.store(true, Ordering::Relaxed);
                }
                std::thread::sleep(Duration::from_millis(1));
            }
            (lo, hi)
        })
    };
    println!("listening on {}", emulator.local_addr());
    let _ = std::io::stdout().flush();
    tracing::info!(addr = %emulator.local_addr(), peer = ?args.allowed_peer, any_host = args.any_host, release_host_s = ?args.release_host_s, "rig emulator listening");
    let served = emulator.run_until(&stop);
    stop.store(true, Ordering::Relaxed);
    let (lo, hi) = monitor.join().unwrap_or((f64::NAN, f64::NAN));
    let c = emulator.counters();
    let rig = emulator.rig();
    println!("state {}", rig.state());
    println!("faults {}", rig.faults());
    println!("frames_ok {}", c.frames_ok);
    println!("responses_sent {}", c.responses_sent);
    println!("send_errors {}", c.send_errors);
    println!("wrong_size {}", c.wrong_size);
    println!("non_finite {}", c.non_finite);
    println!("unknown_command {}", c.unknown_command);
    println!("wrong_peer {}", c.wrong_peer);
    println!("foreign_host {}", c.foreign_host);
    println!("host_bindings {}", c.host_bindings);
    println!("unsupported_command {}", c.unsupported_command);
    println!("ignored {}", c.ignored());
    println!("range_faults {}", c.range_faults);
    println!("watchdog_trips {}", c.watchdog_trips);
    println!("displacement_min {lo}");
    println!("displacement_max {hi}");
    let _ = std::io::stdout().flush();
    served?;
    Ok(())
}
