//! `pgae gae`: the estimators on a CSV file, as a table.

use super::InputError;
use anyhow::{Context, Result};
use clap::Args;
use pgae::gae::{self, Bootstrap, Columns, GaeParams};
use std::io::{Read, Write};
use std::path::PathBuf;

#[derive(Debug, Args)]
pub struct GaeArgs {
    /// Discount factor γ in [0, 1].
    #[arg(long, default_value_t = 0.99)]
    pub gamma: f32,
    /// GAE λ in [0, 1] (`--lambda` is the older spelling).
    #[arg(long, alias = "lambda", default_value_t = 0.95)]
    pub gae_lambda: f32,
    /// Rollout length T: the number of steps in each window.
    #[arg(long, short = 'T', default_value_t = 128)]
    pub horizon: usize,
    /// Partial parameter ε (1 ≤ ε ≤ T): train on the first ε steps of a window and carry the
    /// rest into the next. Defaults to T (plain PPO).
    #[arg(long, short = 'e')]
    pub partial: Option<usize>,
    /// What the last step of a window bootstraps from when its episode goes on: `value`
    /// (r + γV(s') − V(s), CleanRL/SB3) or `zero` (r − V(s), paper Eq. 12).
    #[arg(long, default_value_t = Bootstrap::Value)]
    pub bootstrap: Bootstrap,
    /// CSV with header `reward,value,next_value,terminated,truncated` (booleans as 0/1 or
    /// true/false), one row per step of one environment in time order; `-` or nothing reads
    /// standard input.
    pub input: Option<PathBuf>,
}

const COLUMNS: [&str; 5] = ["reward", "value", "next_value", "terminated", "truncated"];

fn parse_bool(s: &str) -> Option<bool> {
    match s.trim().to_ascii_lowercase().as_str() {
        "1" | "true" => Some(true),
        "0" | "false" => Some(false),
        _ => None,
    }
}

/// Reads the CSV; every problem is an [`InputError`] naming the line.
pub fn read_csv(reader: impl Read) -> Result<Columns> {
    let mut rdr = csv::ReaderBuilder::new()
        .trim(csv::Trim::All)
        .from_reader(reader);
    let header = rdr
        .headers()
        .map_err(|e| InputError(format!("line 1: cannot read the CSV header: {e}")))?
        .clone();
    let mut idx = [0usize; 5];
    for (k, name) in COLUMNS.iter().enumerate() {
        idx[k] = header.iter().position(|h| h == *name).ok_or_else(|| {
            InputError(format!(
                "line 1: missing column `{name}`; the header must contain {}",
                COLUMNS.join(",")
            ))
        })?;
    }
    let mut cols = Columns::default();
    for rec in rdr.records() {
        let rec = rec.map_err(|e| {
            let line = e.position().map(|p| p.line()).unwrap_or(0);
            InputError(format!("line {line}: {e}"))
        })?;
        let line = rec.position().map(|p| p.line()).unwrap_or(0);
        let field = |k: usize| rec.get(idx[k]).unwrap_or("");
        let num = |k: usize| -> Result<f32, InputError> {
            let s = field(k);
            let x: f32 = s.parse().map_err(|_| {
                InputError(format!(
                    "line {line}: column `{}`: `{s}` is not a number",
                    COLUMNS[k]
                ))
            })?;
            if !x.is_finite() {
                return Err(InputError(format!(
                    "line {line}: column `{}`: `{s}` is not finite; rewards and values must be finite numbers",
                    COLUMNS[k]
                )));
            }
            Ok(x)
        };
        let flag = |k: usize| -> Result<bool, InputError> {
            let s = field(k);
            parse_bool(s).ok_or_else(|| {
                InputError(format!(
                    "line {line}: column `{}`: `{s}` is not a boolean (use 0/1 or true/false)",
                    COLUMNS[k]
                ))
            })
        };
        cols.reward.push(num(0)?);
        cols.value.push(num(1)?);
        cols.next_value.push(num(2)?);
        cols.terminated.push(flag(3)?);
        cols.truncated.push(flag(4)?);
    }
    Ok(cols)
}

fn cell(x: Option<f32>) -> String {
    x.map(|v| v.to_string()).unwrap_or_default()
}

pub fn run(args: GaeArgs) -> Result<()> {
    let params = GaeParams::new(args.gamma, args.gae_lambda, args.bootstrap)?;
    let partial = args.partial.unwrap_or(args.horizon);
    gae::validate_partial(args.horizon, partial)?;
    let cols = match &args.input {
        None => read_csv(std::io::stdin().lock())?,
        Some(p) if p.as_os_str() == "-" => read_csv(std::io::stdin().lock())?,
        Some(p) => {
            let f = std::fs::File::open(p)
                .map_err(|e| InputError(format!("cannot open {}: {e}", p.display())))?;
            read_csv(std::io::BufReader::new(f))?
        }
    };
    if cols.reward.len() < args.horizon {
        tracing::warn!(
            "the input has {} steps, fewer than T = {}: no window is complete, no step is used",
            cols.reward.len(),
            args.horizon
        );
    }
    let reports = gae::analyze(&params, &cols.steps(), args.horizon, partial)?;
    let stdout = std::io::stdout();
    let mut out = std::io::BufWriter::new(stdout.lock());
    writeln!(
        out,
        "t,window_start,used,truncated_advantage,full_advantage,bias,return"
    )
    .context("writing to stdout")?;
    for r in &reports {
        writeln!(
            out,
            "{},{},{},{},{},{},{}",
            r.t,
            r.window_start.map(|s| s.to_string()).unwrap_or_default(),
            r.used as u8,
            cell(r.truncated_advantage),
            cell(r.full_advantage),
            cell(r.bias),
            cell(r.ret)
        )
        .context("writing to stdout")?;
    }
    out.flush().context("writing to stdout")?;
    Ok(())
}
