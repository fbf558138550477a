//! The per-tick parts of `washout drive` allocate nothing in the steady state: the pipeline
//! (cueing step, inverse kinematics, supervisor, feed-forward, a mode switch), the UDP input,
//! the control port (a command and its answer), the pacer and the latency histograms.
//! Counted by a global allocator, per thread (tests run in parallel).
use std::io::{BufRead, BufReader, Write};
use std::net::{TcpStream, UdpSocket};
use std::time::{Duration, Instant};

use nalgebra::Vector3;
use washout_cueing::BASELINE_CONFIG_TOML as DEFAULT_CONFIG_TOML;
use washout_cueing::{CueingConfig, Mode, VehicleMotion};
use washout_kinematics::Platform;
use washout_live::control::{Command, ControlServer};
use washout_live::formats::wvm::MotionPacket;
use washout_live::input::UdpInput;
use washout_live::pipeline::Pipeline;
use washout_live::timing::{Histogram, Pacer};
use washout_rig::SupervisorConfig;
use washout_test_support::alloc::{count_allocations, CountingAlloc};

#[global_allocator]
static ALLOC: CountingAlloc = CountingAlloc;

/// Allocations made by `f` on this thread.
fn allocations(f: impl FnOnce()) -> u64 {
    count_allocations(f).1
}

fn vehicle(k: usize) -> VehicleMotion {
    let t = k as f64 * 0.01;
    VehicleMotion::from_acceleration(
        Vector3::new(
            2.0 * (1.3 * t).sin(),
            3.0 * (0.7 * t).sin(),
            0.5 * (2.1 * t).sin(),
        ),
        Vector3::new(
            0.05 * (1.1 * t).sin(),
            0.03 * (0.9 * t).cos(),
            0.1 * (0.5 * t).sin(),
        ),
    )
}

#[test]
fn classical_pipeline_ticks_do_not_allocate() {
    let platform = Platform::default_ifv();
    let cfg = CueingConfig::from_toml_str(DEFAULT_CONFIG_TOML, "default").unwrap();
    let mut p = Pipeline::new(
        &platform,
        &cfg,
        Mode::Classical,
        0.01,
        SupervisorConfig::default(),
    )
    .unwrap();
    p.start(&vehicle(0)).unwrap();
    for k in 0..100 {
        let _ = p.step(&vehicle(k));
    }
    let n = allocations(|| {
        for k in 100..600 {
            let out = p.step(&vehicle(k));
            assert!(out.error.is_none());
        }
        let _ = p.hold_neutral();
    });
    assert_eq!(n, 0, "classical pipeline ticks allocated {n} times");
}

/// The MPC's own step belongs to washout-cueing; this reports its count and checks the
/// pipeline adds nothing around it in the classical case above. A switch into the classical
/// washout (its reset) allocates nothing either.
#[test]
fn switching_to_classical_does_not_allocate() {
    let platform = Platform::default_ifv();
    let cfg = CueingConfig::from_toml_str(DEFAULT_CONFIG_TOML, "default").unwrap();
    let mut p = Pipeline::new(
        &platform,
        &cfg,
        Mode::Mpc,
        0.01,
        SupervisorConfig::default(),
    )
    .unwrap();
    p.start(&vehicle(0)).unwrap();
    for k in 0..50 {
        let _ = p.step(&vehicle(k));
    }
    let mpc = allocations(|| {
        for k in 50..100 {
            let _ = p.step(&vehicle(k));
        }
    });
    println!("MPC: {mpc} allocations in 50 ticks");
    let n = allocations(|| {
        assert!(p.switch(Mode::Classical).unwrap());
        for k in 100..200 {
            let _ = p.step(&vehicle(k));
        }
    });
    assert_eq!(
        n, 0,
        "the switch to classical and its ticks allocated {n} times"
    );
}

#[test]
fn input_control_and_timing_do_not_allocate() {
    let timeout = Duration::from_millis(100);
    let mut input = UdpInput::bind("127.0.0.1:0".parse().unwrap(), timeout).unwrap();
    let to = input.local_addr().unwrap();
    let tx = UdpSocket::bind("127.0.0.1:0").unwrap();
    let mut server = ControlServer::bind("127.0.0.1:0".parse().unwrap()).unwrap();
    let mut client = TcpStream::connect(server.local_addr().unwrap()).unwrap();
    client
        .set_read_timeout(Some(Duration::from_secs(2)))
        .unwrap();
    let mut reader = BufReader::new(client.try_clone().unwrap());
    // Warm up: accept the client, one packet, one command.
    tx.send_to(
        &MotionPacket {
            seq: 0,
            t: 0.0,
            accel: [0.0; 3],
            omega: [0.0; 3],
        }
        .encode(),
        to,
    )
    .unwrap();
    let deadline = Instant::now() + Duration::from_secs(2);
    while input.counters().accepted == 0 && Instant::now() < deadline {
        let _ = input.poll(Instant::now());
        let _ = server.poll();
    }
    let mut lateness = Histogram::new(Duration::from_millis(100));
    let mut pacer = Pacer::new(Instant::now(), Duration::from_millis(1));
    let packets: Vec<[u8; 64]> = (1..=200u32)
        .map(|seq| {
            MotionPacket {
                seq,
                t: seq as f64 * 0.01,
                accel: [1.0, 0.5, 0.0],
                omega: [0.0, 0.0, 0.1],
            }
            .encode()
        })
        .collect();
    client.write_all(b"status\n").unwrap();
    let mut answered = false;
    let n = allocations(|| {
        for p in &packets {
            tx.send_to(p, to).unwrap();
            let late = pacer.wait();
            lateness.record(late);
            let s = input.poll(Instant::now());
            assert!(!s.stale);
            if let Some(cmd) = server.poll() {
                assert_eq!(cmd, Command::Status);
                server.reply(
                    true,
                    format_args!("ticks={} p99_us={}", 7, lateness.quantile(0.99).as_micros()),
                );
                answered = true;
            }
        }
        let _ = lateness.quantile(0.5);
    });
    assert!(answered, "the status command was not seen");
    assert_eq!(n, 0, "input, control and timing allocated {n} times");
    let mut line = String::new();
    reader.read_line(&mut line).unwrap();
    assert!(line.starts_with("ok ticks=7 p99_us="), "{line}");
    assert!(input.counters().accepted >= 2);
}

/// The operator console's per-tick hook (perception models, the snapshot, its publication)
/// allocates nothing, also while a client streams the snapshots from its own thread.
#[test]
fn console_publication_does_not_allocate() {
    use washout_live::console::{Console, ConsoleSetup, TickView};
    use washout_live::stats::DriveStats;
    use washout_rig::{Faults, Feedback, RigState, Setpoint, SupervisorCounters};
    let platform = Platform::default_ifv();
    let cfg = CueingConfig::from_toml_str(DEFAULT_CONFIG_TOML, "default").unwrap();
    let mut console = Console::open(ConsoleSetup {
        addr: "127.0.0.1:0".parse().unwrap(),
        token_file: None,
        platform: &platform,
        config: &cfg,
        dt: 0.01,
        mode: Mode::Classical,
        input_source: "replay",
    })
    .unwrap();
    let addr = console.local_addr();
    let mut client = TcpStream::connect(addr).unwrap();
    client
        .write_all(format!("GET /events HTTP/1.1\r\nHost: {addr}\r\n\r\n").as_bytes())
        .unwrap();
    client
        .set_read_timeout(Some(Duration::from_secs(5)))
        .unwrap();
    let mut reader = BufReader::new(client);
    let stats = DriveStats::new(Instant::now());
    let mut p = Pipeline::new(
        &platform,
        &cfg,
        Mode::Classical,
        0.01,
        SupervisorConfig::default(),
    )
    .unwrap();
    p.start(&vehicle(0)).unwrap();
    let mut tick = |k: usize, console: &mut Console| {
        let v = vehicle(k);
        let out = p.step(&v);
        let sp: Setpoint = out.setpoint;
        let fb = Feedback {
            state: RigState::Engaged,
            displacement: sp.displacement,
            pose: Some(out.command.pose),
            faults: Faults::default(),
            fresh: true,
        };
        console.publish(&TickView {
            phase: "driving",
            rig: RigState::Engaged,
            mode: Mode::Classical,
            elapsed: Duration::from_millis(10 * k as u64),
            drive_s: 0.01 * k as f64,
            driving: true,
            setpoint: &sp,
            feedback: &fb,
            vehicle: &v,
            input_stale: false,
            command: p.last_command(),
            stats: &stats,
            supervisor: SupervisorCounters::default(),
            input: Default::default(),
            link: None,
        });
    };
    for k in 0..50 {
        tick(k, &mut console);
    }
    let mut published = 0;
    let n = allocations(|| {
        for k in 50..150 {
            let t0 = Instant::now();
            tick(k, &mut console);
            published += 1;
            while t0.elapsed() < Duration::from_millis(1) {}
        }
    });
    assert_eq!(published, 100);
    // The pipeline's own step is counted too: the classical one allocates nothing.
    assert_eq!(n, 0, "{n} allocations in 100 published ticks");
    // The client saw the stream (its first frames may predate the ticks: state "starting").
    let mut line = String::new();
    let end = Instant::now() + Duration::from_secs(5);
    while !(line.starts_with("data: ") && line.contains("\"state\":\"driving\""))
        && Instant::now() < end
    {
        line.clear();
        reader.read_line(&mut line).unwrap();
    }
    assert!(line.contains("\"state\":\"driving\""), "{line}");
}
