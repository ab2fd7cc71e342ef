//! The pour measured in the physics (iOA section 3.2): the red bottle holds 30 balls, and the
//! task's criteria count the balls that end in the bowl. A hand (the experimenter's, holding the
//! bottle kinematically) pours over the bowl, and 20 cm beside it: the first passes, the second
//! spills and fails.

mod common;

use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use robotd::clock::Schedule;
use robotd::config::Config;
use robotd::hardware::{Hardware, SimBuilder, SimHardware, SimTruth};
use robotd::run::criteria::Scorer;
use robotd::task::{ResolvedScript, load_task};

/// The bottle's pose at time `t` of a pour over `over` (the point the mouth pours onto,
/// world): up, across, tilt 125 degrees about the mouth (the body swinging towards the robot,
/// away from the other objects) while the mouth comes down to 8 cm above the rim, hold, tilt
/// back, across, down where it stood.
fn pour_path(
    t: f64,
    start: &Isometry3<f64>,
    over: Point3<f64>,
    half_height: f64,
) -> Isometry3<f64> {
    let ease = |a: f64, b: f64| ((t - a) / (b - a)).clamp(0.0, 1.0);
    let smooth = |u: f64| u * u * (3.0 - 2.0 * u);
    let s0 = start.translation.vector;
    let up = Vector3::new(s0.x, s0.y, s0.z + 0.25);
    let across = Vector3::new(over.x, over.y, s0.z + 0.25);
    let at = |v: Vector3<f64>| Isometry3::from_parts(Translation3::from(v), start.rotation);
    let lerp = |a: Vector3<f64>, b: Vector3<f64>, u: f64| a + (b - a) * smooth(u);
    // Upright over the target, the mouth is at across + half_height; tilting lowers it to `over`.
    let mouth_up = across + Vector3::new(0.0, 0.0, half_height);
    let tilted = |u: f64| {
        let u = smooth(u);
        let r = UnitQuaternion::from_axis_angle(&Vector3::y_axis(), 125f64.to_radians() * u);
        let mouth = mouth_up + (over.coords - mouth_up) * u;
        Isometry3::from_parts(
            Translation3::from(mouth - r * Vector3::new(0.0, 0.0, half_height)),
            r,
        )
    };
    match t {
        t if t < 0.5 => *start,
        t if t < 1.0 => at(lerp(s0, up, ease(0.5, 1.0))),
        t if t < 1.6 => at(lerp(up, across, ease(1.0, 1.6))),
        t if t < 2.6 => tilted(ease(1.6, 2.6)),
        t if t < 4.6 => tilted(1.0),
        t if t < 5.6 => tilted(1.0 - ease(4.6, 5.6)),
        t if t < 6.2 => at(lerp(across, up, ease(5.6, 6.2))),
        t if t < 6.8 => at(lerp(up, s0, ease(6.2, 6.8))),
        _ => *start,
    }
}

/// Runs the pour scene with the bottle's mouth brought `offset` (m, world) from above the
/// bowl's centre; returns the criteria's verdicts (kind, passed, detail).
fn pour(offset: [f64; 3]) -> Vec<(String, bool, String)> {
    let spec = common::robot("mybot-ksr");
    let config = Config::load(None, &[]).unwrap();
    let task = load_task(&common::data().tasks(), "pour").unwrap();
    let mut sim: SimHardware = SimBuilder::new(spec.clone(), &config)
        .scene(&task.scene)
        .build();
    let loops = sim.schedule_loops(&config);
    let mut schedule = Schedule::new(config.schedule.dsp_period_us, &loops);
    let script = ResolvedScript::hold(&spec.home);
    let mut scorer = Scorer::new(&task.success, &spec, &script, &task.scene);
    let start = sim.object_pose("red_bottle").unwrap();
    let bowl = sim.object_pose("bowl").unwrap().translation.vector;
    let over = Point3::new(
        bowl.x + offset[0],
        bowl.y + offset[1],
        bowl.z + 0.03 + 0.08 + offset[2],
    );
    sim.hold_in_place("red_bottle").unwrap();
    let ticks = (8.0e6 / schedule.tick_us() as f64) as u64;
    for _ in 0..ticks {
        let tick = schedule.next_tick();
        let t = tick.now.secs();
        sim.move_held_in_place("red_bottle", pour_path(t, &start, over, 0.11))
            .unwrap();
        sim.step(&tick);
        scorer.observe(&tick, &sim);
    }
    let (results, _) = scorer.finish(&sim, 0);
    results
        .into_iter()
        .map(|r| (r.kind, r.passed, r.detail))
        .collect()
}

/// The balls counted in the bowl, from the verdict's detail ("N of 30 particles in bowl ...").
fn in_bowl(v: &(String, bool, String)) -> u32 {
    v.2.split(' ').next().and_then(|n| n.parse().ok()).unwrap()
}

fn verdict<'a>(results: &'a [(String, bool, String)], kind: &str) -> &'a (String, bool, String) {
    results.iter().find(|r| r.0 == kind).unwrap()
}

#[test]
fn a_pour_over_the_bowl_fills_it_and_one_beside_it_spills() {
    let good = pour([0.0, 0.0, 0.0]);
    eprintln!("over the bowl: {good:?}");
    let filled = verdict(&good, "particles-in");
    assert!(filled.1 && in_bowl(filled) >= 27, "{good:?}");
    assert!(verdict(&good, "object-back-in-place").1, "{good:?}");
    assert!(verdict(&good, "others-undisturbed").1, "{good:?}");
    // The same pour aimed 20 cm beside the bowl: the balls land on the table.
    let beside = pour([0.0, -0.20, 0.0]);
    eprintln!("beside it: {beside:?}");
    let spilled = verdict(&beside, "particles-in");
    assert!(!spilled.1 && in_bowl(spilled) < 27, "{beside:?}");
    // Spilling knocked nothing over, and the bottle is back: only the pour failed.
    assert!(verdict(&beside, "others-undisturbed").1, "{beside:?}");
}

#[test]
fn balls_stay_in_a_bottle_that_stands() {
    let spec = common::robot("mybot-ksr");
    let config = Config::load(None, &[]).unwrap();
    let task = load_task(&common::data().tasks(), "pour").unwrap();
    let mut sim = SimBuilder::new(spec, &config).scene(&task.scene).build();
    let loops = sim.schedule_loops(&config);
    let mut schedule = Schedule::new(config.schedule.dsp_period_us, &loops);
    for _ in 0..4000 {
        let tick = schedule.next_tick();
        sim.step(&tick);
    }
    let bottle = sim.object_pose("red_bottle").unwrap();
    let inside = sim
        .particle_positions()
        .iter()
        .map(|p| bottle.inverse() * p)
        .filter(|q| (q.x * q.x + q.y * q.y).sqrt() < 0.033 && q.z > -0.11 && q.z < 0.11)
        .count();
    assert_eq!(sim.particle_positions().len(), 30);
    assert_eq!(
        inside, 30,
        "after 2 s standing, every ball is still in the bottle"
    );
}

/// Which of the pour's objects the head camera sees from the start drawn with `seed` (their
/// centres projected through the camera's intrinsics), with the start's heading turned by
/// `turn_deg` more.
fn seen_at_start(seed: u64, turn_deg: f64) -> (Vec<String>, f64) {
    let mut spec = common::robot("mybot-ksr");
    let task = load_task(&common::data().tasks(), "pour").unwrap();
    let mut start = task.start.clone().expect("the pour has a [start]");
    start.yaw_deg += turn_deg;
    spec.base_pose = start.draw(&spec.base_pose, seed);
    let camera = spec.base_pose * spec.model.link_pose(&spec.home, spec.camera_link);
    let c = &spec.camera;
    let seen = task
        .scene
        .objects
        .iter()
        .filter(|o| {
            let p = camera.inverse() * Point3::from(o.position);
            let (u, v) = (c.fx * p.x / p.z + c.cx, c.fy * p.y / p.z + c.cy);
            p.z > 0.0
                && (0.0..f64::from(c.width)).contains(&u)
                && (0.0..f64::from(c.height)).contains(&v)
        })
        .map(|o| o.name.clone())
        .collect();
    let table = task.scene.table.as_ref().unwrap();
    let near_edge = table.center[0] - table.half_extents[0];
    (seen, near_edge - spec.base_pose.translation.x)
}

#[test]
fn the_robot_starts_away_from_the_table_with_the_objects_out_of_view() {
    for seed in 0..20 {
        let (seen, distance) = seen_at_start(seed, 0.0);
        assert!(seen.is_empty(), "seed {seed}: sees {seen:?}");
        assert!((1.3..=1.7).contains(&distance), "seed {seed}: {distance} m");
    }
    // The check can fail: turned to face the table, the robot sees the objects.
    let (seen, _) = seen_at_start(0, -120.0);
    assert!(seen.len() >= 3, "facing the table it sees {seen:?}");
}
