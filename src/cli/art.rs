//! `robotd art cluster`: a (fusion) ART clustering the rows of a CSV, the tool to tune vigilance
//! and learning rates on one's own data.

use std::path::PathBuf;

use clap::{Args, Subcommand, ValueEnum};
use robotd::memory::{ChannelParams, FusionArt, Norm};

use super::{Context, Failure, bad_input, finite};

/// Arguments of `robotd art`.
#[derive(Debug, Args)]
pub struct ArtArgs {
    #[command(subcommand)]
    pub command: ArtCommand,
}

/// The subcommands of `robotd art`.
#[derive(Debug, Subcommand)]
pub enum ArtCommand {
    /// Cluster the rows of a CSV (values in [0, 1]) with a (fusion) ART: stdout gets each row's
    /// 0-based category in order of creation, stderr a summary.
    #[command(
        after_help = "Example:\n  robotd art cluster --input data.csv --channels 2,3 --rho 0.8 --alpha 0.01 --beta 1"
    )]
    Cluster(ClusterArgs),
}

/// Arguments of `robotd art cluster`.
#[derive(Debug, Args)]
pub struct ClusterArgs {
    /// The CSV file (a first row that is not numbers is taken as a header).
    #[arg(long, value_name = "F.csv")]
    pub input: PathBuf,
    /// Channel sizes, adding up to the row width (default: one channel).
    #[arg(long, value_delimiter = ',')]
    pub channels: Option<Vec<usize>>,
    /// Contribution of each channel (sum 1; default equal).
    #[arg(long, value_delimiter = ',', allow_negative_numbers = true,
        value_parser = finite)]
    pub gamma: Option<Vec<f64>>,
    /// Vigilance: one value, or one per channel.
    #[arg(
        long,
        value_delimiter = ',',
        allow_negative_numbers = true,
        value_parser = finite,
        required = true
    )]
    pub rho: Vec<f64>,
    /// Choice parameter alpha.
    #[arg(long, allow_negative_numbers = true)]
    pub alpha: f64,
    /// Learning rate beta.
    #[arg(long, allow_negative_numbers = true)]
    pub beta: f64,
    /// Norm: l1 (fuzzy ART) or paper / l2 (iOA's).
    #[arg(long, value_enum, default_value_t = NormArg::L1)]
    pub norm: NormArg,
    /// Complement coding.
    #[arg(long, value_enum, default_value_t = OnOff::On)]
    pub complement: OnOff,
    /// Min-max normalise every column into [0, 1] first.
    #[arg(long)]
    pub normalize: bool,
}

/// The choice and match norm.
#[derive(Debug, Clone, Copy, ValueEnum)]
pub enum NormArg {
    /// Standard fuzzy ART (L1).
    L1,
    /// iOA's: Euclidean norm of the element-wise minimum (also accepted as l2).
    #[value(alias = "l2")]
    Paper,
}

/// A switch.
#[derive(Debug, Clone, Copy, ValueEnum)]
pub enum OnOff {
    /// On.
    On,
    /// Off.
    Off,
}

/// Runs `robotd art`.
pub fn run(_ctx: &Context, a: &ArtArgs) -> Result<u8, Failure> {
    match &a.command {
        ArtCommand::Cluster(c) => cluster(c),
    }
}

/// `robotd art cluster`: one category index per row on stdout, a summary on stderr.
fn cluster(a: &ClusterArgs) -> Result<u8, Failure> {
    let norm = match a.norm {
        NormArg::L1 => Norm::L1,
        NormArg::Paper => Norm::Paper,
    };
    let complement = matches!(a.complement, OnOff::On);
    let name = a.input.display().to_string();
    let text =
        robotd::persist::read_text(&a.input).map_err(|e| bad_input(format!("{name}: {e}")))?;
    let mut rdr = csv::ReaderBuilder::new()
        .has_headers(false)
        .from_reader(text.as_bytes());
    let mut rows: Vec<Vec<f64>> = Vec::new();
    for (i, rec) in rdr.records().enumerate() {
        let rec = rec.map_err(|e| bad_input(format!("{name}: {e}")))?;
        let parsed: Result<Vec<f64>, _> = rec.iter().map(|f| f.trim().parse::<f64>()).collect();
        match parsed {
            Ok(v) if v.iter().all(|x| x.is_finite()) => rows.push(v),
            Ok(v) => {
                let col = v.iter().position(|x| !x.is_finite()).unwrap_or(0);
                return Err(bad_input(format!(
                    "{name}: row {}, column {}: '{}' is not a finite number",
                    i + 1,
                    col + 1,
                    rec[col].trim()
                )));
            }
            // A first row that is not numbers is a header.
            Err(_) if i == 0 => continue,
            Err(_) => {
                let col = rec
                    .iter()
                    .position(|f| f.trim().parse::<f64>().is_err())
                    .unwrap_or(0);
                return Err(bad_input(format!(
                    "{name}: row {}, column {}: '{}' is not a number",
                    i + 1,
                    col + 1,
                    &rec[col]
                )));
            }
        }
    }
    if rows.is_empty() {
        return Err(bad_input(format!("{name}: no rows")));
    }
    let width = rows[0].len();
    if let Some((i, r)) = rows.iter().enumerate().find(|(_, r)| r.len() != width) {
        return Err(bad_input(format!(
            "{name}: row {} has {} values, the first has {width}",
            i + 1,
            r.len()
        )));
    }
    if a.normalize {
        for c in 0..width {
            let (lo, hi) = rows
                .iter()
                .fold((f64::MAX, f64::MIN), |(l, h), r| (l.min(r[c]), h.max(r[c])));
            // Halved first: the range of values near f64::MAX would overflow to infinity.
            let span = hi * 0.5 - lo * 0.5;
            for r in &mut rows {
                r[c] = if span > 0.0 {
                    ((r[c] * 0.5 - lo * 0.5) / span).clamp(0.0, 1.0)
                } else {
                    0.0
                };
            }
        }
    } else if let Some((i, c, v)) = rows.iter().enumerate().find_map(|(i, r)| {
        r.iter()
            .position(|v| !(0.0..=1.0).contains(v))
            .map(|c| (i, c, r[c]))
    }) {
        return Err(bad_input(format!(
            "{name}: row {}, column {}: {v} is outside [0, 1] (use --normalize for min-max scaling)",
            i + 1,
            c + 1
        )));
    }
    let sizes = a.channels.clone().unwrap_or_else(|| vec![width]);
    if sizes.iter().sum::<usize>() != width || sizes.contains(&0) {
        return Err(bad_input(format!(
            "--channels {sizes:?} add up to {}, but rows have {width} values",
            sizes.iter().sum::<usize>()
        )));
    }
    let k = sizes.len();
    let gamma = a.gamma.clone().unwrap_or_else(|| vec![1.0 / k as f64; k]);
    let per = |v: &[f64], what: &str| -> Result<Vec<f64>, Failure> {
        match v.len() {
            1 => Ok(vec![v[0]; k]),
            n if n == k => Ok(v.to_vec()),
            n => Err(bad_input(format!("--{what}: {n} values for {k} channels"))),
        }
    };
    let rho = per(&a.rho, "rho")?;
    if gamma.len() != k {
        return Err(bad_input(format!(
            "--gamma: {} values for {k} channels",
            gamma.len()
        )));
    }
    let channels = (0..k)
        .map(|i| ChannelParams {
            size: sizes[i],
            complement,
            alpha: a.alpha,
            gamma: gamma[i],
            rho: rho[i],
            beta: a.beta,
        })
        .collect();
    let mut art = FusionArt::new(channels, norm).map_err(|e| bad_input(format!("art: {e}")))?;
    let mut counts: Vec<usize> = Vec::new();
    let mut out = String::new();
    // A signal ends the clustering after the row under way; the rows done are printed.
    let interrupt = super::interrupt()?;
    let mut done = 0;
    for (i, r) in rows.iter().enumerate() {
        if interrupt.signal().is_some() {
            break;
        }
        let mut input = Vec::with_capacity(k);
        let mut at = 0;
        for &s in &sizes {
            input.push(r[at..at + s].to_vec());
            at += s;
        }
        let res = art
            .learn(&input)
            .map_err(|e| bad_input(format!("{name}: row {}: {e}", i + 1)))?;
        if res.node == counts.len() {
            counts.push(0);
        }
        counts[res.node] += 1;
        out.push_str(&format!("{}\n", res.node));
        done += 1;
    }
    out!("{out}");
    eprintln!(
        "{done} rows, {} categories; rows per category: {:?}",
        counts.len(),
        counts
    );
    if let Some(sig) = interrupt.signal() {
        let what = format!("after {done} of {} rows", rows.len());
        return Ok(super::stopped_by("art cluster", sig, &what));
    }
    Ok(0)
}
