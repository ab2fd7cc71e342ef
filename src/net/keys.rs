//! The key expressions of one robot's topics. A watcher subscribes to `robotd/<robot>/**`.
//!
//! - `robotd/<robot>/<topic>`: a message of the pipeline's topic `<topic>` that crosses the
//!   seam (joint commands and hand commands from the brain; joint states, camera frames, audio,
//!   grip, base pose and faults from the body), named as the pipeline file names it.
//! - `robotd/<robot>/ctl/brain`: the brain's control stream (hello, step requests, the end).
//! - `robotd/<robot>/ctl/body`: the body's (welcome, step replies, the verdict).
//! - Both control streams carry a heartbeat every link cycle.

/// The keys of one robot.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Keys {
    prefix: String,
}

/// Which side of the seam a control stream is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Side {
    /// The process that runs the cognitive nodes and drives the tick.
    Brain,
    /// The process that owns the robot (today the simulation).
    Body,
}

impl Side {
    /// The other side.
    pub fn peer(self) -> Side {
        match self {
            Side::Brain => Side::Body,
            Side::Body => Side::Brain,
        }
    }

    /// Its name in keys and messages.
    pub fn name(self) -> &'static str {
        match self {
            Side::Brain => "brain",
            Side::Body => "body",
        }
    }
}

impl Keys {
    /// The keys of `robot` (a robot file's name: lower case, digits and dashes).
    pub fn new(robot: &str) -> Self {
        Self {
            prefix: format!("robotd/{robot}"),
        }
    }

    /// Every key of the robot, for a subscriber.
    pub fn all(&self) -> String {
        format!("{}/**", self.prefix)
    }

    /// The key of topic `topic`.
    pub fn topic(&self, topic: &str) -> String {
        format!("{}/{topic}", self.prefix)
    }

    /// The control stream of `side`.
    pub fn control(&self, side: Side) -> String {
        format!("{}/ctl/{}", self.prefix, side.name())
    }

    /// What a received key is: a control stream, a topic, or neither of this robot's.
    pub fn classify<'k>(&self, key: &'k str) -> KeyKind<'k> {
        let Some(rest) = key
            .strip_prefix(self.prefix.as_str())
            .and_then(|r| r.strip_prefix('/'))
        else {
            return KeyKind::Foreign;
        };
        match rest {
            "ctl/brain" => KeyKind::Control(Side::Brain),
            "ctl/body" => KeyKind::Control(Side::Body),
            t if !t.contains('/') && !t.is_empty() => KeyKind::Topic(t),
            _ => KeyKind::Foreign,
        }
    }
}

/// What a key names.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum KeyKind<'k> {
    /// A side's control stream.
    Control(Side),
    /// A topic, by name.
    Topic(&'k str),
    /// Something else (another robot's key, or a key robotd does not use).
    Foreign,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keys_classify_as_they_were_made() {
        let k = Keys::new("mybot-ksr");
        assert_eq!(k.topic("joint_states"), "robotd/mybot-ksr/joint_states");
        assert_eq!(
            k.classify(&k.topic("joint_states")),
            KeyKind::Topic("joint_states")
        );
        assert_eq!(
            k.classify(&k.control(Side::Brain)),
            KeyKind::Control(Side::Brain)
        );
        assert_eq!(k.classify("robotd/tx40/joint_states"), KeyKind::Foreign);
        assert_eq!(k.classify("robotd/mybot-ksr/a/b"), KeyKind::Foreign);
        assert_eq!(k.classify("robotd/mybot-ksr"), KeyKind::Foreign);
    }
}
