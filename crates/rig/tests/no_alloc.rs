//! After start-up the per-tick calls allocate nothing: counted with a wrapping global allocator
//! (per thread, so the emulator's thread is not counted).

use std::time::Duration;

use washout_test_support::alloc::{allocations_on_this_thread, CountingAlloc};

use nalgebra::Vector6;
use washout_kinematics::{Platform, Pose};
use washout_rig::{
    Actuator, Emulator, EmulatorConfig, LinkConfig, MoogLink, Recorder, SimRig, Supervisor,
    SupervisorConfig,
};

#[global_allocator]
static ALLOC: CountingAlloc = CountingAlloc;

#[test]
fn ticks_do_not_allocate() {
    let mut p = Platform::default_ifv();
    p.hydraulics = Some(toml::from_str("engage_time_s = 0.2\npark_displacement = -0.05").unwrap());
    let dt = 0.005;
    let mut sup = Supervisor::new(&p, dt, SupervisorConfig::default()).unwrap();
    let mut sim = SimRig::new(&p).unwrap();
    sim.engage().unwrap();
    let path = std::env::temp_dir().join(format!("washout-rig-{}-alloc.csv", std::process::id()));
    let mut rec = Recorder::new(Box::new(SimRig::new(&p).unwrap()), &path).unwrap();
    rec.engage().unwrap();
    let mut emu = Emulator::bind("127.0.0.1:0", &p, EmulatorConfig::default()).unwrap();
    let addr = emu.local_addr();
    let server = std::thread::spawn(move || emu.run_for(Duration::from_millis(400)));
    let mut link = MoogLink::connect(addr, &p, LinkConfig::default()).unwrap();
    link.engage().unwrap();
    // One warm-up tick, then count.
    let tick = |k: usize,
                sup: &mut Supervisor,
                sim: &mut SimRig,
                rec: &mut Recorder,
                link: &mut MoogLink| {
        let t = k as f64 * dt;
        let pose = Pose {
            z: 0.02 * t.sin(),
            roll: if k % 50 == 7 { f64::NAN } else { 0.01 },
            ..Pose::NEUTRAL
        };
        let sp = if k % 40 == 3 {
            sup.stale()
        } else {
            sup.update_pose(&pose)
        }
        .setpoint;
        let sp = if sim.state() == washout_rig::RigState::Engaged {
            sp
        } else {
            washout_rig::Setpoint::NEUTRAL
        };
        sim.send(&sp).unwrap();
        sim.poll(dt).unwrap();
        rec.send(&washout_rig::Setpoint::NEUTRAL).unwrap();
        rec.poll(dt).unwrap();
        link.send(&washout_rig::Setpoint::NEUTRAL).unwrap();
        let _ = link.poll(dt);
        let _ = sup.update(&Vector6::repeat(0.5));
    };
    tick(0, &mut sup, &mut sim, &mut rec, &mut link);
    // The counter works: a Vec allocates.
    let probe = allocations_on_this_thread();
    let v = std::hint::black_box(vec![1u8; 16]);
    assert!(allocations_on_this_thread() > probe && v.len() == 16);
    let before = allocations_on_this_thread();
    for k in 1..150 {
        tick(k, &mut sup, &mut sim, &mut rec, &mut link);
        std::thread::sleep(Duration::from_millis(2));
    }
    assert_eq!(
        allocations_on_this_thread() - before,
        0,
        "allocations in 149 ticks"
    );
    assert_eq!(
        link.state(),
        washout_rig::RigState::Engaged,
        "the link was exercised"
    );
    server.join().unwrap().unwrap();
    let _ = std::fs::remove_file(&path);
}
