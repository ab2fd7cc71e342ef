//! The report's figure like the iOA paper's Fig. 7: the task memory retrieved, its procedures,
//! the behaviours DoC-MoT chose for each (in the order first chosen), and the objects they
//! act on. Read from the run's timeline, so it shows what happened, not what was planned.

use std::path::Path;

use crate::plot::{FigureBox, layered_figure};

use super::timeline::Timeline;

/// Draws the figure of `timeline`'s last recall with bound procedures into `path`; `Ok(false)`
/// (nothing written) when memory recalled no task.
pub fn write_task_figure(path: &Path, timeline: &Timeline) -> Result<bool, String> {
    let Some(recall) = timeline
        .recalls
        .iter()
        .rfind(|r| r.cannot.is_none() && !r.steps.is_empty())
    else {
        return Ok(false);
    };
    let task = vec![FigureBox {
        label: recall.task.clone(),
        parents: Vec::new(),
    }];
    let procedures: Vec<FigureBox> = recall
        .steps
        .iter()
        .map(|s| FigureBox {
            label: s.procedure.clone(),
            parents: vec![0],
        })
        .collect();
    // The behaviours chosen while each procedure was served, once each, in the order first
    // chosen; and each one's procedure's target (OM for the grasp, OA otherwise).
    let mut behaviours: Vec<FigureBox> = Vec::new();
    let mut targets: Vec<Option<String>> = Vec::new();
    for (p, step) in recall.steps.iter().enumerate() {
        let mut seen: Vec<&str> = Vec::new();
        for b in timeline
            .behaviours
            .iter()
            .filter(|b| b.t_s >= recall.t_s && b.procedure == step.procedure)
        {
            if !seen.contains(&b.behaviour.as_str()) {
                seen.push(&b.behaviour);
                behaviours.push(FigureBox {
                    label: b.behaviour.clone(),
                    parents: vec![p],
                });
                targets.push(step.target().cloned());
            }
        }
    }
    let mut objects: Vec<FigureBox> = Vec::new();
    for (i, t) in targets.iter().enumerate() {
        let Some(t) = t else { continue };
        match objects.iter_mut().find(|o| &o.label == t) {
            Some(o) => o.parents.push(i),
            None => objects.push(FigureBox {
                label: t.clone(),
                parents: vec![i],
            }),
        }
    }
    layered_figure(
        path,
        &format!(
            "Task '{}' as retrieved at {:.2} s and carried out (cf. iOA Fig. 7)",
            recall.task, recall.t_s
        ),
        &["retrieved task", "procedures", "behaviours", "objects"],
        &[task, procedures, behaviours, objects],
    )?;
    Ok(true)
}
