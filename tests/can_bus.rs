//! The CAN bus end to end: bus load of a known frame set, the load of Mybot-KSR's cycle, dead
//! node detection within the configured cycles and the safe hold that follows.

mod common;

use robotd::config::Config;
use robotd::hardware::can::{CanBus, CanFrame, Endpoint};
use robotd::hardware::sim::SimTruth;
use robotd::hardware::{Fault, Hardware, JointTarget};
use robotd::robot::Fidelity;

#[test]
fn bus_load_of_a_known_frame_set() {
    // Ten all-zero frames of 53 bits each (hand-computed in frame.rs) in a 10 ms cycle at
    // 1 Mbit/s: 530 us of 10 000 us.
    let mut bus = CanBus::new(1_000_000, 0.0, 0, 0);
    for _ in 0..10 {
        bus.queue(0, Endpoint::Master, CanFrame::new(0, &[]).unwrap());
    }
    bus.advance(10_000_000);
    let s = bus.end_cycle();
    assert_eq!(s.bits, 530);
    let load = (s.bits * bus.bit_ns()) as f64 / 10_000_000.0;
    assert!((load - 0.053).abs() < 1e-12);
}

#[test]
fn mybot_cycle_load_is_what_its_frames_add_up_to() {
    let spec = common::robot("mybot-ksr");
    let config = Config::builtin();
    let hw = common::simulate(
        &spec,
        &config,
        Fidelity::Actuator,
        0.5,
        |_| vec![None; 50],
        |_, _| {},
    );
    let l = hw.link_stats();
    // Per cycle: 1 SYNC, 20 command frames (3 targets each), 31 state frames (2 joints each).
    let nodes = match &spec.link {
        robotd::robot::LinkSpec::Can { nodes } => nodes.clone(),
        _ => unreachable!(),
    };
    let cmd: usize = nodes.iter().map(|n| n.joints.len().div_ceil(3)).sum();
    let st: usize = nodes.iter().map(|n| n.joints.len().div_ceil(2)).sum();
    assert_eq!((cmd, st), (20, 31));
    assert_eq!(l.frames, (l.cycles - 1) * (1 + cmd + st) as u64);
    // Bits without stuffing, and the worst case with it.
    let unstuffed = |n: u64| 47 + 8 * n;
    let worst = |n: u64| 47 + 8 * n + (34 + 8 * n - 1) / 4;
    let sizes: Vec<u64> = std::iter::once(1)
        .chain(nodes.iter().flat_map(|n| {
            let j = n.joints.len() as u64;
            let c = (0..j.div_ceil(3)).map(move |k| 1 + 2 * (j - 3 * k).min(3));
            let s = (0..j.div_ceil(2)).map(move |k| 4 * (j - 2 * k).min(2));
            c.chain(s)
        }))
        .collect();
    let lo: u64 = sizes.iter().map(|&n| unstuffed(n)).sum();
    let hi: u64 = sizes.iter().map(|&n| worst(n)).sum();
    assert!(
        l.bits_max >= lo && l.bits_max <= hi,
        "{} not in [{lo}, {hi}]",
        l.bits_max
    );
    assert!((l.bus_load_max - l.bits_max as f64 / 10_000.0).abs() < 1e-9);
    println!(
        "Mybot-KSR CAN cycle: {} bits, {:.1} % load",
        l.bits_max,
        100.0 * l.bus_load_max
    );
}

fn dead_node_run(deadline_cycles: u32) -> (Vec<robotd::hardware::FaultEvent>, Vec<f64>, Vec<f64>) {
    let spec = common::robot("mybot-ksr");
    let config = Config::load(
        None,
        &[
            "faults.dead_nodes=[7]".into(),
            "faults.dead_after_s=0.5".into(),
            format!("can.deadline_cycles={deadline_cycles}"),
        ],
    )
    .unwrap();
    let elbow = spec.dof("l_shoulder_pitch").unwrap();
    let mut faults = Vec::new();
    let mut q_at_hold = None;
    let mut hw = common::simulate(
        &spec,
        &config,
        Fidelity::Actuator,
        1.5,
        |t| {
            // Keep asking the left shoulder to move: after the hold this must be refused.
            let mut q = spec.home.clone();
            q[elbow] += 0.5 * t;
            q.into_iter()
                .map(|v| Some(JointTarget::Position(v)))
                .collect()
        },
        |_, _| {},
    );
    faults.extend(hw.drain_faults());
    if let Some(h) = faults
        .iter()
        .find(|f| matches!(f.fault, Fault::SafeHold { .. }))
    {
        q_at_hold = Some(h.t_us);
    }
    assert!(q_at_hold.is_some(), "a safe hold was commanded");
    (faults, hw.true_positions().to_vec(), spec.home.clone())
}

#[test]
fn a_dead_node_is_detected_within_the_configured_cycles_and_the_robot_holds() {
    for cycles in [3u32, 6] {
        let (faults, q, home) = dead_node_run(cycles);
        let dead = faults
            .iter()
            .find(|f| matches!(f.fault, Fault::NodeDead { node: 7, .. }))
            .expect("node 7 declared dead");
        // The node stops answering at 0.5 s; each cycle without its states is one miss.
        let limit = 500_000 + (u64::from(cycles) + 1) * 10_000;
        assert!(
            dead.t_us <= limit,
            "detected at {} us, limit {limit}",
            dead.t_us
        );
        assert!(
            dead.t_us >= 500_000 + u64::from(cycles - 1) * 10_000,
            "not before {cycles} misses"
        );
        assert!(
            faults
                .iter()
                .any(|f| matches!(f.fault, Fault::CommandRefused { .. }))
        );
        // The shoulder stopped where it was at the hold, far from where the brain kept asking.
        let spec = common::robot("mybot-ksr");
        let d = spec.dof("l_shoulder_pitch").unwrap();
        let asked = home[d] + 0.5 * 1.5;
        assert!(
            (q[d] - asked).abs() > 0.4,
            "joint kept moving after the hold"
        );
        assert!((q[d] - home[d]).abs() < 0.5 * (dead.t_us as f64 * 1e-6) + 0.02);
    }
}

#[test]
fn lost_frames_are_counted() {
    let spec = common::robot("mybot-ksr");
    let config = Config::load(
        None,
        &[
            "faults.drop_rate=0.1".into(),
            "can.deadline_cycles=100".into(),
        ],
    )
    .unwrap();
    let hw = common::simulate(
        &spec,
        &config,
        Fidelity::Actuator,
        1.0,
        |_| vec![None; 50],
        |_, _| {},
    );
    let l = hw.link_stats();
    let rate = l.dropped as f64 / l.frames as f64;
    assert!((rate - 0.1).abs() < 0.02, "lost {rate}");
}
