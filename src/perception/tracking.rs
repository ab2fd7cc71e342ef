//! Objects tracked across frames (iOA Fig. 1: "objects are tracked across frames"): each frame's
//! objects, already in the world frame, are associated with the tracks by class and distance
//! (greedy nearest first, within a gate), and a matched track's position is smoothed
//! exponentially. A sighting of part of an object (cut by the image's border, or hidden in part
//! by something nearer) is matched within a wider gate and keeps the track where it was seen
//! whole. An object seen again keeps its id; one missed for `forget_s` where the camera
//! would have seen it is dropped, and one out of view is kept (object permanence: the robot
//! turns to a cup and back, and the bowl is still where it was) for `out_of_view_forget_s`.
//!
//! Open choices, stated: association is greedy by distance (the table holds a handful of
//! objects, well apart, so an optimal assignment would choose the same pairs); the class must
//! match; and the smoothing is a fixed exponential average, not a motion model (objects on a table do not move
//! on their own; one that is carried is re-acquired as it moves within the gate each frame).

use serde::{Deserialize, Serialize};

use super::cnn::UNKNOWN;
use crate::msg::{CameraView, SeenObject, TrackedObject};

/// `[perception.tracking]` settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrackerSettings {
    /// A sighting farther than this from a track is another object (m).
    pub gate_m: f64,
    /// Weight of a new sighting in the smoothed position, in (0, 1].
    pub smoothing: f64,
    /// A track missed for this long where the camera would have seen it is dropped (s).
    pub forget_s: f64,
    /// A track out of the camera's view is dropped after this long unseen (s): what the robot
    /// turned away from is still there when it turns back.
    #[serde(default = "default_out_of_view_forget")]
    pub out_of_view_forget_s: f64,
    /// A track last seen touching the robot's hand (held: it moves with the hand, often hidden
    /// by it) is dropped after this long unseen instead (s).
    #[serde(default = "default_held_forget")]
    pub held_forget_s: f64,
    /// A track counts (is published) once seen in this many frames: one frame's
    /// misclassification (a mustard called a yellow bottle) never does.
    #[serde(default = "default_confirm")]
    pub confirm_sightings: u32,
}

fn default_confirm() -> u32 {
    3
}

fn default_held_forget() -> f64 {
    30.0
}

fn default_out_of_view_forget() -> f64 {
    120.0
}

impl Default for TrackerSettings {
    fn default() -> Self {
        Self {
            gate_m: 0.08,
            smoothing: 0.5,
            forget_s: 3.0,
            held_forget_s: default_held_forget(),
            out_of_view_forget_s: default_out_of_view_forget(),
            confirm_sightings: default_confirm(),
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
        if !(1..=100).contains(&self.confirm_sightings) {
            return Err(format!(
                "confirm_sightings = {}: must be 1 to 100 frames",
                self.confirm_sightings
            ));
        }
        if !(self.held_forget_s.is_finite()
            && self.held_forget_s >= self.forget_s
            && self.held_forget_s <= 600.0)
        {
            return Err(format!(
                "held_forget_s = {}: must be in [forget_s, 600] s",
                self.held_forget_s
            ));
        }
        if !(self.out_of_view_forget_s.is_finite()
            && self.out_of_view_forget_s >= self.forget_s
            && self.out_of_view_forget_s <= 3600.0)
        {
            return Err(format!(
                "out_of_view_forget_s = {}: must be in [forget_s, 3600] s",
                self.out_of_view_forget_s
            ));
        }
        Ok(())
    }
}

/// Where a track counts as in view: nearer than this to the camera (m) it is too close to be
/// seen whole...
const VIEW_NEAR_M: f64 = 0.2;
/// ...farther than this, too far to be segmented (m)...
const VIEW_FAR_M: f64 = 3.0;
/// ...and within this share of the image's border, perhaps cut by it.
const VIEW_MARGIN: f64 = 0.05;

/// The tracker.
#[derive(Debug, Clone)]
pub struct ObjectTracker {
    settings: TrackerSettings,
    tracks: Vec<TrackedObject>,
    next_id: u32,
    /// When the previous frame was taken (us).
    last_update_us: Option<u64>,
}

/// How far from its track a sighting cut by the image's border may be and still be that object
/// (m): the part of a table-top object out of view shifts its seen centre by up to about this.
const TRUNCATED_GATE_M: f64 = 0.2;

/// A sighting whose footprint (the product of its two half extents across the table) is less
/// than this share of its track's is a part of the object, not the object moved.
const PART_OF_FOOTPRINT: f64 = 0.5;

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
            last_update_us: None,
        }
    }

    /// The tracks, oldest first.
    pub fn tracks(&self) -> &[TrackedObject] {
        &self.tracks
    }

    /// The tracks seen in at least `confirm_sightings` frames: what the tracker reports.
    pub fn confirmed(&self) -> Vec<TrackedObject> {
        self.tracks
            .iter()
            .filter(|t| t.sightings >= self.settings.confirm_sightings)
            .cloned()
            .collect()
    }

    /// Takes one frame's objects seen at `stamp_us` by a camera with the view `view` (`None`:
    /// not known, and every track unseen counts as missed).
    pub fn update(&mut self, stamp_us: u64, seen: &[SeenObject], view: Option<&CameraView>) {
        let since = self
            .last_update_us
            .map_or(0, |last| stamp_us.saturating_sub(last));
        self.last_update_us = Some(stamp_us);
        for t in &mut self.tracks {
            t.visible = false;
        }
        // Every (class differs, distance, track, sighting) pair within the gate with a
        // matching class. A sighting of part of an object (cut by the image's border, or hidden
        // in part) is matched within a gate as wide as the part it may miss, and to a track of
        // another class too, after those of its own: the classifier cannot name an object from
        // a part of it (the near wall of a box, seen from close). So is a sighting the
        // classifier would not name (`unknown`, the open-set rejection): the track keeps its
        // class.
        let mut pairs: Vec<(bool, f64, usize, usize)> = Vec::new();
        for (ti, t) in self.tracks.iter().enumerate() {
            for (si, s) in seen.iter().enumerate() {
                let d = distance(&t.position, &s.position);
                let partial = s.truncated || s.occluded;
                let gate = if partial {
                    self.settings.gate_m.max(TRUNCATED_GATE_M)
                } else {
                    self.settings.gate_m
                };
                let other = t.class != s.class;
                if d <= gate && (!other || partial || s.class == UNKNOWN) {
                    pairs.push((other, d, ti, si));
                }
            }
        }
        pairs.sort_by(|a, b| {
            a.0.cmp(&b.0)
                .then(a.1.total_cmp(&b.1))
                .then(a.2.cmp(&b.2))
                .then(a.3.cmp(&b.3))
        });
        let mut track_used = vec![false; self.tracks.len()];
        let mut seen_used = vec![false; seen.len()];
        let a = self.settings.smoothing;
        for (_, _, ti, si) in pairs {
            if track_used[ti] || seen_used[si] {
                continue;
            }
            track_used[ti] = true;
            seen_used[si] = true;
            let (t, s) = (&mut self.tracks[ti], &seen[si]);
            // Part of an object (cut by the border, hidden in part by something nearer, or
            // covering less than a share of the footprint it was seen with, where what hides
            // it does not border it in the image): it is still there, where it was seen whole.
            // What a hand holds is seen as it is.
            let footprint = |h: &[f64; 3]| h[1] * h[2];
            let sliver = s.touching.is_none()
                && t.touching.is_none()
                && footprint(&s.box_half_extents) < PART_OF_FOOTPRINT * footprint(&t.half_extents);
            if s.truncated || s.occluded || sliver {
                t.last_seen_us = stamp_us;
                t.missed_us = 0;
                t.visible = true;
                continue;
            }
            for k in 0..3 {
                t.position[k] += a * (s.position[k] - t.position[k]);
                t.color[k] += a * (s.color[k] - t.color[k]);
            }
            t.half_extents = s.box_half_extents;
            t.score = s.score;
            t.touching = s.touching.clone();
            t.last_seen_us = stamp_us;
            t.missed_us = 0;
            t.sightings += 1;
            t.visible = true;
        }
        // What the camera would have seen and did not is missed; what is out of view is not.
        for (ti, t) in self.tracks.iter_mut().enumerate() {
            let in_view =
                view.is_none_or(|v| v.sees(t.position, VIEW_NEAR_M, VIEW_FAR_M, VIEW_MARGIN));
            if !track_used[ti] && in_view {
                t.missed_us += since;
            }
        }
        for (si, s) in seen.iter().enumerate() {
            // An object first seen in part is tracked once it is seen whole: the part of a
            // dish a hand leaves in view may look like another class.
            if seen_used[si] || s.truncated || s.occluded {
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
                missed_us: 0,
            });
            self.next_id += 1;
        }
        let forget_us = (self.settings.forget_s * 1e6) as u64;
        let held_us = (self.settings.held_forget_s * 1e6) as u64;
        let away_us = (self.settings.out_of_view_forget_s * 1e6) as u64;
        self.tracks.retain(|t| {
            let unseen = stamp_us.saturating_sub(t.last_seen_us);
            let missed_limit = if t.touching.is_some() {
                held_us
            } else {
                forget_us
            };
            t.missed_us <= missed_limit && unseen <= away_us.max(missed_limit)
        });
        self.merge_overlapping();
    }

    /// Two tracks of one class, one's centre within the other's footprint, are one object
    /// seen twice (a sliver of a dish the arm left in view, tracked apart): two objects on a
    /// table do not stand in each other. The track seen in fewer frames is dropped.
    fn merge_overlapping(&mut self) {
        let footprint = |t: &TrackedObject| t.half_extents[1].max(t.half_extents[2]);
        let within = |a: &TrackedObject, b: &TrackedObject| {
            a.class == b.class
                && (a.position[0] - b.position[0]).hypot(a.position[1] - b.position[1])
                    < footprint(a).max(footprint(b))
        };
        let mut drop = vec![false; self.tracks.len()];
        for i in 0..self.tracks.len() {
            for j in 0..self.tracks.len() {
                let (a, b) = (&self.tracks[i], &self.tracks[j]);
                // i is dropped for j: seen in fewer frames, or as often and younger.
                if i != j
                    && !drop[j]
                    && within(a, b)
                    && (a.sightings, std::cmp::Reverse(a.id))
                        < (b.sightings, std::cmp::Reverse(b.id))
                {
                    drop[i] = true;
                }
            }
        }
        let mut k = 0;
        self.tracks.retain(|_| {
            k += 1;
            !drop[k - 1]
        });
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
            truncated: false,
            occluded: false,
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
            None,
        );
        let ids: Vec<u32> = t.tracks().iter().map(|o| o.id).collect();
        // Moved 2 cm: the same objects, smoothed halfway.
        t.update(
            33_000,
            &[
                seen("red bottle", [0.42, -0.1, 0.8]),
                seen("bowl", [0.5, 0.0, 0.73]),
            ],
            None,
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
            None,
        );
        assert_eq!(t.tracks().len(), 3);
        assert!(!t.tracks()[1].visible && t.tracks()[0].visible && t.tracks()[2].visible);
        // The bottle unseen for more than forget_s is dropped.
        t.update(3_100_000, &[seen("bowl", [0.5, 0.0, 0.73])], None);
        assert!(
            t.tracks().iter().all(|o| o.class == "bowl"),
            "{:?}",
            t.tracks()
        );
        assert_eq!(t.tracks().len(), 1);
    }

    #[test]
    fn a_sighting_in_part_keeps_the_track_where_it_was_seen_whole() {
        let mut t = ObjectTracker::new(TrackerSettings::default());
        t.update(0, &[seen("dish", [0.44, -0.12, 0.71])], None);
        // A hand over it: the part in view 6 cm off, then 12 cm (beyond the gate).
        for (k, dx) in [(1u64, 0.06), (2, 0.12)] {
            let mut s = seen("dish", [0.44 + dx, -0.12, 0.71]);
            s.occluded = true;
            t.update(k * 33_000, &[s], None);
            assert_eq!(t.tracks().len(), 1, "one dish: {:?}", t.tracks());
            let o = &t.tracks()[0];
            assert_eq!(o.position, [0.44, -0.12, 0.71]);
            assert!(o.visible && o.missed_us == 0);
        }
        // A part of it the classifier cannot name is still it.
        let mut part = seen("unknown", [0.52, -0.12, 0.71]);
        part.truncated = true;
        t.update(99_000, &[part], None);
        assert_eq!(t.tracks().len(), 1);
        assert_eq!(t.tracks()[0].class, "dish");
        assert_eq!(t.tracks()[0].position, [0.44, -0.12, 0.71]);
        assert_eq!(t.tracks()[0].last_seen_us, 99_000);
        // Nor is one seen whole: it is the dish, seen where it is.
        t.update(132_000, &[seen("unknown", [0.44, -0.12, 0.71])], None);
        assert_eq!(t.tracks().len(), 1);
        assert_eq!(t.tracks()[0].class, "dish");
        // Seen whole again, it is smoothed towards where it is seen.
        t.update(165_000, &[seen("dish", [0.46, -0.12, 0.71])], None);
        assert!((t.tracks()[0].position[0] - 0.45).abs() < 1e-12);
    }

    #[test]
    fn a_sighting_of_under_half_the_footprint_is_a_part_and_moves_no_track() {
        let mut t = ObjectTracker::new(TrackerSettings::default());
        let mut dish = seen("dish", [0.45, 0.14, 0.72]);
        dish.box_half_extents = [0.005, 0.10, 0.10];
        t.update(0, std::slice::from_ref(&dish), None);
        // A strip of it, 6 cm off, with nothing nearer beside it in the image.
        let mut strip = seen("dish", [0.51, 0.10, 0.72]);
        strip.box_half_extents = [0.001, 0.07, 0.015];
        t.update(33_000, std::slice::from_ref(&strip), None);
        assert_eq!(t.tracks()[0].position, [0.45, 0.14, 0.72]);
        assert_eq!(t.tracks()[0].half_extents, [0.005, 0.10, 0.10]);
        // Seen whole, it moves; and what a hand holds is seen as it is, however small.
        dish.position = [0.47, 0.14, 0.72];
        t.update(66_000, std::slice::from_ref(&dish), None);
        assert!((t.tracks()[0].position[0] - 0.46).abs() < 1e-12);
        strip.touching = Some("r_hand".into());
        t.update(99_000, &[strip], None);
        assert!((t.tracks()[0].position[0] - 0.485).abs() < 1e-12);
    }

    #[test]
    fn one_object_tracked_twice_is_merged_into_the_track_seen_more() {
        let mut t = ObjectTracker::new(TrackerSettings::default());
        let mut dish = seen("dish", [0.43, 0.10, 0.72]);
        dish.box_half_extents = [0.005, 0.10, 0.10];
        for k in 0..3 {
            t.update(k * 33_000, std::slice::from_ref(&dish), None);
        }
        // A sliver of it, 9 cm off (beyond the gate), seen apart.
        let mut sliver = seen("dish", [0.48, 0.03, 0.72]);
        sliver.box_half_extents = [0.001, 0.034, 0.003];
        t.update(99_000, &[sliver], None);
        assert_eq!(t.tracks().len(), 1, "{:?}", t.tracks());
        assert_eq!(t.tracks()[0].id, 1);
        // Two bottles 8 cm apart are two.
        let mut t = ObjectTracker::new(TrackerSettings::default());
        t.update(
            0,
            &[
                seen("bottle", [0.4, 0.0, 0.8]),
                seen("bottle", [0.48, 0.0, 0.8]),
            ],
            None,
        );
        assert_eq!(t.tracks().len(), 2);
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

    #[test]
    fn an_object_out_of_view_is_remembered_and_one_missed_in_view_is_not() {
        // A camera at the origin looking along +x: optical z = world x, optical x = -world y,
        // optical y = -world z.
        let rot = nalgebra::UnitQuaternion::from_rotation_matrix(
            &nalgebra::Rotation3::from_matrix_unchecked(nalgebra::Matrix3::new(
                0.0, 0.0, 1.0, -1.0, 0.0, 0.0, 0.0, -1.0, 0.0,
            )),
        );
        let view = CameraView {
            pose: (&nalgebra::Isometry3::from_parts(nalgebra::Translation3::identity(), rot))
                .into(),
            intrinsics: crate::msg::Intrinsics {
                fx: 300.0,
                fy: 300.0,
                cx: 160.0,
                cy: 120.0,
                width: 320,
                height: 240,
            },
        };
        assert!(view.sees([1.0, 0.0, 0.0], 0.2, 3.0, 0.05));
        assert!(!view.sees([-1.0, 0.0, 0.0], 0.2, 3.0, 0.05));
        let mut t = ObjectTracker::new(TrackerSettings {
            confirm_sightings: 1,
            ..TrackerSettings::default()
        });
        let behind = [-1.0, 0.0, 0.0];
        let ahead = [1.0, 0.0, 0.0];
        t.update(0, &[seen("bowl", behind), seen("red bottle", ahead)], None);
        // 10 s of frames in which neither is seen: the bowl is behind the camera, the bottle in
        // front of it and gone.
        for k in 1..=300 {
            t.update(k * 33_333, &[], Some(&view));
        }
        let classes: Vec<&str> = t.tracks().iter().map(|o| o.class.as_str()).collect();
        assert_eq!(classes, ["bowl"]);
        // Unseen for longer than out_of_view_forget_s, it is forgotten too.
        let later = (TrackerSettings::default().out_of_view_forget_s * 1e6) as u64 + 20_000_000;
        t.update(later, &[], Some(&view));
        assert!(t.tracks().is_empty());
    }
}
