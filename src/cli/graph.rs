//! `robotd graph`: a pipeline's nodes, their rates and the topics between them, as text or as
//! Graphviz dot.

use std::fmt::Write;

use clap::Args;
use robotd::run::load_pipeline;
use robotd::runtime::{Graph, Rate};

use super::{Context, Failure, bad_input};

/// Arguments of `robotd graph`.
#[derive(Debug, Args)]
#[command(after_help = "Examples:\n  robotd graph --pipeline ioa\n  \
    robotd graph --pipeline crr --dot | dot -Tpng -o crr.png\n\n\
    A pipeline is pipelines/<name>.toml (whose name = is its stem, with exactly one body node): topics (a message type, sensor or command, logged or \
    not, delayed or not) and nodes (a kind, a rate, and the topics bound to its ports). It is \
    checked as it loads; an error names the file, the node and the topic, and exits 2.\n\n\
    The tools that close one loop over a body run pipelines built into robotd: controller \
    (walk, demo), reach (servo reach, experiment --embodied) and joint-limits (servo \
    experiment). `--pipeline controller` shows them; the data directory holds none.")]
pub struct GraphArgs {
    /// The pipeline (ioa, crr, posture: the files in pipelines/; controller, reach,
    /// joint-limits: built in).
    #[arg(long, value_name = "NAME")]
    pub pipeline: String,
    /// Print Graphviz dot instead of text.
    #[arg(long, conflicts_with = "json")]
    pub dot: bool,
    /// Print JSON (nodes with kind, rate and ports; topics with type and kind).
    #[arg(long)]
    pub json: bool,
}

/// Runs `robotd graph`.
pub fn run(ctx: &Context, a: &GraphArgs) -> Result<u8, Failure> {
    let built_in = robotd::run::builtin::find(&a.pipeline);
    let g = match built_in {
        Some(b) => b.graph(),
        None => load_pipeline(&ctx.data, &a.pipeline),
    }
    .map_err(|e| bad_input(format!("graph: {e}")))?;
    let run_by = built_in.map(|b| b.run_by);
    let out = if a.dot {
        dot(&g)
    } else if a.json {
        let mut j = json(&g);
        j["built_in"] = serde_json::json!(built_in.is_some());
        j["run_by"] = serde_json::json!(run_by);
        format!("{j}\n")
    } else {
        let mut t = text(&g);
        if let Some(by) = run_by {
            t.insert_str(
                0,
                &format!("built into robotd, not read from the data directory; run by {by}\n"),
            );
        }
        t
    };
    out!("{out}");
    Ok(0)
}

fn ports(g: &Graph, n: usize, input: bool) -> Vec<(&'static str, &str)> {
    let d = &g.nodes[n];
    let (spec, bound) = if input {
        (d.spec.inputs, &d.inputs)
    } else {
        (d.spec.outputs, &d.outputs)
    };
    spec.iter()
        .zip(bound)
        .filter_map(|(p, t)| Some((p.name, g.topics[(*t)?].name.as_str())))
        .collect()
}

fn rate(r: Rate) -> &'static str {
    r.name()
}

/// The graph as text: nodes in the order they run, then the topics.
pub fn text(g: &Graph) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "pipeline {}: {}", g.name, g.about);
    let _ = writeln!(s, "nodes, in the order they run within a tick:");
    for &i in &g.order {
        let d = &g.nodes[i];
        let _ = writeln!(s, "  {} ({}, rate {})", d.name, d.spec.kind, rate(d.rate));
        for (p, t) in ports(g, i, true) {
            let _ = writeln!(s, "    <- {p:<10} {t}");
        }
        for (p, t) in ports(g, i, false) {
            let _ = writeln!(s, "    -> {p:<10} {t}");
        }
    }
    let _ = writeln!(s, "topics:");
    for t in &g.topics {
        let kind = match t.kind {
            robotd::runtime::TopicKind::Sensor => "sensor",
            robotd::runtime::TopicKind::Command => "command",
        };
        let mut flags = vec![kind];
        if t.log {
            flags.push("logged");
        }
        if t.delay {
            flags.push("delayed");
        }
        let _ = writeln!(
            s,
            "  {:<16} {:<14} {:<24} {}",
            t.name,
            t.ty,
            flags.join(", "),
            t.about
        );
    }
    s
}

fn quote(s: &str) -> String {
    let escaped = s
        .replace('\\', "\\\\")
        .replace('"', "\\\"")
        .replace('\n', "\\n");
    format!("\"{escaped}\"")
}

/// The graph as Graphviz dot: nodes as boxes, topics as edges from each publisher to each
/// reader (a topic nobody reads ends in a point).
pub fn dot(g: &Graph) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "digraph {} {{", quote(&g.name));
    let _ = writeln!(s, "  label={}; labelloc=t; rankdir=LR;", quote(&g.about));
    let _ = writeln!(
        s,
        "  node [shape=box, style=rounded, fontname=\"DejaVu Sans\"];"
    );
    let _ = writeln!(s, "  edge [fontname=\"DejaVu Sans\", fontsize=10];");
    for d in &g.nodes {
        let _ = writeln!(
            s,
            "  {} [label={}];",
            quote(&d.name),
            quote(&format!("{}\n{} @ {}", d.name, d.spec.kind, rate(d.rate)))
        );
    }
    for (ti, t) in g.topics.iter().enumerate() {
        let writers: Vec<&str> = g
            .nodes
            .iter()
            .filter(|n| n.outputs.contains(&Some(ti)))
            .map(|n| n.name.as_str())
            .collect();
        let readers: Vec<&str> = g
            .nodes
            .iter()
            .filter(|n| n.inputs.contains(&Some(ti)))
            .map(|n| n.name.as_str())
            .collect();
        let label = quote(&format!("{} ({})", t.name, t.ty));
        let style = if t.delay { ", style=dashed" } else { "" };
        for w in &writers {
            if readers.is_empty() {
                let sink = format!("{}-out", t.name);
                let _ = writeln!(s, "  {} [shape=point, label=\"\"];", quote(&sink));
                let _ = writeln!(
                    s,
                    "  {} -> {} [label={label}{style}];",
                    quote(w),
                    quote(&sink)
                );
            }
            for r in &readers {
                let _ = writeln!(s, "  {} -> {} [label={label}{style}];", quote(w), quote(r));
            }
        }
    }
    let _ = writeln!(s, "}}");
    s
}

fn json(g: &Graph) -> serde_json::Value {
    serde_json::json!({
        "name": g.name,
        "about": g.about,
        "order": g.order.iter().map(|&i| g.nodes[i].name.clone()).collect::<Vec<_>>(),
        "nodes": g.nodes.iter().enumerate().map(|(i, d)| serde_json::json!({
            "name": d.name,
            "kind": d.spec.kind,
            "rate": rate(d.rate),
            "inputs": ports(g, i, true).into_iter().collect::<std::collections::BTreeMap<_, _>>(),
            "outputs": ports(g, i, false).into_iter().collect::<std::collections::BTreeMap<_, _>>(),
        })).collect::<Vec<_>>(),
        "topics": g.topics.iter().map(|t| serde_json::json!({
            "name": t.name,
            "type": t.ty.name(),
            "kind": match t.kind { robotd::runtime::TopicKind::Sensor => "sensor", robotd::runtime::TopicKind::Command => "command" },
            "log": t.log,
            "delay": t.delay,
        })).collect::<Vec<_>>(),
    })
}
