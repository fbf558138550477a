//! The CSV recorder: every setpoint and feedback sample, read back exactly; the file only ever
//! holds whole rows and is written at least every flush period.

use nalgebra::Vector6;
use std::time::{Duration, Instant};
use washout_kinematics::Platform;
use washout_rig::recorder::{CSV_HEADER, FLUSH_PERIOD};
use washout_rig::{Actuator, Faults, Feedback, Recorder, RigError, RigState, Setpoint, SimRig};

fn temp_path(name: &str) -> std::path::PathBuf {
    std::env::temp_dir().join(format!("washout-rig-{}-{name}.csv", std::process::id()))
}

#[test]
fn records_every_sample_and_reads_back_exactly() {
    let p = Platform::default_ifv();
    let mut sim = SimRig::new(&p).unwrap();
    sim.force_engaged();
    let path = temp_path("sim");
    let created = std::time::Instant::now();
    let mut rec = Recorder::new(Box::new(sim), &path).unwrap();
    assert_eq!(rec.state(), RigState::Engaged);
    let dt = 0.01;
    let mut sent = Vec::new();
    let mut got = Vec::new();
    for k in 0..50 {
        let t = k as f64 * dt;
        let sp = Setpoint {
            displacement: Vector6::from_fn(|i, _| 0.01 * (t + i as f64).sin()),
            velocity: Vector6::from_fn(|i, _| 0.01 * (t + i as f64).cos()),
        };
        rec.send(&sp).unwrap();
        got.push(rec.poll(dt).unwrap());
        sent.push(sp);
    }
    rec.flush().unwrap();
    let elapsed = created.elapsed().as_secs_f64();
    assert_eq!(rec.rows(), 50);
    let text = std::fs::read_to_string(&path).unwrap();
    assert_eq!(text.lines().next().unwrap(), CSV_HEADER);
    let mut r = csv::Reader::from_path(&path).unwrap();
    let header: Vec<String> = r.headers().unwrap().iter().map(str::to_string).collect();
    let mut expect = vec!["t".to_string(), "wall_t".to_string(), "state".to_string()];
    for prefix in ["sp_v", "sp_dv", "fb_v"] {
        for i in 1..=6 {
            expect.push(format!("{prefix}{i}"));
        }
    }
    expect.push("faults".into());
    assert_eq!(header, expect);
    let rows: Vec<csv::StringRecord> = r.records().map(|x| x.unwrap()).collect();
    assert_eq!(rows.len(), 50);
    let mut t = 0.0;
    let mut wall_prev = 0.0;
    for (k, row) in rows.iter().enumerate() {
        t += dt;
        let f = |j: usize| row[j].parse::<f64>().unwrap();
        assert_eq!(f(0), t);
        // Wall-clock time: monotonic, from the recorder's creation, within this test's run.
        let wall = f(1);
        assert!(
            wall >= wall_prev && wall < elapsed,
            "{wall} after {wall_prev}"
        );
        wall_prev = wall;
        assert_eq!(&row[2], "engaged");
        for i in 0..6 {
            assert_eq!(f(3 + i), sent[k].displacement[i]);
            assert_eq!(f(9 + i), sent[k].velocity[i]);
            assert_eq!(f(15 + i), got[k].displacement[i]);
        }
        assert_eq!(&row[21], "0");
    }
    let _ = std::fs::remove_file(&path);
}

#[test]
fn standalone_recorder_is_an_ideal_rig_and_logs_errors() {
    let p = Platform::default_ifv();
    let path = temp_path("ideal");
    let mut rec = Recorder::standalone(&p, &path).unwrap();
    rec.engage().unwrap();
    let sp = Setpoint::hold(Vector6::repeat(0.02));
    rec.send(&sp).unwrap();
    let fb = rec.poll(0.01).unwrap();
    assert_eq!(fb.displacement, sp.displacement);
    let pose = fb.pose.unwrap();
    assert!((p.displacements(&pose) - sp.displacement).amax() < 1e-9);
    assert!(rec.poll(f64::NAN).is_err());
    let inner = rec.into_inner().unwrap();
    assert_eq!(inner.name(), "ideal");
    let text = std::fs::read_to_string(&path).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines.len(), 3);
    let ok: Vec<&str> = lines[1].split(',').collect();
    assert_eq!(ok[0], "0.01");
    assert_eq!(ok[2..4], ["engaged", "0.02"]);
    let err: Vec<&str> = lines[2].split(',').collect();
    assert_eq!(err[2], "error");
    assert!(err[15..21].iter().all(|v| *v == "NaN"));
    assert!(Recorder::standalone(&p, "/nonexistent-dir/x.csv")
        .unwrap_err()
        .to_string()
        .contains("/nonexistent-dir/x.csv"));
    let _ = std::fs::remove_file(&path);
}

/// A backend whose feedback is the most extreme `f64` values Rust formats (the longest text).
struct Extreme {
    k: usize,
}

impl Actuator for Extreme {
    fn name(&self) -> &'static str {
        "extreme"
    }
    fn engage(&mut self) -> Result<(), RigError> {
        Ok(())
    }
    fn park(&mut self) -> Result<(), RigError> {
        Ok(())
    }
    fn reset(&mut self) -> Result<(), RigError> {
        Ok(())
    }
    fn send(&mut self, _: &Setpoint) -> Result<(), RigError> {
        Ok(())
    }
    fn poll(&mut self, _: f64) -> Result<Feedback, RigError> {
        self.k += 1;
        let v = [
            -f64::MAX,
            -f64::MIN_POSITIVE,
            -2.225_073_858_507_201_e-308,
            -5e-324,
            f64::MAX,
            -1.234_567_890_123_456_7e-300,
        ];
        Ok(Feedback {
            state: RigState::Unavailable,
            displacement: Vector6::from_fn(|i, _| v[(i + self.k) % 6]),
            pose: None,
            faults: Faults(u32::MAX),
            fresh: true,
        })
    }
    fn state(&self) -> RigState {
        RigState::Unavailable
    }
}

/// The file's complete lines; panics unless it ends in a newline (no torn row).
fn whole_lines(path: &std::path::Path) -> Vec<String> {
    let text = std::fs::read_to_string(path).unwrap();
    assert!(
        text.ends_with('\n'),
        "torn last row: {:?}",
        text.lines().last()
    );
    text.lines().map(str::to_string).collect()
}

/// Rows in the file so far, read incrementally; panics if the file ends inside a row.
struct Tail {
    path: std::path::PathBuf,
    seen: u64,
    lines: usize,
}

impl Tail {
    fn lines(&mut self) -> usize {
        use std::io::{Read, Seek, SeekFrom};
        let mut f = std::fs::File::open(&self.path).unwrap();
        f.seek(SeekFrom::Start(self.seen)).unwrap();
        let mut new = Vec::new();
        f.read_to_end(&mut new).unwrap();
        if let Some(&last) = new.last() {
            assert_eq!(last, b'\n', "torn row after {} lines", self.lines);
        }
        self.seen += new.len() as u64;
        self.lines += new.iter().filter(|&&b| b == b'\n').count();
        self.lines
    }
}

/// While recording for 0.6 s at up to 1 kHz, the file seen after every poll ends in a whole row
/// and holds every row polled more than one flush period earlier (the test's own clock, taken
/// around each poll, bounds the recorder's); rows are batched, not written one by one.
#[test]
fn the_file_holds_whole_rows_written_at_least_every_flush_period() {
    let p = Platform::default_ifv();
    let path = temp_path("flush");
    let mut rec = Recorder::standalone(&p, &path).unwrap();
    rec.engage().unwrap();
    let mut tail = Tail {
        path: path.clone(),
        seen: 0,
        lines: 0,
    };
    assert_eq!(tail.lines(), 1, "the header at once");
    let start = Instant::now();
    let mut polled_after: Vec<Instant> = Vec::new();
    let (mut writes_seen, mut last_lines) = (0usize, 1usize);
    while start.elapsed() < Duration::from_millis(600) && polled_after.len() < 5000 {
        let k = polled_after.len() as f64;
        rec.send(&Setpoint::hold(Vector6::repeat(0.01 * (0.01 * k).sin())))
            .unwrap();
        let before = Instant::now();
        rec.poll(0.001).unwrap();
        polled_after.push(Instant::now());
        let on_disk = tail.lines() - 1;
        if on_disk + 1 != last_lines {
            writes_seen += 1;
            last_lines = on_disk + 1;
        }
        // Every row polled (and returned) a flush period before this poll began is on disk.
        let due = polled_after
            .iter()
            .filter(|&&t| t + FLUSH_PERIOD < before)
            .count();
        assert!(
            on_disk >= due,
            "{on_disk} rows on disk, {due} due, after {} polls",
            polled_after.len()
        );
        std::thread::sleep(Duration::from_millis(1));
    }
    let polls = polled_after.len();
    // Batched: about one write per flush period over the 0.6 s, far fewer than the rows.
    assert!(
        writes_seen >= 4 && writes_seen * 3 < polls,
        "{writes_seen} writes for {polls} rows"
    );
    drop(rec);
    let lines = whole_lines(&path);
    assert_eq!(lines.len(), polls + 1, "every row is written on drop");
    let _ = std::fs::remove_file(&path);
}

/// Rows of the longest text there is (extreme `f64` in every column) stay whole across the
/// writes forced by a full pending buffer, and read back exactly.
#[test]
fn rows_of_the_longest_numbers_are_whole_and_exact() {
    let path = temp_path("extreme");
    let mut rec = Recorder::new(Box::new(Extreme { k: 0 }), &path).unwrap();
    let sp = Setpoint {
        displacement: Vector6::repeat(-f64::MAX),
        velocity: Vector6::repeat(-5e-324),
    };
    rec.send(&sp).unwrap();
    let mut tail = Tail {
        path: path.clone(),
        seen: 0,
        lines: 0,
    };
    let mut fb = Vec::new();
    for _ in 0..100 {
        fb.push(rec.poll(0.01).unwrap().displacement);
        tail.lines();
    }
    assert!(tail.lines() > 1, "a full pending buffer was written");
    drop(rec);
    let lines = whole_lines(&path);
    assert_eq!(lines.len(), 101);
    assert!(lines.iter().map(String::len).max().unwrap() > 5000);
    for (k, line) in lines[1..].iter().enumerate() {
        let f: Vec<&str> = line.split(',').collect();
        assert_eq!(f.len(), 22, "{line}");
        assert_eq!(f[2], "unavailable");
        for i in 0..6 {
            assert_eq!(f[3 + i].parse::<f64>().unwrap(), -f64::MAX);
            assert_eq!(f[9 + i].parse::<f64>().unwrap(), -5e-324);
            assert_eq!(f[15 + i].parse::<f64>().unwrap(), fb[k][i]);
        }
        assert_eq!(f[21], u32::MAX.to_string());
    }
    let _ = std::fs::remove_file(&path);
}
