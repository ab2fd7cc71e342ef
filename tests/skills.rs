//! Motions learned from demonstration: the shipped demonstrations, GMM/GMR, morphing to a new
//! bowl, and the pour executed on the simulated Mybot-KSR.

mod common;

use robotd::config::Config;
use robotd::ioa::skill::{self, Skill};
use robotd::motion::learned::morph::{correlation, speed_profile};
use robotd::motion::learned::{Demonstration, LearnError, LearnedMotion};

fn demos(skill: Skill) -> Vec<Demonstration> {
    skill::load_demos(&common::data().tasks(), skill).unwrap()
}

#[test]
fn the_shipped_demonstrations_are_what_the_recorder_makes() {
    let spec = common::robot("mybot-ksr");
    let d = skill::record(&spec, &Config::builtin(), Skill::Pour, 3).unwrap();
    let shipped =
        std::fs::read_to_string(common::repo().join("tasks/motions/pour/demo-3.csv")).unwrap();
    let body: Vec<&str> = shipped.lines().filter(|l| !l.starts_with('#')).collect();
    let made = d.to_csv();
    let made: Vec<&str> = made.lines().collect();
    assert_eq!(
        made.len(),
        body.len(),
        "rows (re-record with robotd demo record)"
    );
    if let Some(i) = (0..made.len()).find(|&i| made[i] != body[i]) {
        panic!(
            "line {i} differs: recorded '{}', shipped '{}'",
            made[i], body[i]
        );
    }
}

#[test]
fn demonstrations_vary_naturally_and_each_pours() {
    let ds = demos(Skill::Pour);
    assert_eq!(ds.len(), 5);
    let durations: Vec<f64> = ds.iter().map(Demonstration::duration).collect();
    let spread = durations.iter().copied().fold(f64::NEG_INFINITY, f64::max)
        - durations.iter().copied().fold(f64::INFINITY, f64::min);
    assert!(spread > 0.05, "durations {durations:?}");
    for d in &ds {
        let max_tilt = d.rows.iter().map(|r| r[3]).fold(0.0, f64::max);
        assert!(max_tilt > 1.6, "{max_tilt}");
        assert!(d.rows.last().unwrap()[3].abs() < 0.05, "ends upright");
    }
    assert_eq!(demos(Skill::Shake).len(), 5);
}

/// The demonstrations' mean at `n` time-normalised steps (linear interpolation).
fn mean_of(ds: &[Demonstration], n: usize) -> Vec<Vec<f64>> {
    (0..n)
        .map(|i| {
            let u = i as f64 / (n - 1) as f64;
            let mut acc = vec![0.0; 4];
            for d in ds {
                let t = d.t[0] + u * d.duration();
                let k = d.t.partition_point(|&x| x <= t).clamp(1, d.t.len() - 1);
                let w = ((t - d.t[k - 1]) / (d.t[k] - d.t[k - 1])).clamp(0.0, 1.0);
                for (j, a) in acc.iter_mut().enumerate() {
                    *a += (d.rows[k - 1][j] * (1.0 - w) + d.rows[k][j] * w) / ds.len() as f64;
                }
            }
            acc
        })
        .collect()
}

#[test]
fn gmr_reproduces_the_demonstration_mean() {
    for skill in [Skill::Pour, Skill::Shake] {
        let ds = demos(skill);
        let m = LearnedMotion::learn(&ds, None, 200, 0).unwrap();
        let want = mean_of(&ds, 200);
        let mut worst_pos: f64 = 0.0;
        let mut worst_tilt: f64 = 0.0;
        for (a, b) in m.mean.iter().zip(&want) {
            for j in 0..3 {
                worst_pos = worst_pos.max((a[j] - b[j]).abs());
            }
            worst_tilt = worst_tilt.max((a[3] - b[3]).abs());
        }
        println!(
            "{}: {} components, worst {worst_pos:.4} m, {worst_tilt:.4} rad",
            skill.name(),
            m.gmm.components()
        );
        // Stated tolerance: 50 ms of the fastest motion, as the Gaussians smooth the steep
        // flanks: 2 cm (the pour's mouth comes down at up to 0.375 m/s while tipping), and
        // 0.15 rad of tilt (it turns at up to 3 rad/s).
        assert!(worst_pos < 0.02, "{}: {worst_pos}", skill.name());
        assert!(worst_tilt < 0.15, "{}: {worst_tilt}", skill.name());
    }
}

#[test]
fn morphing_reaches_a_new_goal_and_keeps_the_velocity_profile() {
    for skill in [Skill::Pour, Skill::Shake] {
        let m = LearnedMotion::learn(&demos(skill), None, 200, 0).unwrap();
        let s0 = &m.mean[0];
        let g0 = m.mean.last().unwrap();
        let (start, goal) = match skill {
            // Start 4 cm elsewhere, the goal 5 cm along x and 3 cm higher.
            Skill::Pour => (
                [s0[0] - 0.04, s0[1] + 0.02, s0[2], s0[3]],
                [g0[0] + 0.05, g0[1] - 0.02, g0[2] + 0.03, g0[3]],
            ),
            // Shaking in place, 5 cm farther out and 3 cm higher.
            Skill::Shake => (
                [s0[0] + 0.05, s0[1], s0[2] + 0.03, s0[3]],
                [g0[0] + 0.05, g0[1], g0[2] + 0.03, g0[3]],
            ),
        };
        let r = m.morph(&start, &goal, 1.5).unwrap();
        let end = r.last().unwrap();
        let err = (0..3)
            .map(|j| (end[j] - goal[j]).powi(2))
            .sum::<f64>()
            .sqrt();
        let c = correlation(
            &speed_profile(&m.mean, m.dt),
            &speed_profile(&r[..m.mean.len()], m.dt),
        );
        println!(
            "{}: goal error {err:.5} m, speed-profile correlation {c:.4}",
            skill.name()
        );
        assert!(err < 0.01, "{}: {err}", skill.name());
        assert!(c >= 0.95, "{}: {c}", skill.name());
    }
}

#[test]
fn the_pour_empties_the_bottle_into_the_bowl_and_returns_it_upright() {
    let spec = common::robot("mybot-ksr");
    let m = LearnedMotion::learn(&demos(Skill::Pour), None, 200, 0).unwrap();
    // A bowl 2 cm nearer and 4 cm to the right of where it stood in the demonstrations.
    let bowl = [0.28, -0.16, 0.73];
    let run = skill::run_learned(&spec, &Config::builtin(), &m, bowl, 0.0).unwrap();
    let log = &run.log;
    let most = log.bottle.iter().map(|b| b.1).fold(0.0, f64::max);
    assert!(
        most > 110f64.to_radians(),
        "tipped {:.1} deg",
        most.to_degrees()
    );
    // Poured: the balls are in the bowl, counted in the physics.
    let (n, of) = log.in_bowl.unwrap();
    assert!(n >= 27 && of == 30, "{n} of {of} balls in the bowl");
    let (_, final_tilt) = log.bottle.last().unwrap();
    assert!(
        *final_tilt < 10f64.to_radians(),
        "ends {:.1} deg",
        final_tilt.to_degrees()
    );
    assert!(log.worst_ik_m < 0.02, "{}", log.worst_ik_m);
}

#[test]
fn bad_demonstrations_and_targets_are_explained() {
    let ds = demos(Skill::Pour);
    assert!(matches!(
        LearnedMotion::learn(&ds[..1], Some(200), 200, 0),
        Err(LearnError::Gmm(
            robotd::motion::learned::gmm::GmmError::TooFewSamples { .. }
        ))
    ));
    let mut other = ds[1].clone();
    other.columns.pop();
    other.rows.iter_mut().for_each(|r| {
        r.pop();
    });
    assert!(matches!(
        LearnedMotion::learn(&[ds[0].clone(), other], None, 200, 0),
        Err(LearnError::Columns { index: 1, .. })
    ));
    let e = Demonstration::parse("t,x\n0,1\n0.1,nan\n0.2,3\n").unwrap_err();
    assert!(e.contains("line 3"), "{e}");
    let e = Demonstration::parse("t,x\n0,1\n0.1,2,3\n").unwrap_err();
    assert!(e.contains("2 columns") || e.contains("3 values"), "{e}");
    let spec = common::robot("mybot-ksr");
    let m = LearnedMotion::learn(&ds, None, 200, 0).unwrap();
    let e = skill::run_learned(&spec, &Config::builtin(), &m, [0.9, -0.02, 0.73], 0.0).unwrap_err();
    assert!(
        e.contains("out of the right arm's reach") && e.contains(" m from it"),
        "{e}"
    );
}
