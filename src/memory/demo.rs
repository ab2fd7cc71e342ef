//! Demonstrations on file: a CSV time series of perceived situations with the header
//! `t,moving,aimed,dx,dy,dz,roll,pitch,yaw,action`.

use std::path::Path;

use serde::Deserialize;

use super::procedural::Situation;

#[derive(Debug, Deserialize)]
struct Row {
    t: f64,
    moving: String,
    aimed: String,
    dx: f64,
    dy: f64,
    dz: f64,
    roll: f64,
    pitch: f64,
    yaw: f64,
    action: String,
}

/// Reads a demonstration; errors name the file and the row.
pub fn load_demonstration(path: &Path) -> Result<Vec<Situation>, String> {
    let text = crate::persist::read_text(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let mut r = csv::Reader::from_reader(text.as_bytes());
    let mut out = Vec::new();
    let mut last_t = f64::NEG_INFINITY;
    for (i, row) in r.deserialize::<Row>().enumerate() {
        let line = i + 2;
        let row = row.map_err(|e| format!("{}:{line}: {e}", path.display()))?;
        if !(row.t.is_finite() && row.t >= last_t) {
            return Err(format!(
                "{}:{line}: time {} goes backwards",
                path.display(),
                row.t
            ));
        }
        last_t = row.t;
        let s = Situation {
            moving: row.moving,
            aimed: row.aimed,
            relative: [row.dx, row.dy, row.dz],
            inclination: [row.roll, row.pitch, row.yaw],
            action: row.action,
        };
        s.encode()
            .map_err(|e| format!("{}:{line}: {e}", path.display()))?;
        out.push(s);
    }
    if out.is_empty() {
        return Err(format!("{}: no situations", path.display()));
    }
    Ok(out)
}
