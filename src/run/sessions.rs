//! An experiment run as sessions (CRR's ES1, Table 2.1): each cue order under each policy, each
//! session a continuous simulation of its own, from no prior knowledge, as in the paper ("for
//! each test case ... the first 20 responses of the robot were registered"). The run's report
//! gathers them: Table 2.1's rows, each session's trials, the trial criteria judged over all of
//! them, and a learning curve.

use std::path::Path;

use serde::Serialize;

use super::criteria::{self, CriterionResult, SessionTrials};
use super::experimenter::TrialVerdict;
use super::{EventLog, RunError, RunOptions, RunOutput, Session, TrialsSummary};
use crate::config::Config;
use crate::decision::experiment::Es1Case;
use crate::paths::DataRoot;
use crate::task::{Criterion, SessionPolicy, Sessions, TaskSpec};

/// One session of the report.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SessionSummary {
    /// Its cue order.
    pub case: String,
    /// How the robot decided.
    pub policy: SessionPolicy,
    /// Its trials.
    #[serde(flatten)]
    pub trials: TrialsSummary,
    /// Simulated and wall-clock time (s).
    pub sim_time_s: f64,
    pub wall_time_s: f64,
}

/// Runs every session of `plan` for `task` (cases in order, each under each policy), then
/// reports them as one run. A signal stops after the session it interrupted.
pub fn run_sessions(
    data: &DataRoot,
    config: &Config,
    opts: &RunOptions,
    task: TaskSpec,
    plan: &Sessions,
) -> Result<RunOutput, RunError> {
    let sessions: Vec<Session> = plan
        .cases
        .iter()
        .flat_map(|case| {
            plan.policies.iter().map(|&policy| Session {
                case: case.clone(),
                policy,
            })
        })
        .collect();
    let mut outputs: Vec<(Session, RunOutput)> = Vec::new();
    for (i, s) in sessions.iter().enumerate() {
        tracing::info!(
            "session {} of {}: cues {}, the {} policy",
            i + 1,
            sessions.len(),
            s.case,
            s.policy.name()
        );
        let out = super::run_session(
            data,
            config,
            opts,
            task.clone(),
            super::Judging::default(),
            Some(s),
        )?;
        let stopped = !out.report.stopped.is_finished();
        outputs.push((s.clone(), out));
        if stopped {
            break;
        }
    }
    merge(&task, outputs)
}

/// The sessions' outputs as one run's: times summed, the trial criteria judged over every
/// session, the others passed when they passed in each.
fn merge(task: &TaskSpec, outputs: Vec<(Session, RunOutput)>) -> Result<RunOutput, RunError> {
    let trials: Vec<SessionTrials> = outputs
        .iter()
        .filter_map(|(_, o)| o.trials.clone())
        .collect();
    let judge = |list: &[Criterion], pick: fn(&super::RunReport) -> &Vec<CriterionResult>| {
        list.iter()
            .enumerate()
            .map(|(i, c)| {
                criteria::trial_criterion(c, &trials).unwrap_or_else(|| {
                    let each: Vec<&CriterionResult> = outputs
                        .iter()
                        .filter_map(|(_, o)| pick(&o.report).get(i))
                        .collect();
                    let failed = each.iter().find(|r| !r.passed);
                    let r = failed.or(each.last()).copied();
                    r.cloned().unwrap_or_else(|| CriterionResult {
                        kind: "session".into(),
                        passed: false,
                        detail: "no session ran".into(),
                    })
                })
            })
            .collect::<Vec<_>>()
    };
    let results = judge(&task.success, |r| &r.criteria);
    let diagnosed = judge(&task.diagnostics, |r| &r.diagnostics);
    let mut events = EventLog::default();
    let mut summaries = Vec::new();
    let (mut sim, mut wall, mut faults) = (0.0, 0.0, 0);
    let mut learned = None;
    for (i, (s, o)) in outputs.iter().enumerate() {
        events.push(
            0,
            "session",
            serde_json::json!({ "session": i + 1, "case": s.case, "policy": s.policy }),
        );
        events.append(&o.events);
        sim += o.report.sim_time_s;
        wall += o.report.wall_time_s;
        faults += o.report.faults;
        if s.policy == SessionPolicy::Learned {
            learned = o.report.learned.clone();
        }
        summaries.push(SessionSummary {
            case: s.case.clone(),
            policy: s.policy,
            trials: o
                .report
                .experiment
                .clone()
                .unwrap_or_else(|| TrialsSummary::of(&[], None)),
            sim_time_s: o.report.sim_time_s,
            wall_time_s: o.report.wall_time_s,
        });
    }
    let pooled: Vec<TrialVerdict> = trials
        .iter()
        .filter(|t| t.policy == SessionPolicy::Learned)
        .flat_map(|t| t.verdicts.iter().cloned())
        .collect();
    let Some((_, last)) = outputs.last() else {
        return Err(RunError::Setup(format!(
            "task '{}': its experiment has no sessions to run",
            task.name
        )));
    };
    let mut report = last.report.clone();
    let finished = outputs.iter().all(|(_, o)| o.report.stopped.is_finished())
        && outputs.len() == task_sessions(task);
    let stopped = outputs
        .iter()
        .map(|(_, o)| o.report.stopped.clone())
        .find(|s| !s.is_finished())
        .unwrap_or(report.stopped.clone());
    let all_passed = results.iter().all(|r| r.passed);
    let success = all_passed && report.missing_parts.is_empty() && finished;
    report.summary = if !finished {
        format!(
            "stopped after {} of {} sessions: {}",
            outputs.len(),
            task_sessions(task),
            stopped.describe()
        )
    } else if success {
        format!(
            "done: all {} criteria of task '{}' passed over {} sessions",
            results.len(),
            task.name,
            outputs.len()
        )
    } else {
        let failed: Vec<&str> = results
            .iter()
            .filter(|r| !r.passed)
            .map(|r| r.kind.as_str())
            .collect();
        format!(
            "failed: criteria not met over {} sessions: {}",
            outputs.len(),
            failed.join(", ")
        )
    };
    report.success = success;
    report.stopped = stopped;
    report.criteria = results;
    report.diagnostics = diagnosed;
    report.sim_time_s = sim;
    report.wall_time_s = wall;
    report.real_time_factor = if wall > 0.0 {
        sim / wall
    } else {
        f64::INFINITY
    };
    report.faults = faults;
    report.experiment = Some(TrialsSummary::of(&pooled, None));
    report.table_2_1 = table_2_1(&trials);
    report.sessions = summaries;
    report.learned = learned;
    report.stages = Vec::new();
    Ok(RunOutput {
        report,
        events,
        snapshots: Vec::new(),
        trials: None,
    })
}

fn task_sessions(task: &TaskSpec) -> usize {
    task.experiment
        .as_ref()
        .and_then(|e| e.sessions.as_ref())
        .map_or(1, |s| s.cases.len() * s.policies.len())
}

/// Table 2.1: for each case, the successes and the success rate under the learned policy and
/// under the random one (over the trials in which the robot saw the ball); empty unless both
/// policies ran.
pub fn table_2_1(sessions: &[SessionTrials]) -> Vec<Es1Case> {
    let has = |p| sessions.iter().any(|s| s.policy == p);
    if !has(SessionPolicy::Learned) || !has(SessionPolicy::Random) {
        return Vec::new();
    }
    let mut cases: Vec<&str> = Vec::new();
    for s in sessions {
        if !cases.contains(&s.case.as_str()) {
            cases.push(&s.case);
        }
    }
    cases
        .into_iter()
        .map(|case| {
            let of = |p| {
                sessions
                    .iter()
                    .find(|s| s.case == case && s.policy == p)
                    .map_or((0, 0.0), |s| {
                        (s.counted().filter(|v| v.success).count(), s.success_rate())
                    })
            };
            let (rl_successes, rl_rate) = of(SessionPolicy::Learned);
            let (random_successes, random_rate) = of(SessionPolicy::Random);
            Es1Case {
                case: case.to_owned(),
                rl_successes,
                rl_rate,
                random_successes,
                random_rate,
            }
        })
        .collect()
}

/// The learning curve: for each policy, the success rate so far after each judged trial,
/// averaged over that policy's sessions, drawn into a PNG at `path`.
pub fn write_learning_curve(
    path: &Path,
    title: &str,
    sessions: &[(SessionPolicy, &[TrialVerdict])],
) -> Result<(), String> {
    let mut lines = Vec::new();
    for policy in [SessionPolicy::Learned, SessionPolicy::Random] {
        let runs: Vec<Vec<f64>> = sessions
            .iter()
            .filter(|(p, _)| *p == policy)
            .map(|(_, v)| {
                let mut ok = 0;
                v.iter()
                    .filter(|t| t.unseen.is_none())
                    .enumerate()
                    .map(|(i, t)| {
                        ok += usize::from(t.success);
                        ok as f64 / (i + 1) as f64
                    })
                    .collect()
            })
            .filter(|r: &Vec<f64>| !r.is_empty())
            .collect();
        let longest = runs.iter().map(Vec::len).max().unwrap_or(0);
        let points: Vec<(f64, f64)> = (0..longest)
            .filter_map(|k| {
                let at: Vec<f64> = runs.iter().filter_map(|r| r.get(k).copied()).collect();
                (!at.is_empty()).then(|| ((k + 1) as f64, at.iter().sum::<f64>() / at.len() as f64))
            })
            .collect();
        if !points.is_empty() {
            let label = match (policy, runs.len()) {
                (SessionPolicy::Learned, 1) => "learned (Q-learning)".to_string(),
                (SessionPolicy::Learned, n) => {
                    format!("learned (Q-learning), mean of {n} sessions")
                }
                (SessionPolicy::Random, 1) => "random".to_string(),
                (SessionPolicy::Random, n) => format!("random, mean of {n} sessions"),
            };
            lines.push((label, points));
        }
    }
    let series: Vec<crate::plot::Series> = lines
        .iter()
        .map(|(label, points)| crate::plot::Series {
            label,
            points: points.clone(),
        })
        .collect();
    crate::plot::line_chart(path, title, "trial", "success rate so far", &series)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn verdicts(outcomes: &[Option<bool>]) -> Vec<TrialVerdict> {
        outcomes
            .iter()
            .enumerate()
            .map(|(i, o)| TrialVerdict {
                trial: i as u32 + 1,
                cue: "go".into(),
                judged: Vec::new(),
                success: o.unwrap_or(false),
                landed: None,
                acts: Vec::new(),
                unseen: o.is_none().then(|| "the object was not seen in 5 s".into()),
            })
            .collect()
    }

    #[test]
    fn table_2_1_counts_each_case_under_each_policy_leaving_out_trials_not_seen() {
        let s = |case: &str, policy, o: &[Option<bool>]| SessionTrials {
            case: case.into(),
            policy,
            verdicts: verdicts(o),
        };
        let (t, f) = (Some(true), Some(false));
        let sessions = [
            s("C1", SessionPolicy::Learned, &[t, t, None, f]),
            s("C1", SessionPolicy::Random, &[t, f, f, f]),
            s("C2", SessionPolicy::Learned, &[t, t, t, t]),
            s("C2", SessionPolicy::Random, &[f, f, t, t]),
        ];
        let rows = table_2_1(&sessions);
        assert_eq!(rows.len(), 2);
        assert_eq!((rows[0].rl_successes, rows[0].random_successes), (2, 1));
        assert!((rows[0].rl_rate - 2.0 / 3.0).abs() < 1e-12);
        assert_eq!(
            (rows[1].case.as_str(), rows[1].rl_rate, rows[1].random_rate),
            ("C2", 1.0, 0.5)
        );
        // With one policy only there is no comparison to tabulate.
        assert!(table_2_1(&sessions[..1]).is_empty());
    }

    #[test]
    fn the_learning_curve_is_drawn_per_policy_and_refuses_an_empty_one() {
        let dir = std::env::temp_dir().join(format!("robotd-curve-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("learning.png");
        let a = verdicts(&[Some(false), Some(true), Some(true)]);
        let b = verdicts(&[Some(true), Some(false), None]);
        write_learning_curve(
            &path,
            "test",
            &[(SessionPolicy::Learned, &a), (SessionPolicy::Random, &b)],
        )
        .unwrap();
        let png = std::fs::read(&path).unwrap();
        assert_eq!(&png[1..4], b"PNG");
        let none = verdicts(&[None]);
        assert!(write_learning_curve(&path, "test", &[(SessionPolicy::Learned, &none)]).is_err());
        std::fs::remove_dir_all(&dir).ok();
    }
}
