//! How CRR learned, for `robotd run --report DIR` (CRR section 2.6.3): each trial as a row of
//! `learning.csv` with a moving success rate, the release decisions' Q-values over the trials
//! (`release-q.csv`, `release-q.png`), and Tables 2.1 and 2.2 as the run measured them beside
//! the paper's (`tables.md`).

use std::fmt::Write as _;
use std::path::Path;

use super::experimenter::TrialVerdict;
use crate::crr::cognitive::Learned;
use crate::decision::experiment::Es1Case;

/// The trials the moving success rate of `learning.csv` averages over.
pub const MOVING_WINDOW: usize = 5;

/// A row of Table 2.1: test, RL-S, RL-C, R-S, R-C.
pub type Es1Row = (&'static str, usize, f64, usize, f64);

/// Table 2.1 as the paper gives it.
pub const PAPER_TABLE_2_1: [Es1Row; 5] = [
    ("C1", 17, 0.85, 8, 0.40),
    ("C2", 18, 0.90, 11, 0.55),
    ("C3", 17, 0.85, 12, 0.60),
    ("C4", 18, 0.90, 9, 0.45),
    ("C5", 18, 0.90, 10, 0.50),
];

/// Table 2.2 as the paper gives it: action, frequency, Q-value ("Reward").
pub const PAPER_TABLE_2_2: [(&str, usize, f64); 7] = [
    ("think-Remember", 15, 4.9302),
    ("think-release-loc-2-A", 1, -2.2800),
    ("think-release-loc-2-B", 7, 6.9741),
    ("think-release-loc-1-A", 7, 6.9741),
    ("think-release-loc-1-B", 0, 0.0),
    ("release-loc-2", 2, 0.6840),
    ("release-loc-1", 3, 0.4332),
];

/// Writes `learning.csv`: for each trial, its cue, the robot's acts, whether it recalled before
/// it released, whether it was rewarded, where the ball landed (a container's number, 0 on the
/// floor, empty without a release), and the share of the last [`MOVING_WINDOW`] judged trials
/// rewarded. A trial with the ball out of view is listed, not judged.
pub fn write_trials_csv(path: &Path, trials: &[TrialVerdict]) -> Result<(), String> {
    let mut out = String::from("trial,cue,acts,recalled,rewarded,landed,moving_success_rate\n");
    let mut judged: Vec<bool> = Vec::new();
    for v in trials {
        let recalled = v.recalled_before_release();
        let (rewarded, moving) = if v.unseen.is_some() {
            (String::from("not judged"), String::new())
        } else {
            judged.push(v.success);
            let last = &judged[judged.len().saturating_sub(MOVING_WINDOW)..];
            let rate = last.iter().filter(|&&b| b).count() as f64 / last.len() as f64;
            (v.success.to_string(), format!("{rate:.2}"))
        };
        let _ = writeln!(
            out,
            "{},{},{},{recalled},{rewarded},{},{moving}",
            v.trial,
            v.cue,
            v.acts.join(" "),
            v.landed.map_or(String::new(), |k| k.to_string()),
        );
    }
    std::fs::write(path, out).map_err(|e| format!("{}: {e}", path.display()))
}

/// Writes the release decisions' Q-values as each trial ended: `csv` (a column per decision
/// the MDP labels) and a line chart `png` of the think-release ones and the releases without
/// thinking.
pub fn write_release_q(csv: &Path, png: &Path, learned: &Learned) -> Result<(), String> {
    let labels: Vec<&str> = learned
        .decisions
        .iter()
        .map(|d| d.action.as_str())
        .collect();
    let mut out = format!("trial,{}\n", labels.join(","));
    for t in &learned.q_by_trial {
        let q: Vec<String> = t.q.iter().map(|q| format!("{q:.4}")).collect();
        let _ = writeln!(out, "{},{}", t.trial, q.join(","));
    }
    std::fs::write(csv, out).map_err(|e| format!("{}: {e}", csv.display()))?;
    let series: Vec<crate::plot::Series> = labels
        .iter()
        .enumerate()
        .filter(|(_, l)| l.contains("release"))
        .map(|(i, l)| crate::plot::Series {
            label: l,
            points: learned
                .q_by_trial
                .iter()
                .filter_map(|t| t.q.get(i).map(|&q| (f64::from(t.trial), q)))
                .collect(),
        })
        .collect();
    crate::plot::line_chart(
        png,
        "The release decisions' Q-values as each trial ended (Table 2.2's rows)",
        "trial",
        "Q",
        &series,
    )
}

/// Tables 2.1 (when the run had sessions) and 2.2 (when it made a labelled decision) as
/// Markdown, the run's columns beside the paper's.
pub fn tables_beside_paper(table_2_1: &[Es1Case], learned: Option<&Learned>) -> String {
    let mut s = String::new();
    if !table_2_1.is_empty() {
        s.push_str(
            "## Table 2.1: ES1\n\n| Test | RL-S | RL-C | R-S | R-C | paper RL-S | paper RL-C | \
             paper R-S | paper R-C |\n|---|---|---|---|---|---|---|---|---|\n",
        );
        for c in table_2_1 {
            let p = PAPER_TABLE_2_1.iter().find(|p| p.0 == c.case);
            let paper = p.map_or_else(
                || "| - | - | - | - |".to_string(),
                |p| format!("| {} | {:.2} | {} | {:.2} |", p.1, p.2, p.3, p.4),
            );
            let _ = writeln!(
                s,
                "| {} | {} | {:.2} | {} | {:.2} {paper}",
                c.case, c.rl_successes, c.rl_rate, c.random_successes, c.random_rate
            );
        }
        s.push('\n');
    }
    if let Some(l) = learned.filter(|l| l.decisions.iter().any(|d| d.frequency > 0)) {
        s.push_str(
            "## Table 2.2: the release decisions\n\n| Action | Frequency | Q-value | paper \
             frequency | paper Q-value |\n|---|---|---|---|---|\n",
        );
        for d in &l.decisions {
            let p = PAPER_TABLE_2_2.iter().find(|p| p.0 == d.action);
            let paper = p.map_or_else(
                || "| - | - |".to_string(),
                |p| format!("| {} | {:.4} |", p.1, p.2),
            );
            let _ = writeln!(s, "| {} | {} | {:.4} {paper}", d.action, d.frequency, d.q);
        }
        s.push_str(
            "\nThe paper's Q-values follow from judgements worth +7.6 and -7.6 at a learning rate \
             of 0.3; robotd's MDP gives Fig. 2.4's +2 and -4, so its values are on another scale \
             (docs/crr.md).\n",
        );
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    fn trial(n: u32, cue: &str, acts: &[&str], success: bool, landed: Option<u8>) -> TrialVerdict {
        TrialVerdict {
            trial: n,
            cue: cue.into(),
            judged: Vec::new(),
            success,
            landed,
            acts: acts.iter().map(|a| a.to_string()).collect(),
            unseen: None,
        }
    }

    #[test]
    fn the_trials_csv_has_a_row_per_trial_and_a_moving_rate_over_the_last_five() {
        let dir = std::env::temp_dir().join(format!("robotd-learning-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let mut trials: Vec<TrialVerdict> = (1..=6)
            .map(|n| trial(n, "go", &["reach", "recall", "release"], n != 2, Some(1)))
            .collect();
        trials[5].unseen = Some("the ball is not in view".into());
        let p = dir.join("learning.csv");
        write_trials_csv(&p, &trials).unwrap();
        let text = std::fs::read_to_string(&p).unwrap();
        let rows: Vec<&str> = text.lines().collect();
        assert_eq!(rows.len(), 7, "{text}");
        assert_eq!(rows[1], "1,go,reach recall release,true,true,1,1.00");
        assert_eq!(rows[2], "2,go,reach recall release,true,false,1,0.50");
        // Trials 1-5, one of them not rewarded: 4 of 5.
        assert!(rows[5].ends_with(",0.80"), "{}", rows[5]);
        assert!(
            rows[6].contains("not judged") && rows[6].ends_with(','),
            "{}",
            rows[6]
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn table_2_2_puts_the_papers_values_beside_the_runs() {
        let learned = Learned {
            decisions: vec![crate::crr::cognitive::LabelledDecision {
                action: "think-release-loc-2-B".into(),
                frequency: 3,
                q: 1.25,
            }],
            ..Default::default()
        };
        let t = tables_beside_paper(&[], Some(&learned));
        assert!(
            t.contains("| think-release-loc-2-B | 3 | 1.2500 | 7 | 6.9741 |"),
            "{t}"
        );
        assert!(!t.contains("Table 2.1"));
        assert!(tables_beside_paper(&[], Some(&Learned::default())).is_empty());
    }
}
