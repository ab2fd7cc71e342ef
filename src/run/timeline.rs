//! The timeline of a run, read back from its event log (as one reads a recorded bag): when the
//! behaviour DoC-MoT chose changed, what procedural memory recalled, and how the behaviours
//! carried out went. Only logged topics of the message types [`ChosenBehaviour`],
//! [`RecalledTask`] and [`BehaviourStatus`] are read.

use serde::Serialize;

use crate::msg::{BehaviourState, BehaviourStatus, ChosenBehaviour, MsgType, RecalledTask};
use crate::runtime::Graph;

use super::EventLog;

/// A behaviour chosen from a time on.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct BehaviourSpan {
    /// From when (s).
    pub t_s: f64,
    /// The procedure served.
    pub procedure: String,
    /// The behaviour.
    pub behaviour: String,
}

/// What memory recalled, and when.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RecallEvent {
    /// When (s).
    pub t_s: f64,
    /// The task.
    pub task: String,
    /// Its procedures, with OM and OA ("grasp red bottle -> bowl").
    pub procedures: Vec<String>,
    /// Why it cannot be done with what is seen, if it cannot.
    pub cannot: Option<String>,
    /// Its procedures as recalled (for the report's Fig. 7).
    #[serde(skip)]
    pub steps: Vec<crate::msg::ProcedureStep>,
    /// Its choice value T (eq. 1) and match value M (eq. 2) in F3.
    pub choice: f64,
    pub matched: f64,
    /// The classes seen it was recalled from.
    pub seen: Vec<String>,
    /// The task that fitted next best.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub runner_up: Option<crate::msg::TaskCandidate>,
}

/// The task memory inferred in a run: the last it recalled with every object bound.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Inference {
    /// The task.
    pub task: String,
    /// When it was first recalled so (s).
    pub t_s: f64,
    /// The classes seen it was inferred from.
    pub seen: Vec<String>,
    /// Its choice value T (eq. 1) and match value M (eq. 2) in F3.
    pub choice: f64,
    pub matched: f64,
    /// The task that fitted next best.
    pub runner_up: Option<crate::msg::TaskCandidate>,
}

impl Timeline {
    /// The task memory inferred: the last recalled with its objects bound, with the time it
    /// was first recalled so; `None` when memory never bound a task's objects.
    pub fn inferred(&self) -> Option<Inference> {
        let bound = |r: &&RecallEvent| r.cannot.is_none() && !r.steps.is_empty();
        let last = self.recalls.iter().rfind(bound)?;
        let first = self
            .recalls
            .iter()
            .filter(bound)
            .find(|r| r.task == last.task)?;
        Some(Inference {
            task: last.task.clone(),
            t_s: first.t_s,
            seen: last.seen.clone(),
            choice: last.choice,
            matched: last.matched,
            runner_up: last.runner_up.clone(),
        })
    }

    /// Why memory could not do a task with what it saw last, if it said so.
    pub fn last_cannot(&self) -> Option<&str> {
        self.recalls.last().and_then(|r| r.cannot.as_deref())
    }
}

/// A behaviour carried out: it began, finished or failed.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ExecutionEvent {
    /// When (s).
    pub t_s: f64,
    /// The procedure served.
    pub procedure: String,
    /// The behaviour.
    pub behaviour: String,
    /// Running, done or failed.
    pub state: BehaviourState,
    /// What happened.
    pub detail: String,
    /// The objects it acted on.
    pub objects: Vec<String>,
}

/// The run's timeline.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct Timeline {
    /// Each change of the chosen behaviour (or procedure), in order.
    pub behaviours: Vec<BehaviourSpan>,
    /// Each recall published.
    pub recalls: Vec<RecallEvent>,
    /// Each report of the behaviour generation, in order.
    pub executed: Vec<ExecutionEvent>,
}

impl Timeline {
    /// Whether nothing was chosen or recalled.
    pub fn is_empty(&self) -> bool {
        self.behaviours.is_empty() && self.recalls.is_empty() && self.executed.is_empty()
    }
}

#[derive(serde::Deserialize)]
struct Line<T> {
    t_us: u64,
    msg: T,
}

/// The timeline of `graph`'s logged behaviour and recall topics in `log`.
pub fn timeline(graph: &Graph, log: &EventLog) -> Timeline {
    let logged = |ty: MsgType| -> Vec<String> {
        graph
            .topics
            .iter()
            .filter(|t| t.ty == ty && t.log)
            .map(|t| t.name.clone())
            .collect()
    };
    let (behaviour_topics, task_topics, status_topics) = (
        logged(MsgType::ChosenBehaviour),
        logged(MsgType::RecalledTask),
        logged(MsgType::BehaviourStatus),
    );
    let mut out = Timeline::default();
    if behaviour_topics.is_empty() && task_topics.is_empty() && status_topics.is_empty() {
        return out;
    }
    let text = String::from_utf8_lossy(log.bytes());
    for line in text.lines() {
        let Some(event) = line
            .split("\"event\":\"")
            .nth(1)
            .and_then(|r| r.split('"').next())
        else {
            continue;
        };
        if behaviour_topics.iter().any(|t| t == event) {
            let Ok(l) = serde_json::from_str::<Line<ChosenBehaviour>>(line) else {
                continue;
            };
            let same = out
                .behaviours
                .last()
                .is_some_and(|b| b.behaviour == l.msg.behaviour && b.procedure == l.msg.procedure);
            if !same {
                out.behaviours.push(BehaviourSpan {
                    t_s: l.t_us as f64 * 1e-6,
                    procedure: l.msg.procedure,
                    behaviour: l.msg.behaviour,
                });
            }
        } else if status_topics.iter().any(|t| t == event) {
            let Ok(l) = serde_json::from_str::<Line<BehaviourStatus>>(line) else {
                continue;
            };
            out.executed.push(ExecutionEvent {
                t_s: l.t_us as f64 * 1e-6,
                procedure: l.msg.procedure,
                behaviour: l.msg.behaviour,
                state: l.msg.state,
                detail: l.msg.detail,
                objects: l.msg.objects,
            });
        } else if task_topics.iter().any(|t| t == event) {
            let Ok(l) = serde_json::from_str::<Line<RecalledTask>>(line) else {
                continue;
            };
            out.recalls.push(RecallEvent {
                t_s: l.t_us as f64 * 1e-6,
                task: l.msg.task,
                procedures: l
                    .msg
                    .procedures
                    .iter()
                    .map(|p| {
                        format!(
                            "{} {} -> {}",
                            p.procedure,
                            p.moving_object.as_deref().unwrap_or("?"),
                            p.aimed_object.as_deref().unwrap_or("?")
                        )
                    })
                    .collect(),
                cannot: l.msg.cannot,
                steps: l.msg.procedures,
                choice: l.msg.activation,
                matched: l.msg.matched,
                seen: l.msg.seen,
                runner_up: l.msg.runner_up,
            });
        }
    }
    out
}
