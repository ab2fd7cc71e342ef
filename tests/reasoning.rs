//! iOA's reasoning part: the lambda measure and fuzzy integrals against independent formulas,
//! behaviour selection, learning from recommendations, sequencing, and head control on the
//! simulated Mybot-KSR.

mod common;

use nalgebra::{Point3, Vector3};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use robotd::config::Config;
use robotd::hardware::{Hardware, JointTarget};
use robotd::reasoning::{
    Attention, Behaviour, BehaviourSelector, GazeEvent, GazeState, HeadControl, LambdaMeasure,
    LinkMatrix, Sequencer, Situation, integrate,
};
use robotd::robot::Fidelity;

/// g(A) by the closed form (prod_{i in A}(1 + lambda g_i) - 1) / lambda (sum for lambda = 0).
fn closed_form(g: &[f64], lambda: f64, set: &[usize]) -> f64 {
    if lambda == 0.0 {
        set.iter().map(|&i| g[i]).sum()
    } else {
        (set.iter().fold(1.0, |p, &i| p * (1.0 + lambda * g[i])) - 1.0) / lambda
    }
}

/// The Choquet integral by its definition, with the closed-form measure.
fn choquet_by_definition(g: &[f64], lambda: f64, f: &[f64]) -> f64 {
    let mut idx: Vec<usize> = (0..f.len()).collect();
    idx.sort_by(|&a, &b| f[a].total_cmp(&f[b]));
    let mut sum = 0.0;
    let mut prev = 0.0;
    for j in 0..idx.len() {
        sum += (f[idx[j]] - prev) * closed_form(g, lambda, &idx[j..]);
        prev = f[idx[j]];
    }
    sum
}

#[test]
fn lambda_and_choquet_agree_with_the_closed_forms() {
    let cases: [(&[f64], &[f64]); 5] = [
        (&[0.1, 0.2, 0.3], &[0.9, 0.1, 0.5]), // sum < 1: lambda > 0
        (&[0.5, 0.3, 0.2], &[0.4, 0.8, 0.6]), // sum = 1: lambda = 0
        (&[0.6, 0.5, 0.4], &[0.3, 0.7, 0.2]), // sum > 1: lambda < 0
        (&[0.05, 0.1, 0.15, 0.2, 0.1], &[0.2, 0.4, 0.6, 0.8, 1.0]), // five, lambda > 0
        (&[0.4, 0.3, 0.5, 0.2, 0.35], &[0.9, 0.1, 0.3, 0.7, 0.5]), // five, lambda < 0
    ];
    let mut signs = Vec::new();
    for (g, f) in cases {
        let m = LambdaMeasure::new(g).unwrap();
        let l = m.lambda();
        signs.push(l.partial_cmp(&0.0).unwrap());
        // The defining equation.
        let lhs = g.iter().fold(1.0, |p, &gi| p * (1.0 + l * gi));
        assert!(
            (lhs - (1.0 + l)).abs() < 1e-12,
            "{g:?}: residual {}",
            lhs - 1.0 - l
        );
        // Every subset's measure against the closed form.
        let n = g.len();
        for mask in 1u32..(1 << n) {
            let set: Vec<usize> = (0..n).filter(|i| mask & (1 << i) != 0).collect();
            let want = if set.len() == n {
                1.0
            } else {
                closed_form(g, l, &set)
            };
            assert!((m.measure(&set) - want).abs() < 1e-9, "{g:?} {set:?}");
        }
        let r = integrate(&m, f).unwrap();
        let want = choquet_by_definition(g, l, f);
        assert!(
            (r.choquet - want).abs() < 1e-9,
            "{g:?}: {} vs {want}",
            r.choquet
        );
        assert!(r.sugeno <= f.iter().cloned().fold(0.0, f64::max) + 1e-12);
    }
    use std::cmp::Ordering::*;
    assert_eq!(signs, [Greater, Equal, Less, Greater, Less]);
}

fn selector() -> (Config, BehaviourSelector) {
    let c = Config::builtin();
    let s = BehaviourSelector::new(&c.reasoning, LinkMatrix::new()).unwrap();
    (c, s)
}

#[test]
fn approach_when_far_grasp_when_near_look_around_when_lost() {
    let (c, s) = selector();
    let grasp = &c.reasoning.procedure("grasp").unwrap().candidates;
    for (situation, want) in [
        ([2.0, 2.3, 0.5, 90.0], Behaviour::Approach),
        ([1.2, 1.4, 0.4, 0.0], Behaviour::Approach),
        ([0.4, 0.05, 0.5, 90.0], Behaviour::Grasp),
        ([0.3, 0.1, 0.3, 45.0], Behaviour::Grasp),
        ([5.0, 5.0, 0.5, 90.0], Behaviour::LookAround),
    ] {
        assert_eq!(
            s.select(&situation, &Behaviour::ALL).unwrap(),
            want,
            "{situation:?}, all behaviours"
        );
        assert_eq!(
            s.select(&situation, grasp).unwrap(),
            want,
            "{situation:?}, grasp procedure"
        );
    }
    // Out of range: clamped and reported.
    let e = s.evaluate(&[9.0, 9.0, 0.0, -5.0], &Behaviour::ALL).unwrap();
    assert_eq!(e.winner, Behaviour::LookAround);
    assert_eq!(e.clamped.len(), 3);
    assert!(
        s.evaluate(&[f64::NAN, 0.0, 0.0, 0.0], &Behaviour::ALL)
            .is_err()
    );
    assert!(s.evaluate(&[1.0, 1.0, 0.0, 0.0], &[]).is_err());
}

/// The recommender: a person who knows when each behaviour of the grasp procedure is right.
fn recommend(s: &Situation) -> Behaviour {
    if s[0] >= 4.5 {
        Behaviour::LookAround
    } else if s[0] > 0.675 {
        Behaviour::Approach
    } else if s[1] > 0.525 {
        Behaviour::BendBody
    } else {
        Behaviour::Grasp
    }
}

/// A clear-cut situation: 15 % unseen objects, otherwise away from the recommender's boundaries.
fn situation(rng: &mut ChaCha8Rng) -> Situation {
    if rng.random::<f64>() < 0.15 {
        return [5.0, 5.0, 0.4, 90.0];
    }
    loop {
        let s1: f64 = rng.random_range(0.05..3.5);
        let s2: f64 = if s1 < 0.675 {
            rng.random_range(0.0..1.0)
        } else {
            s1 * rng.random_range(0.9..1.2)
        };
        let clear = (s1 - 0.675).abs() > 0.05 && (s1 > 0.675 || (s2 - 0.525).abs() > 0.05);
        if clear {
            return [
                s1,
                s2,
                rng.random_range(0.1..1.0),
                rng.random_range(0.0..180.0),
            ];
        }
    }
}

#[test]
fn twenty_recommendations_teach_a_mistaught_selector() {
    let c = Config::builtin();
    let grasp = c.reasoning.procedure("grasp").unwrap().candidates.clone();
    // A selector that has learned to neglect approaching: its link strengths for b2 are tiny.
    let mut rows = vec![[1.0; 4]; 7];
    rows[Behaviour::Approach.index()] = [0.01; 4];
    let mut s = BehaviourSelector::new(&c.reasoning, LinkMatrix::from_rows(rows).unwrap()).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let held_out: Vec<Situation> = (0..400).map(|_| situation(&mut rng)).collect();
    let agreement = |s: &BehaviourSelector| {
        held_out
            .iter()
            .filter(|x| s.select(x, &grasp).unwrap() == recommend(x))
            .count() as f64
            / held_out.len() as f64
    };
    let before = agreement(&s);
    let mut train = ChaCha8Rng::seed_from_u64(1234);
    for _ in 0..20 {
        let x = situation(&mut train);
        s.recommend(&x, recommend(&x)).unwrap();
    }
    let after = agreement(&s);
    println!(
        "agreement with the recommender on 400 held-out situations: {before:.3} before, {after:.3} after 20 recommendations"
    );
    assert!(
        before < 0.8,
        "the mistaught selector should disagree often: {before}"
    );
    assert!(after >= 0.95, "after teaching: {after}");
    let sum: f64 = s.links().rows().iter().flatten().sum();
    assert!((sum - 1.0).abs() < 1e-12);
}

#[test]
fn a_procedure_unfolds_into_behaviours_as_the_situation_changes() {
    let (c, s) = selector();
    let mut seq = Sequencer::new(c.reasoning.procedure("grasp").unwrap().clone());
    let steps = [
        [5.0, 5.0, 0.5, 90.0], // the bottle is not seen
        [5.0, 5.0, 0.5, 90.0], // still not: no re-evaluation, same behaviour
        [2.0, 2.2, 0.5, 90.0], // seen, out of reach
        [1.0, 1.1, 0.5, 90.0],
        [0.45, 0.8, 0.5, 90.0], // within reach of the body, but beyond the arm's
        [0.45, 0.1, 0.5, 90.0], // within reach of the hand
    ];
    let chosen: Vec<Behaviour> = steps.iter().map(|x| seq.update(&s, x).unwrap()).collect();
    assert_eq!(
        seq.history(),
        [
            Behaviour::LookAround,
            Behaviour::Approach,
            Behaviour::BendBody,
            Behaviour::Grasp
        ]
    );
    assert_eq!(chosen[1], Behaviour::LookAround);
    assert!(!seq.is_complete(false));
    assert!(seq.is_complete(true));
    // The objects vanish: back to looking around.
    assert_eq!(
        seq.update(&s, &[5.0, 5.0, 0.5, 90.0]).unwrap(),
        Behaviour::LookAround
    );
}

#[test]
fn head_control_keeps_the_moving_object_in_view() {
    let spec = common::robot("mybot-ksr");
    // A faster sweep than the default 8 s, so that the 3 s of looking around show both sides.
    let mut config = Config::builtin();
    config.attention.sweep_period_s = 3.0;
    let yaw = spec.dof("neck_yaw").unwrap();
    let pitch = spec.dof("neck_pitch").unwrap();
    let head = HeadControl::new(yaw, pitch, spec.camera_link, config.attention.clone());
    let mut attention = Attention::new(&config.attention);
    attention.handle(GazeEvent::ObjectsFound {
        task_recognized: true,
    });
    assert_eq!(attention.state(), GazeState::GazeOm);
    // The red bottle of the pour task, as perception would report it.
    let om = Point3::new(0.40, -0.12, 0.81);
    let mut angle = f64::NAN;
    let mut look_yaw = Vec::new();
    let hw = common::simulate(
        &spec,
        &config,
        Fidelity::Actuator,
        4.6,
        |t| {
            if t >= 1.5 && attention.state() != GazeState::LookAround {
                attention.handle(GazeEvent::ObjectsLost);
            }
            attention.handle(GazeEvent::Elapsed(0.01));
            let h = head.head_targets(
                &attention,
                &spec.model,
                &spec.base_pose,
                &spec.home,
                Some(&om),
                None,
            );
            let (y, p) = (h.yaw, h.pitch);
            let mut q: Vec<Option<JointTarget>> = vec![None; spec.dof_count()];
            q[yaw] = Some(JointTarget::Position(y));
            q[pitch] = Some(JointTarget::Position(p));
            q
        },
        |t, hw| {
            let cam = hw.sensors().camera_pose;
            if (t - 1.4).abs() < 1e-9 {
                let axis = cam.rotation * Vector3::z();
                let to = (om - cam.translation.vector).coords.normalize();
                angle = axis.angle(&to).to_degrees();
            }
            if t > 1.5 && ((t * 1e6).round() as u64).is_multiple_of(100_000) {
                look_yaw.push(hw.sensors().joints[yaw].position);
            }
        },
    );
    assert!(
        angle < 2.0,
        "the camera looks {angle:.2} degrees away from OM"
    );
    // Then the objects are lost: the head sweeps to both sides.
    assert_eq!(attention.state(), GazeState::LookAround);
    let (lo, hi) = look_yaw
        .iter()
        .fold((f64::MAX, f64::MIN), |(a, b), &v| (a.min(v), b.max(v)));
    assert!(lo < -0.3 && hi > 0.3, "sweep from {lo} to {hi}");
    assert!(hw.sensors().joints.len() == 50);
}

#[test]
fn situational_information_from_the_world_drives_the_choice() {
    use robotd::reasoning::situation::{SituationFrames, SituationObjects, at, situation};
    let spec = common::robot("mybot-ksr");
    let (c, s) = selector();
    let grasp = &c.reasoning.procedure("grasp").unwrap().candidates;
    let frames = SituationFrames::for_model(&spec.model, "torso", &["l_hand", "r_hand"]).unwrap();
    let q = &spec.home;
    let sit = |target: Option<Vector3<f64>>| {
        situation(
            &spec.model,
            &spec.base_pose,
            q,
            &frames,
            &SituationObjects {
                target: target.map(at),
                grasped: None,
            },
        )
    };
    // The red bottle on the pour table, 1.5 m away, and not seen at all.
    let on_table = sit(Some(Vector3::new(0.40, -0.12, 0.81)));
    let far = sit(Some(Vector3::new(1.9, -0.12, 0.81)));
    let lost = sit(None);
    assert!(on_table[0] < 0.6 && on_table[1] < 0.5, "{on_table:?}");
    assert!((far[0] - 1.93).abs() < 0.1, "{far:?}");
    assert_eq!(lost, [5.0, 5.0, 0.0, 0.0]);
    assert_eq!(s.select(&far, grasp).unwrap(), Behaviour::Approach);
    assert_eq!(s.select(&lost, grasp).unwrap(), Behaviour::LookAround);
    // Within reach of the body and of an arm: grasp (the arm reaches by RRT*).
    assert_eq!(s.select(&on_table, grasp).unwrap(), Behaviour::Grasp);
    let hand = spec.model.link_by_name("r_hand").unwrap();
    let at_hand = (spec.base_pose * spec.model.link_poses(q)[hand])
        .translation
        .vector
        + Vector3::new(0.0, 0.0, -0.05);
    let near = sit(Some(at_hand));
    assert!(near[1] < 0.1, "{near:?}");
    assert_eq!(s.select(&near, grasp).unwrap(), Behaviour::Grasp);
}

/// The situation node serves the recalled task's procedures in order: it moves on when the
/// behaviour generation reports the current procedure's completing behaviour done (not another
/// behaviour, not a failure), and ends the run after the last.
#[test]
fn the_situation_node_sequences_the_procedures_on_the_behaviours_status() {
    use robotd::clock::Schedule;
    use robotd::ioa::nodes::{SITUATION_SPEC, SituationNode};
    use robotd::msg::{
        BehaviourState, BehaviourStatus, JointStates, Msg, ProcedureStep, RecalledTask,
        TrackedObject, TrackedObjects,
    };
    use robotd::reasoning::situation::SituationFrames;
    use robotd::runtime::Harness;
    let spec = common::robot("mybot-ksr");
    let config = Config::builtin();
    let frames = SituationFrames::for_model(&spec.model, "torso", &["l_hand", "r_hand"]).unwrap();
    let node = SituationNode::new(
        spec.model.clone(),
        frames,
        spec.base_pose,
        config.reasoning.procedures.clone(),
        robotd::ioa::nodes::CarryGoals {
            clearance_m: config.motion.carry.clearance_m,
            pour_tilt: config.motion.pour.tilt_deg.to_radians(),
            set_down_m: config.motion.carry.set_down_m,
        },
    );
    let mut h = Harness::new(
        Box::new(node),
        SITUATION_SPEC,
        Schedule::new(10_000, &[]),
        &[false; 6],
    );
    h.start().unwrap();
    let step = |p: &str| ProcedureStep {
        procedure: p.into(),
        moving_object: Some("red bottle".into()),
        aimed_object: Some("bowl".into()),
        learned: None,
    };
    h.feed(
        "task",
        Msg::RecalledTask(RecalledTask {
            task: "pour".into(),
            activation: 1.0,
            procedures: vec![step("grasp"), step("move"), step("put down")],
            cannot: None,
            ..Default::default()
        }),
    )
    .unwrap();
    let q = spec.home.clone();
    let served = |h: &mut Harness, status: Option<(&str, &str, BehaviourState)>| {
        if let Some((p, b, state)) = status {
            h.feed(
                "status",
                Msg::BehaviourStatus(BehaviourStatus {
                    stamp_us: 0,
                    procedure: p.into(),
                    behaviour: b.into(),
                    state,
                    detail: String::new(),
                    objects: Vec::new(),
                    from_here: false,
                }),
            )
            .unwrap();
        }
        // Both targets, a little farther each time, so that the node has news to publish.
        let x = 1.0 + 1e-6 * h.next_us() as f64;
        let track = |class: &str| TrackedObject {
            id: 0,
            class: class.into(),
            score: 1.0,
            color: [0.5; 3],
            position: [x, 0.0, 0.8],
            half_extents: [0.05; 3],
            first_seen_us: 0,
            last_seen_us: 0,
            sightings: 9,
            visible: true,
            touching: None,
            missed_us: 0,
        };
        h.feed(
            "objects",
            Msg::TrackedObjects(TrackedObjects {
                stamp_us: h.next_us(),
                objects: vec![track("red bottle"), track("bowl")],
            }),
        )
        .unwrap();
        h.feed(
            "states",
            Msg::JointStates(JointStates {
                stamp_us: h.next_us(),
                position: q.clone(),
                velocity: vec![0.0; q.len()],
            }),
        )
        .unwrap();
        let (_, out) = h.tick().unwrap();
        out.into_iter().find_map(|(_, m)| match m {
            Msg::Situation(s) => Some(s.procedure),
            _ => None,
        })
    };
    assert_eq!(served(&mut h, None).as_deref(), Some("grasp"));
    // Approach done, or the grasp failed: still the grasp.
    let s = served(&mut h, Some(("grasp", "approach", BehaviourState::Done)));
    assert_eq!(s.as_deref(), Some("grasp"));
    let s = served(&mut h, Some(("grasp", "grasp", BehaviourState::Failed)));
    assert_eq!(s.as_deref(), Some("grasp"));
    // The grasp done: the move; the move done: the put down ("put down" is `put-down`).
    let s = served(&mut h, Some(("grasp", "grasp", BehaviourState::Done)));
    assert_eq!(s.as_deref(), Some("move"));
    let s = served(&mut h, Some(("move", "move", BehaviourState::Done)));
    assert_eq!(s.as_deref(), Some("put down"));
    assert_eq!(
        served(&mut h, Some(("put down", "move", BehaviourState::Done))),
        None
    );
}
