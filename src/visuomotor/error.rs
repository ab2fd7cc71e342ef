//! Why a visual servo step could not be computed.

/// Why no command could be computed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ServoError {
    /// The gain is not a positive number.
    #[error("lambda = {0}: the gain must be a positive number")]
    Gain(f64),
    /// Current and desired features differ in number, or there are none.
    #[error("{current} current and {desired} desired features: they must be equal and non-zero")]
    Count { current: usize, desired: usize },
    /// A feature with a non-finite value or a non-positive depth.
    #[error("feature {index} is not usable (depth {z}, at or behind the camera, or not a number)")]
    BadFeature { index: usize, z: f64 },
    /// The camera does not see the object (features lost).
    #[error("the features are lost: {0}")]
    NotSeen(String),
    /// The interaction matrix has no rank at all.
    #[error("the interaction matrix has rank 0: no motion changes the features")]
    Singular,
}
