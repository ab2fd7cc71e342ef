//! Mybot-KSR's CAN bus (iOA section 3.1: 17 DSPs, control signals every 10 ms): CAN 2.0A frames
//! with exact bit lengths, the fixed-point codec of joint targets and states, a bus model that
//! arbitrates, times and (on request) loses or delays frames, and both ends of the protocol: the
//! master on the brain's side, which also watches every node's deadline, and the DSP nodes.
//!
//! None of this knows about the simulator: a SocketCAN backend would reuse the codec and master.

mod bus;
mod codec;
mod frame;
mod master;

pub use bus::{BusCycleStats, CanBus, Delivery, Endpoint};
pub use codec::{
    CMD_BASE_ID, DecodedStates, JOINTS_PER_COMMAND_FRAME, JOINTS_PER_STATE_FRAME,
    MAX_JOINTS_PER_NODE, POS_LSB, POS_RANGE, STATE_BASE_ID, SYNC_ID, VEL_LSB, WireTarget,
    command_frames, decode_command, decode_states, state_frames,
};
pub use frame::{CanFrame, FrameError};
pub use master::{CanMaster, MasterEvent, NodeLayout};
