//! The per-tick calls allocate nothing: a counting global allocator records allocations made on
//! this test's thread while the hot loop runs.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::atomic::{AtomicUsize, Ordering};

use nalgebra::{Vector3, Vector6};
use washout_kinematics::{Pose, G};
use washout_perception::cab::felt_in_cab;
use washout_perception::{VestibularConfig, VestibularModel, VestibularModelKind};

struct Counting;

static COUNT: AtomicUsize = AtomicUsize::new(0);

thread_local! {
    static ARMED: Cell<bool> = const { Cell::new(false) };
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        if ARMED.with(|a| a.get()) {
            COUNT.fetch_add(1, Ordering::SeqCst);
        }
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        if ARMED.with(|a| a.get()) {
            COUNT.fetch_add(1, Ordering::SeqCst);
        }
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static ALLOC: Counting = Counting;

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
    ARMED.with(|a| a.set(true));
    let v = vec![1.0f64; 3];
    ARMED.with(|a| a.set(false));
    assert!(
        COUNT.load(Ordering::SeqCst) >= 1,
        "counting allocator not active"
    );
    drop(v);
    let before = COUNT.load(Ordering::SeqCst);
    ARMED.with(|a| a.set(true));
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
    ARMED.with(|a| a.set(false));
    assert_eq!(
        COUNT.load(Ordering::SeqCst),
        before,
        "allocations in the hot loop"
    );
    assert!(sum.is_finite());
}
