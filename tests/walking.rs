//! The walking pattern generator: the ZMP stays in the support polygon, the robot stops at its
//! target, and the gait can change while walking.

use robotd::motion::walking::{Gait, WalkingPattern};

fn check(w: &WalkingPattern) -> f64 {
    let mut worst = f64::INFINITY;
    for s in &w.samples {
        let m = w.support_margin(s, s.zmp);
        worst = worst.min(m);
    }
    worst
}

#[test]
fn a_walk_of_one_and_a_half_metres_keeps_the_zmp_in_the_support_polygon_and_stops_at_the_target() {
    let mut w = WalkingPattern::new(1.5, Gait::default(), 0.78, 0.01).unwrap();
    w.run();
    let worst = check(&w);
    let last = w.samples.last().unwrap();
    let feet_mid = (last.feet[0][0] + last.feet[1][0]) / 2.0;
    println!(
        "{} steps, {:.1} s; ZMP margin at least {:.4} m; feet end at x {:.4}, CoM at {:.4}",
        w.steps.len() - 2,
        last.t,
        worst,
        feet_mid,
        last.com[0]
    );
    assert!(
        worst > 0.0,
        "the ZMP left the support polygon by {}",
        -worst
    );
    assert!((feet_mid - 1.5).abs() < 0.05);
    // The CoM ends over the middle of the soles (the ankle is 3 cm behind the sole's centre).
    assert!((last.com[0] - 0.03 - 1.5).abs() < 0.05, "{}", last.com[0]);
    assert!(last.com[1].abs() < 0.01);
    // Every step is within the step length, feet alternate.
    for p in w.steps.windows(2) {
        assert_ne!(p[0].foot, p[1].foot);
        assert!((p[1].x - p[0].x).abs() <= 0.2 + 1e-9);
    }
}

#[test]
fn step_length_and_period_change_while_walking() {
    let mut w = WalkingPattern::new(1.5, Gait::default(), 0.78, 0.01).unwrap();
    while w.samples.len() < 200 {
        w.step();
    }
    let before = w.steps.clone();
    let slow = Gait {
        step_length: 0.12,
        period: 1.0,
        ..Gait::default()
    };
    w.set_gait(slow).unwrap();
    w.run();
    assert!(check(&w) > 0.0, "ZMP left the polygon after the change");
    // Steps begun (or beginning within the change delay) are unchanged; later ones are
    // shorter and slower.
    let t_change = 2.0;
    let taken = before
        .iter()
        .filter(|s| s.t_land - s.period <= t_change + robotd::motion::walking::CHANGE_DELAY_S)
        .count();
    assert_eq!(&w.steps[..taken], &before[..taken]);
    let later: Vec<_> = w.steps[taken..].windows(2).collect();
    assert!(!later.is_empty());
    for p in later {
        assert!((p[1].x - p[0].x).abs() <= 0.12 + 1e-9);
        assert!((p[1].t_land - p[0].t_land - 1.0).abs() < 1e-9);
    }
    let last = w.samples.last().unwrap();
    assert!(((last.feet[0][0] + last.feet[1][0]) / 2.0 - 1.5).abs() < 0.05);
}

#[test]
fn a_gait_change_at_any_moment_keeps_the_zmp_in_the_support_polygon() {
    // Every 0.1 s of the walk, standing still before the first step included (a change at
    // 0.5 s once planned the first step at once, and the ZMP left the polygon by 1.27 m).
    let gaits = [(0.1, 0.8), (0.3, 0.5), (0.12, 1.2)];
    for (step_length, period) in gaits {
        let mut t_change = 0.0;
        while t_change < 8.0 {
            let mut w = WalkingPattern::new(1.5, Gait::default(), 0.78, 0.01).unwrap();
            while w.samples.last().is_none_or(|s| s.t < t_change) {
                if w.step().is_none() {
                    break;
                }
            }
            w.set_gait(Gait {
                step_length,
                period,
                ..Gait::default()
            })
            .unwrap();
            w.run();
            let worst = check(&w);
            assert!(
                worst > 0.0,
                "a change to {step_length} m, {period} s at {t_change:.1} s: the ZMP left the \
                 polygon by {:.3} m",
                -worst
            );
            t_change += 0.1;
        }
    }
}

#[test]
fn bad_gaits_are_refused() {
    let bad = Gait {
        step_length: 0.9,
        ..Gait::default()
    };
    assert!(WalkingPattern::new(1.5, bad, 0.78, 0.01).is_err());
    let bad = Gait {
        period: 0.1,
        ..Gait::default()
    };
    let e = WalkingPattern::new(1.5, bad, 0.78, 0.01).err().unwrap();
    assert!(e.to_string().contains("period"), "{e}");
}

#[test]
fn mybot_walks_to_a_target_in_the_simulation() {
    use robotd::ioa::approach::{ANKLE_HEIGHT, walk};
    let spec = robotd::robot::load_robot(
        &std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("robots"),
        "mybot-ksr",
    )
    .unwrap();
    let config = robotd::config::Config::builtin();
    let slower = Gait {
        step_length: 0.15,
        period: 0.9,
        ..Gait::default()
    };
    let log = walk(&spec, &config, 1.5, Gait::default(), Some((4.0, slower))).unwrap();
    assert!(
        log.worst_ik_m < 1e-3,
        "legs' IK missed by {}",
        log.worst_ik_m
    );
    // Stance feet (where the simulated joints put them) stay on the floor and do not slide.
    let mut worst_z: f64 = 0.0;
    let mut worst_slide: f64 = 0.0;
    // Stance: on the floor for the last 0.1 s (the servos lag at a landing).
    for (k, (s, f)) in log.samples.iter().zip(&log.feet).enumerate() {
        for (fi, (got, want)) in f.iter().zip(&s.feet).enumerate() {
            if k >= 10 && log.samples[k - 10..=k].iter().all(|p| p.support[fi]) {
                worst_z = worst_z.max((got[2] - ANKLE_HEIGHT).abs());
                let d = ((got[0] - want[0]).powi(2) + (got[1] - want[1]).powi(2)).sqrt();
                worst_slide = worst_slide.max(d);
            }
        }
    }
    let end = log.feet.last().unwrap();
    let mid = (end[0][0] + end[1][0]) / 2.0;
    println!(
        "stance feet: height error at most {worst_z:.4} m, off their footprints at most {worst_slide:.4} m; feet end at {mid:.4} m"
    );
    assert!(worst_z < 0.01 && worst_slide < 0.02);
    assert!((mid - 1.5).abs() < 0.05);
    let pelvis = log.pelvis.last().unwrap();
    assert!(pelvis[0] > 1.4 && pelvis[0] < 1.65, "{pelvis:?}");
}

#[test]
fn a_walk_that_turns_ends_at_the_goal_stance_with_the_zmp_in_the_support_polygon() {
    use robotd::motion::walking::{Stance, wrap};
    // Behind and to the left: turn about 120 degrees, walk, turn to face -x.
    let goal = Stance::new(-0.8, 1.0, std::f64::consts::PI);
    let g = Gait::default();
    let mut w = WalkingPattern::to(goal, g, 0.78, 0.01).unwrap();
    w.run();
    let worst = check(&w);
    assert!(
        worst > 0.0,
        "the ZMP left the support polygon by {}",
        -worst
    );
    let last = w.samples.last().unwrap();
    let mid = [
        (last.feet[0][0] + last.feet[1][0]) / 2.0,
        (last.feet[0][1] + last.feet[1][1]) / 2.0,
    ];
    assert!(
        (mid[0] - goal.x).abs() < 1e-6 && (mid[1] - goal.y).abs() < 1e-6,
        "{mid:?}"
    );
    for y in last.feet_yaw {
        assert!(
            wrap(y - goal.yaw).abs() < 1e-9,
            "a foot ends at heading {y}"
        );
    }
    // Each step turns at most max_turn and lands within a step length of the other foot's
    // walking line; the feet alternate.
    for p in w.steps.windows(2) {
        assert_ne!(p[0].foot, p[1].foot);
        assert!(wrap(p[1].yaw - p[0].yaw).abs() <= g.max_turn + 1e-9);
    }
    let turned: f64 = w
        .steps
        .windows(2)
        .map(|p| wrap(p[1].yaw - p[0].yaw).abs())
        .sum();
    println!(
        "{} steps, turned {turned:.2} rad in all, margin {worst:.4} m",
        w.steps.len() - 2
    );
    assert!(
        turned > 3.0,
        "it should turn about 2 + 1.1 rad, turned {turned}"
    );
}

#[test]
fn a_short_goal_behind_is_walked_to_backwards() {
    use robotd::motion::walking::Stance;
    let mut w =
        WalkingPattern::to(Stance::new(-0.4, 0.0, 0.0), Gait::default(), 0.78, 0.01).unwrap();
    w.run();
    assert!(w.steps.iter().all(|s| s.yaw.abs() < 1e-12), "it turned");
    assert!(check(&w) > 0.0);
}
