//! `robotd teach`: recommendations `s1,s2,s3,s4,behaviour` update the behaviour selector's link
//! strengths (iOA eq. 5), which persist in the state directory.

use std::io::BufRead;
use std::path::{Path, PathBuf};

use clap::Args;
use robotd::reasoning::{Behaviour, BehaviourSelector, Situation};

use super::state::{links_path, selector};
use super::{ConfigArgs, Context, EXIT_BAD_INPUT, Failure, bad_input, print_json};

/// Arguments of `robotd teach`.
#[derive(Debug, Args)]
#[command(
    after_help = "Example:\n  printf '1.5,1.0,0.6,0,approach\\n0.3,0.05,0.6,0,grasp\\n' | robotd teach\n\n\
    Each line is a situation (Table 1's s1..s4) and the behaviour a person recommends in it \
    (a name or b1..b8); `#` starts a comment. The link strengths are saved atomically."
)]
pub struct TeachArgs {
    /// Recommendations file ("-" or absent: stdin).
    #[arg(long, value_name = "FILE")]
    pub file: Option<PathBuf>,
    #[command(flatten)]
    pub cfg: ConfigArgs,
    /// Print JSON.
    #[arg(long)]
    pub json: bool,
}

/// One recommendation: a situation and the behaviour a person recommends in it.
pub fn parse_recommendation(line: &str) -> Result<Option<(Situation, Behaviour)>, String> {
    let line = line.split('#').next().unwrap_or("").trim();
    if line.is_empty() {
        return Ok(None);
    }
    let fields: Vec<&str> = line.split(',').map(str::trim).collect();
    if fields.len() != 5 {
        return Err(format!(
            "expected s1,s2,s3,s4,behaviour; got {} fields",
            fields.len()
        ));
    }
    let mut s = [0.0; 4];
    for (j, f) in fields[..4].iter().enumerate() {
        s[j] = f
            .parse::<f64>()
            .map_err(|_| format!("s{} = '{f}' is not a number", j + 1))?;
        if !s[j].is_finite() {
            return Err(format!("s{} = '{f}' is not a finite number", j + 1));
        }
    }
    let b = Behaviour::parse(fields[4]).ok_or_else(|| {
        let names: Vec<&str> = Behaviour::ALL.iter().map(|b| b.name()).collect();
        format!(
            "unknown behaviour '{}'; behaviours: {} (or b1..b8)",
            fields[4],
            names.join(", ")
        )
    })?;
    Ok(Some((s, b)))
}

/// Runs `robotd teach`.
pub fn run(ctx: &Context, a: &TeachArgs) -> Result<u8, Failure> {
    let config = &a.cfg.load()?;
    let (state, file, json) = (&ctx.state, a.file.as_deref(), a.json);
    let _held = ctx.hold_state()?;
    let (name, reader): (String, Box<dyn BufRead>) = match file {
        Some(p) if p != Path::new("-") => {
            robotd::persist::check_regular(p, robotd::persist::MAX_TEXT_BYTES)
                .map_err(|e| bad_input(format!("{}: {e}", p.display())))?;
            let f =
                std::fs::File::open(p).map_err(|e| bad_input(format!("{}: {e}", p.display())))?;
            (
                p.display().to_string(),
                Box::new(std::io::BufReader::new(f)),
            )
        }
        _ => (
            "stdin".into(),
            Box::new(std::io::BufReader::new(std::io::stdin())),
        ),
    };
    let mut recs = Vec::new();
    for (i, line) in reader.lines().enumerate() {
        let line = line.map_err(|e| bad_input(format!("{name}: {e}")))?;
        if let Some(r) =
            parse_recommendation(&line).map_err(|e| bad_input(format!("{name}:{}: {e}", i + 1)))?
        {
            recs.push(r);
        }
    }
    if recs.is_empty() {
        return Err(bad_input(format!(
            "{name}: no recommendations (lines of s1,s2,s3,s4,behaviour)"
        )));
    }
    let (mut sel, before_total) = selector(config, state)?;
    let agree = |sel: &BehaviourSelector| {
        recs.iter()
            .filter(|(s, b)| sel.select(s, &Behaviour::ALL).ok() == Some(*b))
            .count()
    };
    let before = agree(&sel);
    for (s, b) in &recs {
        sel.recommend(s, *b).map_err(bad_input)?;
    }
    let after = agree(&sel);
    let total = before_total + recs.len() as u64;
    let path = links_path(state);
    sel.links().save(&path, total).map_err(|e| Failure {
        code: EXIT_BAD_INPUT,
        message: format!("cannot save the link strengths: {e}"),
    })?;
    if json {
        print_json(&serde_json::json!({
            "recommendations": recs.len(),
            "total_recommendations": total,
            "agreement_before": before as f64 / recs.len() as f64,
            "agreement_after": after as f64 / recs.len() as f64,
            "links": sel.links().rows(),
            "links_raw": sel.links().raw_rows(),
            "saved": path,
        }))?;
    } else {
        outln!(
            "learned {} recommendations ({} in all); the selector agreed with {} of them before, {} after",
            recs.len(),
            total,
            before,
            after
        );
        outln!(
            "link strengths (eq. 5; normalised as eq. 4 uses them) saved to {}",
            path.display()
        );
        for b in Behaviour::ALL {
            let l = sel.links().row(b);
            outln!(
                "  b{} {:<12} {:.5} {:.5} {:.5} {:.5}",
                b.index() + 1,
                b.name(),
                l[0],
                l[1],
                l[2],
                l[3]
            );
        }
    }
    Ok(0)
}
