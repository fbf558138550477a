//! `washout tune`: the tuned classical baseline, found by a deterministic coordinate search over
//! the classical washout's parameters on the whole scenario library.
//!
//! **Feasible** means, on *every* scenario of the library (closed loop of [`washout_sim::closed_loop`], true
//! inverse kinematics):
//! * no tick with a leg outside its stroke (`stroke_violations == 0`) and at most
//!   [`STROKE_MARGIN`] of the stroke used (`max_stroke_fraction <= 0.95`),
//! * no tick outside a per-axis pose limit (`pose_limit_violations == 0`),
//! * false rotation at most the tilt-rate limit plus [`FALSE_RATE_TOLERANCE_DEG_S`]
//!   (`max_false_rotation_rate_deg_s <= 3.01` with the fixed 3 deg/s limit),
//! * piston speed within the platform's `max_speed`,
//! * every controller output finite;
//! * and, independent of the scenarios, a sustained 1 m/s² on each translational axis leaves
//!   at most 0.1 m of displacement on it ([`sustained_displacement`]).
//!
//! **Objective** among feasible candidates, one for every parameter, m/s² (means over the
//! scenarios `s` of the library; perceived specific force, simulator against vehicle, through
//! the vestibular model of `[perception]`):
//!
//! ```text
//! J = J_xy + HEAVE_WEIGHT J_z + WRONG_WEIGHT J_wrong
//! J_xy    = mean_s (rmse_fx + rmse_fy) / 2
//! J_z     = mean_s rmse_fz
//! J_wrong = mean_s (wrong_peak_fx + wrong_peak_fy) / 2
//! ```
//!
//! * [`HEAVE_WEIGHT`] `= 0.5`: the heave error counts as much as each horizontal axis does in
//!   `J_xy`. The split frequency is shared by the three translational channels, so heave and the
//!   horizontal cues are traded against each other in one objective, not chosen one after the
//!   other.
//! * [`WRONG_WEIGHT`] `= 0.1`: a cue in the wrong direction (the simulator's perceived force
//!   opposite to the vehicle's, both beyond `[perception] error_threshold`,
//!   `Summary::wrong_peak_perceived_f`) is penalised by its peak, the strength of the false cue
//!   as felt: a wrong peak of 1 m/s² on both axes of every scenario costs as much as 0.1 m/s² of
//!   RMSE on both. The peak is one tick's value where the RMSE averages the whole run, hence
//!   the small weight; with it the penalty is 5 % of `J` for the committed classical baseline
//!   (`J_wrong` 0.40 m/s² on the training set) and 15 % for the committed MPC (0.92 m/s²; 6 m/s²
//!   against the vehicle at the stop of the hard braking), so that a setting that halves the
//!   worst false cues may cost a few per cent of RMSE. The peak rather than the time: the time
//!   grows with the length of a drive, and a short strong false cue is what is noticed. Heave
//!   is not in `J_wrong`: the sign of a heave cue is that of its deviation from the perceived
//!   gravity, and penalising it would again favour a still platform in z.
//!
//! Candidates whose objective lies within [`TIE_TOLERANCE`] (relative) of the best are ties,
//! and the tie is broken toward the larger gain / the faster washout (more negative `lambda`,
//! higher split frequency): among equally good settings the one that moves the platform most
//! (and washes out fastest).
//!
//! **Search**: start from [`start_point`] (the published defaults with the rotational gains at 0,
//! independent of the current config file, so the result is reproducible) with the tilt-rate
//! limit fixed at 3 deg/s; then sweep the parameters one at a time in the order of [`params`], each over its
//! grid (plus its current value), keeping the best value; repeat the sweep until a whole sweep
//! changes nothing (at most `--sweeps`). While no candidate is feasible, candidates are ranked by
//! a violation measure (see [`Evaluation::violation`]), ties going to the gentler value. The result depends only on the library, the platform and the
//! perception model; threads only split the scenarios of one evaluation.
use std::collections::HashMap;
use std::fmt::Write as _;
use std::path::PathBuf;

use washout_cueing::classical::ClassicalConfig;
use washout_cueing::Mode;

use crate::compare::{format_table, scenario_files, CompareRow};
use washout_scenario::ScenarioSet;
use washout_sim::parallel::map_in_order;
use washout_sim::Summary;
use washout_sim::{load, Loaded, MotionSource};

use crate::args::FileArgs;
use crate::run::AppError;
use washout_sim::{simulate, SimOptions};

/// Largest stroke fraction allowed (a 5 % margin to the limits).
pub const STROKE_MARGIN: f64 = 0.95;
/// False rotation allowed beyond the tilt-rate limit, deg/s (numerical slack).
pub const FALSE_RATE_TOLERANCE_DEG_S: f64 = 0.01;
/// Tilt-rate limit kept fixed during the search, deg/s.
pub const TILT_RATE_LIMIT_DEG_S: f64 = 3.0;
/// Relative tolerance within which two objective values are a tie.
pub const TIE_TOLERANCE: f64 = 2e-3;
/// Weight of `J_z`, the heave RMSE, in the objective ([`Evaluation::j`]; module documentation).
pub const HEAVE_WEIGHT: f64 = 0.5;
/// Weight of `J_wrong`, the wrong-direction peak, in the objective ([`Evaluation::j`]; module
/// documentation).
pub const WRONG_WEIGHT: f64 = 0.1;

/// Arguments of `washout tune`.
#[derive(Debug, Clone, clap::Args)]
pub struct TuneArgs {
    /// Scenario files (TOML); default: every `*.toml` of the library folder.
    pub scenarios: Vec<PathBuf>,
    /// The library folder used when no scenario is given (as for `washout compare`).
    #[arg(long)]
    pub library: Option<PathBuf>,
    /// `--platform`, `--config` (the configuration's `[perception]` table is used; its
    /// `[classical]` table is NOT the start of the search).
    #[command(flatten)]
    pub files: FileArgs,
    /// Write the result into the `[classical]` table of this config file (the rest of the file
    /// is kept as it is); without it the table is printed.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Threads per evaluation (scenarios are split among them).
    #[arg(long, default_value_t = 2)]
    pub jobs: usize,
    /// Instead of the classical search: fit the MPC's reference prediction to the training
    /// scenarios' vehicle motion (`washout_sim::predictor`): `decay` (the default when the value
    /// is left out: decay and trend per channel, printed as `[mpc]` keys) or `linear` (the
    /// linear predictor `[mpc.predictor]`, written to `--out` as a layered config, with its
    /// prediction error per step on the training and the validation scenarios).
    #[arg(long, value_enum, num_args = 0..=1, default_missing_value = "decay")]
    pub predictor: Option<crate::predictor_cmd::PredictorKind>,
    /// Which washout to tune: `classical` (the baseline of `default.toml`) or `mpc` (a coordinate
    /// search of the MPC's weights and horizon, `washout::tune_mpc`, from the config's `[mpc]`).
    #[arg(long, default_value = "classical")]
    pub mode: Mode,
    /// Largest number of sweeps over all parameters.
    #[arg(long, default_value_t = 4)]
    pub sweeps: usize,
}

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

/// The figures of one candidate over the library.
#[derive(Debug, Clone)]
pub struct Evaluation {
    /// The objective `J = J_xy + HEAVE_WEIGHT J_z + WRONG_WEIGHT J_wrong`, m/s² (module
    /// documentation); infinite when a term is not finite.
    pub j: f64,
    /// `J_xy`, mean of `(rmse_fx + rmse_fy) / 2`, m/s².
    pub j_xy: f64,
    /// `J_z`, mean of `rmse_fz`, m/s².
    pub j_z: f64,
    /// `J_wrong`, mean of `(wrong_peak_fx + wrong_peak_fy) / 2`, m/s².
    pub j_wrong: f64,
    /// Constraint violation measure, 0 when feasible: the sum over scenarios of
    /// `max(0, stroke_fraction - 0.95) + 0.01 (stroke + pose + non-finite ticks)
    /// + max(0, false_rate - 3.01)/3 + max(0, piston_speed/max_speed - 1)`.
    pub violation: f64,
    /// Per-scenario summaries.
    pub summaries: Vec<Summary>,
}

impl Evaluation {
    /// The objective's terms over `summaries` (one per scenario) with the violation measure
    /// `violation` (their sum of [`violation`]).
    pub fn new(summaries: Vec<Summary>, violation: f64) -> Evaluation {
        let n = summaries.len().max(1) as f64;
        let mean = |g: &dyn Fn(&Summary) -> f64| {
            let m = summaries.iter().map(g).sum::<f64>() / n;
            if m.is_finite() {
                m
            } else {
                f64::INFINITY
            }
        };
        let j_xy = mean(&|s| 0.5 * (s.rmse_perceived_f[0] + s.rmse_perceived_f[1]));
        let j_z = mean(&|s| s.rmse_perceived_f[2]);
        let j_wrong = mean(&|s| 0.5 * (s.wrong_peak_perceived_f[0] + s.wrong_peak_perceived_f[1]));
        Evaluation {
            j: j_xy + HEAVE_WEIGHT * j_z + WRONG_WEIGHT * j_wrong,
            j_xy,
            j_z,
            j_wrong,
            violation,
            summaries,
        }
    }

    /// Whether every constraint holds on every scenario.
    pub fn feasible(&self) -> bool {
        self.violation == 0.0
    }

    /// The objective's value and its terms, for a log line.
    pub fn terms(&self) -> String {
        format!(
            "J {:.4} (J_xy {:.4} J_z {:.4} J_wrong {:.4})",
            self.j, self.j_xy, self.j_z, self.j_wrong
        )
    }
}

/// The violation measure of one run (0 = inside every limit); see [`Evaluation::violation`].
pub fn violation(s: &Summary, max_speed: f64, tilt_rate_limit_deg_s: f64) -> f64 {
    let mut v = (s.max_stroke_fraction - STROKE_MARGIN).max(0.0);
    v += 0.01 * (s.stroke_violations + s.pose_limit_violations + s.non_finite_outputs) as f64;
    v += (s.max_false_rotation_rate_deg_s - tilt_rate_limit_deg_s - FALSE_RATE_TOLERANCE_DEG_S)
        .max(0.0)
        / 3.0;
    v += (s.max_piston_speed / max_speed - 1.0).max(0.0);
    if !s.max_stroke_fraction.is_finite() || !s.max_false_rotation_rate_deg_s.is_finite() {
        v += 1.0;
    }
    v
}

/// A sustained acceleration the classical's translational channels must wash out, m/s².
pub const SUSTAINED_ACCEL: f64 = 1.0;
/// The largest displacement that sustained acceleration may leave on its axis, m (a third of
/// the default platform's stroke).
pub const SUSTAINED_MAX_DISPLACEMENT_M: f64 = 0.1;

/// The largest displacement on `axis` (0 x, 1 y, 2 z) of the classical washout `cfg` over 60 s
/// of a sustained [`SUSTAINED_ACCEL`] on that axis, from rest. A washout must return the
/// platform from a sustained input: a first-order split passes a step's onset, and a slow washout
/// pole (a double pole at λ) turns it into a long excursion, `g [A e^(−ωt) − A e^(−|λ|t) + C t
/// e^(−|λ|t)]` with `A = 1/(|λ| − ω)²`, `C = 1/(ω − |λ|)` per m/s² (gain g, split ω): 0.42 m at
/// its peak for gain 0.65, a 0.25 Hz split and λ = −0.35, which no training drive needs to
/// show for a simulator (a flight's sustained g, a phone's drifting vertical axis) to meet it.
pub fn sustained_displacement(
    cfg: &ClassicalConfig,
    platform: &washout_kinematics::Platform,
    axis: usize,
) -> Result<f64, AppError> {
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
) -> Result<Evaluation, AppError> {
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

/// Evaluate `mode` on every loaded scenario, each scenario's configuration changed by
/// `configure`; the false-rotation limit of the violation measure is `tilt_rate_limit_deg_s`.
pub fn evaluate_mode(
    scenarios: &[Loaded],
    mode: Mode,
    tilt_rate_limit_deg_s: f64,
    jobs: usize,
    configure: &(dyn Fn(&mut washout_cueing::CueingConfig) + Sync),
) -> Result<Evaluation, AppError> {
    let run = |l: &Loaded| -> Result<Summary, String> {
        let mut config = l.config.clone();
        configure(&mut config);
        simulate(
            &l.name,
            &l.trace,
            &l.platform,
            &config,
            mode,
            &SimOptions::default(),
        )
        .map(|r| r.summary)
        .map_err(|e| format!("{}: {e}", l.name))
    };
    let results: Vec<Result<Summary, String>> = map_in_order(scenarios, jobs, run, &|_| {});
    let summaries = results
        .into_iter()
        .collect::<Result<Vec<_>, _>>()
        .map_err(AppError::from)?;
    let viol = summaries
        .iter()
        .zip(scenarios)
        .map(|(s, l)| violation(s, l.platform.max_speed, tilt_rate_limit_deg_s))
        .sum::<f64>();
    Ok(Evaluation::new(summaries, viol))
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
) -> Result<TuneResult, AppError> {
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
                if e.feasible() {
                    "feasible".to_string()
                } else {
                    format!("violation {:.3}", e.violation)
                }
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
pub fn classical_table(cfg: &ClassicalConfig, e: &Evaluation) -> Result<String, AppError> {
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

/// `doc` with its table `[name]` (and its sub-tables `[name.…]`) replaced by `table`, the rest
/// (comments included) kept; `table` appended when `doc` has no such table.
pub fn splice_table(doc: &str, name: &str, table: &str) -> String {
    let header = format!("[{name}]");
    let sub = format!("[{name}.");
    let lines: Vec<&str> = doc.lines().collect();
    let is_header = |l: &str| {
        let t = l.trim_start();
        t.starts_with('[') && !t.starts_with("[[") && t.contains(']') && !t.contains('=')
    };
    let Some(start) = lines.iter().position(|l| l.trim() == header) else {
        let mut out = doc.trim_end().to_string();
        out.push_str("\n\n");
        out.push_str(table.trim_end());
        out.push('\n');
        return out;
    };
    let mut end = lines[start + 1..]
        .iter()
        .position(|l| is_header(l) && !l.trim().starts_with(&sub))
        .map(|i| start + 1 + i)
        .unwrap_or(lines.len());
    // Keep the comment block (and blank lines) directly above the next header.
    while end > start + 1 && {
        let t = lines[end - 1].trim();
        t.starts_with('#') || t.is_empty()
    } {
        end -= 1;
    }
    while end < lines.len() && lines[end].trim().is_empty() {
        end += 1;
    }
    let mut out = String::new();
    for l in &lines[..start] {
        out.push_str(l);
        out.push('\n');
    }
    out.push_str(table.trim_end());
    out.push_str("\n\n");
    for l in &lines[end..] {
        out.push_str(l);
        out.push('\n');
    }
    out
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

/// `washout tune`.
pub fn main(args: TuneArgs) -> Result<(), AppError> {
    let files = scenario_files(&args.scenarios, args.library.as_deref())?;
    let scenarios = files
        .iter()
        .map(|f| {
            load(
                &MotionSource::scenario(f),
                args.files.platform(),
                args.files.config(),
            )
            .map_err(|e| AppError::from(format!("{}: {e}", f.display())))
        })
        .collect::<Result<Vec<_>, _>>()?;
    // The protocol: every tuning choice on the training set only.
    let (training, validation): (Vec<_>, Vec<_>) = scenarios
        .into_iter()
        .zip(files)
        .partition(|(l, _)| l.set == ScenarioSet::Training);
    for (_, f) in &validation {
        eprintln!("skipping {} (validation set: never tuned on)", f.display());
    }
    let (scenarios, files): (Vec<Loaded>, Vec<PathBuf>) = training.into_iter().unzip();
    if scenarios.is_empty() {
        return Err(
            "no training scenarios to tune on (every file given is in the validation set)".into(),
        );
    }
    match args.predictor {
        Some(crate::predictor_cmd::PredictorKind::Decay) => {
            return predictor_main(&scenarios, &files)
        }
        Some(crate::predictor_cmd::PredictorKind::Linear) => {
            let validation: Vec<Loaded> = validation.into_iter().map(|(l, _)| l).collect();
            return crate::predictor_cmd::linear_main(
                &scenarios,
                &files,
                &validation,
                args.out.as_deref(),
            );
        }
        None => {}
    }
    if args.mode == Mode::Mpc {
        return mpc_main(&scenarios, &args);
    }
    let start = start_point();
    let t0 = std::time::Instant::now();
    let res = search(&scenarios, &start, args.jobs, args.sweeps, |l| {
        eprintln!("{l}")
    })?;
    eprintln!(
        "{} candidates in {} sweeps, {:.0} s",
        res.evaluations,
        res.sweeps,
        t0.elapsed().as_secs_f64()
    );
    let rows: Vec<CompareRow> = res
        .evaluation
        .summaries
        .iter()
        .zip(&files)
        .map(|(s, f)| CompareRow {
            file: f
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_default(),
            set: ScenarioSet::Training,
            summary: s.clone(),
        })
        .collect();
    print!("{}", format_table(&rows));
    let table = classical_table(&res.config, &res.evaluation)?;
    if !res.evaluation.feasible() {
        eprintln!(
            "warning: no feasible candidate found (violation {:.3})",
            res.evaluation.violation
        );
    }
    match &args.out {
        Some(path) => {
            let doc = if path.exists() {
                std::fs::read_to_string(path)
                    .map_err(|e| format!("cannot read {}: {e}", path.display()))?
            } else {
                String::new()
            };
            let new = splice_classical(&doc, &table);
            // The result must still parse as a controller configuration.
            washout_cueing::CueingConfig::from_toml_str(&new, &path.display().to_string())?;
            std::fs::write(path, new)
                .map_err(|e| format!("cannot write {}: {e}", path.display()))?;
            println!("wrote the [classical] table of {}", path.display());
        }
        None => print!("{table}"),
    }
    Ok(())
}

/// `washout tune --predictor`: the fitted reference prediction per channel.
fn predictor_main(scenarios: &[Loaded], files: &[PathBuf]) -> Result<(), AppError> {
    let first = &scenarios[0];
    let mpc =
        washout_cueing::mpc::MpcWashout::new(&first.config.mpc, &first.platform, first.trace.dt)?;
    let grid = mpc.grid();
    let traces: Vec<_> = scenarios.iter().map(|l| l.trace.clone()).collect();
    eprintln!(
        "fitting the reference prediction on {} training scenarios: {}",
        files.len(),
        files
            .iter()
            .map(|f| washout_sim::compare::stem(f))
            .collect::<Vec<_>>()
            .join(", ")
    );
    let fits = washout_sim::predictor::fit(&traces, &first.config.mpc, &grid);
    println!("channel   decay_s  trend_s  mse        mse_hold   change%");
    for (name, f) in ["f_x", "f_y", "f_z", "w_roll", "w_pitch", "w_yaw"]
        .iter()
        .zip(&fits)
    {
        println!(
            "{name:<8} {:>8} {:>8} {:<10.4e} {:<10.4e} {:+.1}",
            fmt_tau(f.decay_s),
            f.trend_s,
            f.error,
            f.hold_error,
            if f.hold_error > 0.0 {
                100.0 * (f.error - f.hold_error) / f.hold_error
            } else {
                0.0
            }
        );
    }
    let list = |v: Vec<String>| v.join(", ");
    println!("\n[mpc]");
    println!(
        "reference_decay_s = [{}]",
        list(fits.iter().map(|f| fmt_tau(f.decay_s)).collect())
    );
    println!(
        "reference_trend_s = [{}]",
        list(fits.iter().map(|f| format!("{:?}", f.trend_s)).collect())
    );
    Ok(())
}

fn fmt_tau(v: f64) -> String {
    if v.is_infinite() {
        "inf".into()
    } else {
        format!("{v:?}")
    }
}

/// `washout tune --mode mpc`.
fn mpc_main(scenarios: &[Loaded], args: &TuneArgs) -> Result<(), AppError> {
    let start = scenarios[0].config.mpc.clone();
    let t0 = std::time::Instant::now();
    let res = crate::tune_mpc::search_mpc(scenarios, &start, args.jobs, args.sweeps, |l| {
        eprintln!("{l}")
    })?;
    eprintln!(
        "{} candidates, {:.0} s",
        res.evaluations,
        t0.elapsed().as_secs_f64()
    );
    let c = &res.config;
    let w = &c.weights;
    println!(
        "{} m/s² ({})",
        res.evaluation.terms(),
        if res.evaluation.feasible() {
            "feasible"
        } else {
            "NOT feasible"
        }
    );
    println!("[mpc]");
    println!("horizon_s = {:?}", c.horizon_s);
    println!("reduced_vestibular = {}", c.reduced_vestibular);
    println!(
        "reduced_fast_pole_rad_s = {}",
        fmt_tau(c.reduced_fast_pole_rad_s)
    );
    println!(
        "reference_decay_s = [{}]",
        c.reference_decay_s
            .iter()
            .map(|v| fmt_tau(*v))
            .collect::<Vec<_>>()
            .join(", ")
    );
    println!("reference_trend_s = {:?}", c.reference_trend_s);
    println!("\n[mpc.weights]");
    println!("perceived_f = {:?}", w.perceived_f);
    println!("position = {:?}", w.position);
    println!("velocity = {:?}", w.velocity);
    println!("perceived_discount_s = {:?}", w.perceived_discount_s);
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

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
    /// tolerance, on the objective `J` (a material improvement next to it would have
    /// been taken by the last sweep). The full search (215 evaluations a sweep) is the command
    /// `washout tune`, too slow for CI; this checks the neighbourhood of its result (22
    /// evaluations).
    #[test]
    fn the_committed_baseline_is_a_local_optimum_of_the_search() {
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
        let files = washout_scenario::library(&root.join("problems/scenarios")).unwrap();
        let training: Vec<Loaded> = files
            .iter()
            .map(|f| load(&MotionSource::scenario(f), None, None).unwrap())
            .filter(|l| l.set == ScenarioSet::Training)
            .collect();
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

    /// `J` of two scenarios worked by hand: the means of the horizontal RMSE, of the heave RMSE
    /// and of the horizontal wrong-direction peaks (heave's peak is not a term).
    #[test]
    fn objective_hand_worked() {
        let s1 = Summary {
            rmse_perceived_f: [0.4, 0.2, 0.1],
            wrong_peak_perceived_f: [1.0, 0.0, 3.0],
            ..Summary::default()
        };
        let s2 = Summary {
            rmse_perceived_f: [0.6, 0.4, 0.5],
            wrong_peak_perceived_f: [0.0, 2.0, 0.0],
            ..Summary::default()
        };
        let e = Evaluation::new(vec![s1.clone(), s2], 0.0);
        // J_xy = (0.3 + 0.5) / 2, J_z = (0.1 + 0.5) / 2, J_wrong = (0.5 + 1.0) / 2.
        assert!((e.j_xy - 0.4).abs() < 1e-12);
        assert!((e.j_z - 0.3).abs() < 1e-12);
        assert!((e.j_wrong - 0.75).abs() < 1e-12);
        assert!((e.j - (0.4 + HEAVE_WEIGHT * 0.3 + WRONG_WEIGHT * 0.75)).abs() < 1e-12);
        assert!(
            (e.j - 0.625).abs() < 1e-12,
            "the documented weights 0.5 and 0.1"
        );
        assert!(e.feasible());
        let bad = Summary {
            rmse_perceived_f: [f64::NAN, 0.0, 0.0],
            ..Summary::default()
        };
        let e = Evaluation::new(vec![s1, bad], 0.3);
        assert_eq!(e.j, f64::INFINITY);
        assert!(!e.feasible());
    }

    /// Heave is in the objective: on the off-road heave scenario alone, where the horizontal
    /// terms are the same for every heave setting, a heave cue with a slow washout lowers `J`
    /// below the still platform's (the baseline's heave gain 0), through `J_z`.
    #[test]
    fn a_heave_cue_lowers_the_objective_on_the_heave_scenario() {
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
        let l = load(
            &MotionSource::scenario(&root.join("problems/scenarios/offroad-heave.toml")),
            None,
            None,
        )
        .unwrap();
        let still = ClassicalConfig {
            translation_gain: [0.3, 0.05, 0.0],
            ..washout_cueing::CueingConfig::baseline().classical
        };
        let mut heave = still.clone();
        heave.translation_gain[2] = 0.3;
        heave.lambda[2] = -1.0;
        let scenarios = [l];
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
