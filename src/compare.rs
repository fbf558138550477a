//! `washout compare`: run the cueing modes over a scenario library and print one table.
//!
//! Every (scenario, mode) pair is loaded and simulated by [`washout_sim::compare::compare_runs`] (`keep_rows = false`, so nothing is written per run). The table has
//! one row per scenario and mode with the figures of [`Summary`], a `mean` row per mode, and, when
//! both `classical` and `mpc` run, the MPC's change of the perceived specific-force RMSE (x, y)
//! against the classical washout in percent: `100 (rmse_mpc - rmse_classical) / rmse_classical`
//! (negative = the MPC is better).
//!
//! Runs are sequential by default because the compute-time figures (`tick_us`) of runs sharing
//! the machine's cores disturb each other; `--jobs N` runs N at once (faster, tick times then
//! only indicative).
use std::fmt::Write as _;
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use washout_cueing::Mode;
pub use washout_sim::compare::{compare_runs, stem, CompareRow, CompareSetup};
use washout_sim::Summary;

use crate::args::FileArgs;
use crate::run::AppError;

/// Arguments of `washout compare`.
#[derive(Debug, Clone, clap::Args)]
pub struct CompareArgs {
    /// Scenario files (TOML); default: every `*.toml` of the library folder.
    pub scenarios: Vec<PathBuf>,
    /// The library folder used when no scenario is given; default `problems/scenarios` of the
    /// current directory, else of the source tree the binary was built from.
    #[arg(long)]
    pub library: Option<PathBuf>,
    /// Cueing modes, comma separated.
    #[arg(long, value_delimiter = ',', default_value = "classical,mpc")]
    pub modes: Vec<Mode>,
    /// `--platform`, `--config` for every run.
    #[command(flatten)]
    pub files: FileArgs,
    /// Also write every run's summary (the `summary.json` object plus `file`) as a JSON array.
    #[arg(long)]
    pub json: Option<PathBuf>,
    /// Also write the table as CSV (one line per run, same figures, SI units except `_deg_s`).
    #[arg(long)]
    pub csv: Option<PathBuf>,
    /// Runs at once (1 = sequential: undisturbed compute times).
    #[arg(long, default_value_t = 1)]
    pub jobs: usize,
    /// Give the MPC a perfect preview of each scenario's future (an oracle, for research; sets
    /// `mpc.preview = true` as `washout run --preview` does).
    #[arg(long)]
    pub preview: bool,
}

/// The library folder: `problems/scenarios` under the current directory if it exists, else
/// under the source tree the binary was built from.
pub fn default_library() -> PathBuf {
    let local = PathBuf::from("problems/scenarios");
    if local.is_dir() {
        local
    } else {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("problems/scenarios")
    }
}

/// The scenario files to use: `given`, or every `*.toml` of `library` (sorted).
pub fn scenario_files(given: &[PathBuf], library: Option<&Path>) -> Result<Vec<PathBuf>, AppError> {
    if !given.is_empty() {
        return Ok(given.to_vec());
    }
    let dir = library
        .map(Path::to_path_buf)
        .unwrap_or_else(default_library);
    let files = washout_scenario::library(&dir)?;
    if files.is_empty() {
        return Err(format!("no scenario files (*.toml) in {}", dir.display()).into());
    }
    Ok(files)
}

/// Run every scenario in every mode ([`compare_runs`]); results in the order scenario-major,
/// mode-minor. `progress` shows a bar on a terminal.
pub fn run_all(
    files: &[PathBuf],
    modes: &[Mode],
    setup: &CompareSetup<'_>,
    progress: bool,
) -> Result<Vec<CompareRow>, AppError> {
    let bar = if progress && std::io::stderr().is_terminal() {
        let b = indicatif::ProgressBar::new((files.len() * modes.len()) as u64);
        if let Ok(style) =
            indicatif::ProgressStyle::with_template("{bar:40} {pos}/{len} {elapsed} {msg}")
        {
            b.set_style(style);
        }
        b
    } else {
        indicatif::ProgressBar::hidden()
    };
    let done = |file: &Path, mode: Mode| {
        bar.set_message(format!("{} {mode}", stem(file)));
        bar.inc(1);
    };
    let rows = compare_runs(files, modes, setup, &done);
    bar.finish_and_clear();
    Ok(rows?)
}

fn mean(v: impl Iterator<Item = f64>) -> f64 {
    let (s, n) = v.fold((0.0, 0usize), |(s, n), x| (s + x, n + 1));
    if n == 0 {
        f64::NAN
    } else {
        s / n as f64
    }
}

fn mean_opt(v: impl Iterator<Item = Option<f64>>) -> Option<f64> {
    let m = mean(v.flatten());
    m.is_finite().then_some(m)
}

/// Percent change of `new` against `base`: `100 (new - base) / base`; `None` when `base` is
/// below [`CHANGE_FLOOR`] (no cue to compare with: the percentage would be meaningless).
pub fn change_percent(new: f64, base: f64) -> Option<f64> {
    (base.abs() >= CHANGE_FLOOR).then(|| 100.0 * (new - base) / base)
}

/// Smallest base RMSE for a percent change, m/s² (1 mm/s², far below perception thresholds).
pub const CHANGE_FLOOR: f64 = 1e-3;

const HEADER: [&str; 17] = [
    "scenario", "mode", "rmse_fx", "rmse_fy", "rmse_fz", "corr_x", "corr_y", "rmse_wr", "rmse_wp",
    "rmse_wy", "stroke%", "viol", "false_w", "fallbk", "p99_us", "dfx%", "dfy%",
];

/// One table line's figures (strings), from a summary or a mean.
struct Line {
    cells: Vec<String>,
}

#[allow(clippy::too_many_arguments)]
fn line(
    name: &str,
    mode: &str,
    f: [f64; 3],
    corr: [Option<f64>; 2],
    w: [f64; 3],
    stroke: f64,
    viol: usize,
    false_w: f64,
    fallbacks: usize,
    p99: f64,
    change: Option<[Option<f64>; 2]>,
) -> Line {
    let c = |x: Option<f64>| x.map(|v| format!("{v:.3}")).unwrap_or_else(|| "-".into());
    // Empty on rows without a comparison; `-` where the classical RMSE is below CHANGE_FLOOR.
    let pc = |i: usize| match change {
        None => String::new(),
        Some(c) => c[i]
            .map(|v| format!("{v:+.1}"))
            .unwrap_or_else(|| "-".into()),
    };
    Line {
        cells: vec![
            name.to_string(),
            mode.to_string(),
            format!("{:.3}", f[0]),
            format!("{:.3}", f[1]),
            format!("{:.3}", f[2]),
            c(corr[0]),
            c(corr[1]),
            format!("{:.2}", w[0].to_degrees()),
            format!("{:.2}", w[1].to_degrees()),
            format!("{:.2}", w[2].to_degrees()),
            format!("{:.1}", 100.0 * stroke),
            viol.to_string(),
            format!("{false_w:.2}"),
            fallbacks.to_string(),
            format!("{p99:.1}"),
            pc(0),
            pc(1),
        ],
    }
}

/// The comparison table (plain text, aligned columns) with a legend of the units.
pub fn format_table(rows: &[CompareRow]) -> String {
    let classical = |file: &str| {
        rows.iter()
            .find(|r| r.file == file && r.summary.mode == Mode::Classical.to_string())
    };
    let mpc_name = Mode::Mpc.to_string();
    let mut lines: Vec<Line> = Vec::new();
    for r in rows {
        let s = &r.summary;
        let change = match (s.mode == mpc_name, classical(&r.file)) {
            (true, Some(c)) => Some([
                change_percent(s.rmse_perceived_f[0], c.summary.rmse_perceived_f[0]),
                change_percent(s.rmse_perceived_f[1], c.summary.rmse_perceived_f[1]),
            ]),
            _ => None,
        };
        lines.push(line(
            &r.file,
            &s.mode,
            s.rmse_perceived_f,
            [s.corr_perceived_f[0], s.corr_perceived_f[1]],
            s.rmse_perceived_w,
            s.max_stroke_fraction,
            s.stroke_violations,
            s.max_false_rotation_rate_deg_s,
            s.fallbacks,
            s.tick_us.p99,
            change,
        ));
    }
    let n_runs = lines.len();
    lines.extend(mean_lines(rows));
    render(&lines, n_runs)
}

/// The `mean` rows, one per mode in order of first appearance.
fn mean_lines(rows: &[CompareRow]) -> Vec<Line> {
    let mpc_name = Mode::Mpc.to_string();
    let mut lines = Vec::new();
    let mut modes: Vec<&str> = Vec::new();
    for r in rows {
        if !modes.contains(&r.summary.mode.as_str()) {
            modes.push(&r.summary.mode);
        }
    }
    let mut mean_f = Vec::new();
    for m in &modes {
        let sel: Vec<&Summary> = rows
            .iter()
            .map(|r| &r.summary)
            .filter(|s| s.mode == *m)
            .collect();
        let f = [0, 1, 2].map(|a| mean(sel.iter().map(|s| s.rmse_perceived_f[a])));
        let w = [0, 1, 2].map(|a| mean(sel.iter().map(|s| s.rmse_perceived_w[a])));
        let corr = [0, 1].map(|a| mean_opt(sel.iter().map(|s| s.corr_perceived_f[a])));
        mean_f.push((*m, f));
        let change = match mean_f
            .iter()
            .find(|(mm, _)| *mm == Mode::Classical.to_string())
        {
            Some((_, cf)) if *m == mpc_name => {
                Some([change_percent(f[0], cf[0]), change_percent(f[1], cf[1])])
            }
            _ => None,
        };
        lines.push(line(
            "mean",
            m,
            f,
            corr,
            w,
            mean(sel.iter().map(|s| s.max_stroke_fraction)),
            sel.iter().map(|s| s.stroke_violations).sum(),
            mean(sel.iter().map(|s| s.max_false_rotation_rate_deg_s)),
            sel.iter().map(|s| s.fallbacks).sum(),
            mean(sel.iter().map(|s| s.tick_us.p99)),
            change,
        ));
    }
    lines
}

/// The table text: header, run lines, a rule, the mean lines, the legend.
fn render(lines: &[Line], n_runs: usize) -> String {
    let mut width = HEADER.map(str::len);
    for l in lines {
        for (i, c) in l.cells.iter().enumerate() {
            width[i] = width[i].max(c.chars().count());
        }
    }
    let mut out = String::new();
    let fmt_row = |out: &mut String, cells: &[String]| {
        for (i, c) in cells.iter().enumerate() {
            let pad = width[i] - c.chars().count();
            if i < 2 {
                let _ = write!(out, "{c}{}", " ".repeat(pad));
            } else {
                let _ = write!(out, "{}{c}", " ".repeat(pad));
            }
            out.push_str(if i + 1 < cells.len() { "  " } else { "" });
        }
        let trimmed = out.trim_end().len();
        out.truncate(trimmed);
        out.push('\n');
    };
    fmt_row(&mut out, &HEADER.map(String::from));
    let total: usize = width.iter().sum::<usize>() + 2 * (width.len() - 1);
    out.push_str(&"-".repeat(total));
    out.push('\n');
    for (i, l) in lines.iter().enumerate() {
        if i == n_runs {
            out.push_str(&"-".repeat(total));
            out.push('\n');
        }
        fmt_row(&mut out, &l.cells);
    }
    out.push_str(
        "rmse_f: perceived specific force RMSE, m/s²; corr: Pearson correlation of perceived f \
         (- = a constant signal); rmse_w: perceived angular velocity RMSE roll/pitch/yaw, deg/s;\n\
         stroke%: largest stroke fraction used; viol: ticks outside the stroke; false_w: largest \
         false rotation rate, deg/s; fallbk: MPC fallback ticks; p99_us: 99th percentile tick time;\n\
         dfx%/dfy%: MPC rmse_f change vs classical (negative = better; - = no classical cue). mean rows: means, counts \
         (viol, fallbk) summed.\n",
    );
    out
}

/// Write the summaries as CSV (one line per run).
pub fn write_csv(path: &Path, rows: &[CompareRow]) -> Result<(), AppError> {
    let mut s = String::from(
        "file,scenario,mode,duration_s,rate_hz,rmse_fx,rmse_fy,rmse_fz,corr_fx,corr_fy,corr_fz,\
         rmse_wx,rmse_wy,rmse_wz,max_stroke_fraction,stroke_violations,pose_limit_violations,\
         max_false_rotation_rate_deg_s,max_piston_speed,non_finite_outputs,fallbacks,\
         tick_us_p50,tick_us_p99,tick_us_max\n",
    );
    let o = |c: Option<f64>| c.map(|v| v.to_string()).unwrap_or_default();
    for r in rows {
        let m = &r.summary;
        let name = m.scenario.replace('"', "\"\"");
        let _ = writeln!(
            s,
            "{},\"{name}\",{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}",
            r.file,
            m.mode,
            m.duration_s,
            m.rate_hz,
            m.rmse_perceived_f[0],
            m.rmse_perceived_f[1],
            m.rmse_perceived_f[2],
            o(m.corr_perceived_f[0]),
            o(m.corr_perceived_f[1]),
            o(m.corr_perceived_f[2]),
            m.rmse_perceived_w[0],
            m.rmse_perceived_w[1],
            m.rmse_perceived_w[2],
            m.max_stroke_fraction,
            m.stroke_violations,
            m.pose_limit_violations,
            m.max_false_rotation_rate_deg_s,
            m.max_piston_speed,
            m.non_finite_outputs,
            m.fallbacks,
            m.tick_us.p50,
            m.tick_us.p99,
            m.tick_us.max
        );
    }
    std::fs::write(path, s).map_err(|e| format!("cannot write {}: {e}", path.display()).into())
}

/// `washout compare`.
pub fn main(args: CompareArgs) -> Result<(), AppError> {
    if args.modes.is_empty() {
        return Err("--modes: give at least one of classical, mpc".into());
    }
    let files = scenario_files(&args.scenarios, args.library.as_deref())?;
    let setup = CompareSetup {
        platform: args.files.platform(),
        config: args.files.config(),
        jobs: args.jobs,
        preview: args.preview,
    };
    let rows = run_all(&files, &args.modes, &setup, true)?;
    print!("{}", format_table(&rows));
    if let Some(p) = &args.json {
        let json = serde_json::to_string_pretty(&rows).map_err(|source| AppError::Json {
            path: p.clone(),
            source,
        })?;
        std::fs::write(p, json + "\n").map_err(|e| AppError::io("write", p, e))?;
        println!("wrote {}", p.display());
    }
    if let Some(p) = &args.csv {
        write_csv(p, &rows)?;
        println!("wrote {}", p.display());
    }
    Ok(())
}
