//! The toast measured in the physics (iOA section 3.2): the toaster's carriage is sprung up on a
//! slide and latches 3.5 cm down. The experimenter's hand drops the bread into the slot, and
//! the carriage holds it up (the lever is not down: the task's slid-down criterion fails); it
//! then presses the bread 5 cm down and lifts its hand, and the carriage stays latched (it
//! passes).

mod common;

use nalgebra::{Isometry3, Translation3, UnitQuaternion};
use robotd::clock::Schedule;
use robotd::config::Config;
use robotd::hardware::{Hardware, SimBuilder, SimHardware, SimTruth};
use robotd::run::criteria::Scorer;
use robotd::task::{ResolvedScript, ShapeSpec, TaskSpec, load_task};

/// The toast task, as its file gives it.
fn task() -> TaskSpec {
    load_task(&common::data().tasks(), "toast").unwrap()
}

/// What the test needs of the task file's shapes (m): the bread's half height, the toaster's
/// half height, and how far below the toaster's top its carriage rests with nothing on it.
struct Geometry {
    bread_half: f64,
    toaster_half: f64,
    depth: f64,
}

impl Geometry {
    fn of(task: &TaskSpec) -> Self {
        let shape = |name: &str| {
            &task
                .scene
                .objects
                .iter()
                .find(|o| o.name == name)
                .unwrap()
                .shape
        };
        let ShapeSpec::Cylinder { height, .. } = shape("bread") else {
            panic!("the bread is not a cylinder");
        };
        let ShapeSpec::Slotted {
            half_extents,
            depth,
            ..
        } = shape("toaster")
        else {
            panic!("the toaster is not slotted");
        };
        Self {
            bread_half: height / 2.0,
            toaster_half: half_extents[2],
            depth: *depth,
        }
    }

    /// The toaster's top (m, world z).
    fn toaster_top(&self, sim: &SimHardware) -> f64 {
        sim.object_pose("toaster").unwrap().translation.z + self.toaster_half
    }

    /// The bread upright over the toaster's slot, its bottom at `bottom` (world z).
    fn over_slot(&self, sim: &SimHardware, bottom: f64) -> Isometry3<f64> {
        let t = sim.object_pose("toaster").unwrap().translation;
        Isometry3::from_parts(
            Translation3::new(t.x, t.y, bottom + self.bread_half),
            UnitQuaternion::identity(),
        )
    }
}

/// Runs `task`'s scene for `seconds`, the experimenter's hand doing `hand` at each time;
/// returns the criteria's verdicts (kind, passed, detail) and how far the carriage slid (m).
fn run(
    task: &TaskSpec,
    seconds: f64,
    mut hand: impl FnMut(f64, &mut SimHardware),
) -> (Vec<(String, bool, String)>, f64) {
    let spec = common::robot("mybot-ksr");
    let config = Config::load(None, &[]).unwrap();
    let mut sim: SimHardware = SimBuilder::new(spec.clone(), &config)
        .scene(&task.scene)
        .build();
    let loops = sim.schedule_loops(&config);
    let mut schedule = Schedule::new(config.schedule.dsp_period_us, &loops);
    let script = ResolvedScript::hold(&spec.home);
    let mut scorer = Scorer::new(&task.success, &spec, &script, &task.scene);
    sim.hold_in_place("bread").unwrap();
    let ticks = (seconds * 1e6 / schedule.tick_us() as f64) as u64;
    for _ in 0..ticks {
        let tick = schedule.next_tick();
        hand(tick.now.secs(), &mut sim);
        sim.step(&tick);
        scorer.observe(&tick, &sim);
    }
    let slide = sim.slide("toaster").unwrap();
    let (results, _) = scorer.finish(&sim, 0);
    let results = results
        .into_iter()
        .map(|r| (r.kind, r.passed, r.detail))
        .collect();
    (results, slide)
}

fn verdict<'a>(results: &'a [(String, bool, String)], kind: &str) -> &'a (String, bool, String) {
    results.iter().find(|r| r.0 == kind).unwrap()
}

#[test]
fn bread_dropped_into_the_slot_rests_on_the_carriage_and_does_not_latch_it() {
    let task = task();
    let g = Geometry::of(&task);
    let (mut held, mut dropped) = (false, false);
    let (results, slide) = run(&task, 3.0, |t, sim| {
        if !held {
            held = true;
            // Held 2 cm over the toaster's top, let go of at 0.2 s.
            let pose = g.over_slot(sim, g.toaster_top(sim) + 0.02);
            sim.place_held_in_place("bread", pose).unwrap();
        } else if t >= 0.2 && !dropped {
            dropped = true;
            sim.let_go_in_place("bread").unwrap();
        }
    });
    eprintln!("dropped: slide {slide:.4} m, {results:?}");
    assert!(verdict(&results, "object-inside").1, "{results:?}");
    // A 50 g slice sags the carriage a millimetre or two; the latch is 3.5 cm down.
    assert!(
        slide < 0.01,
        "the carriage slid {slide} m under the bread alone"
    );
    assert!(!verdict(&results, "slid-down").1, "{results:?}");
}

#[test]
fn bread_pressed_five_centimetres_down_latches_the_carriage() {
    let task = task();
    let g = Geometry::of(&task);
    let (mut rest, mut held) = (None, false);
    let (results, slide) = run(&task, 4.0, |t, sim| {
        // Where the carriage rests, and 2 cm over the toaster's top.
        let rest = *rest.get_or_insert_with(|| g.toaster_top(sim) - g.depth);
        let over = rest + g.depth + 0.02;
        // Down onto the carriage, 5 cm further, and back up over the toaster's top.
        let bottom = match t {
            t if t < 0.5 => over,
            t if t < 1.0 => over + (rest - over) * (t - 0.5) / 0.5,
            t if t < 2.0 => rest - 0.05 * (t - 1.0),
            t if t < 2.5 => rest - 0.05,
            t if t < 3.5 => rest - 0.05 + (over - rest + 0.05) * (t - 2.5),
            _ => over,
        };
        let pose = g.over_slot(sim, bottom);
        if !held {
            held = true;
            sim.place_held_in_place("bread", pose).unwrap();
        } else {
            sim.move_held_in_place("bread", pose).unwrap();
        }
    });
    eprintln!("pressed: slide {slide:.4} m, {results:?}");
    assert!(slide >= 0.035, "the carriage ends {slide} m down");
    assert!(verdict(&results, "slid-down").1, "{results:?}");
}
