//! The real-time test tier of the application, one test binary: drives in real time end to end
//! over loopback (the emulated base, UDP input, the control port, stops, the preview channel,
//! the soak), the operator console (in a headless browser too), bumpless switching and the
//! allocation-free tick. Their outcome can depend on the machine keeping the loop's schedule,
//! so they are not part of `cargo test --workspace`; `.ci/run` runs them one at a time (each
//! runs real-time processes that need the cores) with `cargo test --features realtime --test
//! realtime -- --test-threads=1`.
#[path = "../common/mod.rs"]
mod common;

mod bumpless;
mod console_lock;
mod drive_base;
mod drive_e2e;
mod drive_no_alloc;
mod drive_plumbing;
mod drive_stop;
mod preview_lies;
