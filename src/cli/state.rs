//! Where learned state lives in the state directory (`--state DIR`), and how the tools load it.

use std::path::Path;

use robotd::config::Config;
use robotd::reasoning::{BehaviourSelector, LinkMatrix};

use super::{Failure, bad_input};

pub use robotd::reasoning::links_path;

/// The behaviour selector with the link strengths taught so far, and how many
/// recommendations taught them.
pub fn selector(config: &Config, state: &Path) -> Result<(BehaviourSelector, u64), Failure> {
    let (links, n) = LinkMatrix::load_or_new(&links_path(state)).map_err(bad_input)?;
    let s = BehaviourSelector::new(&config.reasoning, links).map_err(bad_input)?;
    Ok((s, n))
}
