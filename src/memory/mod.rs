//! The memory part: fusion ART (iOA eqs. (1)-(3)), the procedural memory built on it (iOA
//! section 2.2), and CRR's episodic and semantic memory (CRR section 2.5.4); all persist in the
//! state directory.

pub mod art;
pub mod demo;
pub mod episodic;
pub mod procedural;
pub mod semantic;
pub mod store;

pub use art::{ArtError, ChannelParams, FusionArt, Norm, Resonance};
pub use episodic::{Episode, EpisodicMemory};
pub use procedural::{ProceduralConfig, ProceduralMemory, Recall, Situation};
pub use semantic::{Modality, SemanticMemory, Stimulus, Valence};
