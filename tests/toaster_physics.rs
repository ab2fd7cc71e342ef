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
use robotd::task::{ResolvedScript, load_task};

/// The bread's half height (m), `tasks/toast.toml`.
const BREAD_HALF_M: f64 = 0.11;

/// Where the toaster's carriage rests when nothing is on it (m, world z): 4 cm below its top.
fn carriage_top(sim: &SimHardware) -> f64 {
    sim.object_pose("toaster").unwrap().translation.z + 0.06 - 0.04
}

/// The bread upright over the toaster's slot, its bottom at `bottom` (world z).
fn over_slot(sim: &SimHardware, bottom: f64) -> Isometry3<f64> {
    let t = sim.object_pose("toaster").unwrap().translation;
    Isometry3::from_parts(
        Translation3::new(t.x, t.y, bottom + BREAD_HALF_M),
        UnitQuaternion::identity(),
    )
}

/// Runs the toast scene for `seconds`, the experimenter's hand doing `hand` at each time;
/// returns the criteria's verdicts (kind, passed, detail) and how far the carriage slid (m).
fn run(
    seconds: f64,
    mut hand: impl FnMut(f64, &mut SimHardware),
) -> (Vec<(String, bool, String)>, f64) {
    let spec = common::robot("mybot-ksr");
    let config = Config::load(None, &[]).unwrap();
    let task = load_task(&common::data().tasks(), "toast").unwrap();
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
    let mut placed = false;
    let (results, slide) = run(3.0, |t, sim| {
        if !placed {
            // 2 cm over the toaster's top, let go at once.
            let top = carriage_top(sim) + 0.04;
            let pose = over_slot(sim, top + 0.02);
            sim.place_held_in_place("bread", pose).unwrap();
            placed = true;
        } else if t > 0.2 && t < 0.21 {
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
    let mut start = None;
    let (results, slide) = run(4.0, |t, sim| {
        let rest = *start.get_or_insert_with(|| carriage_top(sim));
        // Down onto the carriage, 5 cm further, and back up to 2 cm over the toaster's top.
        let bottom = match t {
            t if t < 0.5 => rest + 0.06,
            t if t < 1.0 => rest + 0.06 - 0.06 * (t - 0.5) / 0.5,
            t if t < 2.0 => rest - 0.05 * (t - 1.0),
            t if t < 2.5 => rest - 0.05,
            t if t < 3.5 => rest - 0.05 + 0.11 * (t - 2.5),
            _ => rest + 0.06,
        };
        let pose = over_slot(sim, bottom);
        if t < 1e-3 {
            sim.place_held_in_place("bread", pose).unwrap();
        } else {
            sim.move_held_in_place("bread", pose).unwrap();
        }
    });
    eprintln!("pressed: slide {slide:.4} m, {results:?}");
    assert!(slide >= 0.035, "the carriage ends {slide} m down");
    assert!(verdict(&results, "slid-down").1, "{results:?}");
}
