//! The body's face on the Hardware trait beyond the joints: hands that close until they touch
//! and hold only what enough fingers touch, the microphone hearing what is played into the
//! room, and the experimenter moving an object during a run.

mod common;

use nalgebra::{Isometry3, Translation3};
use robotd::clock::Schedule;
use robotd::config::Config;
use robotd::hardware::{Hardware, HardwareError, SimBuilder, SimHardware, SimTruth};
use robotd::msg::{HandAction, HandCommand};
use robotd::robot::RobotSpec;
use robotd::task::{Scene, SceneObject, ShapeSpec};

/// A weightless world (so that an object floats where it is put) with a small box at `offset`
/// in the right hand's frame, in the home posture.
fn hand_and_box(offset: [f64; 3]) -> (Rig, RobotSpec) {
    let shape = ShapeSpec::Box {
        half_extents: [0.04, 0.015, 0.02],
    };
    robot_and_object("mybot-ksr", "r_hand", offset, shape)
}

/// A weightless world with the object `shape` at `offset` in the frame of `robot`'s link `at`,
/// in the home posture.
fn robot_and_object(robot: &str, at: &str, offset: [f64; 3], shape: ShapeSpec) -> (Rig, RobotSpec) {
    let spec = common::robot(robot);
    let mut config = Config::load(None, &[]).unwrap();
    config.sim.gravity = 0.0;
    let hand = spec.model.link_by_name(at).unwrap();
    let pose: Isometry3<f64> = spec.base_pose
        * spec.model.link_pose(&spec.home, hand)
        * Translation3::new(offset[0], offset[1], offset[2]);
    let (r, p, y) = pose.rotation.euler_angles();
    let t = pose.translation.vector;
    let scene = Scene {
        particles: Vec::new(),
        moves: Vec::new(),
        placement: None,
        table: None,
        objects: vec![SceneObject {
            name: "box".into(),
            class: "box".into(),
            shape,
            mass: 0.1,
            position: [t.x, t.y, t.z],
            rpy: [r, p, y],
            color: [0.8, 0.1, 0.1],
            jitter: 0.0,
        }],
    };
    let sim = SimBuilder::new(spec.clone(), &config).scene(&scene).build();
    (Rig::new(sim), spec)
}

/// A simulation and its schedule.
struct Rig {
    sim: SimHardware,
    schedule: Schedule,
}

impl Rig {
    fn new(sim: SimHardware) -> Self {
        let config = Config::load(None, &[]).unwrap();
        let loops = sim.schedule_loops(&config);
        let schedule = Schedule::new(config.schedule.dsp_period_us, &loops);
        Self { sim, schedule }
    }

    /// Steps for `s` simulated seconds with no joint commands.
    fn run(&mut self, s: f64) {
        let ticks = (s * 1e6 / self.schedule.tick_us() as f64).round() as u64;
        for _ in 0..ticks {
            let tick = self.schedule.next_tick();
            self.sim.step(&tick);
        }
    }
}

fn close(rig: &mut Rig) {
    command(rig, "right", HandAction::Close);
}

fn command(rig: &mut Rig, hand: &str, action: HandAction) {
    rig.sim
        .command_hand(&HandCommand {
            hand: hand.into(),
            action,
        })
        .unwrap();
}

#[test]
fn a_closing_hand_stops_at_the_object_and_holds_it() {
    let (mut rig, spec) = hand_and_box([0.01, 0.10, -0.13]);
    close(&mut rig);
    rig.run(1.5);
    let g = rig.sim.grip_state();
    assert_eq!(
        g.holding,
        vec![("right".to_string(), "box".to_string())],
        "{g:?}"
    );
    // The index finger stopped where it touched, far short of its 1.5 rad limit.
    let index = spec.dof("r_index").unwrap();
    let q = rig.sim.true_positions()[index];
    assert!(q > 0.3 && q < 1.2, "index at {q} rad");
    // Held, the box follows the hand; opened, the hand lets it go.
    rig.sim
        .command_hand(&HandCommand {
            hand: "right".into(),
            action: HandAction::Open,
        })
        .unwrap();
    rig.run(0.5);
    assert!(rig.sim.grip_state().holding.is_empty());
    assert!(rig.sim.true_positions()[index] < 0.05);
}

#[test]
fn a_hand_closing_on_air_holds_nothing() {
    // The box 15 cm in front of the fingers: they close to their limits without touching it.
    let (mut rig, spec) = hand_and_box([0.01, 0.20, -0.13]);
    close(&mut rig);
    rig.run(1.5);
    let g = rig.sim.grip_state();
    assert!(g.holding.is_empty(), "{g:?}");
    // Every finger closed on air to its limit.
    let index = spec.dof("r_index").unwrap();
    assert!(rig.sim.true_positions()[index] > 1.4);
}

#[test]
fn a_hand_that_is_not_there_is_refused() {
    let (mut rig, _) = hand_and_box([0.01, 0.10, -0.13]);
    let e = rig
        .sim
        .command_hand(&HandCommand {
            hand: "middle".into(),
            action: HandAction::Close,
        })
        .unwrap_err();
    assert!(
        matches!(&e, HardwareError::Unsupported(m) if m.contains("left, right")),
        "{e}"
    );
    let mut tx40 =
        SimBuilder::new(common::robot("tx40"), &Config::load(None, &[]).unwrap()).build();
    let e = tx40
        .command_hand(&HandCommand {
            hand: "right".into(),
            action: HandAction::Close,
        })
        .unwrap_err();
    assert!(e.to_string().contains("gripper"), "{e}");
}

const BALL: ShapeSpec = ShapeSpec::Sphere { radius: 0.025 };

#[test]
fn the_tx40s_parallel_jaw_closes_on_the_ball_and_holds_it() {
    // The ball between the open jaws, at the gripper's grasp point.
    let (mut rig, spec) = robot_and_object("tx40", "grasp_point", [0.0, 0.0, 0.0], BALL);
    command(&mut rig, "gripper", HandAction::Close);
    rig.run(1.0);
    let g = rig.sim.grip_state();
    assert_eq!(g.holding, vec![("gripper".into(), "box".into())], "{g:?}");
    // Both jaws' touches earned the hold.
    let mut links: Vec<&str> = g.grasped_with.iter().map(|c| c.link.as_str()).collect();
    links.sort();
    assert_eq!(links, ["jaw_left_link", "jaw_right_link"], "{g:?}");
    // Each jaw slid in until its face touched the ball: 45 mm from the axis to about 25 mm.
    for jaw in ["jaw_left", "jaw_right"] {
        let q = rig.sim.true_positions()[spec.dof(jaw).unwrap()];
        assert!((0.015..0.025).contains(&q), "{jaw} at {q} m");
    }
    command(&mut rig, "gripper", HandAction::Open);
    rig.run(0.8);
    assert!(rig.sim.grip_state().holding.is_empty());
    assert!(rig.sim.true_positions()[spec.dof("jaw_left").unwrap()] < 0.003);
}

#[test]
fn the_tx40s_jaws_closing_beside_the_ball_hold_nothing() {
    // The ball 6 cm beyond the jaws' ends: they close to their 10 mm stop on air.
    let (mut rig, spec) = robot_and_object("tx40", "grasp_point", [0.0, 0.0, 0.09], BALL);
    command(&mut rig, "gripper", HandAction::Close);
    rig.run(1.0);
    assert!(rig.sim.grip_state().holding.is_empty());
    for jaw in ["jaw_left", "jaw_right"] {
        let q = rig.sim.true_positions()[spec.dof(jaw).unwrap()];
        assert!(q > 0.038, "{jaw} at {q} m");
    }
}

#[test]
fn the_microphone_hears_what_is_played_when_it_is_played() {
    for robot in ["mybot-ksr", "tx40"] {
        let mut rig = Rig::new(
            SimBuilder::new(common::robot(robot), &Config::load(None, &[]).unwrap()).build(),
        );
        rig.run(0.1);
        let silence = rig.sim.audio().expect("the microphone records");
        assert_eq!(silence.sample_rate_hz, 16_000);
        // Whole 20 ms blocks up to the last sensor stamp (one link cycle at most before now).
        let n = silence.samples.len();
        assert!(
            n.is_multiple_of(320) && (1280..=1600).contains(&n),
            "{robot}: {n} samples"
        );
        assert!(silence.samples.iter().all(|&s| s == 0));
        // A 0.2 s tone from now.
        let tone: Vec<i16> = (1..=3200)
            .map(|i| ((f64::from(i) * 0.3).sin() * 8000.0) as i16 | 1)
            .collect();
        let played_at = rig.sim.sensors().stamp.us();
        rig.sim.play(tone.clone()).unwrap();
        assert!(rig.sim.sound_pending());
        let mut heard = Vec::new();
        for _ in 0..20 {
            rig.run(0.02);
            if let Some(c) = rig.sim.audio() {
                heard.extend(c.samples);
            }
        }
        assert!(!rig.sim.sound_pending());
        let k = heard
            .iter()
            .position(|&s| s != 0)
            .expect("the tone is heard");
        // Heard from the sensor stamp it was played at, to the sample.
        assert_eq!(k as u64, played_at * 16 / 1000 - n as u64, "{robot}");
        assert_eq!(&heard[k..k + 3200], &tone[..], "{robot}");
        assert!(heard[k + 3200..].iter().all(|&s| s == 0));
    }
}

/// The experimenter's move (`[[scene.moves]]`): the pour's bowl and bottle, the bottle moved
/// 10 cm at 0.5 s with its balls, the bowl not at all; nothing moves before its time. A move of
/// an object the scene lacks is refused.
#[test]
fn the_experimenter_moves_an_object_and_what_is_inside_it_at_its_time() {
    let repo = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let task = robotd::task::load_task(&repo.join("tasks"), "pour").unwrap();
    let mut scene = task.scene.clone();
    scene.moves = vec![robotd::task::SceneMove {
        object: "red_bottle".into(),
        at_s: 0.5,
        // Away from the bowl (towards it, 10 cm would put the bottle into the bowl, a move the
        // task loader refuses).
        by: [0.0, -0.1, 0.0],
    }];
    scene.validate().unwrap();
    let spec = common::robot("mybot-ksr");
    let config = Config::load(None, &[]).unwrap();
    let sim = SimBuilder::new(spec, &config).scene(&scene).build();
    let mut rig = Rig::new(sim);
    rig.run(0.3);
    let bottle = |rig: &Rig| {
        rig.sim
            .object_pose("red_bottle")
            .unwrap()
            .translation
            .vector
    };
    let before = bottle(&rig);
    let balls_before = rig.sim.particle_positions();
    rig.run(0.15);
    assert!((bottle(&rig) - before).norm() < 0.005, "moved early");
    rig.run(0.35);
    let moved = bottle(&rig) - before;
    assert!(
        (moved.y + 0.1).abs() < 0.01 && moved.x.abs() < 0.01,
        "{moved:?}"
    );
    // The balls went with it: each is within the bottle's radius of its axis.
    let b = bottle(&rig);
    let balls = rig.sim.particle_positions();
    assert_eq!(balls.len(), balls_before.len());
    for p in &balls {
        assert!((p.x - b.x).hypot(p.y - b.y) < 0.033, "{p:?} left behind");
    }
    let bowl = rig.sim.object_pose("bowl").unwrap().translation.vector;
    let bowl0 = task
        .scene
        .objects
        .iter()
        .find(|o| o.name == "bowl")
        .unwrap()
        .position;
    assert!((bowl.xy() - nalgebra::Vector3::from(bowl0).xy()).norm() < 0.03);
    scene.moves[0].object = "jug".into();
    let e = scene.validate().unwrap_err();
    assert!(e.contains("no scene object 'jug'"), "{e}");
}
