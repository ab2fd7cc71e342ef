//! The report's figure like the iOA paper's Fig. 7: the task memory retrieved, named with its
//! objects ("pour the red bottle (OM) into the bowl (OA)"); every procedure of its sequence;
//! under each procedure every primitive behaviour DoC-MoT chose while it ran, in order; and
//! beside each behaviour the objects it acted on, as the behaviour generation reported them.
//! It is read from the whole run's timeline, so it shows what happened, not what was planned.

use std::path::Path;

use serde::Serialize;

use crate::msg::BehaviourState;
use crate::plot::{TreeProcedure, task_tree_figure};

use super::timeline::Timeline;

/// Fig. 7 of a run: the task retrieved and how each of its procedures was carried out.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TaskFigure {
    /// The task memory retrieved (its F3 node's name).
    pub task: String,
    /// The task named with its objects, as the paper's Fig. 7 names it.
    pub named: String,
    /// When memory first recalled it with its objects bound (s).
    pub recalled_at_s: f64,
    /// What the robot did before it had a task, or while it had lost one's objects: the search
    /// (looking around), with when.
    pub searched: Vec<FigureBehaviour>,
    /// Its procedures, in the order of its sequence.
    pub procedures: Vec<FigureProcedure>,
}

/// One procedure of the sequence, with the behaviours chosen while it ran.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FigureProcedure {
    /// The procedure (grasp, move, pour, put-down, ...).
    pub procedure: String,
    /// Its moving object OM, as memory bound it.
    pub moving_object: Option<String>,
    /// Its aimed object OA.
    pub aimed_object: Option<String>,
    /// Every behaviour carried out for it, in order (one carried out again is listed again).
    pub behaviours: Vec<FigureBehaviour>,
}

/// A primitive behaviour carried out for a procedure.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FigureBehaviour {
    /// The behaviour.
    pub behaviour: String,
    /// When it began (s).
    pub t_s: f64,
    /// The objects it acted on, as the behaviour generation reported them (none for looking
    /// around, which the gaze carries out).
    pub objects: Vec<String>,
    /// How it ended, as the behaviour generation last reported it (`None` for looking around,
    /// which the gaze carries out).
    pub outcome: Option<BehaviourState>,
}

impl TaskFigure {
    /// Fig. 7 of `timeline`: the task of the last recall with every object bound, named as
    /// bound then, with each of its procedures' behaviours over the whole run. `None` when
    /// memory never recalled a task it could bind.
    pub fn of(timeline: &Timeline) -> Option<Self> {
        let bound = |r: &&super::timeline::RecallEvent| {
            r.cannot.is_none()
                && !r.steps.is_empty()
                && r.steps.iter().all(|s| s.moving_object.is_some())
        };
        let last = timeline.recalls.iter().rfind(bound)?;
        let first = timeline
            .recalls
            .iter()
            .filter(bound)
            .find(|r| r.task == last.task)?;
        let procedures = last
            .steps
            .iter()
            .map(|step| FigureProcedure {
                procedure: step.procedure.clone(),
                moving_object: step.moving_object.clone(),
                aimed_object: step.aimed_object.clone(),
                behaviours: behaviours_of(timeline, &step.procedure),
            })
            .collect();
        Some(Self {
            task: last.task.clone(),
            named: name_task(&last.task, &last.steps),
            recalled_at_s: first.t_s,
            searched: looked_around(timeline, SEARCH),
            procedures,
        })
    }
}

/// The behaviours carried out for `procedure` over the whole run, in order: each execution the
/// behaviour generation began (or failed to begin), with the objects it reported and how it
/// ended, and each choice to look around, which the gaze carries out. A choice that was never
/// taken up (the executor finishes a walk or a manipulation before it takes another) is not
/// one.
fn behaviours_of(timeline: &Timeline, procedure: &str) -> Vec<FigureBehaviour> {
    let mut out: Vec<FigureBehaviour> = Vec::new();
    let reports: Vec<&super::timeline::ExecutionEvent> = timeline
        .executed
        .iter()
        .filter(|e| e.procedure == procedure)
        .collect();
    for (i, e) in reports.iter().enumerate() {
        // An execution begins with its first report: running, or failed at once.
        let begins = e.state != BehaviourState::Done
            && !reports[..i]
                .last()
                .is_some_and(|p| p.behaviour == e.behaviour && p.state == BehaviourState::Running);
        if !begins {
            continue;
        }
        let end = reports[i + 1..]
            .iter()
            .take_while(|n| n.behaviour == e.behaviour && n.state != BehaviourState::Running)
            .last()
            .map_or(e.state, |n| n.state);
        out.push(FigureBehaviour {
            behaviour: e.behaviour.clone(),
            t_s: e.t_s,
            objects: e.objects.clone(),
            outcome: Some(end),
        });
    }
    out.extend(looked_around(timeline, procedure));
    out.sort_by(|a, b| a.t_s.total_cmp(&b.t_s));
    out
}

/// Each time DoC-MoT chose to look around for `procedure` (the gaze carries it out; it acts on
/// no object).
fn looked_around(timeline: &Timeline, procedure: &str) -> Vec<FigureBehaviour> {
    timeline
        .behaviours
        .iter()
        .filter(|b| b.procedure == procedure && b.behaviour == LOOK_AROUND)
        .map(|b| FigureBehaviour {
            behaviour: b.behaviour.clone(),
            t_s: b.t_s,
            objects: Vec::new(),
            outcome: None,
        })
        .collect()
}

/// The behaviour the gaze carries out.
const LOOK_AROUND: &str = "look-around";

/// The procedure the robot serves while no task is recalled with its objects.
const SEARCH: &str = "search";

/// The task named as Fig. 7 names it, from its procedures' actions and objects: "pour the red
/// bottle (OM) into the bowl (OA)". The verb is the task's most telling action (a pour, a push
/// down, a tilt; else putting OM with OA).
fn name_task(task: &str, steps: &[crate::msg::ProcedureStep]) -> String {
    let om = steps.iter().find_map(|s| s.moving_object.clone());
    let oa = steps.iter().find_map(|s| s.aimed_object.clone());
    let (Some(om), Some(oa)) = (om, oa) else {
        return task.to_string();
    };
    let has = |a: &str| steps.iter().any(|s| s.procedure == a);
    // "in" for what holds things, "on" for what they rest on.
    let into = |o: &str| {
        if o.contains("dish") { "onto" } else { "into" }
    };
    if has("pour") {
        format!("pour the {om} (OM) into the {oa} (OA)")
    } else if has("push-down") {
        format!("put the {om} (OM) into the {oa} (OA) and push it down")
    } else if has("tilt") {
        format!("tilt the {om} (OM) over the {oa} (OA)")
    } else {
        format!("put the {om} (OM) {} the {oa} (OA)", into(&oa))
    }
}

/// Draws `figure` into `path` as the paper draws Fig. 7: the task, its procedures, their
/// behaviours and the behaviours' objects, left to right.
pub fn write_task_figure(path: &Path, figure: &TaskFigure) -> Result<(), String> {
    let rows = |behaviours: &[FigureBehaviour]| -> Vec<(String, String)> {
        behaviours
            .iter()
            .map(|b| {
                let mark = match b.outcome {
                    Some(BehaviourState::Failed) => " (failed)",
                    _ => "",
                };
                (format!("{}{mark}", b.behaviour), b.objects.join(", "))
            })
            .collect()
    };
    let mut procedures = Vec::new();
    if !figure.searched.is_empty() {
        procedures.push(TreeProcedure {
            label: format!("({SEARCH})"),
            rows: rows(&figure.searched),
        });
    }
    procedures.extend(figure.procedures.iter().map(|p| TreeProcedure {
        label: p.procedure.clone(),
        rows: rows(&p.behaviours),
    }));
    task_tree_figure(
        path,
        &format!(
            "The retrieved procedural memory, as carried out (cf. iOA Fig. 7): task '{}' \
             recalled at {:.2} s",
            figure.task, figure.recalled_at_s
        ),
        [
            "Selected task",
            "Sequence of procedures",
            "Primitive behaviours",
            "Objects",
        ],
        &figure.named,
        &procedures,
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::msg::ProcedureStep;
    use crate::run::timeline::{BehaviourSpan, ExecutionEvent, RecallEvent};

    fn step(p: &str, oa: &str) -> ProcedureStep {
        ProcedureStep {
            procedure: p.into(),
            moving_object: Some("red bottle".into()),
            aimed_object: Some(oa.into()),
            learned: None,
        }
    }

    fn span(t_s: f64, procedure: &str, behaviour: &str) -> BehaviourSpan {
        BehaviourSpan {
            t_s,
            procedure: procedure.into(),
            behaviour: behaviour.into(),
        }
    }

    fn report(
        t_s: f64,
        procedure: &str,
        behaviour: &str,
        state: BehaviourState,
        objects: &[&str],
    ) -> ExecutionEvent {
        ExecutionEvent {
            t_s,
            procedure: procedure.into(),
            behaviour: behaviour.into(),
            state,
            detail: String::new(),
            objects: objects.iter().map(|o| o.to_string()).collect(),
        }
    }

    fn recall(t_s: f64, steps: Vec<ProcedureStep>) -> RecallEvent {
        RecallEvent {
            t_s,
            task: "pour".into(),
            procedures: Vec::new(),
            cannot: None,
            steps,
            choice: 0.99,
            matched: 1.0,
            seen: vec!["bowl".into(), "red bottle".into()],
            runner_up: None,
        }
    }

    #[test]
    fn every_procedure_gets_every_behaviour_carried_out_over_the_whole_run() {
        use BehaviourState::{Done, Failed, Running};
        let steps = vec![
            step("grasp", "bowl"),
            step("move", "bowl"),
            step("pour", "bowl"),
            step("put-down", "bowl"),
        ];
        let om = &["red bottle"][..];
        let both = &["red bottle", "bowl"][..];
        let timeline = Timeline {
            // Recalled twice: the figure is of the whole run, not of the last recall.
            recalls: vec![recall(2.0, steps.clone()), recall(30.0, steps)],
            behaviours: vec![
                span(0.0, "search", "look-around"),
                span(2.0, "grasp", "look-around"),
                span(3.0, "grasp", "approach"),
                // Chosen while the walk goes on: not taken up until it ends.
                span(6.0, "grasp", "grasp"),
                span(14.0, "move", "move"),
                span(18.0, "pour", "tilt"),
                span(18.5, "pour", "pour"),
                span(21.0, "pour", "tilt"),
                span(25.0, "put-down", "move"),
                span(26.0, "search", "look-around"),
                span(26.5, "put-down", "move"),
            ],
            executed: vec![
                report(3.0, "grasp", "approach", Running, om),
                report(8.0, "grasp", "approach", Done, om),
                report(8.0, "grasp", "grasp", Failed, om),
                report(9.0, "grasp", "grasp", Running, om),
                report(13.0, "grasp", "grasp", Done, om),
                report(14.0, "move", "move", Running, both),
                report(17.0, "move", "move", Done, both),
                report(18.0, "pour", "tilt", Running, both),
                report(19.0, "pour", "tilt", Done, both),
                report(19.0, "pour", "pour", Running, both),
                report(22.0, "pour", "pour", Done, both),
                report(25.0, "put-down", "move", Running, om),
                report(29.0, "put-down", "move", Done, om),
            ],
        };
        let f = TaskFigure::of(&timeline).unwrap();
        assert_eq!(f.named, "pour the red bottle (OM) into the bowl (OA)");
        assert_eq!(f.recalled_at_s, 2.0);
        let names: Vec<Vec<&str>> = f
            .procedures
            .iter()
            .map(|p| p.behaviours.iter().map(|b| b.behaviour.as_str()).collect())
            .collect();
        assert_eq!(
            names,
            [
                vec!["look-around", "approach", "grasp", "grasp"],
                vec!["move"],
                vec!["tilt", "pour"],
                vec!["move"]
            ]
        );
        let grasp = &f.procedures[0].behaviours;
        assert!(grasp[0].objects.is_empty());
        assert_eq!(grasp[1].outcome, Some(Done));
        assert_eq!(
            (grasp[2].outcome, grasp[3].outcome),
            (Some(Failed), Some(Done))
        );
        assert_eq!(
            f.procedures[1].behaviours[0].objects,
            ["red bottle", "bowl"]
        );
        assert_eq!(f.procedures[3].behaviours[0].objects, ["red bottle"]);
        let searched: Vec<f64> = f.searched.iter().map(|b| b.t_s).collect();
        assert_eq!(searched, [0.0, 26.0]);
    }

    #[test]
    fn no_figure_without_a_task_recalled_with_its_objects() {
        let mut t = Timeline::default();
        assert!(TaskFigure::of(&t).is_none());
        t.recalls.push(RecallEvent {
            cannot: Some("no red bottle is seen".into()),
            ..recall(1.0, vec![step("grasp", "bowl")])
        });
        assert!(TaskFigure::of(&t).is_none());
    }
}
