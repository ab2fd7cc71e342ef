//! CRR's whole case study learns in one continuous run what ES1 and ES2 learn apart (section
//! 2.6.3): `robotd run --robot tx40 --task crr-reach` from no prior knowledge, on ten seeds no
//! other test uses. From the 16th trial on, at least 90 % of the trials are rewarded in at
//! least 9 of the 10 runs, and after a recall of the last location at least 90 % of the
//! releases (over the ten runs) go into the other container, at most one amiss in a run; a
//! second run from the first's state directory, for five of them, is rewarded in at least
//! 90 % of its trials from its first.
//!
//! The runs are the embodied ones (speech, visual servoing, the grasp and the drop judged in the
//! physics), two at a time.

mod common;

use robotd::config::Config;
use robotd::run::experimenter::TrialVerdict;
use robotd::run::{RunOptions, run_task};

/// From this trial on the figures are counted (the first 15 are the learning).
const FROM_TRIAL: u32 = 16;

/// One run of the shipped crr-reach task with `seed` on `state`: its judged trials.
fn crr_reach(seed: u64, state: &std::path::Path) -> Vec<TrialVerdict> {
    let opts = RunOptions {
        seed,
        state: Some(state.to_owned()),
        ..RunOptions::new("tx40", "crr-reach")
    };
    let out = run_task(&common::data(), &Config::builtin(), &opts).unwrap();
    let t = out.report.experiment.expect("the trials' summary");
    t.trial_log
        .into_iter()
        .filter(|v| v.unseen.is_none())
        .collect()
}

/// The share of `trials` from trial `from` on that were rewarded.
fn rewarded_from(trials: &[TrialVerdict], from: u32) -> f64 {
    let later: Vec<_> = trials.iter().filter(|v| v.trial >= from).collect();
    later.iter().filter(|v| v.success).count() as f64 / later.len().max(1) as f64
}

/// Of the releases made after a recall in the same trial, from trial `from` on: how many went
/// into the other container than the ball last landed in, and how many there were.
fn alternated_after_recall(trials: &[TrialVerdict], from: u32) -> (usize, usize) {
    let (mut last, mut right, mut all) = (None, 0, 0);
    for v in trials {
        let Some(k) = v.landed else { continue };
        if v.trial >= from && v.recalled_before_release() {
            all += 1;
            right += usize::from(k != 0 && last != Some(k));
        }
        if k != 0 {
            last = Some(k);
        }
    }
    (right, all)
}

/// [`crr_reach`] of each (seed, state), two at a time; the trials in the same order.
fn two_at_a_time(runs: &[(u64, std::path::PathBuf)]) -> Vec<Vec<TrialVerdict>> {
    let next = std::sync::atomic::AtomicUsize::new(0);
    let done = std::sync::Mutex::new(vec![Vec::new(); runs.len()]);
    std::thread::scope(|s| {
        for _ in 0..2 {
            s.spawn(|| {
                loop {
                    let i = next.fetch_add(1, std::sync::atomic::Ordering::SeqCst);
                    let Some((seed, state)) = runs.get(i) else {
                        break;
                    };
                    let t = crr_reach(*seed, state);
                    done.lock().unwrap()[i] = t;
                }
            });
        }
    });
    done.into_inner().unwrap()
}

#[test]
fn one_run_learns_to_reach_and_to_alternate_and_a_second_run_starts_knowing_it() {
    let seeds: Vec<u64> = (961..=970).collect();
    let states: Vec<_> = seeds
        .iter()
        .map(|s| common::scratch(&format!("crr-learning-{s}")))
        .collect();
    let runs: Vec<_> = seeds.iter().copied().zip(states.iter().cloned()).collect();
    let first = two_at_a_time(&runs);
    // The second runs go on from the first five runs' state directories.
    let again: Vec<_> = runs[..5]
        .iter()
        .map(|(s, st)| (s + 1000, st.clone()))
        .collect();
    let second = two_at_a_time(&again);
    let (mut met, mut right_all, mut releases_all) = (0, 0, 0);
    for (seed, t) in seeds.iter().zip(&first) {
        let rate = rewarded_from(t, FROM_TRIAL);
        let (right, all) = alternated_after_recall(t, FROM_TRIAL);
        let (right_run, all_run) = alternated_after_recall(t, 1);
        met += usize::from(rate >= 0.9);
        right_all += right;
        releases_all += all;
        println!(
            "seed {seed}: {rate:.2} rewarded from trial {FROM_TRIAL}; after a recall, {right} of \
             {all} releases into the other container from trial {FROM_TRIAL} ({right_run} of \
             {all_run} in the run)"
        );
        // A release after a recall goes wrong only on a first visit of its thinking state (both
        // think-release values still 0): at most once a run from trial 16.
        assert!(all > 0 && right + 1 >= all, "seed {seed}: {t:#?}");
    }
    assert!(
        met >= 9,
        "{met} of 10 runs were rewarded in 90 % of the trials from {FROM_TRIAL}"
    );
    assert!(
        right_all as f64 >= 0.9 * releases_all as f64,
        "{right_all} of {releases_all} releases after a recall into the other container"
    );
    // The figure can fail: over the first 15 trials, while the robot learns, most runs fall
    // short of it.
    let learning = first
        .iter()
        .filter(|t| {
            let early: Vec<_> = t.iter().filter(|v| v.trial < FROM_TRIAL).cloned().collect();
            rewarded_from(&early, 1) < 0.9
        })
        .count();
    println!("{learning} of 10 runs were rewarded in under 90 % of their first 15 trials");
    assert!(learning >= 5, "{learning}");
    for (seed, t) in seeds.iter().zip(&second) {
        let rate = rewarded_from(t, 1);
        println!(
            "seed {} after seed {seed}: {rate:.2} rewarded from trial 1",
            seed + 1000
        );
        assert!(rate >= 0.9, "seed {}: {rate:.2}: {t:#?}", seed + 1000);
    }
}
