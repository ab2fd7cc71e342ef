//! Motion: kinematics agree, planned paths are collision-free, the anytime cost never grows,
//! targets are reached in order through the Hardware trait, the closer arm is chosen.

mod common;

use nalgebra::{Isometry3, Point3};
use rand::{RngExt, SeedableRng};
use robotd::config::Config;
use robotd::hardware::SafetyLimits;
use robotd::hardware::sim::SimBuilder;
use robotd::ioa::anytime::execute_goals;
use robotd::motion::collision::scene::PlanningScene;
use robotd::motion::kinematics::chain::{IkSettings, pose_error};
use robotd::motion::planning::anytime::Anytime;
use robotd::motion::planning::anytime::ExecSettings;
use robotd::motion::planning::arm::{ArmProblem, closer_arm};
use robotd::motion::planning::planner::{Budget, PlannerKind, plan};
use robotd::motion::planning::post::shortcut;
use robotd::motion::planning::rrt_star::{RrtStar, RrtStarSettings};
use robotd::motion::planning::space::{Space, Validity};
use robotd::motion::{OpwParams, Problem};

fn bench() -> Problem {
    Problem::load(&common::repo().join("tests/data/tx40-tabletop.toml")).unwrap()
}

/// Re-checks every segment by sampling it ten times finer than the benchmark's resolution
/// (the planners check motions exactly, by conservative advancement).
fn densely_valid<V: Validity + ?Sized>(space: &Space, v: &V, path: &[Vec<f64>]) -> bool {
    let fine = Space {
        resolution: space.resolution / 10.0,
        ..space.clone()
    };
    fine.path_valid_sampled(v, path)
}

fn tabletop_scene() -> PlanningScene {
    PlanningScene::parse(
        r#"
        [[obstacles]]
        name = "table"
        type = "box"
        position = [0.0, 0.0, -0.05]
        half_extents = [1.0, 1.0, 0.05]
        [[obstacles]]
        name = "post"
        type = "cylinder"
        position = [0.35, 0.0, 0.2]
        radius = 0.04
        height = 0.4
        [[obstacles]]
        name = "ball"
        type = "sphere"
        position = [0.2, 0.35, 0.25]
        radius = 0.06
        "#,
    )
    .unwrap()
}

#[test]
fn rrt_star_solves_the_benchmark_and_its_paths_are_collision_free_when_rechecked_densely() {
    let p = bench();
    let settings = RrtStarSettings::default();
    for seed in 0..5 {
        // An iteration budget: reproducible whatever the machine's speed.
        let budget = Budget {
            time_s: f64::INFINITY,
            iterations: Some(3000),
        };
        let r = plan(
            &p.space,
            &p.model,
            &p.start,
            &p.goal,
            PlannerKind::RrtStar,
            &settings,
            budget,
            seed,
        )
        .unwrap();
        assert!(r.success, "seed {seed}");
        let path = r.path.unwrap();
        assert!(densely_valid(&p.space, &p.model, &path), "seed {seed}");
        let cost = r.final_cost.unwrap();
        // The straight line (1.3148 rad) collides; OMPL's BIT* reaches 2.22 rad in 1 s.
        assert!(cost > 1.3148 && cost < 2.6, "seed {seed}: {cost}");
        let short = shortcut(&p.space, &p.model, &path, 200, seed);
        assert!(densely_valid(&p.space, &p.model, &short));
        assert!(robotd::motion::planning::space::path_length(&short) <= cost + 1e-9);
    }
}

#[test]
fn rrt_connect_paths_are_collision_free_and_a_run_is_reproducible_from_its_seed() {
    let p = bench();
    let budget = Budget {
        time_s: f64::INFINITY,
        iterations: Some(5000),
    };
    let s = RrtStarSettings::default();
    let a = plan(
        &p.space,
        &p.model,
        &p.start,
        &p.goal,
        PlannerKind::RrtConnect,
        &s,
        budget,
        7,
    )
    .unwrap();
    let b = plan(
        &p.space,
        &p.model,
        &p.start,
        &p.goal,
        PlannerKind::RrtConnect,
        &s,
        budget,
        7,
    )
    .unwrap();
    assert!(a.success);
    assert_eq!(a.path, b.path);
    assert!(densely_valid(&p.space, &p.model, a.path.as_ref().unwrap()));
    let c = plan(
        &p.space,
        &p.model,
        &p.start,
        &p.goal,
        PlannerKind::RrtStar,
        &s,
        Budget {
            iterations: Some(500),
            ..budget
        },
        7,
    )
    .unwrap();
    let d = plan(
        &p.space,
        &p.model,
        &p.start,
        &p.goal,
        PlannerKind::RrtStar,
        &s,
        Budget {
            iterations: Some(500),
            ..budget
        },
        7,
    )
    .unwrap();
    assert_eq!(c.path, d.path);
}

#[test]
fn the_tree_stays_consistent_and_the_anytime_cost_never_increases() {
    let p = bench();
    let settings = RrtStarSettings::default();
    let mut t = RrtStar::new(&p.space, &p.model, &p.start, &p.goal, settings, 3);
    assert!(t.solve_first(3, |it| it > 10_000));
    let mut last = t.best_cost().unwrap();
    for _ in 0..2000 {
        t.step();
        let c = t.best_cost().unwrap();
        assert!(c <= last + 1e-12);
        last = c;
    }
    t.check_invariants().unwrap();
    // Consumed edge by edge while improving: the total never grows and ends at the goal.
    let mut any = Anytime::new(&p.space, &p.model, &p.start, &p.goal, settings, 5, 10_000).unwrap();
    let mut last = any.total_cost();
    let mut here = p.start.clone();
    let mut walked = vec![here.clone()];
    while let Some(next) = any.commit_next() {
        assert!(p.space.motion_valid(&p.model, &here, &next));
        here = next;
        walked.push(here.clone());
        any.improve(300);
        let c = any.total_cost();
        assert!(c <= last + 1e-9, "{c} > {last}");
        last = c;
    }
    assert!(any.at_goal());
    assert_eq!(walked.last().unwrap(), &p.goal);
    assert!((robotd::motion::planning::space::path_length(&walked) - last).abs() < 1e-9);
    assert!(densely_valid(&p.space, &p.model, &walked));
}

#[test]
fn an_anytime_plan_detached_between_cycles_goes_on_exactly_as_one_never_detached() {
    // A behaviour that owns its planning problem keeps the planner detached between control
    // cycles; attached again, it must grow and commit as if it had run on uninterrupted.
    let p = bench();
    let settings = RrtStarSettings::default();
    let mut kept =
        Anytime::new(&p.space, &p.model, &p.start, &p.goal, settings, 9, 10_000).unwrap();
    let mut held = Anytime::new(&p.space, &p.model, &p.start, &p.goal, settings, 9, 10_000)
        .unwrap()
        .detach();
    let (mut a, mut b) = (Vec::new(), Vec::new());
    for _ in 0..40 {
        kept.improve(25);
        a.push((kept.total_cost(), kept.commit_next()));
        let mut any = Anytime::attach(&p.space, &p.model, held).unwrap();
        any.improve(25);
        b.push((any.total_cost(), any.commit_next()));
        held = any.detach();
    }
    assert_eq!(a, b);
    assert!(
        a.iter().any(|(_, next)| next.is_none()),
        "the plan reached its goal"
    );
    // Between two states a free straight line joins, the plan is that line, and nothing can
    // improve on it by more than `NEAR_OPTIMAL`: improving runs no iteration. (The bench
    // problem's plan above is 50 % longer than its colliding straight line, and improves.)
    let mid: Vec<f64> = p.start.iter().map(|x| x + 0.01).collect();
    assert!(p.space.motion_valid(&p.model, &p.start, &mid));
    let mut straight = Anytime::new(&p.space, &p.model, &p.start, &mid, settings, 9, 10).unwrap();
    assert!(straight.is_optimal());
    let before = straight.iterations();
    straight.improve(1000);
    assert_eq!(straight.iterations(), before);
}

#[test]
fn opw_and_numeric_ik_agree() {
    let p = bench();
    let chain = &p.model.chain;
    let opw: OpwParams = p.opw;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
    for _ in 0..50 {
        let mut q: Vec<f64> = (0..6).map(|_| rng.random_range(-1.5..1.5)).collect();
        // Away from the wrist (q5 = 0) and elbow (q3 = 0) singularities, where the numeric
        // solution converges slowly along the singular direction.
        q[4] = q[4].signum() * q[4].abs().max(0.3);
        q[2] = q[2].signum() * q[2].abs().max(0.3);
        let target = chain.fk(&q);
        // Numeric IK from a perturbed start converges to one of the closed-form solutions.
        let q0: Vec<f64> = q.iter().map(|v| v + rng.random_range(-0.2..0.2)).collect();
        let tight = IkSettings {
            tol_position: 1e-9,
            tol_rotation: 1e-8,
            iterations: 2000,
            ..IkSettings::default()
        };
        let num = chain.ik_dls(&target, &q0, &tight).unwrap();
        let (ep, er) = pose_error(&chain.fk(&num), &target);
        assert!(ep.norm() < 1e-8 && er.norm() < 1e-7);
        let sols = opw.inverse(&target);
        let nearest = sols
            .iter()
            .map(|s| {
                s.iter()
                    .zip(&num)
                    .map(|(a, b)| robotd::motion::kinematics::opw::wrap(a - b).abs())
                    .fold(0.0, f64::max)
            })
            .fold(f64::INFINITY, f64::min);
        assert!(nearest < 1e-6, "numeric {num:?} is none of {sols:?}");
    }
}

#[test]
fn the_closer_arm_is_chosen() {
    let spec = common::robot("mybot-ksr");
    let q = spec.home.clone();
    // The robot faces +x; its left is +y.
    let left = closer_arm(&spec, &q, &Point3::new(0.35, 0.25, 0.9)).unwrap();
    let right = closer_arm(&spec, &q, &Point3::new(0.35, -0.25, 0.9)).unwrap();
    assert_eq!(left.name, "left");
    assert_eq!(right.name, "right");
    assert_eq!(
        closer_arm(&common::robot("tx40"), &[0.0; 8], &Point3::origin())
            .unwrap()
            .name,
        "arm"
    );
}

#[test]
fn a_mybot_arm_plans_around_the_table_objects_and_reaches_a_pose_goal() {
    let spec = common::robot("mybot-ksr");
    let q = spec.home.clone();
    let scene = PlanningScene::parse(
        r#"
        [[obstacles]]
        name = "table"
        type = "box"
        position = [0.55, 0.0, 0.68]
        half_extents = [0.25, 0.45, 0.02]
        [[obstacles]]
        name = "bottle"
        type = "cylinder"
        position = [0.40, -0.12, 0.79]
        radius = 0.035
        height = 0.18
        "#,
    )
    .unwrap();
    let target = Point3::new(0.35, -0.25, 0.85);
    let arm = closer_arm(&spec, &q, &target).unwrap();
    assert_eq!(arm.name, "right");
    let prob = ArmProblem::new(&spec, arm, &q, &scene).unwrap();
    let start = prob.arm_q(&q);
    assert!(
        prob.checker.is_valid(&start),
        "{:?}",
        prob.checker.explain(&start)
    );
    let goal = prob
        .goal_for(
            &Isometry3::translation(target.x, target.y, target.z),
            &start,
            None,
            0,
        )
        .unwrap();
    let reached = prob.chain.fk(&goal).translation.vector;
    assert!((reached - target.coords).norm() < 1e-4);
    let budget = Budget {
        time_s: f64::INFINITY,
        iterations: Some(400),
    };
    let r = plan(
        &prob.space,
        &prob.checker,
        &start,
        &goal,
        PlannerKind::RrtStar,
        &RrtStarSettings::default(),
        budget,
        1,
    )
    .unwrap();
    assert!(r.success);
    assert!(densely_valid(
        &prob.space,
        &prob.checker,
        r.path.as_ref().unwrap()
    ));
}

#[test]
fn a_sequence_of_targets_is_reached_in_order_through_the_hardware_trait() {
    let spec = common::robot("tx40");
    let config = Config::builtin();
    let arm = &spec.arms[0];
    let prob = ArmProblem::new(&spec, arm, &spec.home, &tabletop_scene()).unwrap();
    let start = prob.arm_q(&spec.home);
    let goals = vec![
        vec![0.6, 1.0, 1.0, 0.0, 1.0, 0.0],
        vec![-0.6, 1.0, 1.0, 0.0, 1.0, 0.0],
        vec![0.0, 0.3, 1.2, 0.0, 0.5, 0.0],
    ];
    for g in &goals {
        assert!(prob.checker.is_valid(g), "{:?}", prob.checker.explain(g));
    }
    // The actuator model keeps the test quick; full dynamics tracks within 0.2 mrad of it.
    let sim = SimBuilder::new(spec.clone(), &config)
        .fidelity(robotd::robot::Fidelity::Actuator)
        .start(spec.home.clone())
        .build();
    let loops = sim.schedule_loops(&config);
    let link = sim.link_loop();
    let hw = std::sync::Arc::new(std::sync::Mutex::new(SafetyLimits::new(sim)));
    let vmax: Vec<f64> = prob.chain.joints.iter().map(|j| j.velocity).collect();
    let settings = ExecSettings {
        iterations_per_cycle: 1,
        ..ExecSettings::default()
    };
    let reports = execute_goals(
        hw,
        &loops,
        link,
        &arm.dofs,
        &vmax,
        &prob.space,
        &prob.checker,
        &start,
        &goals,
        &settings,
        0,
    )
    .unwrap();
    println!(
        "{:?}",
        reports
            .iter()
            .map(|r| (r.arrived_at_s, r.executed.len(), r.switches))
            .collect::<Vec<_>>()
    );
    assert_eq!(reports.len(), 3);
    let mut last_arrival = 0.0;
    for (g, r) in goals.iter().zip(&reports) {
        assert!(r.reached);
        assert!(r.final_error < 0.01, "goal {g:?}: error {}", r.final_error);
        assert!(r.arrived_at_s > last_arrival, "reached in order");
        last_arrival = r.arrived_at_s;
        assert!(densely_valid(&prob.space, &prob.checker, &r.executed));
        assert_eq!(r.executed.last().unwrap(), g);
        for w in r.cost_history.windows(2) {
            assert!(w[1].1 <= w[0].1 + 1e-9, "cost grew: {:?}", r.cost_history);
        }
    }
}

/// Mybot-KSR standing where the pour's approach leaves it (seed 1), its right arm as a planning
/// problem in an empty scene, and how its hand holds a bottle.
fn right_arm_after_the_approach() -> (
    robotd::robot::RobotSpec,
    ArmProblem,
    robotd::motion::grasp::GraspGeometry,
) {
    use nalgebra::{Translation3, UnitQuaternion, Vector3};
    let mut spec = common::robot("mybot-ksr");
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
    (spec, p, robotd::ioa::nodes::MYBOT_GRASP)
}

/// The grasp's poses for Mybot-KSR's right arm, standing after an approach: the held object's
/// centre lands on the target with its axis upright, the hand does not come from beyond it, the
/// pre-grasp is the standoff back and the lift up; a bottle too low to hold upright is refused
/// with where the hand would have to be; and the perceived table (the hull of points on it)
/// blocks the arm as the true one would.
#[test]
fn the_grasp_holds_the_object_upright_and_comes_from_the_robots_side_of_it() {
    use nalgebra::Vector3;
    use robotd::motion::grasp::GraspError;
    let (spec, p, g) = right_arm_after_the_approach();
    let q0 = p.arm_q(&spec.home);
    let centre = Vector3::new(0.38, -0.13, 0.86);
    let approach = Vector3::new(0.29, -0.25, 0.0).normalize();
    let valid = |q: &[f64]| p.checker.is_valid(q);
    let poses = g
        .poses(&p.chain, &centre, &q0, &approach, (&valid, &valid))
        .unwrap();
    let held = g.held_chain(&p.chain).fk(&poses.grasp);
    assert!((held.translation.vector - centre).norm() < 0.005);
    let axis = held.rotation * g.axis_in_palm;
    assert!(axis.z > 0.99, "the object's axis is not upright: {axis:?}");
    // The fingers close horizontally, both poses are free of collisions (the arm's own links
    // too), and the hand does not come from beyond the object: the pre-grasp is no farther
    // ahead of the robot than the object (the right hand comes from the object's right side).
    let closing = held.rotation * g.closing;
    assert!(closing.z.abs() < 0.1, "{closing:?}");
    assert!(valid(&poses.grasp) && valid(&poses.pregrasp));
    let ahead = |v: &Vector3<f64>| {
        let d = v - spec.base_pose.translation.vector;
        let f = spec.base_pose.rotation * Vector3::x();
        d.x * f.x + d.y * f.y
    };
    assert!(
        ahead(&poses.pregrasp_centre) <= ahead(&centre) + 0.02,
        "the hand comes from beyond the object: {closing:?}"
    );
    let back = centre - poses.pregrasp_centre;
    assert!((back.z + 0.03).abs() < 1e-9);
    assert!((Vector3::new(back.x, back.y, 0.0).norm() - 0.08).abs() < 1e-9);
    assert!((g.centre_at(&p.chain, &poses.pregrasp) - poses.pregrasp_centre).norm() < 0.005);
    // Too low: upright, the hand cannot go down to 0.10 m above the pelvis.
    let low = Vector3::new(0.38, -0.13, 0.80);
    match g.poses(&p.chain, &low, &q0, &approach, (&valid, &valid)) {
        Err(GraspError::Unreachable { z, position_m, .. }) => {
            assert_eq!(z, 0.80);
            assert!(position_m > 0.005);
        }
        other => panic!("{other:?}"),
    }
    // The perceived table top: points on it, 0.70 m high, from x = 0.30 m.
    let points: Vec<[f64; 3]> = (0..8)
        .flat_map(|i| (0..8).map(move |j| [0.30 + 0.07 * i as f64, -0.45 + 0.13 * j as f64, 0.70]))
        .collect();
    let scene = PlanningScene::from_perceived(&points, 0.04, &[], 0.01);
    let with_table = ArmProblem::new(&spec, &p.arm, &spec.home, &scene).unwrap();
    assert!(
        with_table.checker.is_valid(&poses.grasp),
        "{:?}",
        with_table.checker.explain(&poses.grasp)
    );
    // The arm at the home posture has its fingers in the table top from this stance.
    assert!(!with_table.checker.is_valid(&q0));
}

/// Carrying a held bottle upright (the move and the put down): from the grasp of the test
/// above, the path rises, crosses and comes down to a goal over the bowl with the bottle's axis
/// vertical at every sample and the joints moving by small steps; a goal beyond the arm's reach
/// is refused with where the top would have to be, and a path through another object with what
/// it would hit.
#[test]
fn the_carry_keeps_the_bottle_upright_and_refuses_what_it_cannot_do() {
    use nalgebra::Vector3;
    use robotd::motion::carry::{self, CarryError, Held};
    let (spec, p, g) = right_arm_after_the_approach();
    let valid = |q: &[f64]| p.checker.is_valid(q);
    let centre = Vector3::new(0.38, -0.13, 0.86);
    let approach = Vector3::new(0.29, -0.25, 0.0).normalize();
    let poses = g
        .poses(
            &p.chain,
            &centre,
            &p.arm_q(&spec.home),
            &approach,
            (&valid, &valid),
        )
        .unwrap();
    let held = Held {
        geometry: g,
        below: 0.154,
        above: 0.066,
    };
    let top = held.top_chain(&p.chain);
    let from = top.fk(&poses.grasp).translation.vector;
    assert!((from - (centre + Vector3::z() * 0.066)).norm() < 0.005);
    let plan = |points: &[Vector3<f64>], clear: &carry::Clearance<'_>| {
        carry::plan(
            &top,
            &g.axis_in_palm,
            &poses.grasp,
            points,
            0.15,
            0.01,
            clear,
        )
    };
    let goal = Vector3::new(0.44, 0.04, 1.05);
    let points = carry::waypoints(&from, &goal, goal.z + 0.05);
    let free = |_: &[f64], _: &Vector3<f64>| None;
    let path = plan(&points, &free).unwrap();
    let mut highest = f64::MIN;
    for w in path.q.windows(2) {
        let tip = top.fk(&w[1]);
        let axis = tip.rotation * g.axis_in_palm;
        assert!(axis.z > 0.999, "the bottle tilts on the way: {axis:?}");
        highest = highest.max(tip.translation.z);
        let step = w[0]
            .iter()
            .zip(&w[1])
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        assert!(step < 0.1, "a joint jumps {step} rad in one cycle");
    }
    assert!(highest > goal.z + 0.045, "the path did not rise: {highest}");
    let end = top.fk(path.q.last().unwrap()).translation.vector;
    assert!(
        (end - goal).norm() < 0.01,
        "ends {:.3} m from the goal",
        (end - goal).norm()
    );
    // Out of reach: 0.8 m ahead.
    let far = Vector3::new(0.9, -0.1, 1.0);
    let points = carry::waypoints(&from, &far, far.z);
    match plan(&points, &free) {
        Err(CarryError::Unreachable { miss_m, .. }) => assert!(miss_m > 0.01),
        other => panic!("{other:?}"),
    }
    // Something in the way: the clearance check names it.
    let blocked = |_: &[f64], t: &Vector3<f64>| (t.y > 0.0).then(|| "the bowl".to_string());
    let points = carry::waypoints(&from, &goal, goal.z + 0.05);
    match plan(&points, &blocked) {
        Err(CarryError::Collides { y, what, .. }) => {
            assert!(y > 0.0);
            assert_eq!(what, "the bowl");
        }
        other => panic!("{other:?}"),
    }
}

/// Bend body as the behaviour generation carries it out: chosen for a red bottle ahead and to
/// the left, the waist turns the upper body (to the right) along a smooth profile until the
/// left shoulder is as near the bottle as the waist allows, then reports done; for a bottle on
/// the waist's own axis no turn brings a shoulder nearer, and it fails saying so.
#[test]
fn bend_body_turns_the_upper_body_at_the_waist_towards_the_target() {
    use robotd::clock::Schedule;
    use robotd::ioa::nodes::{BEHAVIOURS_SPEC, BehavioursNode, Manipulation};
    use robotd::msg::{
        BasePose, BehaviourState, ChosenBehaviour, JointStates, Msg, Pose, ProcedureStep,
        RecalledTask, TrackedObject, TrackedObjects,
    };
    use robotd::runtime::Harness;
    let spec = common::robot("mybot-ksr");
    let config = Config::builtin();
    let waist = spec.dof("waist_yaw").unwrap();
    let run = |bottle: [f64; 3]| -> (Vec<f64>, Vec<(BehaviourState, String)>) {
        let demos = robotd::ioa::skill::load_demos(
            &common::data().tasks(),
            robotd::ioa::skill::Skill::Pour,
        )
        .unwrap();
        let motion = robotd::motion::learned::LearnedMotion::learn(&demos, None, 200, 0).unwrap();
        let node = BehavioursNode::new(
            spec.clone(),
            robotd::ioa::approach::legs(&spec, &spec.home).unwrap(),
            &config.motion.approach,
            (&config.motion.grasp, &config.motion.rrt_star),
            Manipulation {
                carry: config.motion.carry.clone(),
                pour: config.motion.pour.clone(),
                push: config.motion.push.clone(),
                motion,
            },
            0.01,
            1,
        )
        .unwrap()
        .with_waist(Some(waist));
        let mut queued = [false; 8];
        queued[7] = true;
        let mut h = Harness::new(
            Box::new(node),
            BEHAVIOURS_SPEC,
            Schedule::new(10_000, &[]),
            &queued,
        );
        h.start().unwrap();
        h.feed(
            "task",
            Msg::RecalledTask(RecalledTask {
                task: "pour".into(),
                activation: 1.0,
                procedures: vec![ProcedureStep {
                    procedure: "grasp".into(),
                    moving_object: Some("red bottle".into()),
                    aimed_object: Some("bowl".into()),
                    learned: None,
                }],
                cannot: None,
                ..Default::default()
            }),
        )
        .unwrap();
        h.feed(
            "base",
            Msg::BasePose(BasePose {
                stamp_us: 0,
                pose: Pose::from(&spec.base_pose),
            }),
        )
        .unwrap();
        h.feed(
            "objects",
            Msg::TrackedObjects(TrackedObjects {
                stamp_us: 0,
                objects: vec![TrackedObject {
                    id: 1,
                    class: "red bottle".into(),
                    score: 1.0,
                    color: [0.8, 0.1, 0.1],
                    position: bottle,
                    half_extents: [0.033, 0.033, 0.11],
                    first_seen_us: 0,
                    last_seen_us: 0,
                    sightings: 9,
                    visible: true,
                    touching: None,
                    missed_us: 0,
                }],
            }),
        )
        .unwrap();
        h.feed(
            "states",
            Msg::JointStates(JointStates {
                stamp_us: 0,
                position: spec.home.clone(),
                velocity: vec![0.0; spec.home.len()],
            }),
        )
        .unwrap();
        h.feed(
            "behaviour",
            Msg::ChosenBehaviour(ChosenBehaviour {
                procedure: "grasp".into(),
                behaviour: "bend-body".into(),
                situation: [0.45, 0.6, 5.0, 0.0],
                evaluations: Vec::new(),
            }),
        )
        .unwrap();
        let (mut waists, mut statuses) = (Vec::new(), Vec::new());
        for _ in 0..400 {
            let (_, out) = h.tick().unwrap();
            for (_, m) in out {
                match m {
                    Msg::JointCommand(c) => {
                        if let Some(robotd::msg::JointTarget::Position(v)) = c.targets[waist] {
                            waists.push(v);
                        }
                    }
                    Msg::BehaviourStatus(s) => statuses.push((s.state, s.detail)),
                    _ => {}
                }
            }
            if statuses.iter().any(|(s, _)| *s != BehaviourState::Running) {
                break;
            }
        }
        (waists, statuses)
    };
    // The base at the spec's pose: the bottle ahead and to the left of the waist.
    let world = |p: [f64; 3]| {
        let w = spec.base_pose * Point3::from(p);
        [w.x, w.y, w.z]
    };
    let (waists, statuses) = run(world([0.35, 0.3, 0.1]));
    let states: Vec<BehaviourState> = statuses.iter().map(|s| s.0).collect();
    assert_eq!(
        states,
        [BehaviourState::Running, BehaviourState::Done],
        "{statuses:?}"
    );
    assert!(statuses[1].1.contains("left shoulder"), "{}", statuses[1].1);
    let last = *waists.last().unwrap();
    assert!(last < -0.3, "the waist ends at {last} rad");
    // Smoothly, from where it stood, without overshoot.
    assert!(
        waists.windows(2).all(|w| w[1] <= w[0] + 1e-12),
        "{waists:?}"
    );
    assert!(waists[0].abs() < 0.05, "{}", waists[0]);
    // On the waist's axis, above the shoulders: every turn leaves them as far.
    let (waists, statuses) = run(world([0.0, 0.0, 0.9]));
    assert!(waists.is_empty(), "{waists:?}");
    assert_eq!(statuses.len(), 1, "{statuses:?}");
    assert_eq!(statuses[0].0, BehaviourState::Failed);
    assert!(statuses[0].1.contains("no turn"), "{}", statuses[0].1);
}
