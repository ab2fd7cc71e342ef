//! The fixed-point codec of robotd's CAN protocol.
//!
//! | frame   | identifier              | data |
//! |---------|-------------------------|------|
//! | SYNC    | 0x080                   | 1 byte: cycle counter mod 256 |
//! | command | 0x100 + 4 node + k      | 1 byte mode mask (bit i: joint i is a velocity target), then up to 3 targets as i16 |
//! | state   | 0x400 + 4 node + k      | up to 2 joints: position i16, velocity i16 |
//!
//! Positions are in units of 2^-13 rad (range +-4 rad, resolution 0.12 mrad), velocities in
//! 2^-10 rad/s (range +-32 rad/s). Integers are little-endian. Commands have lower identifiers
//! than states, so they win arbitration.

use super::frame::CanFrame;

/// Identifier of the SYNC frame that opens each cycle.
pub const SYNC_ID: u16 = 0x080;
/// First command-frame identifier.
pub const CMD_BASE_ID: u16 = 0x100;
/// First state-frame identifier.
pub const STATE_BASE_ID: u16 = 0x400;
/// Joint targets per command frame.
pub const JOINTS_PER_COMMAND_FRAME: usize = 3;
/// Joint states per state frame.
pub const JOINTS_PER_STATE_FRAME: usize = 2;
/// Joints a node may drive (four state frames).
pub const MAX_JOINTS_PER_NODE: usize = 8;
/// Position resolution (rad per count).
pub const POS_LSB: f64 = 1.0 / 8192.0;
/// Largest encodable position magnitude (rad).
pub const POS_RANGE: f64 = i16::MAX as f64 * POS_LSB;
/// Velocity resolution (rad/s per count).
pub const VEL_LSB: f64 = 1.0 / 1024.0;

fn to_fixed(v: f64, lsb: f64) -> i16 {
    // Saturates: an out-of-range value is sent as the extreme, never wrapped.
    (v / lsb)
        .round()
        .clamp(f64::from(i16::MIN), f64::from(i16::MAX)) as i16
}

/// A joint target as sent on the bus.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum WireTarget {
    /// Position (rad).
    Position(f64),
    /// Velocity (rad/s).
    Velocity(f64),
}

/// Encodes the targets of one node's joints (in the node's joint order) into command frames.
pub fn command_frames(node: u8, targets: &[WireTarget]) -> Vec<CanFrame> {
    targets
        .chunks(JOINTS_PER_COMMAND_FRAME)
        .enumerate()
        .map(|(k, chunk)| {
            let mut data = vec![0u8];
            for (i, t) in chunk.iter().enumerate() {
                let raw = match *t {
                    WireTarget::Position(p) => to_fixed(p, POS_LSB),
                    WireTarget::Velocity(v) => {
                        data[0] |= 1 << i;
                        to_fixed(v, VEL_LSB)
                    }
                };
                data.extend_from_slice(&raw.to_le_bytes());
            }
            CanFrame::new(CMD_BASE_ID + 4 * u16::from(node) + k as u16, &data)
                .expect("node ids are validated to 1..=63 and payloads are at most 7 bytes")
        })
        .collect()
}

/// Decodes a command frame: the index of its first joint within the node and the targets.
/// Returns `None` for a frame that is not a well-formed command.
pub fn decode_command(frame: &CanFrame) -> Option<(u8, usize, Vec<WireTarget>)> {
    let id = frame.id();
    if !(CMD_BASE_ID..CMD_BASE_ID + 0x100).contains(&id) {
        return None;
    }
    let node = ((id - CMD_BASE_ID) / 4) as u8;
    let k = usize::from((id - CMD_BASE_ID) % 4);
    let d = frame.data();
    if d.is_empty() || !(d.len() - 1).is_multiple_of(2) {
        return None;
    }
    let mask = d[0];
    let targets = d[1..]
        .chunks(2)
        .enumerate()
        .map(|(i, b)| {
            let raw = f64::from(i16::from_le_bytes([b[0], b[1]]));
            if mask & (1 << i) != 0 {
                WireTarget::Velocity(raw * VEL_LSB)
            } else {
                WireTarget::Position(raw * POS_LSB)
            }
        })
        .collect();
    Some((node, k * JOINTS_PER_COMMAND_FRAME, targets))
}

/// Encodes one node's joint states (position, velocity) into state frames.
pub fn state_frames(node: u8, states: &[(f64, f64)]) -> Vec<CanFrame> {
    states
        .chunks(JOINTS_PER_STATE_FRAME)
        .enumerate()
        .map(|(k, chunk)| {
            let mut data = Vec::with_capacity(8);
            for &(p, v) in chunk {
                data.extend_from_slice(&to_fixed(p, POS_LSB).to_le_bytes());
                data.extend_from_slice(&to_fixed(v, VEL_LSB).to_le_bytes());
            }
            CanFrame::new(STATE_BASE_ID + 4 * u16::from(node) + k as u16, &data)
                .expect("node ids are validated to 1..=63 and payloads are at most 8 bytes")
        })
        .collect()
}

/// A decoded state frame: node, index of its first joint within the node, and (position,
/// velocity) per joint.
pub type DecodedStates = (u8, usize, Vec<(f64, f64)>);

/// Decodes a state frame.
pub fn decode_states(frame: &CanFrame) -> Option<DecodedStates> {
    let id = frame.id();
    if !(STATE_BASE_ID..STATE_BASE_ID + 0x100).contains(&id) {
        return None;
    }
    let node = ((id - STATE_BASE_ID) / 4) as u8;
    let k = usize::from((id - STATE_BASE_ID) % 4);
    let d = frame.data();
    if d.is_empty() || !d.len().is_multiple_of(4) {
        return None;
    }
    let states = d
        .chunks(4)
        .map(|b| {
            (
                f64::from(i16::from_le_bytes([b[0], b[1]])) * POS_LSB,
                f64::from(i16::from_le_bytes([b[2], b[3]])) * VEL_LSB,
            )
        })
        .collect();
    Some((node, k * JOINTS_PER_STATE_FRAME, states))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn commands_round_trip_within_half_a_count() {
        let targets = [
            WireTarget::Position(1.234_567),
            WireTarget::Velocity(-2.5),
            WireTarget::Position(-3.9),
            WireTarget::Position(0.0),
            WireTarget::Velocity(0.001),
        ];
        let frames = command_frames(17, &targets);
        assert_eq!(frames.len(), 2);
        assert_eq!(frames[0].id(), CMD_BASE_ID + 68);
        let mut decoded = Vec::new();
        for f in &frames {
            let (node, first, t) = decode_command(f).unwrap();
            assert_eq!(node, 17);
            assert_eq!(first, decoded.len());
            decoded.extend(t);
        }
        for (a, b) in targets.iter().zip(&decoded) {
            match (a, b) {
                (WireTarget::Position(x), WireTarget::Position(y)) => {
                    assert!((x - y).abs() <= POS_LSB / 2.0)
                }
                (WireTarget::Velocity(x), WireTarget::Velocity(y)) => {
                    assert!((x - y).abs() <= VEL_LSB / 2.0)
                }
                _ => panic!("mode changed in transit: {a:?} -> {b:?}"),
            }
        }
    }

    #[test]
    fn states_round_trip_and_saturate() {
        let states = [(0.5, -1.0), (-2.0, 3.0), (9.0, 40.0)];
        let frames = state_frames(3, &states);
        assert_eq!(frames.len(), 2);
        let mut out = Vec::new();
        for f in &frames {
            let (node, first, s) = decode_states(f).unwrap();
            assert_eq!((node, first), (3, out.len()));
            out.extend(s);
        }
        assert!((out[0].0 - 0.5).abs() <= POS_LSB / 2.0);
        assert!((out[1].1 - 3.0).abs() <= VEL_LSB / 2.0);
        // Out of range: saturated at the extreme, not wrapped.
        assert!((out[2].0 - POS_RANGE).abs() < 1e-12);
        assert!(out[2].1 > 31.9);
    }

    #[test]
    fn foreign_frames_are_not_decoded() {
        let f = CanFrame::new(SYNC_ID, &[0]).unwrap();
        assert!(decode_command(&f).is_none());
        assert!(decode_states(&f).is_none());
        let odd = CanFrame::new(STATE_BASE_ID + 4, &[1, 2, 3]).unwrap();
        assert!(decode_states(&odd).is_none());
    }
}
