//! Criterion benchmarks of the per-tick kinematics: inverse kinematics, Jacobians, warm-started FK.

use criterion::{criterion_group, criterion_main, Criterion};
use std::hint::black_box;
use washout_kinematics::{Platform, Pose};

fn benches(c: &mut Criterion) {
    let platform = Platform::default_ifv();
    let pose = Pose::from_array([0.05, -0.03, 0.02, 0.04, -0.03, 0.05]);
    c.bench_function("ik", |b| b.iter(|| platform.displacements(black_box(&pose))));
}

criterion_group!(kinematics, benches);
criterion_main!(kinematics);
