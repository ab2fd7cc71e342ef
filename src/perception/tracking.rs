//! Objects tracked across frames (iOA Fig. 1: "objects are tracked across frames"): each frame's
//! objects, already in the world frame, are associated with the tracks by class and distance
//! (greedy nearest first, within a gate), and a matched track's position is smoothed
//! exponentially. An object seen again keeps its id; one not seen for `forget_s` is dropped.
//!
//! Open choices, stated: association is greedy by distance (the table holds a handful of
//! objects, well apart, so an optimal assignment would choose the same pairs); the class must
//! match; and the smoothing is a fixed exponential average, not a motion model (objects on a table do not move
//! on their own; one that is carried is re-acquired as it moves within the gate each frame).

use serde::{Deserialize, Serialize};

use crate::msg::{SeenObject, TrackedObject};

/// `[perception.tracking]` settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrackerSettings {
    /// A sighting farther than this from a track is another object (m).
    pub gate_m: f64,
    /// Weight of a new sighting in the smoothed position, in (0, 1].
    pub smoothing: f64,
    /// A track not seen for this long is dropped (s).
    pub forget_s: f64,
}

impl Default for TrackerSettings {
    fn default() -> Self {
        Self {
            gate_m: 0.08,
            smoothing: 0.5,
            forget_s: 3.0,
        }
    }
}

impl TrackerSettings {
    /// Checks ranges.
    pub fn validate(&self) -> Result<(), String> {
        if !(self.gate_m.is_finite() && self.gate_m > 0.0 && self.gate_m <= 1.0) {
            return Err(format!("gate_m = {}: must be in (0, 1] m", self.gate_m));
        }
        if !(self.smoothing.is_finite() && self.smoothing > 0.0 && self.smoothing <= 1.0) {
            return Err(format!("smoothing = {}: must be in (0, 1]", self.smoothing));
        }
        if !(self.forget_s.is_finite() && self.forget_s > 0.0 && self.forget_s <= 600.0) {
            return Err(format!(
                "forget_s = {}: must be in (0, 600] s",
                self.forget_s
            ));
        }
        Ok(())
    }
}

/// The tracker.
#[derive(Debug, Clone)]
pub struct ObjectTracker {
    settings: TrackerSettings,
    tracks: Vec<TrackedObject>,
    next_id: u32,
}

fn distance(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

impl ObjectTracker {
    /// A tracker with no tracks.
    pub fn new(settings: TrackerSettings) -> Self {
        Self {
            settings,
            tracks: Vec::new(),
            next_id: 1,
        }
    }

    /// The tracks, oldest first.
    pub fn tracks(&self) -> &[TrackedObject] {
        &self.tracks
    }

    /// Takes one frame's objects seen at `stamp_us`.
    pub fn update(&mut self, stamp_us: u64, seen: &[SeenObject]) {
        for t in &mut self.tracks {
            t.visible = false;
        }
        // Every (distance, track, sighting) pair within the gate with a matching class.
        let mut pairs: Vec<(f64, usize, usize)> = Vec::new();
        for (ti, t) in self.tracks.iter().enumerate() {
            for (si, s) in seen.iter().enumerate() {
                let d = distance(&t.position, &s.position);
                if d <= self.settings.gate_m && t.class == s.class {
                    pairs.push((d, ti, si));
                }
            }
        }
        pairs.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)).then(a.2.cmp(&b.2)));
        let mut track_used = vec![false; self.tracks.len()];
        let mut seen_used = vec![false; seen.len()];
        let a = self.settings.smoothing;
        for (_, ti, si) in pairs {
            if track_used[ti] || seen_used[si] {
                continue;
            }
            track_used[ti] = true;
            seen_used[si] = true;
            let (t, s) = (&mut self.tracks[ti], &seen[si]);
            for k in 0..3 {
                t.position[k] += a * (s.position[k] - t.position[k]);
                t.color[k] += a * (s.color[k] - t.color[k]);
            }
            t.half_extents = s.box_half_extents;
            t.score = s.score;
            t.touching = s.touching.clone();
            t.last_seen_us = stamp_us;
            t.sightings += 1;
            t.visible = true;
        }
        for (si, s) in seen.iter().enumerate() {
            if seen_used[si] {
                continue;
            }
            self.tracks.push(TrackedObject {
                id: self.next_id,
                class: s.class.clone(),
                score: s.score,
                color: s.color,
                position: s.position,
                half_extents: s.box_half_extents,
                first_seen_us: stamp_us,
                last_seen_us: stamp_us,
                sightings: 1,
                visible: true,
                touching: s.touching.clone(),
            });
            self.next_id += 1;
        }
        let forget_us = (self.settings.forget_s * 1e6) as u64;
        self.tracks
            .retain(|t| stamp_us.saturating_sub(t.last_seen_us) <= forget_us);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn seen(class: &str, p: [f64; 3]) -> SeenObject {
        SeenObject {
            class: class.into(),
            score: 0.9,
            color: [0.5; 3],
            position: p,
            box_center: p,
            box_axes: [[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]],
            box_half_extents: [0.1, 0.03, 0.03],
            region: [0, 0, 1, 1],
            touching: None,
        }
    }

    #[test]
    fn an_object_keeps_its_id_across_frames_and_is_forgotten_when_gone() {
        let mut t = ObjectTracker::new(TrackerSettings::default());
        t.update(
            0,
            &[
                seen("bowl", [0.5, 0.0, 0.73]),
                seen("red bottle", [0.4, -0.1, 0.8]),
            ],
        );
        let ids: Vec<u32> = t.tracks().iter().map(|o| o.id).collect();
        // Moved 2 cm: the same objects, smoothed halfway.
        t.update(
            33_000,
            &[
                seen("red bottle", [0.42, -0.1, 0.8]),
                seen("bowl", [0.5, 0.0, 0.73]),
            ],
        );
        assert_eq!(t.tracks().iter().map(|o| o.id).collect::<Vec<_>>(), ids);
        assert!((t.tracks()[1].position[0] - 0.41).abs() < 1e-12);
        assert_eq!(t.tracks()[1].sightings, 2);
        // A bowl 20 cm away is another bowl; the bottle is not seen.
        t.update(
            66_000,
            &[
                seen("bowl", [0.7, 0.0, 0.73]),
                seen("bowl", [0.5, 0.0, 0.73]),
            ],
        );
        assert_eq!(t.tracks().len(), 3);
        assert!(!t.tracks()[1].visible && t.tracks()[0].visible && t.tracks()[2].visible);
        // The bottle unseen for more than forget_s is dropped.
        t.update(3_100_000, &[seen("bowl", [0.5, 0.0, 0.73])]);
        assert!(
            t.tracks().iter().all(|o| o.class == "bowl"),
            "{:?}",
            t.tracks()
        );
        assert_eq!(t.tracks().len(), 1);
    }

    #[test]
    fn bad_settings_are_refused() {
        let s = TrackerSettings {
            smoothing: 0.0,
            ..TrackerSettings::default()
        };
        assert!(s.validate().is_err());
        let s = TrackerSettings {
            gate_m: f64::NAN,
            ..TrackerSettings::default()
        };
        assert!(s.validate().is_err());
    }
}
