//! The simulated microphone: sounds played into the room (the experimenter's voice) are mixed
//! into mono samples on the simulated clock and delivered in whole blocks.
//!
//! **Simplification.** The room is silent but for the sounds played: no background noise, no
//! echo, no attenuation with distance. A sound is heard exactly as played, starting at the
//! simulated time it was played.

use crate::msg::AudioChunk;

/// The length of one delivered block (ms): 320 samples at 16 kHz, a usual capture period.
pub const BLOCK_MS: u64 = 20;

/// A microphone at one sample rate.
#[derive(Debug, Clone)]
pub struct Microphone {
    rate: u32,
    /// Index of the next sample to deliver.
    next: u64,
    /// Sounds playing: (index of the first sample, samples).
    sounds: Vec<(u64, Vec<i16>)>,
}

impl Microphone {
    /// A microphone sampling at `rate` Hz.
    pub fn new(rate: u32) -> Self {
        Self {
            rate,
            next: 0,
            sounds: Vec::new(),
        }
    }

    /// The sample rate (Hz).
    pub fn rate(&self) -> u32 {
        self.rate
    }

    fn index(&self, t_us: u64) -> u64 {
        t_us * u64::from(self.rate) / 1_000_000
    }

    /// Plays `samples` (at the microphone's rate) into the room from simulated time `t_us`.
    pub fn play(&mut self, t_us: u64, samples: Vec<i16>) {
        let start = self.index(t_us).max(self.next);
        self.sounds.push((start, samples));
    }

    /// Whether some sound played is not delivered yet.
    pub fn pending(&self) -> bool {
        self.sounds
            .iter()
            .any(|(s, v)| s + v.len() as u64 > self.next)
    }

    /// The whole blocks of audio recorded up to simulated time `t_us` and not yet delivered, as
    /// one chunk; `None` before a block is complete.
    pub fn read(&mut self, t_us: u64) -> Option<AudioChunk> {
        let block = u64::from(self.rate) * BLOCK_MS / 1000;
        let now = self.index(t_us);
        let blocks = now.saturating_sub(self.next) / block;
        if blocks == 0 {
            return None;
        }
        let (from, to) = (self.next, self.next + blocks * block);
        let mut samples = vec![0i16; (to - from) as usize];
        for (start, sound) in &self.sounds {
            let end = start + sound.len() as u64;
            for i in (*start).max(from)..end.min(to) {
                let s = &mut samples[(i - from) as usize];
                *s = s.saturating_add(sound[(i - start) as usize]);
            }
        }
        self.sounds.retain(|(s, v)| s + v.len() as u64 > to);
        self.next = to;
        Some(AudioChunk {
            stamp_us: from * 1_000_000 / u64::from(self.rate),
            sample_rate_hz: self.rate,
            samples,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_sound_arrives_in_whole_blocks_at_its_time() {
        let mut m = Microphone::new(16_000);
        assert!(m.read(10_000).is_none(), "half a block");
        m.play(30_000, vec![100; 800]); // 50 ms of sound from 30 ms
        assert!(m.pending());
        let c = m.read(100_000).unwrap(); // five blocks, 0..100 ms
        assert!(!m.pending());
        assert_eq!(c.samples.len(), 1600);
        assert_eq!(c.stamp_us, 0);
        assert!(c.samples[..480].iter().all(|&s| s == 0));
        assert!(c.samples[480..1280].iter().all(|&s| s == 100));
        assert!(c.samples[1280..].iter().all(|&s| s == 0));
        let c = m.read(125_000).unwrap();
        assert_eq!((c.stamp_us, c.samples.len()), (100_000, 320));
    }
}
