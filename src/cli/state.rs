//! Where learned state lives in the state directory (`--state DIR`), and how the tools load it.

use std::path::{Path, PathBuf};

use robotd::config::Config;
use robotd::reasoning::{BehaviourSelector, LinkMatrix};

use super::{Failure, bad_input};

/// The format tag of the Q-table file.
pub const Q_TABLE_FORMAT: &str = "robotd-q-table";

pub use robotd::reasoning::links_path;

/// The Q-table the last CRR experiment learned.
pub fn q_table_path(state: &Path) -> PathBuf {
    state.join("decision").join("q-table.json")
}

/// The behaviour selector with the link strengths taught so far, and how many
/// recommendations taught them.
pub fn selector(config: &Config, state: &Path) -> Result<(BehaviourSelector, u64), Failure> {
    let (links, n) = LinkMatrix::load_or_new(&links_path(state)).map_err(bad_input)?;
    let s = BehaviourSelector::new(&config.reasoning, links).map_err(bad_input)?;
    Ok((s, n))
}
