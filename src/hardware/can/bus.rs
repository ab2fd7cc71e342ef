//! A CAN bus as a shared medium: frames wait until the bus is idle, the lowest identifier wins
//! arbitration, each frame holds the bus for its real bit length, and every endpoint sees every
//! frame at the end of its transmission. Fault injection loses frames at a given rate (the bus
//! time is spent; no error frame or retransmission is modelled) and delays their delivery.

use rand::RngExt;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

use super::frame::CanFrame;

/// Who put a frame on the bus.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Endpoint {
    /// The brain-side master.
    Master,
    /// A DSP node.
    Node(u8),
}

/// A frame arriving at every endpoint.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Delivery {
    /// Arrival time (ns since the start of the run).
    pub at_ns: u64,
    /// Sender.
    pub from: Endpoint,
    /// The frame.
    pub frame: CanFrame,
}

/// What the bus carried during one cycle.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct BusCycleStats {
    /// Frames that started transmission in the cycle.
    pub frames: u32,
    /// Bits they occupied, stuffing included.
    pub bits: u64,
    /// Frames lost by fault injection.
    pub dropped: u32,
}

#[derive(Debug, Clone)]
struct Pending {
    ready_ns: u64,
    seq: u64,
    from: Endpoint,
    frame: CanFrame,
}

/// The bus model.
#[derive(Debug, Clone)]
pub struct CanBus {
    bit_ns: u64,
    drop_rate: f64,
    delay_ns: u64,
    rng: ChaCha8Rng,
    pending: Vec<Pending>,
    seq: u64,
    free_at_ns: u64,
    in_transit: Vec<Delivery>,
    cycle: BusCycleStats,
}

impl CanBus {
    /// A bus at `bitrate` bit/s that loses each frame with probability `drop_rate` and delivers
    /// the rest `delay_ns` after their last bit; `seed` drives the losses.
    pub fn new(bitrate: u32, drop_rate: f64, delay_ns: u64, seed: u64) -> Self {
        Self {
            bit_ns: 1_000_000_000 / u64::from(bitrate.max(1)),
            drop_rate,
            delay_ns,
            rng: ChaCha8Rng::seed_from_u64(seed ^ 0x00CA_4B05),
            pending: Vec::new(),
            seq: 0,
            free_at_ns: 0,
            in_transit: Vec::new(),
            cycle: BusCycleStats::default(),
        }
    }

    /// Duration of one bit (ns).
    pub fn bit_ns(&self) -> u64 {
        self.bit_ns
    }

    /// Queues `frame` from `from`, ready for arbitration at `ready_ns`.
    pub fn queue(&mut self, ready_ns: u64, from: Endpoint, frame: CanFrame) {
        self.pending.push(Pending {
            ready_ns,
            seq: self.seq,
            from,
            frame,
        });
        self.seq += 1;
    }

    /// Transmits, in arbitration order, every queued frame whose transmission starts before
    /// `until_ns`.
    pub fn advance(&mut self, until_ns: u64) {
        loop {
            let Some(earliest) = self.pending.iter().map(|p| p.ready_ns).min() else {
                return;
            };
            let start = self.free_at_ns.max(earliest);
            if start >= until_ns {
                return;
            }
            // Arbitration among the frames ready at `start`: lowest id, then first queued.
            let (i, _) = self
                .pending
                .iter()
                .enumerate()
                .filter(|(_, p)| p.ready_ns <= start)
                .min_by_key(|(_, p)| (p.frame.id(), p.seq))
                .expect("at least the earliest frame is ready");
            let p = self.pending.swap_remove(i);
            let bits = u64::from(p.frame.bits_on_wire());
            let end = start + bits * self.bit_ns;
            self.free_at_ns = end;
            self.cycle.frames += 1;
            self.cycle.bits += bits;
            let lost = self.drop_rate > 0.0 && self.rng.random::<f64>() < self.drop_rate;
            if lost {
                self.cycle.dropped += 1;
            } else {
                self.in_transit.push(Delivery {
                    at_ns: end + self.delay_ns,
                    from: p.from,
                    frame: p.frame,
                });
            }
        }
    }

    /// Removes and returns, in arrival order, the frames that have arrived by `now_ns`.
    pub fn take_arrived(&mut self, now_ns: u64) -> Vec<Delivery> {
        let mut due: Vec<Delivery> = Vec::new();
        self.in_transit.retain(|d| {
            if d.at_ns <= now_ns {
                due.push(*d);
                false
            } else {
                true
            }
        });
        due.sort_by_key(|d| (d.at_ns, d.frame.id()));
        due
    }

    /// Frames still waiting for the bus.
    pub fn backlog(&self) -> usize {
        self.pending.len()
    }

    /// Ends the current accounting cycle and returns what it carried.
    pub fn end_cycle(&mut self) -> BusCycleStats {
        std::mem::take(&mut self.cycle)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn arbitration_is_by_identifier_and_timing_by_bit_length() {
        let mut bus = CanBus::new(1_000_000, 0.0, 0, 1);
        let hi = CanFrame::new(0x400, &[1, 2, 3, 4]).unwrap();
        let lo = CanFrame::new(0x100, &[9]).unwrap();
        bus.queue(0, Endpoint::Node(1), hi);
        bus.queue(0, Endpoint::Master, lo);
        bus.advance(1_000_000);
        let got = bus.take_arrived(u64::MAX);
        assert_eq!(got[0].frame, lo);
        let lo_ns = u64::from(lo.bits_on_wire()) * 1000;
        assert_eq!(got[0].at_ns, lo_ns);
        assert_eq!(got[1].at_ns, lo_ns + u64::from(hi.bits_on_wire()) * 1000);
        let s = bus.end_cycle();
        assert_eq!(s.frames, 2);
        assert_eq!(s.bits, u64::from(lo.bits_on_wire() + hi.bits_on_wire()));
    }

    #[test]
    fn frames_are_lost_at_the_configured_rate() {
        let mut bus = CanBus::new(1_000_000, 0.25, 0, 7);
        let f = CanFrame::new(0x123, &[0xAA; 8]).unwrap();
        for i in 0..4000 {
            bus.queue(i * 200_000, Endpoint::Master, f);
        }
        bus.advance(u64::MAX);
        let s = bus.end_cycle();
        assert_eq!(s.frames, 4000);
        let rate = f64::from(s.dropped) / 4000.0;
        assert!((rate - 0.25).abs() < 0.03, "lost {rate}");
    }

    #[test]
    fn delay_shifts_delivery() {
        let mut bus = CanBus::new(500_000, 0.0, 3_000_000, 1);
        let f = CanFrame::new(0x10, &[]).unwrap();
        bus.queue(0, Endpoint::Master, f);
        bus.advance(1);
        assert!(bus.take_arrived(3_000_000).is_empty());
        let d = bus.take_arrived(u64::MAX);
        assert_eq!(d[0].at_ns, u64::from(f.bits_on_wire()) * 2000 + 3_000_000);
    }
}
