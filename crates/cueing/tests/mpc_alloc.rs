//! The MPC tick allocates nothing of its own: per tick it allocates exactly what one bare
//! Clarabel `solve()` allocates internally (its timers), measured on a tiny problem.

use washout_test_support::alloc::{allocations_on_this_thread, CountingAlloc};

use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSettingsBuilder, DefaultSolver, IPSolver, SupportedConeT};
use washout_cueing::mpc::{MpcConfig, MpcWashout};
use washout_cueing::{CueInput, CueingAlgorithm, VehicleMotion};
use washout_kinematics::{Platform, Vector3};

#[global_allocator]
static ALLOC: CountingAlloc = CountingAlloc;

/// Allocations of one `solve()` of a reused Clarabel solver (min x² s.t. x ≥ 1).
fn clarabel_solve_allocs() -> u64 {
    let p = CscMatrix::new(1, 1, vec![0, 1], vec![0], vec![2.0]);
    let a = CscMatrix::new(1, 1, vec![0, 1], vec![0], vec![-1.0]);
    let settings = DefaultSettingsBuilder::default()
        .verbose(false)
        .presolve_enable(false)
        .build()
        .unwrap();
    let cones = [SupportedConeT::NonnegativeConeT(1)];
    let mut s = DefaultSolver::new(&p, &[0.0], &a, &[-1.0], &cones, settings).unwrap();
    s.solve();
    let before = allocations_on_this_thread();
    for _ in 0..10 {
        s.solve();
    }
    (allocations_on_this_thread() - before) / 10
}

#[test]
fn mpc_tick_allocates_only_inside_the_solver() {
    let per_solve = clarabel_solve_allocs();
    let dt = 0.01;
    let cfg = MpcConfig {
        budget_ms: 1e3,
        ..MpcConfig::default()
    };
    let mut m = MpcWashout::new(&cfg, &Platform::default_ifv(), dt).unwrap();
    let inputs: Vec<VehicleMotion> = (0..200)
        .map(|k| {
            let t = k as f64 * dt;
            VehicleMotion::from_acceleration(
                Vector3::new(2.0 * t.sin(), -(0.7 * t).cos(), 0.5 * t.sin()),
                Vector3::new(0.05 * t.cos(), 0.02, -0.1 * t.sin()),
            )
        })
        .collect();
    for v in &inputs[..20] {
        let _ = m
            .step(&CueInput {
                now: *v,
                dt,
                preview: &[],
            })
            .unwrap();
    }
    let before = allocations_on_this_thread();
    for v in &inputs[20..] {
        let _ = m
            .step(&CueInput {
                now: *v,
                dt,
                preview: &[],
            })
            .unwrap();
    }
    let ticks = (inputs.len() - 20) as u64;
    let n = allocations_on_this_thread() - before;
    assert_eq!(m.stats().solves as usize, inputs.len());
    assert!(
        n <= ticks * per_solve,
        "{n} allocations in {ticks} ticks; Clarabel's solve alone makes {per_solve} per call"
    );
}
