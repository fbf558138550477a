//! The tuned classical baseline: a deterministic coordinate search over the classical washout's
//! parameters on the training set, with the objective and the limits of [`crate::objective`],
//! and one more limit independent of the scenarios: a sustained 1 m/s² on each translational
//! axis leaves at most 0.1 m of displacement on it ([`sustained_displacement`]).
//!
//! Among candidates whose objective is a tie ([`TIE_TOLERANCE`]) the tie is broken toward the
//! larger gain / the faster washout (more negative `lambda`, higher split frequency): among
//! equally good settings the one that moves the platform most (and washes out fastest).
//!
//! **Search**: start from [`start_point`] (the published defaults with the rotational gains at 0,
//! independent of the current config file, so the result is reproducible) with the tilt-rate
//! limit fixed at 3 deg/s; then sweep the parameters one at a time in the order of [`params`],
//! each over its grid (plus its current value), keeping the best value; repeat the sweep until a
//! whole sweep changes nothing (at most `max_sweeps`). While no candidate is feasible,
//! candidates are ranked by the violation measure ([`Evaluation::violation`]), ties going to the
//! gentler value. The result depends only on the scenarios, the platform and the perception
//! model; threads only split the scenarios of one evaluation.
use std::collections::HashMap;
use std::fmt::Write as _;

use washout_cueing::classical::ClassicalConfig;
use washout_cueing::Mode;

use crate::load::Loaded;
use crate::objective::{
    evaluate_mode, Evaluation, TuneError, TIE_TOLERANCE, TILT_RATE_LIMIT_DEG_S,
};
use crate::splice::splice_table;

/// One searched parameter.
pub struct Param {
    /// TOML key, e.g. `lambda[0]`.
    pub name: &'static str,
    /// The values tried.
    pub grid: Vec<f64>,
    /// `+1`: ties go to the larger value; `-1`: to the smaller (more negative `lambda`).
    pub prefer: f64,
    get: fn(&ClassicalConfig) -> f64,
    set: fn(&mut ClassicalConfig, f64),
}

impl Param {
    /// The parameter's value in `c`.
    pub fn get(&self, c: &ClassicalConfig) -> f64 {
        (self.get)(c)
    }
    /// Set the parameter in `c`.
    pub fn set(&self, c: &mut ClassicalConfig, v: f64) {
        (self.set)(c, v)
    }
}

fn steps(from: i32, to: i32, step: i32) -> Vec<f64> {
    (from..=to)
        .step_by(step as usize)
        .map(|k| k as f64 / 100.0)
        .collect()
}

/// The searched parameters in sweep order, with their grids:
/// rotation gains (roll, pitch, yaw) `0..1` step 0.05 first (they decide the false rotation);
/// then `split_hz` in `{0.1, 0.15, 0.2, 0.25, 0.3, 0.4, 0.5, 0.6, 0.8, 1, 1.25, 1.6, 2, 2.5}` Hz,
/// `tilt_gain`
/// `0..1` step 0.05 (a gain above 1 would cue a sustained acceleration stronger than the
/// vehicle's), translation gains x, y, z `0..1` step 0.05 and washout poles
/// `lambda` in `-{0.25, 0.35, 0.5, 0.75, 1, 1.25, 1.5, 2, 2.5, 3, 3.5, 4, 5, 6, 8, 10, 12, 16}`
/// 1/s, per axis.
pub fn params() -> Vec<Param> {
    let gains = steps(0, 100, 5);
    let lambdas: Vec<f64> = [
        -1600, -1200, -1000, -800, -600, -500, -400, -350, -300, -250, -200, -150, -125, -100, -75,
        -50, -35, -25,
    ]
    .iter()
    .map(|k| *k as f64 / 100.0)
    .collect();
    let split: Vec<f64> = [10, 15, 20, 25, 30, 40, 50, 60, 80, 100, 125, 160, 200, 250]
        .iter()
        .map(|k| *k as f64 / 100.0)
        .collect();
    macro_rules! p {
        ($name:expr, $grid:expr, $prefer:expr, $($field:tt)+) => {
            Param {
                name: $name,
                grid: $grid.clone(),
                prefer: $prefer,
                get: |c| c.$($field)+,
                set: |c, v| c.$($field)+ = v,
            }
        };
    }
    vec![
        p!("rotation_gain[0]", gains, 1.0, rotation_gain[0]),
        p!("rotation_gain[1]", gains, 1.0, rotation_gain[1]),
        p!("rotation_gain[2]", gains, 1.0, rotation_gain[2]),
        p!("split_hz", split, 1.0, split_hz),
        p!("tilt_gain", gains, 1.0, tilt_gain),
        p!("translation_gain[0]", gains, 1.0, translation_gain[0]),
        p!("lambda[0]", lambdas, -1.0, lambda[0]),
        p!("translation_gain[1]", gains, 1.0, translation_gain[1]),
        p!("lambda[1]", lambdas, -1.0, lambda[1]),
        p!("translation_gain[2]", gains, 1.0, translation_gain[2]),
        p!("lambda[2]", lambdas, -1.0, lambda[2]),
    ]
}

/// A sustained acceleration the classical's translational channels must wash out, m/s²: the
/// level of sustained cornering in real driving (|a_y| above 1 m/s² for seconds).
pub const SUSTAINED_ACCEL: f64 = 1.0;
/// The largest displacement that sustained acceleration may leave on its axis, m: the
/// excursion of the paper's own design point, whose double integrator closed at a double pole
/// λ = −π leaves `A/λ²` = 0.101 m per m/s² of a sustained input (about a third of the default
/// platform's stroke), so that a sustained cue leaves room for the onsets on top of it.
pub const SUSTAINED_MAX_DISPLACEMENT_M: f64 = 0.1;

/// The largest displacement on `axis` (0 x, 1 y, 2 z) of the classical washout `cfg` over 60 s
/// of a sustained [`SUSTAINED_ACCEL`] on that axis, from rest. A washout must return the
/// platform from a sustained input: a first-order split passes a step's onset, and a slow washout
/// pole (a double pole at λ) turns it into a long excursion, `g [A e^(−ωt) − A e^(−|λ|t) + C t
/// e^(−|λ|t)]` with `A = 1/(|λ| − ω)²`, `C = 1/(ω − |λ|)` per m/s² (gain g, split ω): 0.42 m at
/// its peak for gain 0.65, a 0.25 Hz split and λ = −0.35. The check holds independently of
/// the scenarios: a simulator meets sustained inputs (a flight's sustained g, a long climb)
/// whether or not a training drive shows them.
pub fn sustained_displacement(
    cfg: &ClassicalConfig,
    platform: &washout_kinematics::Platform,
    axis: usize,
) -> Result<f64, TuneError> {
    use washout_cueing::{CueInput, CueingAlgorithm, VehicleMotion};
    let dt = 0.01;
    let mut w = washout_cueing::classical::ClassicalWashout::new(cfg, platform, dt)?;
    let mut a = nalgebra::Vector3::zeros();
    a[axis] = SUSTAINED_ACCEL;
    let now = VehicleMotion::from_acceleration(a, nalgebra::Vector3::zeros());
    let mut worst = 0.0f64;
    for _ in 0..6000 {
        let p = w
            .step(&CueInput {
                now,
                dt,
                preview: &[],
            })?
            .command
            .pose;
        worst = worst.max([p.x, p.y, p.z][axis].abs());
    }
    Ok(worst)
}

/// Evaluate the classical washout with `cfg` on every loaded scenario (`jobs` threads), plus the
/// sustained-input check of [`sustained_displacement`] (its excess over
/// [`SUSTAINED_MAX_DISPLACEMENT_M`] counts as violation, per axis, in m).
pub fn evaluate(
    scenarios: &[Loaded],
    cfg: &ClassicalConfig,
    jobs: usize,
) -> Result<Evaluation, TuneError> {
    let mut e = evaluate_mode(
        scenarios,
        Mode::Classical,
        cfg.tilt_rate_limit_deg_s,
        jobs,
        &|config| config.classical = cfg.clone(),
    )?;
    if let Some(first) = scenarios.first() {
        for axis in 0..3 {
            let d = sustained_displacement(cfg, &first.platform, axis)?;
            e.violation += (d - SUSTAINED_MAX_DISPLACEMENT_M).max(0.0);
        }
    }
    Ok(e)
}

/// The outcome of [`search`].
pub struct TuneResult {
    /// The tuned parameters.
    pub config: ClassicalConfig,
    /// Its evaluation.
    pub evaluation: Evaluation,
    /// Candidates evaluated (distinct).
    pub evaluations: usize,
    /// Sweeps done.
    pub sweeps: usize,
    /// One line per sweep and parameter: what was chosen.
    pub log: Vec<String>,
}

/// Pick the index of the best candidate among `(value, evaluation)` for a parameter.
/// `best_seen` is the best objective `J` of any feasible candidate so far: ties
/// are measured against it, so that accepting ties cannot make the objective creep upwards from
/// sweep to sweep.
fn pick(cands: &[(f64, &Evaluation)], p: &Param, best_seen: f64) -> usize {
    let feasible: Vec<usize> = (0..cands.len())
        .filter(|&i| cands[i].1.feasible())
        .collect();
    if feasible.is_empty() {
        // Least violation; ties (equal violation) to the gentler value (smaller gain, slower
        // washout), the safer way out of infeasibility.
        let best = cands
            .iter()
            .map(|c| c.1.violation)
            .fold(f64::INFINITY, f64::min);
        return (0..cands.len())
            .filter(|&i| cands[i].1.violation <= best * (1.0 + 1e-9))
            .min_by(|&a, &b| (p.prefer * cands[a].0).total_cmp(&(p.prefer * cands[b].0)))
            .unwrap_or(0);
    }
    let best = feasible
        .iter()
        .map(|&i| cands[i].1.j)
        .fold(f64::INFINITY, f64::min)
        .min(best_seen);
    feasible
        .into_iter()
        .filter(|&i| cands[i].1.j <= best * (1.0 + TIE_TOLERANCE))
        .max_by(|&a, &b| (p.prefer * cands[a].0).total_cmp(&(p.prefer * cands[b].0)))
        .unwrap_or(0)
}

/// The coordinate search described in the module documentation, from `start`.
pub fn search(
    scenarios: &[Loaded],
    start: &ClassicalConfig,
    jobs: usize,
    max_sweeps: usize,
    mut progress: impl FnMut(&str),
) -> Result<TuneResult, TuneError> {
    let ps = params();
    let key = |c: &ClassicalConfig| -> Vec<u64> { ps.iter().map(|p| p.get(c).to_bits()).collect() };
    let mut cache: HashMap<Vec<u64>, Evaluation> = HashMap::new();
    let mut current = start.clone();
    let mut log = Vec::new();
    let mut sweeps = 0;
    for sweep in 1..=max_sweeps.max(1) {
        sweeps = sweep;
        let mut changed = false;
        for p in &ps {
            let now = p.get(&current);
            let mut values = p.grid.clone();
            if !values.contains(&now) {
                values.push(now);
            }
            values.sort_by(f64::total_cmp);
            for &v in &values {
                let mut c = current.clone();
                p.set(&mut c, v);
                if let std::collections::hash_map::Entry::Vacant(slot) = cache.entry(key(&c)) {
                    slot.insert(evaluate(scenarios, &c, jobs)?);
                }
            }
            let evals: Vec<(f64, &Evaluation)> = values
                .iter()
                .map(|&v| {
                    let mut c = current.clone();
                    p.set(&mut c, v);
                    (v, &cache[&key(&c)])
                })
                .collect();
            let best_seen = cache
                .values()
                .filter(|e| e.feasible())
                .map(|e| e.j)
                .fold(f64::INFINITY, f64::min);
            let i = pick(&evals, p, best_seen);
            let (v, e) = evals[i];
            let line = format!(
                "sweep {sweep} {:<20} {:>7} -> {:>7}  {}  {}",
                p.name,
                format!("{now}"),
                format!("{v}"),
                e.terms(),
                e.feasibility()
            );
            progress(&line);
            log.push(line);
            if v != now {
                p.set(&mut current, v);
                changed = true;
            }
        }
        if !changed {
            break;
        }
    }
    let evaluation = cache[&key(&current)].clone();
    Ok(TuneResult {
        config: current,
        evaluation,
        evaluations: cache.len(),
        sweeps,
        log,
    })
}

/// The `[classical]` table for `cfg` (every field), with a comment naming the search.
pub fn classical_table(cfg: &ClassicalConfig, e: &Evaluation) -> Result<String, TuneError> {
    let body = toml::to_string(cfg)?;
    let mut s = String::from("[classical]\n");
    s.push_str(
        "# Tuned baseline: `cargo run --release -- tune --out problems/configs/default.toml`\n\
         # (coordinate search over the training set: the scenarios with `set = \"training\"`;\n\
         # problems/configs/README.md).\n",
    );
    let _ = writeln!(
        s,
        "# Training-set objective J = {:.4} m/s^2: mean perceived-f RMSE (x+y)/2 = {:.4}, z = {:.4},\n\
         # wrong-direction peak (x+y)/2 = {:.4} m/s^2; {}.",
        e.j,
        e.j_xy,
        e.j_z,
        e.j_wrong,
        if e.feasible() {
            "inside every limit on every scenario"
        } else {
            "NOT feasible"
        }
    );
    s.push_str(&body);
    Ok(s)
}

/// Replace the `[classical]` table of the TOML text `doc` by `table` (which starts with its
/// `[classical]` header), keeping everything else, including the comments just above the next
/// table's header; append the table when `doc` has none.
pub fn splice_classical(doc: &str, table: &str) -> String {
    splice_table(doc, "classical", table)
}

/// The start of the search: the published defaults ([`ClassicalConfig::default`]) with the
/// tilt-rate limit at [`TILT_RATE_LIMIT_DEG_S`] and the rotational gains at 0 (the defaults'
/// 0.6 makes the rotational high-pass swing beyond the vehicle's own rate, a false rotation far
/// above 3 deg/s on every scenario with vehicle rotation); the search raises them again as far
/// as the limits allow.
pub fn start_point() -> ClassicalConfig {
    ClassicalConfig {
        tilt_rate_limit_deg_s: TILT_RATE_LIMIT_DEG_S,
        rotation_gain: [0.0; 3],
        ..ClassicalConfig::default()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::load::{load, MotionSource};
    use crate::training::repository_sets;
    use crate::Summary;
    use std::path::Path;

    fn scenario(name: &str) -> Loaded {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../problems/scenarios");
        load(&MotionSource::scenario(&dir.join(name)), None, None).unwrap()
    }

    #[test]
    fn splice_replaces_only_the_classical_table() {
        let doc = "# head\n\n[classical]\nsplit_hz = 0.5\n\n# mpc comment\n[mpc]\nx = 1\n\n[perception]\nmodel = \"a\"\n";
        let out = splice_classical(doc, "[classical]\nsplit_hz = 0.3\n");
        assert_eq!(
            out,
            "# head\n\n[classical]\nsplit_hz = 0.3\n\n# mpc comment\n[mpc]\nx = 1\n\n[perception]\nmodel = \"a\"\n"
        );
        let appended = splice_classical("[mpc]\n", "[classical]\na = 1\n");
        assert_eq!(appended, "[mpc]\n\n[classical]\na = 1\n");
    }

    /// The committed baseline (`problems/configs/default.toml` `[classical]`, what `washout tune`
    /// wrote) is where the search converged: on the training set it is feasible and no grid
    /// neighbour of any parameter is feasible and better by more than the search's tie
    /// tolerance, on the objective `J` (a material improvement next to it would have been
    /// taken by the last sweep). The full search (215 evaluations a sweep) is the command
    /// `washout tune`, too slow for CI; this checks the neighbourhood of its result (22
    /// evaluations).
    #[test]
    fn the_committed_baseline_is_a_local_optimum_of_the_search() {
        let training = repository_sets().training;
        let committed = washout_cueing::CueingConfig::baseline().classical;
        let base = evaluate(&training, &committed, 2).unwrap();
        assert!(base.feasible(), "violation {}", base.violation);
        for p in params() {
            let now = p.get(&committed);
            let i = p
                .grid
                .iter()
                .position(|v| *v == now)
                .unwrap_or_else(|| panic!("{} = {now} is not on its grid", p.name));
            for j in [i.wrapping_sub(1), i + 1] {
                let Some(&v) = p.grid.get(j) else { continue };
                let mut c = committed.clone();
                p.set(&mut c, v);
                let e = evaluate(&training, &c, 2).unwrap();
                let (jn, jc) = (e.j, base.j);
                assert!(
                    !e.feasible() || jn >= jc * (1.0 - TIE_TOLERANCE),
                    "{} = {v}: objective {jn:.5} against {jc:.5} at {now}",
                    p.name
                );
            }
        }
    }

    /// One sweep of the search on a short scenario: one log line per parameter, every distinct
    /// candidate evaluated once, and the result feasible and no worse than the start's
    /// objective by more than the tie tolerance (a tie may go to the larger gain).
    #[test]
    fn one_sweep_of_the_search_on_a_short_step() {
        let mut l = scenario("accel-step.toml");
        l.trace.t.truncate(200);
        l.trace.accel.truncate(200);
        l.trace.omega.truncate(200);
        let scenarios = [l];
        let start = start_point();
        let start_eval = evaluate(&scenarios, &start, 1).unwrap();
        let mut lines = Vec::new();
        let res = search(&scenarios, &start, 1, 1, |s| lines.push(s.to_string())).unwrap();
        assert_eq!(res.sweeps, 1);
        assert_eq!(lines.len(), params().len());
        assert_eq!(res.log, lines);
        let most: usize = params().iter().map(|p| p.grid.len() + 1).sum();
        assert!(res.evaluations > params().len() && res.evaluations <= most);
        assert!(res.evaluation.feasible(), "{}", res.evaluation.violation);
        if start_eval.feasible() {
            assert!(res.evaluation.j <= start_eval.j * (1.0 + TIE_TOLERANCE));
        }
        let again = evaluate(&scenarios, &res.config, 1).unwrap();
        assert_eq!(again.j, res.evaluation.j, "deterministic");
    }

    /// The sustained-input check against the closed form of its doc: heave gain 0.65, split
    /// 0.25 Hz (first order), λ = −0.35: the peak of `g [A e^(−ωt) − A e^(−pt) + C t e^(−pt)]`.
    #[test]
    fn sustained_displacement_matches_the_closed_form() {
        let cfg = ClassicalConfig {
            split_hz: 0.25,
            split_order: 1,
            translation_gain: [0.0, 0.0, 0.65],
            lambda: [-16.0, -16.0, -0.35],
            tilt_gain: 0.0,
            rotation_gain: [0.0; 3],
            ..ClassicalConfig::default()
        };
        let (g, w, p) = (0.65, 2.0 * std::f64::consts::PI * 0.25, 0.35);
        let a = 1.0 / (p - w) / (p - w);
        let c = 1.0 / (w - p);
        let peak = (0..60000)
            .map(|k| {
                let t = k as f64 * 0.001;
                g * (a * (-w * t).exp() - a * (-p * t).exp() + c * t * (-p * t).exp())
            })
            .fold(0.0f64, f64::max);
        let d =
            sustained_displacement(&cfg, &washout_kinematics::Platform::default_ifv(), 2).unwrap();
        assert!((d - peak).abs() < 0.02 * peak, "{d} against {peak}");
        assert!(d > SUSTAINED_MAX_DISPLACEMENT_M);
    }

    /// Heave is in the objective: on the off-road heave scenario alone, where the horizontal
    /// terms are the same for every heave setting, a heave cue with a slow washout lowers `J`
    /// below the still platform's (the baseline's heave gain 0), through `J_z`.
    #[test]
    fn a_heave_cue_lowers_the_objective_on_the_heave_scenario() {
        let still = ClassicalConfig {
            translation_gain: [0.3, 0.05, 0.0],
            ..washout_cueing::CueingConfig::baseline().classical
        };
        let mut heave = still.clone();
        heave.translation_gain[2] = 0.3;
        heave.lambda[2] = -1.0;
        let scenarios = [scenario("offroad-heave.toml")];
        let (a, b) = (
            evaluate(&scenarios, &still, 1).unwrap(),
            evaluate(&scenarios, &heave, 1).unwrap(),
        );
        assert!(a.feasible() && b.feasible());
        assert!(b.j_z < a.j_z, "z RMSE {} against {} still", b.j_z, a.j_z);
        assert!(
            b.j < a.j * (1.0 - TIE_TOLERANCE),
            "J {} against {}",
            b.j,
            a.j
        );
        let summaries: Vec<Summary> = b.summaries;
        assert_eq!(summaries.len(), 1);
    }

    #[test]
    fn grids_hold_valid_values() {
        for p in params() {
            let mut c = ClassicalConfig::default();
            for &v in &p.grid {
                p.set(&mut c, v);
                assert_eq!(p.get(&c), v, "{}", p.name);
                c.validate()
                    .unwrap_or_else(|e| panic!("{} = {v}: {e}", p.name));
            }
        }
    }
}
