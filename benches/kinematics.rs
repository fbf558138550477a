//! Criterion benchmarks of the per-tick kinematics of the default platform: inverse kinematics
//! (eq. 6), the two analytic Jacobians, and forward kinematics warm-started from the previous
//! tick's pose along a smooth trajectory.

use std::f64::consts::TAU;
use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion};
use washout_kinematics::{FkOptions, Platform, Pose, Vector6};

/// Ticks in one period of the benchmark trajectory.
const TICKS: usize = 1000;
/// Tick length, s (a 100 Hz cueing loop).
const DT: f64 = 0.01;

/// A smooth periodic pose inside the workspace: every axis oscillates with a whole number of
/// cycles per period `TICKS * DT`, so the trajectory closes on itself.
fn trajectory(t: f64) -> Pose {
    let w = TAU / (TICKS as f64 * DT);
    Pose::from_array([
        0.15 * (w * t).sin(),
        0.12 * (2.0 * w * t).sin(),
        0.08 * (3.0 * w * t).cos(),
        0.12 * (2.0 * w * t).cos(),
        0.12 * (w * t).sin(),
        0.15 * (3.0 * w * t).sin(),
    ])
}

fn benches(c: &mut Criterion) {
    let platform = Platform::default_ifv();
    let pose = Pose::from_array([0.05, -0.03, 0.02, 0.04, -0.03, 0.05]);

    c.bench_function("ik", |b| {
        b.iter(|| platform.displacements(black_box(&pose)))
    });
    c.bench_function("jacobian_pose", |b| {
        b.iter(|| platform.jacobian_pose(black_box(&pose)))
    });
    c.bench_function("jacobian_twist", |b| {
        b.iter(|| platform.jacobian_twist(black_box(&pose)))
    });

    let ticks: Vec<(Pose, Vector6<f64>)> = (0..TICKS)
        .map(|n| {
            let p = trajectory(n as f64 * DT);
            assert!(platform.check_workspace(&p).is_ok(), "tick {n} outside");
            (p, platform.displacements(&p))
        })
        .collect();
    let opts = FkOptions::default();
    let mut n = 0;
    let mut previous = ticks[0].0;
    c.bench_function("fk", |b| {
        b.iter(|| {
            n = (n + 1) % TICKS;
            let sol = platform
                .forward_kinematics(black_box(&ticks[n].1), &previous, &opts)
                .expect("warm-started FK converges");
            previous = sol.pose;
            sol
        })
    });
}

criterion_group!(kinematics, benches);
criterion_main!(kinematics);
