//! The classical washout's `step` allocates nothing after construction (counting allocator).

use washout_test_support::alloc::{allocations_on_this_thread, CountingAlloc};

use washout_cueing::classical::{ClassicalConfig, ClassicalWashout};
use washout_cueing::{CueInput, CueingAlgorithm, VehicleMotion};
use washout_kinematics::{Platform, Vector3};

#[global_allocator]
static ALLOC: CountingAlloc = CountingAlloc;

#[test]
fn step_does_not_allocate() {
    let dt = 0.01;
    for order in [1, 2] {
        let cfg = ClassicalConfig {
            split_order: order,
            ..Default::default()
        };
        let mut cw = ClassicalWashout::new(&cfg, &Platform::default_ifv(), dt).unwrap();
        let inputs: Vec<VehicleMotion> = (0..500)
            .map(|k| {
                let t = k as f64 * dt;
                VehicleMotion::from_acceleration(
                    Vector3::new(3.0 * t.sin(), -2.0 * (0.7 * t).cos(), t.sin()),
                    Vector3::new(0.1 * t.cos(), 0.2, -0.1 * t.sin()),
                )
            })
            .collect();
        let before = allocations_on_this_thread();
        let mut acc = 0.0;
        for v in &inputs {
            let out = cw
                .step(&CueInput {
                    now: *v,
                    dt,
                    preview: &[],
                })
                .unwrap();
            acc += out.command.pose.pitch;
        }
        let after = allocations_on_this_thread();
        assert!(acc.is_finite());
        assert_eq!(after - before, 0, "step allocated {} times", after - before);
    }
}
