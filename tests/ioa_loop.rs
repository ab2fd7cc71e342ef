//! The iOA loop of Fig. 1 in `robotd run --task pour`, from the head camera on: the robot starts
//! turned away from the table, looks around (the gaze sweep), perceives the objects through
//! its camera, recalls the pour from memory with OM = the red bottle and OA = the bowl, DoC-MoT
//! chooses to approach from the perceived situation, the robot walks, turning, to a stance
//! with the bottle within its right arm's reach, grasps it (RRT* to a pre-grasp, in, fingers
//! closed until they touch), moves it upright over the bowl, tilts and pours it (the learned
//! pour), and puts it back where it stood; then every procedure is complete and the run ends.
//! Without the red bottle on the table, the search fails and the run says why. With the bowl
//! moved 10 cm while the robot walks, it notices through perception and pours into the bowl
//! where it now stands; pulled away as the bottle tips, the balls spill and particles-in fails;
//! out of reach, the run ends saying where the bottle would have to be. With the bowl taken out
//! of view and put back, the robot looks around with the bottle in its hand until it sees it
//! again; a grasp that misses the bottle by 5 cm draws back and grasps it where it now
//! stands; with a CAN node dropping out, the run ends in a safe hold naming it. Over 20 seeded
//! placements, at least 19 pass every criterion.

mod common;

use common::messages;
use robotd::config::Config;
use robotd::run::{RunOptions, run_task};
use robotd::runtime::Stop;

#[test]
fn the_robot_looks_around_recalls_the_pour_walks_grasps_pours_and_puts_the_bottle_back() {
    let state = common::learned_state("ioa-loop", &["pour"]);
    let config = Config::builtin();
    let opts = RunOptions {
        seed: 1,
        duration_s: Some(45.0),
        state: Some(state),
        frames: true,
        ..RunOptions::new("mybot-ksr", "pour")
    };
    let out = run_task(&common::data(), &config, &opts).unwrap();
    let log = out.events.bytes();
    // Nothing is in view at the start: the first scenes have no objects, and the selector's
    // first choice, with nothing seen (s1 = s2 = 5 m), is to look around.
    let scenes = messages(log, "table_scene");
    assert!(scenes[0]["msg"]["objects"].as_array().unwrap().is_empty());
    let behaviours = messages(log, "behaviour");
    assert_eq!(behaviours[0]["msg"]["behaviour"], "look-around");
    assert_eq!(behaviours[0]["msg"]["situation"][0], 5.0);
    // Looking around brings the table into view; memory recalls the pour with the red bottle
    // (not the yellow one, also seen) as OM and the bowl as OA.
    let tasks = messages(log, "task");
    let bound = tasks
        .iter()
        .find(|t| !t["msg"]["procedures"].as_array().unwrap().is_empty())
        .unwrap_or_else(|| panic!("no task recalled with its objects bound: {tasks:?}"));
    assert!(bound["t_us"].as_u64().unwrap() > 1_000_000, "{bound}");
    assert_eq!(bound["msg"]["task"], "pour");
    let procedures: Vec<&str> = bound["msg"]["procedures"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| p["procedure"].as_str().unwrap())
        .collect();
    assert_eq!(procedures, ["grasp", "move", "pour", "put-down"]);
    assert_eq!(bound["msg"]["procedures"][0]["moving_object"], "red bottle");
    assert_eq!(bound["msg"]["procedures"][0]["aimed_object"], "bowl");
    let seen: Vec<&str> = scenes
        .iter()
        .flat_map(|s| s["msg"]["objects"].as_array().unwrap())
        .map(|o| o["class"].as_str().unwrap())
        .collect();
    assert!(seen.contains(&"yellow bottle"), "{seen:?}");
    // Then DoC-MoT chooses to approach: the red bottle is seen 1.3 to 2 m from the upper body.
    let after: Vec<&serde_json::Value> = behaviours
        .iter()
        .filter(|b| b["msg"]["procedure"] == "grasp")
        .collect();
    assert!(!after.is_empty(), "{behaviours:?}");
    assert_eq!(after[0]["msg"]["behaviour"], "approach");
    let s1 = after[0]["msg"]["situation"][0].as_f64().unwrap();
    assert!((1.3..2.0).contains(&s1), "s1 = {s1}");
    // The perceived bottle is where the simulation put it (the world-frame placement from the
    // head's measured pose): within 3 cm of the truth, read from the log's state samples.
    // Both before the hand comes near it (by 20 s the robot still walks).
    let states = messages(log, "state");
    let before_us = 20_000_000;
    let truth = &states
        .iter()
        .rfind(|s| s["t_us"].as_u64().unwrap() <= before_us)
        .unwrap()["objects"]["red_bottle"];
    let tracked = scenes
        .iter()
        .rev()
        .filter(|s| s["t_us"].as_u64().unwrap() <= before_us)
        .flat_map(|s| s["msg"]["objects"].as_array().unwrap())
        .find(|o| o["class"] == "red bottle")
        .unwrap();
    let d: f64 = (0..2)
        .map(|k| (tracked["position"][k].as_f64().unwrap() - truth[k].as_f64().unwrap()).powi(2))
        .sum::<f64>()
        .sqrt();
    assert!(d < 0.03, "seen {:.3} m from where it is", d);
    // The approach is carried out: a walk for the grasp, planned from the perceived bottle,
    // that ends.
    let status = messages(log, "behaviour_status");
    let walk: Vec<&serde_json::Value> = status
        .iter()
        .filter(|s| s["msg"]["behaviour"] == "approach")
        .collect();
    assert_eq!(walk.len(), 2, "{walk:?}");
    assert_eq!(walk[0]["msg"]["state"], "running");
    assert_eq!(walk[0]["msg"]["procedure"], "grasp");
    assert_eq!(walk[1]["msg"]["state"], "done");
    // It turned (it started turned away, 100 to 140 degrees from the table), and stands with
    // the bottle (where the simulation has it) ahead and on its right, within the arm's reach.
    let base = |s: &serde_json::Value| -> Vec<f64> {
        s["base"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_f64().unwrap())
            .collect()
    };
    let walked = states
        .iter()
        .rfind(|s| s["t_us"].as_u64() <= walk[1]["t_us"].as_u64())
        .unwrap();
    let (b0, b1) = (base(&states[0]), base(walked));
    let turned = (b1[3] - b0[3] + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU)
        - std::f64::consts::PI;
    assert!(turned.abs() > 1.5, "turned only {turned:.2} rad");
    let (dx, dy) = (
        truth[0].as_f64().unwrap() - b1[0],
        truth[1].as_f64().unwrap() - b1[1],
    );
    let (c, s) = (b1[3].cos(), b1[3].sin());
    let local = [c * dx + s * dy, -s * dx + c * dy];
    assert!(
        (0.2..0.45).contains(&local[0]) && (-0.35..-0.05).contains(&local[1]),
        "the bottle is at {local:?} from the pelvis"
    );
    // The walk's footsteps are published once, as it sets out: left and right alternate, each
    // lands no earlier than the one before, and the last two stand either side of where the
    // base ended. While it walks, and only then, the ZMP is published; on one foot it stays
    // within that foot's sole (0.22 m by 0.11 m, its centre 3 cm ahead of the ankle).
    let footsteps = messages(log, "footsteps");
    assert_eq!(footsteps.len(), 1, "{footsteps:?}");
    assert_eq!(footsteps[0]["t_us"], walk[0]["t_us"]);
    let steps = footsteps[0]["msg"]["steps"].as_array().unwrap();
    assert!(steps.len() > 4, "{steps:?}");
    for w in steps.windows(2) {
        assert_ne!(w[0]["foot"], w[1]["foot"], "{steps:?}");
        assert!(
            w[0]["t_land_s"].as_f64() <= w[1]["t_land_s"].as_f64(),
            "{steps:?}"
        );
    }
    let xy = |v: &serde_json::Value| [v[0].as_f64().unwrap(), v[1].as_f64().unwrap()];
    let (a, b) = (
        xy(&steps[steps.len() - 2]["position"]),
        xy(&steps[steps.len() - 1]["position"]),
    );
    let mid = [(a[0] + b[0]) / 2.0 - b1[0], (a[1] + b[1]) / 2.0 - b1[1]];
    assert!(
        mid[0].hypot(mid[1]) < 0.05,
        "the last steps' midpoint is {mid:?} off the base"
    );
    let zmp = messages(log, "zmp");
    let (walk_from, walk_to) = (walk[0]["t_us"].as_u64(), walk[1]["t_us"].as_u64());
    assert!(zmp.len() > 100, "{} ZMP samples", zmp.len());
    assert!(
        zmp.iter()
            .all(|z| (walk_from..=walk_to).contains(&z["t_us"].as_u64()))
    );
    let mut one_foot = 0;
    for z in &zmp {
        let support = &z["msg"]["support"];
        if support[0] == support[1] {
            continue;
        }
        one_foot += 1;
        let foot = if support[0] == true { "left" } else { "right" };
        let t = (z["t_us"].as_u64().unwrap() - walk_from.unwrap()) as f64 * 1e-6;
        let stand = steps
            .iter()
            .rfind(|s| s["foot"] == foot && s["t_land_s"].as_f64().unwrap() <= t + 1e-9)
            .unwrap();
        let (p, ankle, yaw) = (
            xy(&z["msg"]["zmp"]),
            xy(&stand["position"]),
            stand["yaw"].as_f64().unwrap(),
        );
        let (d, (s, c)) = ([p[0] - ankle[0], p[1] - ankle[1]], yaw.sin_cos());
        let sole = [c * d[0] + s * d[1] - 0.03, -s * d[0] + c * d[1]];
        assert!(
            sole[0].abs() <= 0.11 && sole[1].abs() <= 0.055,
            "at {t:.2} s of the walk, the ZMP is {sole:?} from the {foot} sole's centre"
        );
    }
    assert!(one_foot > 100, "{one_foot} ZMP samples on one foot");
    // The perceived situation says so too: the upper body is within reach (s1 < 0.6 m).
    let situations = messages(log, "situation");
    let s1 = situations
        .iter()
        .rfind(|s| s["msg"]["procedure"] == "grasp")
        .unwrap()["msg"]["s"][0]
        .as_f64()
        .unwrap();
    assert!(s1 < 0.6, "s1 = {s1}");
    // The grasp is carried out, and earned: it is done only once the body reports that the
    // right hand holds the bottle, at least two of its fingers touching it.
    let grasp: Vec<&serde_json::Value> = status
        .iter()
        .filter(|s| s["msg"]["behaviour"] == "grasp")
        .collect();
    assert_eq!(grasp.len(), 2, "{grasp:?}");
    assert_eq!(grasp[0]["msg"]["state"], "running");
    assert_eq!(grasp[1]["msg"]["state"], "done");
    let done_us = grasp[1]["t_us"].as_u64().unwrap();
    let grips = messages(log, "grip");
    let first_held = grips
        .iter()
        .find(|g| !g["msg"]["holding"].as_array().unwrap().is_empty())
        .unwrap_or_else(|| panic!("the hand never held anything"));
    assert_eq!(first_held["msg"]["holding"][0][0], "right");
    assert_eq!(first_held["msg"]["holding"][0][1], "red_bottle");
    assert!(first_held["t_us"].as_u64().unwrap() <= done_us);
    // Before it held the bottle (a held object reports no contacts), the fingers touched it:
    // the grip states of the closing show a touch, and the held grip state names the links
    // whose touches earned the hold, at least two of the right hand's (the last finger often
    // arrives between two 10 ms grip states).
    let held_us = first_held["t_us"].as_u64().unwrap();
    let mut touching: Vec<&str> = grips
        .iter()
        .filter(|g| {
            (held_us.saturating_sub(1_000_000)..held_us).contains(&g["t_us"].as_u64().unwrap())
        })
        .flat_map(|g| g["msg"]["contacts"].as_array().unwrap())
        .filter(|c| c["object"] == "red_bottle")
        .filter_map(|c| c["link"].as_str())
        .filter(|l| l.starts_with("r_"))
        .collect();
    touching.sort();
    touching.dedup();
    assert!(
        !touching.is_empty(),
        "no right-hand link touched the bottle first"
    );
    let earned: Vec<&str> = first_held["msg"]["grasped_with"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|c| c["object"] == "red_bottle")
        .filter_map(|c| c["link"].as_str())
        .filter(|l| l.starts_with("r_"))
        .collect();
    assert!(earned.len() >= 2, "{first_held}");
    // The grasp's RRT* path is published when the arm sets out and at each edge it commits to:
    // each from where the arm is commanded at that tick, timed from 0, all to the one
    // pre-grasp, which the arm's commands reach when the last plan's time has run.
    let plans = messages(log, "plan");
    assert!(!plans.is_empty(), "no planned path");
    let commands = messages(log, "joint_commands");
    let arm_at = |t_us: &serde_json::Value, dofs: &[usize]| -> Option<Vec<f64>> {
        let c = commands.iter().find(|c| &c["t_us"] == t_us)?;
        dofs.iter()
            .map(|&d| c["msg"]["targets"][d]["value"].as_f64())
            .collect()
    };
    let dofs_of = |p: &serde_json::Value| -> Vec<usize> {
        let dofs = p["msg"]["dofs"].as_array().unwrap().iter();
        dofs.map(|d| d.as_u64().unwrap() as usize).collect()
    };
    let goal = plans[0]["msg"]["points"]
        .as_array()
        .unwrap()
        .last()
        .unwrap();
    for p in &plans {
        let dofs = dofs_of(p);
        let points = p["msg"]["points"].as_array().unwrap();
        let times: Vec<f64> = p["msg"]["times"]
            .as_array()
            .unwrap()
            .iter()
            .map(|t| t.as_f64().unwrap())
            .collect();
        assert_eq!(times.len(), points.len(), "{p}");
        assert_eq!(times[0], 0.0, "{p}");
        assert!(times.windows(2).all(|w| w[0] < w[1]), "{p}");
        assert_eq!(points.last().unwrap(), goal, "{p}");
        let at = arm_at(&p["t_us"], &dofs).unwrap_or_else(|| panic!("no arm command with {p}"));
        let from: Vec<f64> = points[0]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_f64().unwrap())
            .collect();
        let off = at
            .iter()
            .zip(&from)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        assert!(
            off < 1e-3,
            "the plan at {} starts {off} rad off the arm",
            p["t_us"]
        );
    }
    let last = plans.last().unwrap();
    let arrive_us = last["t_us"].as_u64().unwrap()
        + (last["msg"]["times"]
            .as_array()
            .unwrap()
            .last()
            .unwrap()
            .as_f64()
            .unwrap()
            * 1e6) as u64;
    let dofs = dofs_of(last);
    let reached = commands
        .iter()
        .find(|c| {
            let q = dofs
                .iter()
                .map(|&d| c["msg"]["targets"][d]["value"].as_f64());
            q.zip(goal.as_array().unwrap())
                .all(|(a, g)| a.is_some_and(|a| (a - g.as_f64().unwrap()).abs() < 1e-6))
        })
        .unwrap_or_else(|| panic!("the arm was never commanded to the planned pre-grasp"));
    let late = reached["t_us"].as_u64().unwrap() as f64 - arrive_us as f64;
    assert!(
        late.abs() < 50_000.0,
        "reached the pre-grasp {late} us after the plan's end"
    );
    // Then the sequencing serves the next procedures, each carried out to done, in Fig. 7's
    // order: move, then pour's tilt and pour, then the put down's move.
    let tl = &out.report.timeline;
    let done: Vec<(&str, &str)> = tl
        .executed
        .iter()
        .filter(|e| e.state == robotd::msg::BehaviourState::Done)
        .map(|e| (e.procedure.as_str(), e.behaviour.as_str()))
        .collect();
    assert_eq!(
        done,
        [
            ("grasp", "approach"),
            ("grasp", "grasp"),
            ("move", "move"),
            ("pour", "tilt"),
            ("pour", "pour"),
            ("put-down", "move")
        ]
    );
    let chosen: Vec<(&str, &str)> = tl
        .behaviours
        .iter()
        .map(|b| (b.procedure.as_str(), b.behaviour.as_str()))
        .collect();
    assert_eq!(
        chosen[..3],
        [
            ("search", "look-around"),
            ("grasp", "approach"),
            ("grasp", "grasp")
        ]
    );
    // s3 and s4 come from the held bottle, as the arm's measured joints put it: the move starts
    // far from above the bowl and ends there; the pour starts far from the pour's tilt.
    let s_of = |procedure: &str| -> Vec<[f64; 4]> {
        situations
            .iter()
            .filter(|s| s["msg"]["procedure"] == procedure)
            .map(|s| std::array::from_fn(|k| s["msg"]["s"][k].as_f64().unwrap()))
            .collect()
    };
    let moving = s_of("move");
    assert!(moving.iter().any(|s| s[2] > 0.2), "{moving:?}");
    // (The perceived bowl shifts by a few centimetres as the camera turns to the hand.)
    assert!(moving.last().unwrap()[2] < 0.08, "{moving:?}");
    let pouring = s_of("pour");
    assert!(pouring[0][3] > 100.0, "{pouring:?}");
    // The run ends when the last procedure is complete, the bottle back upright where it stood,
    // nothing else knocked.
    assert!(
        matches!(&out.report.stopped, Stop::Completed { node, .. } if node == "situation"),
        "{:?}",
        out.report.stopped
    );
    let passed = |kind: &str| {
        out.report
            .criteria
            .iter()
            .find(|c| c.kind == kind)
            .unwrap_or_else(|| panic!("no {kind}"))
            .passed
    };
    assert!(passed("particles-in"), "{:?}", out.report.criteria);
    assert!(passed("object-back-in-place"), "{:?}", out.report.criteria);
    assert!(passed("others-undisturbed"), "{:?}", out.report.criteria);
    assert!(passed("no-faults"));
    // So the task was done.
    assert!(out.report.success, "{}", out.report.summary);
    let last = tl.recalls.last().unwrap();
    assert!(
        last.cannot.is_none() && last.procedures[0] == "grasp red bottle -> bowl",
        "{last:?}"
    );
    report_figures(&out);
}

/// The report's figures of a whole pour: Fig. 7 from the timeline, and the camera's view at
/// the six moments of Fig. 8, each when the behaviour marking it was reported done.
fn report_figures(out: &robotd::run::RunOutput) {
    use robotd::run::frames::{Moment, write_frames};
    let moments: Vec<Moment> = out.snapshots.iter().map(|s| s.moment).collect();
    assert_eq!(moments, Moment::ALL);
    let tl = &out.report.timeline;
    let done = |procedure: &str, behaviour: &str| {
        tl.executed
            .iter()
            .find(|e| {
                e.procedure == procedure
                    && e.behaviour == behaviour
                    && e.state == robotd::msg::BehaviourState::Done
            })
            .unwrap_or_else(|| panic!("{procedure}/{behaviour} never done"))
            .t_s
    };
    let marks = [
        tl.recalls.iter().find(|r| !r.steps.is_empty()).unwrap().t_s,
        done("grasp", "approach"),
        done("grasp", "grasp"),
        done("move", "move"),
        done("pour", "pour"),
        done("put-down", "move"),
    ];
    for (s, t) in out.snapshots.iter().zip(marks) {
        // Taken the tick the status arrives (one tick after it was published), of a frame
        // perceived within the camera's period and perception's latency before.
        assert!(
            (s.t_s - t).abs() < 0.01,
            "{:?} at {} s, marked {t} s",
            s.moment,
            s.t_s
        );
        assert!(
            s.frame_t_s <= s.t_s && s.t_s - s.frame_t_s < 0.2,
            "{:?}",
            s.moment
        );
        assert!(!s.scene.objects.is_empty(), "{:?}: nothing seen", s.moment);
    }
    // Found: memory recalled the task from the red bottle and the bowl, both in the frame.
    let found: Vec<&str> = out.snapshots[0]
        .scene
        .objects
        .iter()
        .map(|o| o.class.as_str())
        .collect();
    assert!(found.contains(&"red bottle"), "{found:?}");
    // Fig. 8's top row: the robot at the table, from beside them, at every moment; it walked
    // between the first and the second.
    let witness: Vec<&robotd::msg::RgbdFrame> = out
        .snapshots
        .iter()
        .map(|s| {
            s.witness
                .as_ref()
                .expect("a view of the robot at the table")
        })
        .collect();
    assert_ne!(witness[0].rgb, witness[1].rgb);
    let dir = common::scratch("ioa-loop-figures");
    let files = write_frames(&dir, &out.snapshots).unwrap();
    assert_eq!(files.len(), 6);
    assert!(files[5].ends_with("fig8-6-put-back.png"), "{files:?}");
    for f in &files {
        let img = opencv::imgcodecs::imread(f.to_str().unwrap(), opencv::imgcodecs::IMREAD_COLOR)
            .unwrap();
        use opencv::core::MatTraitConst;
        // The robot at the table seen from beside them, then colour and depth side by side,
        // each as the brain read it (320 x 240 by default, `[run] camera_binning`).
        let k = &out.snapshots[0].frame.intrinsics;
        assert_eq!((k.width, k.height), (320, 240));
        assert_eq!((img.cols(), img.rows()), (960, 240), "{}", f.display());
    }
    // Fig. 7 from the report's JSON: the task named with its objects, every procedure of its
    // sequence, and under each every behaviour the run carried out for it, in order, with the
    // objects it acted on: each execution the timeline has begun, and each look around chosen.
    let json = serde_json::to_value(&out.report).unwrap();
    let fig = &json["fig7"];
    assert_eq!(fig["named"], "pour the red bottle (OM) into the bowl (OA)");
    let procedures: Vec<&str> = fig["procedures"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| p["procedure"].as_str().unwrap())
        .collect();
    assert_eq!(procedures, ["grasp", "move", "pour", "put-down"]);
    for p in fig["procedures"].as_array().unwrap() {
        let procedure = p["procedure"].as_str().unwrap();
        let drawn: Vec<(&str, f64)> = p["behaviours"]
            .as_array()
            .unwrap()
            .iter()
            .map(|b| (b["behaviour"].as_str().unwrap(), b["t_s"].as_f64().unwrap()))
            .collect();
        let mut expected: Vec<(&str, f64)> = tl
            .executed
            .iter()
            .filter(|e| e.procedure == procedure && e.state == robotd::msg::BehaviourState::Running)
            .map(|e| (e.behaviour.as_str(), e.t_s))
            .chain(
                tl.behaviours
                    .iter()
                    .filter(|b| b.procedure == procedure && b.behaviour == "look-around")
                    .map(|b| (b.behaviour.as_str(), b.t_s)),
            )
            .collect();
        expected.sort_by(|a, b| a.1.total_cmp(&b.1));
        assert_eq!(drawn, expected, "{procedure}");
        for b in p["behaviours"].as_array().unwrap() {
            let objects: Vec<&str> = b["objects"]
                .as_array()
                .unwrap()
                .iter()
                .map(|o| o.as_str().unwrap())
                .collect();
            let expected: &[&str] = match (procedure, b["behaviour"].as_str().unwrap()) {
                (_, "look-around") => &[],
                ("grasp", _) | ("put-down", _) => &["red bottle"],
                _ => &["red bottle", "bowl"],
            };
            assert_eq!(objects, expected, "{procedure}: {b}");
        }
    }
    let carried_out = |p: usize| -> Vec<&str> {
        fig["procedures"][p]["behaviours"]
            .as_array()
            .unwrap()
            .iter()
            .map(|b| b["behaviour"].as_str().unwrap())
            .filter(|b| *b != "look-around")
            .collect()
    };
    assert_eq!(carried_out(0), ["approach", "grasp"]);
    assert_eq!(carried_out(1), ["move"]);
    assert_eq!(carried_out(2), ["tilt", "pour"]);
    assert_eq!(carried_out(3), ["move"]);
    // The search before the task was recalled: looking around, from the start.
    assert_eq!(fig["searched"][0]["behaviour"], "look-around");
    assert_eq!(fig["searched"][0]["t_s"], 0.0);
    let fig7 = dir.join("fig7.png");
    robotd::run::task_figure::write_task_figure(&fig7, out.report.task_figure.as_ref().unwrap())
        .unwrap();
    assert!(std::fs::metadata(&fig7).unwrap().len() > 10_000);
}

#[test]
fn without_the_red_bottle_the_search_fails_and_says_why() {
    // The pour's scene with the red bottle (and its balls) taken away.
    let dir = pour_task_with("no-red-bottle", |task| {
        let scene = task["scene"].as_table_mut().unwrap();
        scene["objects"]
            .as_array_mut()
            .unwrap()
            .retain(|o| o["name"].as_str() != Some("red_bottle"));
        scene.remove("particles");
        task.insert(
            "success".into(),
            toml::Value::Array(vec![toml::Value::Table(
                toml::from_str("kind = \"no-faults\"").unwrap(),
            )]),
        );
        task.remove("diagnostics");
    });
    let state = common::learned_state("no-red-bottle-state", &["pour"]);
    let config = Config::load(None, &["attention.search_timeout_s=7".to_string()]).unwrap();
    let opts = RunOptions {
        seed: 1,
        duration_s: Some(9.0),
        state: Some(state),
        ..RunOptions::new("mybot-ksr", "pour")
    };
    let out = run_task(&robotd::paths::DataRoot::at(&dir), &config, &opts).unwrap();
    let Stop::Requested { node, why } = &out.report.stopped else {
        panic!("{:?}", out.report.stopped);
    };
    assert_eq!(node, "gaze");
    assert!(why.contains("no red bottle is seen"), "{why}");
    assert!(why.contains("yellow bottle"), "{why}");
    assert!(!out.report.success);
}

/// The pour task in a data directory of its own, changed by `edit`.
fn pour_task_with(name: &str, edit: impl FnOnce(&mut toml::Table)) -> std::path::PathBuf {
    let dir = common::scratch(name);
    let repo = common::repo();
    for d in ["robots", "pipelines", "models", "config"] {
        std::os::unix::fs::symlink(repo.join(d), dir.join(d)).unwrap();
    }
    std::fs::create_dir_all(dir.join("tasks")).unwrap();
    for d in ["tasks/demos", "tasks/motions"] {
        std::os::unix::fs::symlink(repo.join(d), dir.join(d)).unwrap();
    }
    let text = std::fs::read_to_string(repo.join("tasks/pour.toml")).unwrap();
    let mut task: toml::Table = toml::from_str(&text).unwrap();
    edit(&mut task);
    std::fs::write(dir.join("tasks/pour.toml"), toml::to_string(&task).unwrap()).unwrap();
    dir
}

/// The experimenter's move of the bowl `by` (m) at `at_s`, for [`pour_task_with`].
fn bowl_moved(at_s: f64, by: [f64; 3]) -> impl FnOnce(&mut toml::Table) {
    bowl_moves(vec![(at_s, by)])
}

/// The experimenter's moves of the bowl, each `by` (m) at its time (s).
fn bowl_moves(moves: Vec<(f64, [f64; 3])>) -> impl FnOnce(&mut toml::Table) {
    move |task| {
        let m: Vec<String> = moves
            .iter()
            .map(|(at_s, by)| {
                format!(
                    "{{ object = \"bowl\", at_s = {at_s:?}, by = [{:?}, {:?}, {:?}] }}",
                    by[0], by[1], by[2]
                )
            })
            .collect();
        let m = format!("m = [{}]", m.join(", "));
        task["scene"].as_table_mut().unwrap().insert(
            "moves".into(),
            toml::from_str::<toml::Table>(&m).unwrap()["m"].clone(),
        );
    }
}

/// The pour task changed by `edit`, run with seed 1 for up to 45 s on a state that learned it.
fn run_changed_pour(name: &str, edit: impl FnOnce(&mut toml::Table)) -> robotd::run::RunOutput {
    run_changed_pour_with(name, &Config::builtin(), edit)
}

/// [`run_changed_pour`] with `config`.
fn run_changed_pour_with(
    name: &str,
    config: &Config,
    edit: impl FnOnce(&mut toml::Table),
) -> robotd::run::RunOutput {
    let dir = pour_task_with(name, edit);
    let state = common::learned_state(&format!("{name}-state"), &["pour"]);
    let opts = RunOptions {
        seed: 1,
        duration_s: Some(45.0),
        state: Some(state),
        ..RunOptions::new("mybot-ksr", "pour")
    };
    run_task(&robotd::paths::DataRoot::at(&dir), config, &opts).unwrap()
}

#[test]
fn the_bowl_moved_while_the_robot_walks_is_poured_into_where_it_now_stands() {
    // The experimenter moves the bowl 10 cm at 10 s, while the robot walks: to the robot's left
    // and nearer it (straight to the left would put it into the yellow bottle, a move the task
    // loader refuses).
    let by = [-0.05, 0.0866, 0.0];
    let out = run_changed_pour("bowl-moved", bowl_moved(10.0, by));
    let log = out.events.bytes();
    // Perception saw it move: the bowl as perceived before 10 s and in the 8 s after, while
    // the robot walks up (the median of its sightings: seen from afar, 20 pixels wide, and
    // nearer at the image's edge, where less of it is in view, its centre wanders by a few
    // centimetres).
    let bowl_at = |from_us: u64, to_us: u64| -> [f64; 2] {
        let seen: Vec<[f64; 2]> = messages(log, "table_scene")
            .iter()
            .filter(|s| (from_us..to_us).contains(&s["t_us"].as_u64().unwrap()))
            .flat_map(|s| {
                s["msg"]["objects"]
                    .as_array()
                    .unwrap()
                    .iter()
                    .filter(|o| o["class"] == "bowl")
                    .map(|o| {
                        let p = &o["position"];
                        [p[0].as_f64().unwrap(), p[1].as_f64().unwrap()]
                    })
                    .collect::<Vec<_>>()
            })
            .collect();
        assert!(seen.len() >= 3, "the bowl seen {} times", seen.len());
        std::array::from_fn(|k| {
            let mut v: Vec<f64> = seen.iter().map(|p| p[k]).collect();
            v.sort_by(f64::total_cmp);
            v[v.len() / 2]
        })
    };
    let (before, after) = (bowl_at(0, 10_000_000), bowl_at(10_000_000, 18_000_000));
    let off =
        ((after[0] - before[0] - by[0]).powi(2) + (after[1] - before[1] - by[1]).powi(2)).sqrt();
    assert!(
        off < 0.05,
        "perceived at {before:.3?}, then {after:.3?}: {off:.3} m off the move {by:?}"
    );
    eprintln!("perceived at {before:.3?}, then {after:.3?}: {off:.3} m off the move");
    // The pour is done, in the physics: every criterion passes (the bowl judged where the
    // experimenter put it), and the run ended itself with every procedure complete.
    assert!(
        out.report.criteria.iter().all(|c| c.passed),
        "{:?}",
        out.report.criteria
    );
    assert!(
        matches!(&out.report.stopped, Stop::Completed { node, .. } if node == "situation"),
        "{:?}",
        out.report.stopped
    );
}

#[test]
fn the_bowl_taken_out_of_view_is_looked_around_for_and_poured_into_once_it_is_back() {
    // The experimenter takes the bowl off the table, out of every view (onto the floor 1.5 m
    // to the robot's left), while the robot grasps (21.5 s), and puts it back 5 cm to the left of
    // where it stood at 30 s. The bottle is in the hand by then; the bowl, unseen, is dropped
    // by the tracker, so the selector looks around and the gaze sweeps, the neck alone (the
    // waist carries the arm), along the table, until it sees the bowl again.
    let out = run_changed_pour(
        "bowl-out-of-view",
        bowl_moves(vec![(21.5, [0.0, 1.5, -0.7]), (30.0, [0.0, -1.45, 0.7])]),
    );
    let log = out.events.bytes();
    let chosen: Vec<(u64, String, String)> = messages(log, "behaviour")
        .iter()
        .map(|b| {
            (
                b["t_us"].as_u64().unwrap(),
                b["msg"]["procedure"].as_str().unwrap().to_string(),
                b["msg"]["behaviour"].as_str().unwrap().to_string(),
            )
        })
        .collect();
    // The choice in force from 25.5 s (the bowl forgotten 3 s after it went, the grasp done
    // at 24.6 s), and every choice made until 30 s, is to look around. (Taken later, at 22 s,
    // the bowl is still tracked where it stood when the move begins, and the bottle is poured
    // there.)
    let gone: Vec<&(u64, String, String)> = chosen
        .iter()
        .filter(|(t, _, _)| *t < 30_000_000)
        .skip_while(|(t, _, _)| *t < 25_500_000)
        .chain(chosen.iter().rfind(|(t, _, _)| *t < 25_500_000))
        .collect();
    assert!(
        gone.iter()
            .all(|(_, p, b)| p == "move" && b == "look-around"),
        "{gone:?}"
    );
    // The gaze swept: the neck yaw covered more than a radian, and the waist was not turned.
    let spec = common::robot("mybot-ksr");
    let (yaw, waist) = (
        spec.dof("neck_yaw").unwrap(),
        spec.dof("waist_yaw").unwrap(),
    );
    let heads: Vec<serde_json::Value> = messages(log, "head_commands")
        .into_iter()
        .filter(|h| (25_500_000..30_000_000).contains(&h["t_us"].as_u64().unwrap()))
        .collect();
    let yaws: Vec<f64> = heads
        .iter()
        .filter_map(|h| h["msg"]["targets"][yaw]["value"].as_f64())
        .collect();
    let span = yaws.iter().cloned().fold(f64::MIN, f64::max)
        - yaws.iter().cloned().fold(f64::MAX, f64::min);
    assert!(span > 1.0, "neck yaw spanned {span} rad");
    assert!(
        heads.iter().all(|h| h["msg"]["targets"][waist].is_null()),
        "the waist was turned while the hand held the bottle"
    );
    // Seen again, the bowl is carried over and poured into, in its new place.
    assert!(
        chosen
            .iter()
            .any(|(t, p, b)| *t >= 30_000_000 && p == "pour" && b == "tilt"),
        "{chosen:?}"
    );
    for c in &out.report.criteria {
        assert!(c.passed, "{c:?}");
    }
}

/// The point in a status detail's "at (x, y, z)".
fn point_in(detail: &str) -> [f64; 3] {
    let inner = detail
        .split(" at (")
        .nth(1)
        .and_then(|r| r.split(')').next())
        .unwrap_or_else(|| panic!("no point in {detail:?}"));
    let v: Vec<f64> = inner.split(", ").map(|x| x.parse().unwrap()).collect();
    [v[0], v[1], v[2]]
}

#[test]
fn a_grasp_that_misses_by_5_cm_draws_back_and_grasps_the_bottle_where_it_now_stands() {
    // The experimenter moves the red bottle (and its balls) 5 cm nearer the robot at 23 s,
    // after the grasp was planned to where it stood: the hand closes 5 cm off, on nothing.
    // (Moved 5 cm to the side or away instead, it is in the fingers' sweep: they close on it
    // off-centre, the hand holds it, and the pour that assumes it centred fails its criteria.)
    let out = run_changed_pour("grasp-missed", |task| {
        let m = "m = [{ object = \"red_bottle\", at_s = 23.0, by = [-0.05, 0.0, 0.0] }]";
        task["scene"].as_table_mut().unwrap().insert(
            "moves".into(),
            toml::from_str::<toml::Table>(m).unwrap()["m"].clone(),
        );
    });
    let grasps: Vec<&robotd::run::timeline::ExecutionEvent> = out
        .report
        .timeline
        .executed
        .iter()
        .filter(|e| e.behaviour == "grasp")
        .collect();
    use robotd::msg::BehaviourState as S;
    let states: Vec<S> = grasps.iter().map(|e| e.state).collect();
    // Begun, failed (the fingers met nothing; the hand opened and drew back), begun again
    // from what perception then saw, done.
    assert_eq!(
        states,
        [S::Running, S::Failed, S::Running, S::Done],
        "{grasps:#?}"
    );
    assert!(
        grasps[1].detail.contains("holds nothing"),
        "{}",
        grasps[1].detail
    );
    assert!(
        grasps[1].detail.contains("drawn back"),
        "{}",
        grasps[1].detail
    );
    let (first, second) = (point_in(&grasps[0].detail), point_in(&grasps[2].detail));
    assert!(
        (second[0] - first[0] + 0.05).abs() < 0.015 && (second[1] - first[1]).abs() < 0.015,
        "aimed at {first:?}, then at {second:?}"
    );
    // Nothing held the bottle before the fingers closed on it the second time: it was not
    // attached to a hand that missed it.
    let grips = messages(out.events.bytes(), "grip");
    let t_again = (grasps[2].t_s * 1e6) as u64;
    assert!(
        grips
            .iter()
            .filter(|g| g["t_us"].as_u64().unwrap() < t_again)
            .all(|g| g["msg"]["holding"].as_array().is_none_or(|h| h.is_empty())),
        "something was held before the second grasp"
    );
    // And the pour goes on: every criterion passes, the bottle back where the experimenter put
    // it.
    for c in &out.report.criteria {
        assert!(c.passed, "{c:?}");
    }
}

#[test]
fn a_can_node_dropping_out_mid_task_ends_the_run_in_a_safe_hold_naming_it() {
    // The right elbow and wrist's DSP (CAN node 9) stops answering at 27 s, as the bottle is
    // carried over the bowl: the body holds every joint, and the behaviour generation, which
    // can no longer carry anything out, ends the run, naming the node.
    let config = Config::load(
        None,
        &[
            "faults.dead_nodes=[9]".into(),
            "faults.dead_after_s=27.0".into(),
        ],
    )
    .unwrap();
    let out = run_changed_pour_with("can-node-drop", &config, |_| {});
    let Stop::Requested { node, why } = &out.report.stopped else {
        panic!("{:?}", out.report.stopped);
    };
    assert_eq!(node, "behaviours");
    assert!(why.contains("safe hold"), "{why}");
    assert!(why.contains("CAN node 9 (dsp09-r-elbow-wrist)"), "{why}");
    // Within the deadline (3 cycles of 10 ms) of the node going quiet.
    assert!(
        (27.0..27.1).contains(&out.report.sim_time_s),
        "{}",
        out.report.sim_time_s
    );
    assert!(!out.report.success);
    let faults = messages(out.events.bytes(), "faults");
    assert!(
        faults.iter().any(|f| f["msg"]["kind"] == "safe-hold"),
        "{faults:?}"
    );
}

#[test]
fn a_pour_aimed_where_the_bowl_no_longer_is_spills_and_the_run_fails() {
    // The experimenter pulls the bowl 20 cm away just as the bottle tips (27.5 s; the tilt
    // begins at 26.6 s, and the first balls leave the mouth about 0.8 s later): the pour was
    // aimed where the bowl stood, 20 cm beside where it now is. The balls land on the table,
    // and the physics says so: particles-in fails, and so does the run.
    let out = run_changed_pour("bowl-pulled-away", bowl_moved(27.5, [0.2, 0.0, 0.0]));
    // The tilt had begun before the bowl went.
    let tl = &out.report.timeline;
    let tilt = tl
        .executed
        .iter()
        .find(|e| e.behaviour == "tilt")
        .unwrap_or_else(|| panic!("no tilt: {:?}", tl.executed));
    assert!(tilt.t_s < 27.5, "{tilt:?}");
    let poured = out
        .report
        .criteria
        .iter()
        .find(|c| c.kind == "particles-in")
        .unwrap();
    assert!(!poured.passed, "{poured:?}");
    assert!(!out.report.success);
}

#[test]
fn a_bowl_out_of_reach_fails_the_move_saying_where_the_bottle_would_have_to_be() {
    // The bowl at the table's far edge: from where the robot can stand at the table's near
    // side, over it is beyond the right arm's reach. The move says where the bottle's top
    // would have to be; DoC-MoT chooses approach for the move (the robot walks, the bottle in
    // its hand), and the pour is not done.
    let out = run_changed_pour("bowl-out-of-reach", |task| {
        let objects = task["scene"]["objects"].as_array_mut().unwrap();
        let bowl = objects
            .iter_mut()
            .find(|o| o["name"].as_str() == Some("bowl"))
            .unwrap();
        bowl["position"] = toml::Value::try_from([0.74, 0.10, 0.73]).unwrap();
    });
    let executed = &out.report.timeline.executed;
    // Refused as beyond the arm's reach from the shoulder, or by the arm's IK: either names
    // where the bottle's top would have to be.
    let failed = executed
        .iter()
        .find(|e| {
            e.procedure == "move"
                && e.behaviour == "move"
                && e.state == robotd::msg::BehaviourState::Failed
        })
        .unwrap_or_else(|| panic!("no failed move in {executed:#?}"));
    assert!(
        failed.detail.contains("top would have to be at")
            || failed.detail.contains("upright with its top at"),
        "{}",
        failed.detail
    );
    assert!(
        executed
            .iter()
            .any(|e| e.procedure == "move" && e.behaviour == "approach"),
        "{executed:#?}"
    );
    assert!(!out.report.success);
    let poured = out
        .report
        .criteria
        .iter()
        .find(|c| c.kind == "particles-in")
        .unwrap();
    assert!(!poured.passed, "{}", poured.detail);
}

/// Runs `task` on Mybot-KSR for each of `seeds` (on two workers), each from a state that has
/// learned `learned` in that order, for `duration_s` or the task's own; by seed, the criteria
/// each run failed.
fn seeded_runs(
    task: &str,
    seeds: std::ops::RangeInclusive<u64>,
    learned: &[&str],
    duration_s: Option<f64>,
) -> Vec<(u64, Vec<String>)> {
    let seeds: Vec<u64> = seeds.collect();
    let results = std::sync::Mutex::new(Vec::new());
    std::thread::scope(|s| {
        for part in seeds.chunks(seeds.len().div_ceil(2).max(1)) {
            let results = &results;
            s.spawn(move || {
                for &seed in part {
                    let state =
                        common::learned_state(&format!("{task}-placements-{seed}"), learned);
                    let opts = RunOptions {
                        seed,
                        duration_s,
                        state: Some(state),
                        ..RunOptions::new("mybot-ksr", task)
                    };
                    let out = run_task(&common::data(), &Config::builtin(), &opts).unwrap();
                    let failed: Vec<String> = out
                        .report
                        .criteria
                        .iter()
                        .filter(|c| !c.passed)
                        .map(|c| format!("{}: {}", c.kind, c.detail))
                        .collect();
                    results.lock().unwrap().push((seed, failed));
                }
            });
        }
    });
    let mut results = results.into_inner().unwrap();
    results.sort();
    results
}

#[test]
fn the_pour_succeeds_in_at_least_19_of_20_seeded_placements() {
    // Seeds 1 to 20: each draws the robot's start pose and the objects' placements within the
    // task's ranges. A pour succeeds when every criterion passes: the balls in the bowl, the
    // bottle back upright where it stood, nothing else knocked, no faults. (Two workers: each
    // run takes about 40 s.)
    let results = seeded_runs("pour", 1..=20, &["pour"], Some(50.0));
    for (seed, failed) in &results {
        println!(
            "seed {seed:2}: {}",
            if failed.is_empty() {
                "pass".to_string()
            } else {
                failed.join("; ")
            }
        );
    }
    let passed = results.iter().filter(|(_, f)| f.is_empty()).count();
    assert_eq!(results.len(), 20);
    assert!(passed >= 19, "{passed} of 20 passed: {results:?}");
}

#[test]
fn toy_on_dish_learned_after_the_other_five_is_inferred_and_done_in_11_of_12_seeds() {
    // The sixth task, learned after the other five (iOA's memory stays stable): from a start
    // turned away from the table, the robot infers it from the scene (no task is named to the
    // memory: the run's task only places the objects), takes the toy on its left in the right
    // hand, walks round to stand square to the table's edge for the dish on its right, and
    // sets the toy on it. Measured: 12 of seeds 1 to 12 (before the approach faced the table's
    // edge, 0 of 4: the back-off across the table's corner left the dish out of reach).
    let results = seeded_runs("toy-on-dish", 1..=12, &common::IOA_TASKS, None);
    let passed = results.iter().filter(|(_, f)| f.is_empty()).count();
    assert_eq!(results.len(), 12);
    assert!(passed >= 11, "{passed} of 12 passed: {results:?}");
}

#[test]
fn water_flowers_is_inferred_and_done_in_7_of_8_seeds() {
    // The watering: inferred from the scene, the watering pot grasped and carried over the
    // flowerpot, the learned tilt played whole (tipping and righting in one procedure), at
    // least 90 % of its 30 balls in the flowerpot, the pot set back upright where it stood.
    // Measured: 11 of seeds 1 to 12 (on 7 the carried pot knocks the flowerpot 5 cm). Before,
    // 0 of 4: the tilt's plan did not count the pot's axis (the one the arm followed most
    // smoothly left it upright, the wrist at its limit), its stream's lead shifted the whole
    // phase and so moved nothing, and its righting ended the pot higher than the arm could
    // hold it upright to carry it back.
    let results = seeded_runs("water-flowers", 1..=8, &common::IOA_TASKS, None);
    for (seed, failed) in &results {
        println!("seed {seed}: {failed:?}");
    }
    let passed = results.iter().filter(|(_, f)| f.is_empty()).count();
    assert_eq!(results.len(), 8);
    assert!(passed >= 7, "{passed} of 8 passed: {results:?}");
}

#[test]
fn an_object_of_no_known_class_on_the_table_is_seen_as_unknown_and_the_pour_goes_on() {
    // A purple can, of none of the CNN's eleven classes, stands at the table's far corner.
    let out = run_changed_pour("novel-object", |task| {
        let can: toml::Value = toml::from_str::<toml::Table>(
            r#"name = "purple_can"
            class = "purple can"
            shape = { type = "cylinder", radius = 0.04, height = 0.12 }
            mass = 0.3
            position = [0.68, 0.33, 0.76]
            color = [0.5, 0.1, 0.6]"#,
        )
        .unwrap()
        .into();
        task["scene"]["objects"].as_array_mut().unwrap().push(can);
    });
    let log = out.events.bytes();
    // Perception reports it, as "unknown", in most of the scenes it is in; the known objects
    // keep their classes.
    let scenes = messages(log, "table_scene");
    let classes = |s: &serde_json::Value| -> Vec<String> {
        s["msg"]["objects"]
            .as_array()
            .unwrap()
            .iter()
            .map(|o| o["class"].as_str().unwrap().to_string())
            .collect()
    };
    let with_unknown = scenes
        .iter()
        .filter(|s| classes(s).iter().any(|c| c == "unknown"))
        .count();
    let with_bowl = scenes
        .iter()
        .filter(|s| classes(s).iter().any(|c| c == "bowl"))
        .count();
    eprintln!(
        "{} scenes: {with_unknown} with an unknown object, {with_bowl} with the bowl",
        scenes.len()
    );
    assert!(
        with_unknown >= 10,
        "the can was unknown in {with_unknown} scenes"
    );
    assert!(with_bowl >= 10, "the bowl was seen in {with_bowl} scenes");
    // Memory recalls the pour from the known objects, and the pour is done in the physics.
    let task = messages(log, "task")
        .into_iter()
        .find(|t| !t["msg"]["procedures"].as_array().unwrap().is_empty())
        .expect("a task recalled");
    assert_eq!(task["msg"]["task"], "pour");
    assert!(
        out.report.criteria.iter().all(|c| c.passed),
        "{:?}",
        out.report.criteria
    );
}
