//! `robotd robots`: the robots in the data root.

use clap::Args;
use robotd::robot::{available_robots, load_robot};

use super::{Context, Failure, bad_input, print_json};

/// Arguments of `robotd robots`.
#[derive(Debug, Args)]
pub struct RobotsArgs {
    /// Print JSON: an array of robots on one line.
    #[arg(long)]
    pub json: bool,
}

/// Runs `robotd robots`.
pub fn run(ctx: &Context, a: &RobotsArgs) -> Result<u8, Failure> {
    let data = &ctx.data;
    let mut rows = Vec::new();
    for name in available_robots(&data.robots()) {
        let spec = load_robot(&data.robots(), &name).map_err(bad_input)?;
        rows.push(serde_json::json!({
            "name": spec.name,
            "dof": spec.dof_count(),
            "mass_kg": (spec.model.total_mass() * 1000.0).round() / 1000.0,
            "link": match spec.link { robotd::robot::LinkSpec::Can { .. } => "can", _ => "controller" },
            "default_fidelity": spec.default_fidelity.name(),
            "camera": format!("{}x{}{}", spec.camera.width, spec.camera.height, if spec.camera.depth { " RGB-D" } else { "" }),
            "description": spec.description,
        }));
    }
    if rows.is_empty() {
        return Err(bad_input(format!(
            "no robots in {} (set --data or ROBOTD_DATA)",
            data.robots().display()
        )));
    }
    if a.json {
        print_json(&rows)?;
    } else {
        outln!(
            "{:<10} {:>4} {:>7}  {:<10} {:<14} {:<12} description",
            "robot",
            "dof",
            "mass",
            "link",
            "fidelity",
            "camera"
        );
        for r in rows {
            outln!(
                "{:<10} {:>4} {:>5.1}kg  {:<10} {:<14} {:<12} {}",
                r["name"].as_str().unwrap_or(""),
                r["dof"],
                r["mass_kg"].as_f64().unwrap_or(0.0),
                r["link"].as_str().unwrap_or(""),
                r["default_fidelity"].as_str().unwrap_or(""),
                r["camera"].as_str().unwrap_or(""),
                r["description"].as_str().unwrap_or("")
            );
        }
    }
    Ok(0)
}
