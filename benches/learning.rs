//! Motions learned from demonstration: fitting a GMM with K = 5 by EM on 1,000 samples of 7
//! dimensions (5 demonstrations of 200 steps: time plus 6 joints), Gaussian mixture regression
//! over 200 steps, morphing the pour (whole, and its tipping phase learned and morphed on its
//! own, as `robotd run` plays it), one walking-pattern sample, and planning the move's upright
//! carry of a held bottle for Mybot-KSR's right arm.
//!
//! cargo bench --bench learning

use criterion::{Criterion, criterion_group, criterion_main};
use rand::{RngExt, SeedableRng};

use robotd::motion::learned::LearnedMotion;
use robotd::motion::learned::gmm::{FitSettings, Gmm};
use robotd::motion::walking::{Gait, WalkingPattern};

/// Five demonstrations of a smooth 6-joint motion with seeded variation in timing and amplitude.
fn data() -> Vec<Vec<f64>> {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
    let mut rows = Vec::new();
    for _ in 0..5 {
        let amp: Vec<f64> = (0..6)
            .map(|_| 0.5 + rng.random_range(-0.05..0.05))
            .collect();
        let phase: f64 = rng.random_range(-0.1..0.1);
        for i in 0..200 {
            let t = i as f64 / 199.0 * 4.0;
            let mut r = vec![t];
            for (j, a) in amp.iter().enumerate() {
                let u = t / 4.0 + phase * 0.1;
                r.push(
                    a * (std::f64::consts::PI * u * (1.0 + j as f64 * 0.2)).sin()
                        + rng.random_range(-0.005..0.005),
                );
            }
            rows.push(r);
        }
    }
    rows
}

fn bench(c: &mut Criterion) {
    let rows = data();
    let s = FitSettings::default();
    let (g, rep) = Gmm::fit(&rows, 5, &s).unwrap();
    println!(
        "K = 5 on {} samples of 7 dimensions: {} EM iterations",
        rows.len(),
        rep.iterations
    );
    c.bench_function("gmm_fit_k5_1000x7", |b| {
        b.iter(|| Gmm::fit(&rows, 5, &s).unwrap().1.iterations)
    });
    let r = g.regressor(&[0], &[1, 2, 3, 4, 5, 6]).unwrap();
    c.bench_function("gmr_200_steps_6_outputs", |b| {
        b.iter(|| {
            let mut acc = 0.0;
            for i in 0..200 {
                acc += r.predict(&[i as f64 / 199.0 * 4.0]).0[0];
            }
            acc
        })
    });
    let demos = robotd::ioa::skill::load_demos(
        &std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tasks"),
        robotd::ioa::skill::Skill::Pour,
    )
    .unwrap();
    let m = LearnedMotion::learn(&demos, None, 200, 0).unwrap();
    let s0 = m.mean[0].clone();
    let g0 = m.mean.last().unwrap().clone();
    c.bench_function("pour_morph_200_steps", |b| {
        b.iter(|| {
            m.morph(&s0, &[g0[0] + 0.05, g0[1], g0[2], g0[3]], 0.0)
                .unwrap()
                .len()
        })
    });
    let ph = robotd::ioa::nodes::PourPhases::of(&m).unwrap();
    let ph = (ph.tip, ph.steepest);
    c.bench_function("pour_tipping_phase_learn_and_morph", |b| {
        b.iter(|| {
            let (a, z) = (&m.mean[ph.0], &m.mean[ph.1]);
            let start = [a[0] + 0.03, a[1], a[2], a[3]];
            let goal = [start[0] + z[0] - a[0], start[1] + z[1] - a[1], z[2], z[3]];
            m.morph_part(ph.0, ph.1, &start, &goal, 0.3).unwrap().len()
        })
    });
    let (top, axis, q0, points) = carry_problem();
    let free = |_: &[f64], _: &nalgebra::Vector3<f64>| None;
    c.bench_function("carry_plan_move_over_the_bowl", |b| {
        b.iter(|| {
            robotd::motion::carry::plan(&top, &axis, &q0, &points, 0.15, 0.01, &free)
                .unwrap()
                .q
                .len()
        })
    });
    c.bench_function("walking_pattern_1_5m", |b| {
        b.iter(|| {
            let mut w = WalkingPattern::new(1.5, Gait::default(), 0.78, 0.01).unwrap();
            w.run().len()
        })
    });
}

/// Mybot-KSR standing where the pour's approach leaves it (seed 1), its right hand holding a
/// bottle where the grasp takes it: the chain to the bottle's top, its axis in the palm, the
/// arm's joints, and the move's waypoints to 0.29 m over the bowl.
fn carry_problem() -> (
    robotd::motion::Chain,
    nalgebra::Vector3<f64>,
    Vec<f64>,
    Vec<nalgebra::Vector3<f64>>,
) {
    use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
    use robotd::motion::carry::{Held, waypoints};
    use robotd::motion::collision::scene::PlanningScene;
    use robotd::motion::planning::arm::ArmProblem;
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut spec = robotd::robot::load_robot(&root.join("robots"), "mybot-ksr").unwrap();
    spec.base_pose = Isometry3::from_parts(
        Translation3::new(0.09, 0.12, 0.72),
        UnitQuaternion::from_axis_angle(&Vector3::z_axis(), -0.08),
    );
    let arm = spec
        .arms
        .iter()
        .find(|a| a.name == "right")
        .unwrap()
        .clone();
    let p = ArmProblem::new(&spec, &arm, &spec.home, &PlanningScene::default()).unwrap();
    let g = robotd::ioa::nodes::MYBOT_GRASP;
    let centre = Vector3::new(0.38, -0.13, 0.86);
    let q = g
        .hold_at(&p.chain, &centre, &p.arm_q(&spec.home), 500)
        .unwrap();
    let held = Held {
        geometry: g,
        below: 0.154,
        above: 0.066,
    };
    let top = held.top_chain(&p.chain);
    let from = top.fk(&q).translation.vector;
    let goal = Vector3::new(0.44, 0.04, 1.05);
    (
        top,
        g.axis_in_palm,
        q,
        waypoints(&from, &goal, goal.z + 0.05),
    )
}

criterion_group!(benches, bench);
criterion_main!(benches);
