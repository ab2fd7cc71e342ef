//! Simulated time and the multi-rate schedule (DESIGN.md, "Time").
//!
//! Time is an integer count of microseconds. The schedule ticks at the DSP period (0.5 ms) and,
//! at each tick, says which loops fire: the DSP loop, the rapier world, the CAN cycle, the TX-40
//! controller, the visual servo loop, the camera. Loops fire at integer multiples of their
//! period, so a lockstep run is exactly reproducible. The real-time executor
//! ([`crate::runtime::realtime`]) paces the same ticks to the wall clock.

use serde::Serialize;

/// Simulated time since the start of a run, in microseconds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Default, Serialize)]
pub struct SimTime(pub u64);

impl SimTime {
    /// Microseconds.
    pub fn us(self) -> u64 {
        self.0
    }

    /// Seconds.
    pub fn secs(self) -> f64 {
        self.0 as f64 * 1e-6
    }
}

/// The loops of the schedule.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum LoopKind {
    /// The DSP motor loop: joint PD controllers and the actuator model.
    Dsp,
    /// A step of the rapier world.
    Physics,
    /// Mybot-KSR's CAN bus cycle.
    CanCycle,
    /// The TX-40 joint controller cycle.
    Controller,
    /// The visual servo loop.
    Servo,
    /// A camera frame.
    Camera,
}

impl LoopKind {
    /// Every loop, in the order they run within a tick.
    pub const ALL: [LoopKind; 6] = [
        LoopKind::CanCycle,
        LoopKind::Controller,
        LoopKind::Servo,
        LoopKind::Camera,
        LoopKind::Dsp,
        LoopKind::Physics,
    ];

    fn bit(self) -> u8 {
        1 << (self as u8)
    }

    /// The loop of name `name` ([`LoopKind::name`]), if there is one.
    pub fn named(name: &str) -> Option<LoopKind> {
        Self::ALL.into_iter().find(|k| k.name() == name)
    }

    /// The loop's name in reports.
    pub fn name(self) -> &'static str {
        match self {
            LoopKind::Dsp => "dsp",
            LoopKind::Physics => "physics",
            LoopKind::CanCycle => "can-cycle",
            LoopKind::Controller => "controller",
            LoopKind::Servo => "servo",
            LoopKind::Camera => "camera",
        }
    }
}

/// One tick of the schedule: the time and the loops that fire at it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Tick {
    /// Tick number since the start.
    pub index: u64,
    /// Simulated time of the tick.
    pub now: SimTime,
    fired: u8,
}

impl Tick {
    /// Time zero, before any loop fires: when nodes start (and stop, if no tick ran).
    pub fn start() -> Self {
        Self {
            index: 0,
            now: SimTime(0),
            fired: 0,
        }
    }

    /// Whether `kind` fires at this tick.
    pub fn fires(&self, kind: LoopKind) -> bool {
        self.fired & kind.bit() != 0
    }
}

/// A set of loops with their periods, ticking at the shortest one.
#[derive(Debug, Clone)]
pub struct Schedule {
    tick_us: u64,
    loops: Vec<(LoopKind, u64)>,
    next_index: u64,
}

impl Schedule {
    /// A schedule ticking every `tick_us` with `loops` as (kind, period); every period must be a
    /// positive multiple of the tick (the config validation guarantees it for user input).
    pub fn new(tick_us: u64, loops: &[(LoopKind, u64)]) -> Self {
        assert!(tick_us > 0, "tick must be positive");
        for &(k, p) in loops {
            assert!(
                p >= tick_us && p % tick_us == 0,
                "{} period {p} us is not a multiple of the {tick_us} us tick",
                k.name()
            );
        }
        Self {
            tick_us,
            loops: loops.to_vec(),
            next_index: 0,
        }
    }

    /// The tick period (us).
    pub fn tick_us(&self) -> u64 {
        self.tick_us
    }

    /// The period of `kind`, if it is scheduled.
    pub fn period_us(&self, kind: LoopKind) -> Option<u64> {
        self.loops.iter().find(|(k, _)| *k == kind).map(|&(_, p)| p)
    }

    /// The loops and their periods.
    pub fn loops(&self) -> &[(LoopKind, u64)] {
        &self.loops
    }

    /// Moves on to tick `index` without running the ticks between: the next tick is
    /// `index`'s (a node run only at the ticks its loop fires, or a run resumed mid-way). A
    /// schedule never goes back: an `index` already passed leaves it where it is.
    pub fn skip_to(&mut self, index: u64) {
        self.next_index = self.next_index.max(index);
    }

    /// The moment nodes start: the next tick's index and time, before any loop fires ([`Tick::start`]
    /// for a run from time zero; a later one for a run that resumes).
    pub fn start_tick(&self) -> Tick {
        Tick {
            index: self.next_index,
            now: SimTime(self.next_index * self.tick_us),
            fired: 0,
        }
    }

    /// The index of the tick [`Schedule::next_tick`] gives next.
    pub fn next_index(&self) -> u64 {
        self.next_index
    }

    /// The next tick.
    pub fn next_tick(&mut self) -> Tick {
        let index = self.next_index;
        self.next_index += 1;
        let now = index * self.tick_us;
        let mut fired = 0;
        for &(k, p) in &self.loops {
            if now.is_multiple_of(p) {
                fired |= k.bit();
            }
        }
        Tick {
            index,
            now: SimTime(now),
            fired,
        }
    }
}

/// What [`elevate_for_realtime`] managed to do.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct RealtimeSetup {
    /// SCHED_FIFO priority obtained (0: the normal scheduler).
    pub fifo_priority: i32,
    /// Whether the process's memory is locked (no page faults in the loop).
    pub memory_locked: bool,
    /// Why something could not be done.
    pub notes: Vec<String>,
}

/// Asks Linux for what a real-time control loop needs: the SCHED_FIFO scheduler at `priority`
/// (1 to 99; 0 skips it), locked memory, and a 1 ns timer slack. Needs root or CAP_SYS_NICE
/// and CAP_IPC_LOCK; without them the loop runs on the normal scheduler and says so.
pub fn elevate_for_realtime(priority: i32) -> RealtimeSetup {
    let mut s = RealtimeSetup {
        fifo_priority: 0,
        memory_locked: false,
        notes: Vec::new(),
    };
    // SAFETY: plain system calls on the calling process/thread with valid arguments.
    unsafe {
        libc::prctl(libc::PR_SET_TIMERSLACK, 1 as libc::c_ulong, 0, 0, 0);
        if libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) == 0 {
            s.memory_locked = true;
        } else {
            s.notes
                .push(format!("mlockall: {}", std::io::Error::last_os_error()));
        }
        if priority > 0 {
            let param = libc::sched_param {
                sched_priority: priority.clamp(1, 99),
            };
            if libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) == 0 {
                s.fifo_priority = param.sched_priority;
            } else {
                s.notes
                    .push(format!("SCHED_FIFO: {}", std::io::Error::last_os_error()));
            }
        }
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn loops_fire_at_multiples_of_their_periods() {
        let mut s = Schedule::new(
            500,
            &[
                (LoopKind::Dsp, 500),
                (LoopKind::CanCycle, 10_000),
                (LoopKind::Camera, 33_000),
            ],
        );
        let ticks: Vec<Tick> = (0..200).map(|_| s.next_tick()).collect();
        assert!(ticks.iter().all(|t| t.fires(LoopKind::Dsp)));
        let can: Vec<u64> = ticks
            .iter()
            .filter(|t| t.fires(LoopKind::CanCycle))
            .map(|t| t.now.us())
            .collect();
        assert_eq!(can, (0..10).map(|i| i * 10_000).collect::<Vec<_>>());
        let cam: Vec<u64> = ticks
            .iter()
            .filter(|t| t.fires(LoopKind::Camera))
            .map(|t| t.now.us())
            .collect();
        assert_eq!(cam, vec![0, 33_000, 66_000, 99_000]);
        assert!(!ticks[1].fires(LoopKind::Physics));
    }

    #[test]
    fn a_schedule_skipped_ahead_starts_and_fires_as_one_that_ran_there() {
        let loops = [(LoopKind::Dsp, 500), (LoopKind::CanCycle, 10_000)];
        let mut ran = Schedule::new(500, &loops);
        let walked: Vec<Tick> = (0..45).map(|_| ran.next_tick()).collect();
        let mut skipped = Schedule::new(500, &loops);
        assert_eq!(skipped.start_tick(), Tick::start());
        skipped.skip_to(40);
        let start = skipped.start_tick();
        assert_eq!((start.index, start.now.us()), (40, 20_000));
        assert!(
            !start.fires(LoopKind::Dsp),
            "nothing fires when nodes start"
        );
        let next: Vec<Tick> = (0..5).map(|_| skipped.next_tick()).collect();
        assert_eq!(next, walked[40..]);
        assert!(next[0].fires(LoopKind::CanCycle));
        // It never goes back.
        skipped.skip_to(3);
        assert_eq!(skipped.next_index(), 45);
    }
}
