//! `robotd doc-mot`, `robotd behaviors explain` and `robotd teach`: the tools to tune and teach
//! iOA's behaviour selection.

use std::io::BufRead;
use std::path::{Path, PathBuf};

use robotd::config::Config;
use robotd::reasoning::{
    Behaviour, BehaviourSelector, LambdaMeasure, LinkMatrix, Situation, integrate,
};

use super::{Failure, bad_input};

/// The link strengths' file in the state directory.
pub fn links_path(state: &Path) -> PathBuf {
    state.join("reasoning").join("links.json")
}

/// `robotd doc-mot`.
pub fn doc_mot(densities: &[f64], values: &[f64], json: bool) -> Result<u8, Failure> {
    let m = LambdaMeasure::new(densities).map_err(|e| bad_input(format!("--densities: {e}")))?;
    let r = integrate(&m, values).map_err(|e| bad_input(format!("--values: {e}")))?;
    let sets: Vec<Vec<String>> = (0..r.order.len())
        .map(|j| {
            r.order[j..]
                .iter()
                .map(|&i| format!("s{}", i + 1))
                .collect()
        })
        .collect();
    if json {
        let nested: Vec<_> = sets
            .iter()
            .zip(&r.nested)
            .zip(&r.order)
            .map(|((set, g), &i)| serde_json::json!({ "set": set, "g": g, "value": values[i] }))
            .collect();
        println!(
            "{}",
            serde_json::json!({
                "lambda": m.lambda(),
                "densities": densities,
                "nested": nested,
                "choquet": r.choquet,
                "sugeno": r.sugeno,
            })
        );
    } else {
        println!("lambda = {:.9}", m.lambda());
        println!("nested sets S_j, criteria by increasing value:");
        for (j, ((set, g), &i)) in sets.iter().zip(&r.nested).zip(&r.order).enumerate() {
            println!(
                "  S{} = {{{}}}  g = {:.6}  (h of s{} = {})",
                j + 1,
                set.join(", "),
                g,
                i + 1,
                values[i]
            );
        }
        println!("Choquet integral = {:.9}", r.choquet);
        println!("Sugeno integral  = {:.9}", r.sugeno);
    }
    Ok(0)
}

fn selector(config: &Config, state: &Path) -> Result<(BehaviourSelector, u64), Failure> {
    let (links, n) = LinkMatrix::load_or_new(&links_path(state)).map_err(bad_input)?;
    let s = BehaviourSelector::new(&config.reasoning, links).map_err(bad_input)?;
    Ok((s, n))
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

/// `robotd behaviors explain`.
pub fn explain(
    config: &Config,
    state: &Path,
    situation: &[f64],
    procedure: Option<&str>,
    json: bool,
) -> Result<u8, Failure> {
    let s: Situation = situation.try_into().map_err(|_| {
        bad_input(format!(
            "--situation: expected 4 numbers s1,s2,s3,s4, got {}",
            situation.len()
        ))
    })?;
    let (sel, taught) = selector(config, state)?;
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
        println!(
            "{}",
            serde_json::json!({
                "situation": e.situation,
                "clamped": e.clamped,
                "lambda": sel.measure().lambda(),
                "recommendations_learned": taught,
                "scores": scores,
                "winner": e.winner.name(),
            })
        );
    } else {
        println!(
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
        println!(
            "lambda = {:.6}; link strengths from {taught} recommendations",
            sel.measure().lambda()
        );
        println!(
            "{:<4} {:<12} {:>28}   {:>10}",
            "", "behaviour", "h(s1)  h(s2)  h(s3)  h(s4)", "E(b)"
        );
        for (b, h, v) in &e.scores {
            println!(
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
            "unknown behaviour '{}'; behaviours: {} (or b1..b7)",
            fields[4],
            names.join(", ")
        )
    })?;
    Ok(Some((s, b)))
}

/// `robotd teach`.
pub fn teach(
    config: &Config,
    state: &Path,
    file: Option<&Path>,
    json: bool,
) -> Result<u8, Failure> {
    let (name, reader): (String, Box<dyn BufRead>) = match file {
        Some(p) if p != Path::new("-") => {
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
        code: super::EXIT_BAD_INPUT,
        message: format!("cannot save the link strengths: {e}"),
    })?;
    if json {
        println!(
            "{}",
            serde_json::json!({
                "recommendations": recs.len(),
                "total_recommendations": total,
                "agreement_before": before as f64 / recs.len() as f64,
                "agreement_after": after as f64 / recs.len() as f64,
                "links": sel.links().rows(),
                "links_raw": sel.links().raw_rows(),
                "saved": path,
            })
        );
    } else {
        println!(
            "learned {} recommendations ({} in all); the selector agreed with {} of them before, {} after",
            recs.len(),
            total,
            before,
            after
        );
        println!(
            "link strengths (eq. 5; normalised as eq. 4 uses them) saved to {}",
            path.display()
        );
        for b in Behaviour::ALL {
            let l = sel.links().row(b);
            println!(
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
