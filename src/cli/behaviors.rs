//! `robotd behaviors explain`: every behaviour's evaluation E(b) in a situation (iOA Table 1's
//! s1..s4, eq. 4 over the taught link strengths), and the winner.

use clap::{Args, Subcommand};
use robotd::config::Config;
use robotd::reasoning::{Behaviour, Situation};

use super::state::selector;
use super::{ConfigArgs, Context, Failure, bad_input, finite, print_json};

/// Arguments of `robotd behaviors`.
#[derive(Debug, Args)]
pub struct BehaviorsArgs {
    #[command(subcommand)]
    pub command: BehaviorsCommand,
}

/// The subcommands of `robotd behaviors`.
#[derive(Debug, Subcommand)]
pub enum BehaviorsCommand {
    /// Every behaviour's evaluation E(b) in a situation (Table 1's s1..s4), and the winner.
    #[command(
        after_help = "Example:\n  robotd behaviors explain --situation 1.2,0.8,0.5,10 --procedure grasp"
    )]
    Explain(ExplainArgs),
}

/// Arguments of `robotd behaviors explain`.
#[derive(Debug, Args)]
pub struct ExplainArgs {
    /// s1,s2,s3,s4: distances in m (body, hand, object to its target), orientation difference
    /// in degrees.
    #[arg(
        long,
        value_delimiter = ',',
        allow_negative_numbers = true,
        value_parser = finite,
        required = true
    )]
    pub situation: Vec<f64>,
    /// Only the behaviours that serve this procedure (grasp, move, tilt, put-down, push-down,
    /// pour).
    #[arg(long)]
    pub procedure: Option<String>,
    #[command(flatten)]
    pub cfg: ConfigArgs,
    /// Print JSON.
    #[arg(long)]
    pub json: bool,
}

fn candidates(config: &Config, procedure: Option<&str>) -> Result<Vec<Behaviour>, Failure> {
    match procedure {
        None => Ok(Behaviour::ALL.to_vec()),
        Some(p) => config
            .reasoning
            .procedure(p)
            .map(|p| p.candidates.clone())
            .ok_or_else(|| {
                let known: Vec<&str> = config
                    .reasoning
                    .procedures
                    .iter()
                    .map(|p| p.action.as_str())
                    .collect();
                bad_input(format!(
                    "--procedure {p}: unknown; known procedures: {}",
                    known.join(", ")
                ))
            }),
    }
}

/// Runs `robotd behaviors`.
pub fn run(ctx: &Context, a: &BehaviorsArgs) -> Result<u8, Failure> {
    match &a.command {
        BehaviorsCommand::Explain(e) => explain(ctx, e),
    }
}

/// `robotd behaviors explain`.
fn explain(ctx: &Context, a: &ExplainArgs) -> Result<u8, Failure> {
    let config = &a.cfg.load()?;
    let (situation, procedure, json) = (&a.situation[..], a.procedure.as_deref(), a.json);
    let s: Situation = situation.try_into().map_err(|_| {
        bad_input(format!(
            "--situation: expected 4 numbers s1,s2,s3,s4, got {}",
            situation.len()
        ))
    })?;
    let (sel, taught) = selector(config, &ctx.state)?;
    let cands = candidates(config, procedure)?;
    let e = sel
        .evaluate(&s, &cands)
        .map_err(|e| bad_input(format!("--situation: {e}")))?;
    for c in &e.clamped {
        tracing::warn!(
            "{} = {} is outside Table 1's range: clamped to {}",
            c.input,
            c.given,
            c.used
        );
    }
    if json {
        let scores: Vec<_> = e
            .scores
            .iter()
            .map(|(b, h, v)| {
                serde_json::json!({
                    "behaviour": b.name(),
                    "label": format!("b{}", b.index() + 1),
                    "h": h,
                    "l": sel.links().row(*b),
                    "evaluation": v,
                })
            })
            .collect();
        print_json(&serde_json::json!({
            "situation": e.situation,
            "clamped": e.clamped,
            "lambda": sel.measure().lambda(),
            "recommendations_learned": taught,
            "scores": scores,
            "winner": e.winner.name(),
        }))?;
    } else {
        outln!(
            "situation: s1 = {} m, s2 = {} m, s3 = {} m, s4 = {} deg{}",
            e.situation[0],
            e.situation[1],
            e.situation[2],
            e.situation[3],
            if e.clamped.is_empty() {
                ""
            } else {
                " (clamped into Table 1's ranges)"
            }
        );
        outln!(
            "lambda = {:.6}; link strengths from {taught} recommendations",
            sel.measure().lambda()
        );
        outln!(
            "{:<4} {:<12} {:>28}   {:>10}",
            "",
            "behaviour",
            "h(s1)  h(s2)  h(s3)  h(s4)",
            "E(b)"
        );
        for (b, h, v) in &e.scores {
            outln!(
                "{:<4} {:<12} {:>6.3} {:>6.3} {:>6.3} {:>6.3}   {:>10.6}{}",
                format!("b{}", b.index() + 1),
                b.name(),
                h[0],
                h[1],
                h[2],
                h[3],
                v,
                if *b == e.winner { "  <- selected" } else { "" }
            );
        }
    }
    Ok(0)
}
