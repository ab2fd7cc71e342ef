//! Where a lockstep run's wall time went, by the stages of the iOA loop (render, perceive,
//! recall, select, plan and act, gaze, physics), from each node's measured time and the
//! simulator's own. Measured, so it differs from run to run: it is in the report, never in the
//! event log.

use serde::Serialize;

use crate::hardware::SimWallTimes;
use crate::runtime::Graph;

/// One stage's wall time.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StageTime {
    /// The stage.
    pub stage: String,
    /// Wall time (s).
    pub wall_s: f64,
    /// Its share of the run's wall time.
    pub share: f64,
    /// The nodes (or the simulator's part) it is measured on.
    pub from: Vec<String>,
}

/// The stage a node of `kind` belongs to.
fn stage_of(kind: &str) -> &str {
    match kind {
        "table-perception" | "object-tracker" => "perceive",
        "procedural-memory" => "recall",
        "situation" | "doc-mot" => "select",
        "behaviour-generation" => "plan and act",
        "gaze" => "gaze",
        other => other,
    }
}

/// The stages of a run of `graph` that took `wall_s` in all, its nodes `node_wall_s` each (in
/// the graph's order) and the simulator `sim`: the body node's time is split into the
/// simulator's rendering and physics and the rest (the CAN bus and the motor loops, and with
/// a `remote` body, in another process, the network's round trips); what no node took is the
/// executor's (routing, scoring, the event log). Largest first.
pub fn stages(
    graph: &Graph,
    node_wall_s: &[f64],
    sim: SimWallTimes,
    wall_s: f64,
    remote: bool,
) -> Vec<StageTime> {
    let mut out: Vec<StageTime> = Vec::new();
    let mut add =
        |stage: &str, wall: f64, from: String| match out.iter_mut().find(|s| s.stage == stage) {
            Some(s) => {
                s.wall_s += wall;
                s.from.push(from);
            }
            None => out.push(StageTime {
                stage: stage.to_string(),
                wall_s: wall,
                share: 0.0,
                from: vec![from],
            }),
        };
    let mut in_nodes = 0.0;
    for (d, &w) in graph.nodes.iter().zip(node_wall_s) {
        in_nodes += w;
        if d.spec.kind == "body" {
            add("render", sim.render_s, "simulator: camera".into());
            add(
                "physics",
                sim.physics_s,
                "simulator: actuators and rapier".into(),
            );
            let rest = (w - sim.render_s - sim.physics_s).max(0.0);
            let stage = if remote {
                "network, CAN bus and motor loops"
            } else {
                "CAN bus and motor loops"
            };
            add(stage, rest, d.name.clone());
        } else {
            add(stage_of(d.spec.kind), w, d.name.clone());
        }
    }
    add(
        "executor, scoring and log",
        (wall_s - in_nodes).max(0.0),
        "run harness".into(),
    );
    for s in &mut out {
        s.share = if wall_s > 0.0 { s.wall_s / wall_s } else { 0.0 };
    }
    out.sort_by(|a, b| b.wall_s.total_cmp(&a.wall_s));
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_body_is_split_into_render_physics_and_the_bus_and_the_rest_is_the_executors() {
        let data = crate::paths::DataRoot::at(env!("CARGO_MANIFEST_DIR"));
        let graph = crate::run::load_pipeline(&data, "ioa").unwrap();
        // Every node 1 s, the body 10 s of which the simulator rendered 4 and stepped 3.
        let walls: Vec<f64> = graph
            .nodes
            .iter()
            .map(|d| if d.spec.kind == "body" { 10.0 } else { 1.0 })
            .collect();
        let total: f64 = walls.iter().sum::<f64>() + 2.0;
        let sim = SimWallTimes {
            render_s: 4.0,
            physics_s: 3.0,
        };
        let s = stages(&graph, &walls, sim, total, false);
        let of = |name: &str| s.iter().find(|x| x.stage == name).unwrap().wall_s;
        assert_eq!(of("render"), 4.0);
        assert_eq!(of("physics"), 3.0);
        assert_eq!(of("CAN bus and motor loops"), 3.0);
        assert_eq!(of("perceive"), 2.0, "perception and the tracker");
        assert_eq!(of("select"), 2.0, "the situation and DoC-MoT");
        assert_eq!(of("recall"), 1.0);
        assert_eq!(of("executor, scoring and log"), 2.0);
        let shares: f64 = s.iter().map(|x| x.share).sum();
        assert!((shares - 1.0).abs() < 1e-12);
        assert!(s.windows(2).all(|w| w[0].wall_s >= w[1].wall_s));
        // With the body in another process, its rest includes the network.
        let s = stages(&graph, &walls, sim, total, true);
        assert!(s.iter().all(|x| x.stage != "CAN bus and motor loops"));
        let of = |name: &str| s.iter().find(|x| x.stage == name).unwrap().wall_s;
        assert_eq!(of("network, CAN bus and motor loops"), 3.0);
    }
}
