//! A node of the world beside the body, as a node of the brain's graph when the body is
//! another process: CRR's simulated experimenter, which reads and moves the simulation, runs in
//! the body's process ([`crate::net::WorldNode`]). This proxy stands in its place in the
//! brain's graph. When the executor would run the node, the proxy sends what arrived on the
//! node's inputs and asks the body to make the same call at the same tick. It then publishes
//! what the node published, and passes on the node's request to end the run.
//!
//! The body's proxy never steps past a tick at which this node runs: the node runs on a loop,
//! and the executor's lookahead ends the body's stretch before the loop fires. So the world
//! sees the node's acts at the tick it would in one process.

use super::node::{Io, Node, NodeError};
use super::remote_body::{SharedLink, exchange, expect_sent, net, unexpected};
use crate::net::{NodeCall, Payload, StopAsk};

/// The brain's proxy of a world node run by the body's process.
pub struct RemoteWorldNode {
    /// The node's name in the graph (the body's process knows it by it).
    name: String,
    link: SharedLink,
    /// The topic bound to each input port, and to each output port.
    inputs: Vec<Option<String>>,
    outputs: Vec<Option<String>>,
}

impl RemoteWorldNode {
    /// The proxy of node `name` over `link`, its ports bound to `inputs` and `outputs`
    /// (topic names).
    pub fn new(
        name: String,
        link: SharedLink,
        inputs: Vec<Option<String>>,
        outputs: Vec<Option<String>>,
    ) -> Self {
        Self {
            name,
            link,
            inputs,
            outputs,
        }
    }

    fn call(&mut self, io: &mut Io<'_>, call: NodeCall) -> Result<(), NodeError> {
        {
            let link = self
                .link
                .lock()
                .map_err(|_| NodeError("the link's lock was poisoned by a panic".into()))?;
            for (port, topic) in self.inputs.iter().enumerate() {
                let news = io.take_news(port);
                if let Some(topic) = topic {
                    for m in news {
                        link.publish(topic, &m).map_err(net)?;
                    }
                }
            }
        }
        let ask = Payload::Run {
            node: self.name.clone(),
            call,
            tick: io.tick().index,
        };
        let (msgs, answer, faults) =
            exchange(&self.link, &self.inputs, &self.outputs, ask, io.now().us())?;
        let Payload::Ran { sent, stop, failed } = answer else {
            return Err(unexpected("ran", &answer));
        };
        if let Some(why) = failed {
            return Err(NodeError(format!("in the body's process: {why}")));
        }
        expect_sent("run", sent, msgs.len())?;
        // The node has no fault port: what could not be read is said in the log.
        for f in faults {
            tracing::warn!(node = %self.name, fault = ?f.fault, "dropped a message from the network");
        }
        for (port, m) in msgs {
            io.publish(port, m);
        }
        match stop {
            Some(StopAsk {
                why,
                complete: true,
            }) => io.complete(why),
            Some(StopAsk { why, .. }) => io.request_stop(why),
            None => {}
        }
        Ok(())
    }
}

impl Node for RemoteWorldNode {
    fn start(&mut self, io: &mut Io<'_>) -> Result<(), NodeError> {
        self.call(io, NodeCall::Start)
    }

    fn process(&mut self, io: &mut Io<'_>) -> Result<(), NodeError> {
        self.call(io, NodeCall::Process)
    }

    fn stop(&mut self, io: &mut Io<'_>) -> Result<(), NodeError> {
        self.call(io, NodeCall::Stop)
    }
}
