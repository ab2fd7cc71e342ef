//! Brain and body over Zenoh on loopback (`robotd body`, `robotd run --body`): the round trip
//! of a joint command and the joint states of the tick it was applied in, through the real body
//! server stepping Mybot-KSR's `hold` world one tick at a time; and the throughput of the head
//! camera's 640 x 480 RGB-D frames from one link end to the other. The round trip's p50, p99 and
//! max are printed over 5000 trips after criterion's figures.
//!
//! `cargo bench --bench network`

use std::time::{Duration, Instant};

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use robotd::msg::{
    CameraFrame, CameraImage, Intrinsics, JointCommand, JointTarget, Msg, RgbdFrame,
};
use robotd::net::keys::Side;
use robotd::net::{Endpoint, Keys, Link, Payload, Received};
use robotd::paths::DataRoot;

fn free_endpoint() -> Endpoint {
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .map(|a| a.port())
        .expect("a free port");
    Endpoint::parse(&format!("tcp/127.0.0.1:{port}")).unwrap()
}

fn brain_link(ep: &Endpoint) -> Link {
    let session = robotd::net::session::open_brain(ep, None, 20_000).expect("the body is there");
    let beat = Duration::from_millis(10);
    Link::new(
        session,
        Keys::new("mybot-ksr"),
        Side::Brain,
        beat,
        beat * 500,
    )
    .unwrap()
}

/// Waits for the body's answer, dropping its topic messages.
fn answer(link: &mut Link) -> Payload {
    loop {
        if let Received::Control { payload, .. } = link.recv().expect("the body answers") {
            return payload;
        }
    }
}

fn round_trip(c: &mut Criterion) {
    let data = DataRoot::at(env!("CARGO_MANIFEST_DIR"));
    let config = robotd::config::Config::load(None, &[]).unwrap();
    let ep = free_endpoint();
    let opts = robotd::run::body_server::ServeOptions {
        robot: "mybot-ksr".into(),
        listen: ep.clone(),
        auth: None,
        once: false,
        interrupt: robotd::runtime::signal::Interrupt::never(),
    };
    std::thread::spawn(move || {
        let _ = robotd::run::body_server::serve(&data, &config, &opts, &mut |_| {});
    });
    let mut link = brain_link(&ep);
    // The posture pipeline's hello: the body's joint commands in, its states and faults out.
    let graph =
        robotd::run::load_pipeline(&DataRoot::at(env!("CARGO_MANIFEST_DIR")), "posture").unwrap();
    let hello = robotd::run::brain::hello(&graph, "mybot-ksr", "hold", 0, None, None).unwrap();
    let welcomed = (0..200).any(|_| {
        link.send(Payload::Hello(hello.clone())).unwrap();
        matches!(
            link.try_recv_for(Duration::from_millis(100)),
            Ok(Some(Received::Control {
                payload: Payload::Welcome(_),
                ..
            }))
        )
    });
    assert!(welcomed, "the body welcomed the bench's brain");
    link.send(Payload::Start).unwrap();
    answer(&mut link);
    let dofs = robotd::robot::load_robot(
        &DataRoot::at(env!("CARGO_MANIFEST_DIR")).robots(),
        "mybot-ksr",
    )
    .unwrap()
    .dof_count();
    let command = Msg::JointCommand(JointCommand {
        targets: vec![Some(JointTarget::Position(0.0)); dofs],
    });
    let mut tick = 0u64;
    let mut trip = |link: &mut Link| {
        link.publish("joint_commands", &command).unwrap();
        link.send(Payload::Step {
            from_tick: tick,
            ticks: 1,
        })
        .unwrap();
        answer(link);
        tick += 1;
    };
    let mut g = c.benchmark_group("network");
    g.bench_function("step_round_trip/mybot-ksr-one-tick", |b| {
        b.iter(|| trip(&mut link))
    });
    g.finish();
    let mut us: Vec<f64> = (0..5000)
        .map(|_| {
            let t = Instant::now();
            trip(&mut link);
            t.elapsed().as_secs_f64() * 1e6
        })
        .collect();
    us.sort_by(f64::total_cmp);
    eprintln!(
        "network/step_round_trip over {} trips: p50 {:.0} us, p99 {:.0} us, max {:.0} us",
        us.len(),
        us[us.len() / 2],
        us[us.len() * 99 / 100],
        us[us.len() - 1]
    );
}

fn frames(c: &mut Criterion) {
    let ep = free_endpoint();
    let body = robotd::net::session::open_body(&ep, None).unwrap();
    let beat = Duration::from_millis(10);
    let body = Link::new(body, Keys::new("mybot-ksr"), Side::Body, beat, beat * 500).unwrap();
    let mut brain = brain_link(&ep);
    let (w, h) = (640u32, 480u32);
    let px = (w * h) as usize;
    let frame = Msg::CameraFrame(CameraFrame {
        seq: 0,
        stamp_us: 0,
        image: CameraImage::Rgbd(RgbdFrame {
            intrinsics: Intrinsics {
                fx: 525.0,
                fy: 525.0,
                cx: 319.5,
                cy: 239.5,
                width: w,
                height: h,
            },
            rgb: (0..3 * px).map(|i| (i * 31 % 251) as u8).collect(),
            depth_mm: (0..px).map(|i| (800 + i % 2000) as u16).collect(),
        }),
    });
    let bytes = robotd::net::wire::encode(&Payload::Topic((&frame).into())).len() as u64;
    // Until the brain's subscription is known to the body's session.
    let mut seen = false;
    for _ in 0..100 {
        body.publish("camera", &frame).unwrap();
        if let Ok(Some(Received::Topic { .. })) = brain.try_recv_for(Duration::from_millis(100)) {
            seen = true;
            break;
        }
    }
    assert!(seen, "frames arrive");
    let mut g = c.benchmark_group("network");
    g.throughput(Throughput::Bytes(bytes));
    g.bench_function("camera_frame/640x480-rgbd", |b| {
        b.iter(|| {
            body.publish("camera", &frame).unwrap();
            loop {
                if let Received::Topic { .. } = brain.recv().unwrap() {
                    break;
                }
            }
        })
    });
    g.finish();
}

criterion_group!(benches, round_trip, frames);
criterion_main!(benches);
