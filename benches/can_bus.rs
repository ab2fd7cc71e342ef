//! The CAN layer's cost: a frame's exact length on the wire, and one whole Mybot-KSR bus cycle
//! (encode SYNC and 20 command frames, arbitrate and time 52 frames, decode 31 state frames).
//!
//! cargo bench --bench can_bus

use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;

use robotd::hardware::can::{CanBus, CanFrame, CanMaster, Endpoint, NodeLayout, state_frames};

fn bench(c: &mut Criterion) {
    let f = CanFrame::new(0x123, &[0xDE, 0xAD, 0xBE, 0xEF, 0x00, 0x11, 0x22, 0x33]).unwrap();
    c.bench_function("frame_bits_on_wire_8_bytes", |b| {
        b.iter(|| black_box(&f).bits_on_wire())
    });

    let sizes = [3, 3, 3, 3, 1, 3, 2, 3, 2, 5, 5, 3, 3, 2, 2, 3, 4];
    let mut dof = 0;
    let nodes: Vec<NodeLayout> = sizes
        .iter()
        .enumerate()
        .map(|(i, &n)| {
            let dofs = (dof..dof + n).collect();
            dof += n;
            NodeLayout {
                id: i as u8 + 1,
                name: format!("n{i}"),
                dofs,
            }
        })
        .collect();
    let mut master = CanMaster::new(nodes.clone(), 3, vec![0.1; 50]);
    let mut bus = CanBus::new(1_000_000, 0.0, 0, 1);
    let mut t = 0u64;
    c.bench_function("mybot_can_cycle", |b| {
        b.iter(|| {
            let (frames, _) = master.begin_cycle();
            for f in frames {
                bus.queue(t, Endpoint::Master, f);
            }
            for n in &nodes {
                for f in state_frames(n.id, &vec![(0.1, 0.0); n.dofs.len()]) {
                    bus.queue(t + 100_000, Endpoint::Node(n.id), f);
                }
            }
            bus.advance(t + 10_000_000);
            for d in bus.take_arrived(t + 10_000_000) {
                master.receive(&d.frame);
            }
            black_box(bus.end_cycle());
            t += 10_000_000;
        })
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
