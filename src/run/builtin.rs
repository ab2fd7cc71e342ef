//! The pipelines built into the binary: the tools that close one loop over a body (`robotd
//! walk`, `robotd demo`, `robotd servo`, anytime execution) run these, never a file of the
//! data directory. `robotd graph --pipeline NAME` shows them as it shows the data files.

use crate::runtime::{Graph, GraphError};

/// A pipeline built into the binary.
#[derive(Debug, Clone, Copy)]
pub struct BuiltIn {
    /// Its name (`robotd graph --pipeline NAME`).
    pub name: &'static str,
    /// The commands that run it.
    pub run_by: &'static str,
    graph: fn() -> Result<Graph, GraphError>,
}

impl BuiltIn {
    /// The checked graph.
    pub fn graph(&self) -> Result<Graph, GraphError> {
        (self.graph)()
    }
}

/// Every built-in pipeline.
pub const BUILT_IN: [BuiltIn; 3] = [
    BuiltIn {
        name: "controller",
        run_by: "robotd walk, robotd demo and anytime execution",
        graph: crate::runtime::drive::controller_pipeline,
    },
    BuiltIn {
        name: "reach",
        run_by: "robotd servo reach and the embodied experiments (robotd experiment --embodied)",
        graph: || crate::crr::servo::servo_pipeline(true),
    },
    BuiltIn {
        name: "joint-limits",
        run_by: "robotd servo experiment (the joint-limit experiment)",
        graph: || crate::crr::servo::servo_pipeline(false),
    },
];

/// Says, on the log, that `tool` runs the built-in pipeline `name` (not a data file).
pub fn announce(tool: &str, name: &str) {
    tracing::info!(
        "{tool} runs the pipeline '{name}' built into robotd, not a file of the data directory \
         (robotd graph --pipeline {name} shows it)"
    );
}

/// The built-in pipeline called `name`.
pub fn find(name: &str) -> Option<&'static BuiltIn> {
    BUILT_IN.iter().find(|b| b.name == name)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_built_in_pipeline_loads_with_one_body() {
        for b in &BUILT_IN {
            let g = b.graph().unwrap_or_else(|e| panic!("{}: {e}", b.name));
            assert_eq!(g.name, b.name);
            assert_eq!(g.nodes.iter().filter(|n| n.spec.kind == "body").count(), 1);
        }
        assert!(find("ioa").is_none());
    }
}
