//! `robotd learn`, `robotd memory show|recall` and `robotd art cluster`.

use std::path::Path;

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use robotd::config::Config;
use robotd::memory::demo::load_demonstration;
use robotd::memory::procedural::memory_object;
use robotd::memory::store::{load_procedural, save_procedural};
use robotd::memory::{ChannelParams, FusionArt, Norm};
use robotd::paths::DataRoot;
use robotd::task::{available_tasks, load_task};

use super::{Failure, bad_input};

/// `robotd learn --task T` (or every task with a demonstration).
pub fn learn(
    config: &Config,
    data: &DataRoot,
    state: &Path,
    task: Option<&str>,
    json: bool,
) -> Result<u8, Failure> {
    let names: Vec<String> = match task {
        Some(t) => vec![t.to_owned()],
        None => available_tasks(&data.tasks())
            .into_iter()
            .filter(|n| load_task(&data.tasks(), n).is_ok_and(|t| t.demonstration.is_some()))
            .collect(),
    };
    let mut memory = load_procedural(state, &config.memory.procedural).map_err(bad_input)?;
    let mut reports = Vec::new();
    for name in &names {
        let t = load_task(&data.tasks(), name).map_err(bad_input)?;
        let path = t.demonstration.ok_or_else(|| {
            bad_input(format!(
                "task '{name}' has no demonstration (add demonstration = \"demos/{name}.csv\")"
            ))
        })?;
        let demo = load_demonstration(&path).map_err(bad_input)?;
        let r = memory
            .learn(name, &demo)
            .map_err(|e| bad_input(format!("{name}: {e}")))?;
        tracing::info!(
            "learned '{name}': {} situations, task node {}",
            r.situations,
            r.task_node
        );
        reports.push((name.clone(), r));
    }
    let saved = save_procedural(state, &memory).map_err(|e| Failure {
        code: super::EXIT_BAD_INPUT,
        message: e,
    })?;
    if json {
        let v: Vec<_> = reports
            .iter()
            .map(|(n, r)| {
                serde_json::json!({
                    "task": n,
                    "task_node": r.task_node,
                    "new_task": r.new_task,
                    "sequence": r.sequence.iter().map(|&j| memory.procedure(j)).collect::<Vec<_>>(),
                    "new_procedures": r.new_procedures,
                    "situations": r.situations,
                })
            })
            .collect();
        println!(
            "{}",
            serde_json::json!({ "learned": v, "procedures": memory.f2().len(), "tasks": memory.tasks().len(), "saved": saved })
        );
    } else {
        for (n, r) in &reports {
            let seq: Vec<String> = r
                .sequence
                .iter()
                .map(|&j| {
                    let p = memory.procedure(j);
                    format!("{} {} -> {} (F2 {j})", p.action, p.moving, p.aimed)
                })
                .collect();
            println!(
                "{n}: {} situations -> task node F3 {}{}; {} new procedures; sequence: {}",
                r.situations,
                r.task_node,
                if r.new_task { " (new)" } else { "" },
                r.new_procedures,
                seq.join(", ")
            );
        }
        println!(
            "memory: {} procedures, {} tasks; saved to {}",
            memory.f2().len(),
            memory.tasks().len(),
            saved.display()
        );
    }
    Ok(0)
}

/// `robotd memory show`.
pub fn show(config: &Config, state: &Path, json: bool) -> Result<u8, Failure> {
    let memory = load_procedural(state, &config.memory.procedural).map_err(bad_input)?;
    if json {
        let procs: Vec<_> = (0..memory.f2().len())
            .map(|j| serde_json::json!({ "procedure": memory.procedure(j), "weights": memory.f2().node(j) }))
            .collect();
        println!(
            "{}",
            serde_json::json!({ "procedures": procs, "tasks": memory.tasks() })
        );
        return Ok(0);
    }
    println!("F2 procedures ({}):", memory.f2().len());
    for j in 0..memory.f2().len() {
        let p = memory.procedure(j);
        let w = memory.f2().node(j);
        let fmt = |v: &[f64]| {
            v.iter()
                .map(|x| format!("{x:.3}"))
                .collect::<Vec<_>>()
                .join(" ")
        };
        println!("  F2 {j:>3}: {} {} -> {}", p.action, p.moving, p.aimed);
        println!("          relative position w = [{}]", fmt(&w[2]));
        println!("          inclination w       = [{}]", fmt(&w[3]));
    }
    println!("F3 tasks ({}):", memory.tasks().len());
    for (i, t) in memory.tasks().iter().enumerate() {
        let seq: Vec<String> = t
            .sequence
            .iter()
            .map(|&j| format!("{} ({j})", memory.procedure(j).action))
            .collect();
        println!("  F3 {i}: {} : {}", t.names.join(", "), seq.join(" -> "));
    }
    Ok(0)
}

/// `robotd memory recall --task T`: perceives the task's scene (objects placed with the seed)
/// and recalls the most adequate task and its procedures.
pub fn recall(
    config: &Config,
    data: &DataRoot,
    state: &Path,
    task: &str,
    seed: u64,
    json: bool,
) -> Result<u8, Failure> {
    let memory = load_procedural(state, &config.memory.procedural).map_err(bad_input)?;
    let t = load_task(&data.tasks(), task).map_err(bad_input)?;
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    // Until perception exists, the scene's objects are what is perceived (placement drawn from
    // the seed as the simulation places them).
    let perceived: Vec<(String, [f64; 3])> = t
        .scene
        .objects
        .iter()
        .map(|o| {
            let j = o.jitter;
            let (dx, dy) = if j > 0.0 {
                (rng.random_range(-j..=j), rng.random_range(-j..=j))
            } else {
                (0.0, 0.0)
            };
            (
                o.class.clone(),
                [o.position[0] + dx, o.position[1] + dy, o.position[2]],
            )
        })
        .collect();
    let classes: Vec<&str> = perceived.iter().map(|(c, _)| c.as_str()).collect();
    let r = memory.recall(&classes);
    if json {
        println!(
            "{}",
            serde_json::json!({ "perceived": perceived, "recall": r })
        );
    } else {
        let objs: Vec<String> = classes
            .iter()
            .map(|c| memory_object(c).to_string())
            .collect();
        println!("perceived: {}", objs.join(", "));
        match &r {
            Some(r) => {
                println!(
                    "recalled task: {} (F3 {}, T = {:.3})",
                    r.task, r.task_node, r.choice
                );
                for (i, p) in r.procedures.iter().enumerate() {
                    println!(
                        "  {}. {} the {} ({} the {})",
                        i + 1,
                        p.action,
                        p.moving,
                        if p.action == "grasp" { "for" } else { "toward" },
                        p.aimed
                    );
                }
            }
            None => println!("no task in memory fits what is perceived"),
        }
    }
    Ok(if r.is_some() {
        0
    } else {
        super::EXIT_TASK_FAILED
    })
}

/// The options of `robotd art cluster`.
pub struct ClusterArgs<'a> {
    pub input: &'a Path,
    pub channels: Option<Vec<usize>>,
    pub gamma: Option<Vec<f64>>,
    pub rho: Vec<f64>,
    pub alpha: f64,
    pub beta: f64,
    pub norm: Norm,
    pub complement: bool,
    pub normalize: bool,
}

/// `robotd art cluster`: one category index per row on stdout, a summary on stderr.
pub fn cluster(a: &ClusterArgs) -> Result<u8, Failure> {
    let name = a.input.display().to_string();
    let mut rdr = csv::ReaderBuilder::new()
        .has_headers(false)
        .from_path(a.input)
        .map_err(|e| bad_input(format!("{name}: {e}")))?;
    let mut rows: Vec<Vec<f64>> = Vec::new();
    for (i, rec) in rdr.records().enumerate() {
        let rec = rec.map_err(|e| bad_input(format!("{name}: {e}")))?;
        let parsed: Result<Vec<f64>, _> = rec.iter().map(|f| f.trim().parse::<f64>()).collect();
        match parsed {
            Ok(v) => rows.push(v),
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
            for r in &mut rows {
                r[c] = if hi > lo {
                    (r[c] - lo) / (hi - lo)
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
            complement: a.complement,
            alpha: a.alpha,
            gamma: gamma[i],
            rho: rho[i],
            beta: a.beta,
        })
        .collect();
    let mut art = FusionArt::new(channels, a.norm).map_err(|e| bad_input(format!("art: {e}")))?;
    let mut counts: Vec<usize> = Vec::new();
    let mut out = String::new();
    for r in &rows {
        let mut input = Vec::with_capacity(k);
        let mut at = 0;
        for &s in &sizes {
            input.push(r[at..at + s].to_vec());
            at += s;
        }
        let res = art.learn(&input).map_err(bad_input)?;
        if res.node == counts.len() {
            counts.push(0);
        }
        counts[res.node] += 1;
        out.push_str(&format!("{}\n", res.node));
    }
    print!("{out}");
    eprintln!(
        "{} rows, {} categories; rows per category: {:?}",
        rows.len(),
        counts.len(),
        counts
    );
    Ok(0)
}
