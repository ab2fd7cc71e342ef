//! The vocabulary of behaviour selection: the situational information of Table 1 (s1..s4) and
//! the primitive behaviours of Table 2 (b1..b7), with push down (b8), shared by DoC-MoT,
//! link-strength learning and sequencing. Table 2 is "an example of primitive behaviors";
//! section 2.2's behaviours {grasp, move, tilt, put down, push down, pour} name one it lacks,
//! push down (the toast's lever), which robotd adds as b8. (Put down is the put-down
//! procedure's move: a move that sets the object down and lets go.)

use serde::{Deserialize, Serialize};

/// Number of situational inputs (Table 1).
pub const SITUATIONS: usize = 4;

/// The situational information of Table 1: name, meaning, unit and range.
pub const SITUATION_INFO: [(&str, &str, &str, f64, f64); SITUATIONS] = [
    (
        "s1",
        "distance between the robot's upper body and the target object",
        "m",
        0.0,
        5.0,
    ),
    (
        "s2",
        "distance between the robot's hand and the target object",
        "m",
        0.0,
        5.0,
    ),
    (
        "s3",
        "distance between the current and target positions of the grasping object",
        "m",
        0.0,
        5.0,
    ),
    (
        "s4",
        "difference between the current and target orientation of the grasping object",
        "deg",
        0.0,
        360.0,
    ),
];

/// The primitive behaviours of Table 2.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Deserialize, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Behaviour {
    /// b1
    LookAround,
    /// b2
    Approach,
    /// b3
    BendBody,
    /// b4
    Grasp,
    /// b5
    Move,
    /// b6
    Tilt,
    /// b7
    Pour,
    /// b8: push down (section 2.2's behaviours, not in Table 2's example).
    PushDown,
}

impl Behaviour {
    /// b1 to b8 in order.
    pub const ALL: [Behaviour; 8] = [
        Behaviour::LookAround,
        Behaviour::Approach,
        Behaviour::BendBody,
        Behaviour::Grasp,
        Behaviour::Move,
        Behaviour::Tilt,
        Behaviour::Pour,
        Behaviour::PushDown,
    ];

    /// The behaviours of the paper's Table 2, b1 to b7.
    pub const TABLE_2: usize = 7;

    /// Index 0..8 (b1 is 0).
    pub fn index(self) -> usize {
        self as usize
    }

    /// The name used in files and on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Behaviour::LookAround => "look-around",
            Behaviour::Approach => "approach",
            Behaviour::BendBody => "bend-body",
            Behaviour::Grasp => "grasp",
            Behaviour::Move => "move",
            Behaviour::Tilt => "tilt",
            Behaviour::Pour => "pour",
            Behaviour::PushDown => "push-down",
        }
    }

    /// Parses a name ("grasp") or a paper label ("b4").
    pub fn parse(s: &str) -> Option<Behaviour> {
        let s = s.trim();
        Behaviour::ALL.into_iter().find(|b| {
            b.name().eq_ignore_ascii_case(s)
                || format!("b{}", b.index() + 1).eq_ignore_ascii_case(s)
        })
    }
}

/// Situational information s1..s4 in Table 1's units.
pub type Situation = [f64; SITUATIONS];
