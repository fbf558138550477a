//! The per-tick calls allocate nothing: a counting global allocator records allocations made on
//! this test's thread while the hot loop runs.

use nalgebra::{Vector3, Vector6};
use washout_kinematics::{Pose, G};
use washout_perception::cab::felt_in_cab;
use washout_perception::{VestibularConfig, VestibularModel, VestibularModelKind};
use washout_test_support::alloc::{allocations_on_this_thread, CountingAlloc};

#[global_allocator]
static ALLOC: CountingAlloc = CountingAlloc;

#[test]
fn step_and_felt_in_cab_do_not_allocate() {
    let cfg = VestibularConfig {
        model: VestibularModelKind::ReidNahon,
        ..Default::default()
    };
    let mut m = VestibularModel::new(&cfg, 0.01).unwrap();
    m.reset_steady(Vector3::new(0.0, 0.0, G), Vector3::zeros())
        .unwrap();
    let head = Vector3::new(0.3, 0.0, 1.0);
    let mut sum = 0.0;
    // Check the counter works at all.
    let probe = allocations_on_this_thread();
    let v = vec![1.0f64; 3];
    assert!(
        allocations_on_this_thread() > probe,
        "counting allocator not active"
    );
    drop(v);
    let before = allocations_on_this_thread();
    for k in 0..1000 {
        let t = k as f64 * 0.01;
        let pose = Pose {
            roll: 0.1 * t.sin(),
            x: 0.1 * t.cos(),
            ..Pose::NEUTRAL
        };
        let vel = Vector6::new(-0.1 * t.sin(), 0.0, 0.0, 0.1 * t.cos(), 0.0, 0.0);
        let acc = Vector6::new(-0.1 * t.cos(), 0.0, 0.0, -0.1 * t.sin(), 0.0, 0.0);
        let felt = felt_in_cab(&head, &pose, &vel, &acc);
        let p = m.step(felt.f, felt.w);
        let q = m.try_step(felt.f, felt.w).unwrap();
        sum += p.f.x + q.w.x;
    }
    assert_eq!(
        allocations_on_this_thread(),
        before,
        "allocations in the hot loop"
    );
    assert!(sum.is_finite());
}
