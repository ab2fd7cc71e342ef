//! The executor's own cost in lockstep: per node activation, and per message published,
//! delivered and taken. Two trivial nodes at the 0.5 ms DSP rate; one iteration is one tick.
//!
//! `cargo bench --bench runtime`

use std::path::Path;

use criterion::{Criterion, criterion_group, criterion_main};
use robotd::clock::{LoopKind, Schedule};
use robotd::msg::{JointCommand, JointTarget, MsgType};
use robotd::runtime::{Graph, Io, Lockstep, Node, NodeError, NodeSpec, Port};

const TALKER: NodeSpec = NodeSpec {
    kind: "talker",
    about: "publishes one small command per activation (or nothing)",
    inputs: &[],
    outputs: &[Port::new("out", MsgType::JointCommand)],
};

const LISTENER: NodeSpec = NodeSpec {
    kind: "listener",
    about: "takes every command",
    inputs: &[Port::new("commands", MsgType::JointCommand)],
    outputs: &[],
};

struct Talker(bool);
impl Node for Talker {
    fn process(&mut self, io: &mut Io<'_>) -> Result<(), NodeError> {
        if self.0 {
            io.publish(
                0,
                JointCommand {
                    targets: vec![Some(JointTarget::Position(0.1))],
                },
            );
        }
        Ok(())
    }
}

struct Listener;
impl Node for Listener {
    fn process(&mut self, io: &mut Io<'_>) -> Result<(), NodeError> {
        while io.pop::<JointCommand>(0).is_some() {}
        Ok(())
    }
}

fn executor(talk: bool, listener: bool) -> Lockstep<'static> {
    let mut text = String::from(
        "name = \"bench\"\n[topics.c]\ntype = \"JointCommand\"\nkind = \"command\"\n\
         [[nodes]]\nname = \"talker\"\nkind = \"talker\"\nrate = \"dsp\"\n",
    );
    let mut nodes: Vec<Box<dyn Node>> = vec![Box::new(Talker(talk))];
    if talk {
        text.push_str("outputs = { out = \"c\" }\n");
    }
    if listener {
        text.push_str("[[nodes]]\nname = \"listener\"\nkind = \"listener\"\nrate = \"dsp\"\n");
        if talk {
            text.push_str("inputs = { commands = \"c\" }\n");
        }
        nodes.push(Box::new(Listener));
    }
    let specs = |k: &str| [TALKER, LISTENER].into_iter().find(|s| s.kind == k);
    let mut g = Graph::parse(
        Path::new("bench.toml"),
        &text,
        &specs,
        &["talker", "listener"],
    )
    .expect("the bench graph is valid");
    let loops = [(LoopKind::Dsp, 500)];
    g.check_rates(&loops, LoopKind::Dsp).expect("rates");
    let mut e = Lockstep::new(g, Schedule::new(500, &loops), nodes);
    e.start().expect("starts");
    e
}

fn bench(c: &mut Criterion) {
    let mut one = executor(false, false);
    c.bench_function("lockstep tick, one idle node (per activation)", |b| {
        b.iter(|| one.tick().expect("ticks"))
    });
    let mut two = executor(false, true);
    c.bench_function("lockstep tick, two idle nodes", |b| {
        b.iter(|| two.tick().expect("ticks"))
    });
    let mut talk = executor(true, true);
    c.bench_function("lockstep tick, two nodes and one message", |b| {
        b.iter(|| talk.tick().expect("ticks"))
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
