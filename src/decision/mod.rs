//! CRR's decision layer (section 2.5.4): the task MDP as data, tabular Q-learning / SARSA, and
//! the experiments with the simulated experimenter.

pub mod agent;
pub mod cycle;
pub mod experiment;
pub mod mdp;
pub mod store;

pub use agent::{Agent, Algorithm, DecisionConfig, Policy};
pub use cycle::{Cognition, DecisionCount, Feedback, LearnedTable, QEntry};
pub use mdp::{Mdp, Skill};
