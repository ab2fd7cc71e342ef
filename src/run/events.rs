//! The event log of a run: one JSON object per line, in simulated time, with nothing from the
//! wall clock, so that a lockstep run with a seed gives the same bytes every time.

use serde::Serialize;

use crate::msg::Msg;

/// An append-only JSON-lines log.
#[derive(Debug, Default, Clone)]
pub struct EventLog {
    buf: Vec<u8>,
    count: usize,
}

#[derive(Serialize)]
struct Line<'a, T: Serialize> {
    t_us: u64,
    event: &'a str,
    #[serde(flatten)]
    body: T,
}

impl EventLog {
    /// Appends an event of kind `event` at `t_us` with fields from `body` (a struct or map).
    pub fn push<T: Serialize>(&mut self, t_us: u64, event: &str, body: T) {
        let line = Line { t_us, event, body };
        // Serialising plain data into a Vec cannot fail.
        serde_json::to_writer(&mut self.buf, &line).expect("events serialise");
        self.buf.push(b'\n');
        self.count += 1;
    }

    /// Appends a message published on `topic` at `t_us`: `{"t_us":..,"event":"<topic>",
    /// "type":"<message type>","msg":{..}}`, the same line [`EventLog::push`] writes for a
    /// [`Msg`], without its generic path.
    pub fn push_msg(&mut self, t_us: u64, topic: &str, msg: &Msg) {
        use std::io::Write;
        let _ = write!(self.buf, "{{\"t_us\":{t_us},\"event\":");
        // Writing plain data into a Vec cannot fail.
        serde_json::to_writer(&mut self.buf, topic).expect("names serialise");
        let _ = write!(self.buf, ",\"type\":\"{}\",\"msg\":", msg.ty().name());
        msg.write_body(&mut self.buf).expect("messages serialise");
        self.buf.extend_from_slice(b"}\n");
        self.count += 1;
    }

    /// Appends every event of `other`.
    pub fn append(&mut self, other: &EventLog) {
        self.buf.extend_from_slice(&other.buf);
        self.count += other.count;
    }

    /// The log's bytes.
    pub fn bytes(&self) -> &[u8] {
        &self.buf
    }

    /// Number of events.
    pub fn len(&self) -> usize {
        self.count
    }

    /// Whether the log is empty.
    pub fn is_empty(&self) -> bool {
        self.count == 0
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::msg::{JointCommand, JointTarget};

    #[test]
    fn a_message_line_is_what_the_generic_path_writes() {
        let m: Msg = JointCommand {
            targets: vec![Some(JointTarget::Position(0.25)), None],
        }
        .into();
        let mut fast = EventLog::default();
        fast.push_msg(500, "joint_commands", &m);
        let mut slow = EventLog::default();
        slow.push(500, "joint_commands", &m);
        assert_eq!(fast.bytes(), slow.bytes());
        assert_eq!(fast.len(), 1);
    }
}
