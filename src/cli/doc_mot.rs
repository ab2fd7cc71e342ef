//! `robotd doc-mot`: the lambda fuzzy measure and the fuzzy integrals of given densities and
//! values (iOA eq. 4), the tool to tune degrees of consideration.

use clap::Args;
use robotd::reasoning::{LambdaMeasure, integrate};

use super::{Context, Failure, bad_input, finite, print_json};

/// Arguments of `robotd doc-mot`.
#[derive(Debug, Args)]
#[command(
    after_help = "Example:\n  robotd doc-mot --densities 0.35,0.3,0.2,0.25 --values 1,0.8,0,0.2"
)]
pub struct DocMotArgs {
    /// Singleton densities g1,...,gn, each in [0, 1].
    #[arg(
        long,
        value_delimiter = ',',
        allow_negative_numbers = true,
        value_parser = finite,
        required = true
    )]
    pub densities: Vec<f64>,
    /// Partial evaluations h1,...,hn, one per density, each in [0, 1].
    #[arg(
        long,
        value_delimiter = ',',
        allow_negative_numbers = true,
        value_parser = finite,
        required = true
    )]
    pub values: Vec<f64>,
    /// Print JSON (keys lambda, nested, choquet, sugeno).
    #[arg(long)]
    pub json: bool,
}

/// Runs `robotd doc-mot`.
pub fn run(_ctx: &Context, a: &DocMotArgs) -> Result<u8, Failure> {
    let (densities, values, json) = (&a.densities[..], &a.values[..], a.json);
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
        print_json(&serde_json::json!({
            "lambda": m.lambda(),
            "densities": densities,
            "nested": nested,
            "choquet": r.choquet,
            "sugeno": r.sugeno,
        }))?;
    } else {
        outln!("lambda = {:.9}", m.lambda());
        outln!("nested sets S_j, criteria by increasing value:");
        for (j, ((set, g), &i)) in sets.iter().zip(&r.nested).zip(&r.order).enumerate() {
            outln!(
                "  S{} = {{{}}}  g = {:.6}  (h of s{} = {})",
                j + 1,
                set.join(", "),
                g,
                i + 1,
                values[i]
            );
        }
        outln!("Choquet integral = {:.9}", r.choquet);
        outln!("Sugeno integral  = {:.9}", r.sugeno);
    }
    Ok(0)
}
