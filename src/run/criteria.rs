//! Scoring a run against its task's success criteria, on the simulator's truth.

use nalgebra::{Point3, Vector3};
use serde::Serialize;

use crate::clock::Tick;
use crate::hardware::{Hardware, SimTruth};
use crate::robot::RobotSpec;
use crate::task::{Criterion, ResolvedScript, Scene, SessionPolicy, ShapeSpec};

use super::TrackingSummary;
use super::experimenter::TrialVerdict;

/// The verdict on one criterion.
#[derive(Debug, Clone, PartialEq, Serialize, serde::Deserialize)]
pub struct CriterionResult {
    /// The criterion's kind.
    pub kind: String,
    /// Whether it was met.
    pub passed: bool,
    /// What was measured.
    pub detail: String,
}

fn tilt_deg(pose: &nalgebra::Isometry3<f64>) -> f64 {
    let up = pose.rotation * Vector3::z();
    up.z.clamp(-1.0, 1.0).acos().to_degrees()
}

fn inside(p: &Point3<f64>, min: &[f64; 3], max: &[f64; 3]) -> bool {
    (0..3).all(|i| p[i] >= min[i] && p[i] <= max[i])
}

/// Accumulates what the criteria need while the run goes.
pub struct Scorer<'a> {
    criteria: &'a [Criterion],
    script: &'a ResolvedScript,
    names: Vec<String>,
    reference: Vec<f64>,
    after_s: f64,
    max_err: f64,
    worst: usize,
    sq_sum: f64,
    samples: u64,
    tilted_in_region: Vec<bool>,
    /// When each object first moved from where it started (or where the experimenter put it)
    /// by more than [`FIRST_MOVED_M`], to say when it was knocked.
    first_moved: Vec<(String, f64)>,
    scene: &'a Scene,
    /// Every object's pose at the first observation.
    start: Vec<(String, nalgebra::Isometry3<f64>)>,
    /// The experimenter's verdicts, when it ran trials ([`Scorer::set_sessions`]).
    sessions: Vec<SessionTrials>,
}

/// How far an object must move for the scorer to note when it was first moved (m).
const FIRST_MOVED_M: f64 = 0.005;
/// How often the world is scored (us of simulated time): 30 Hz, whatever the camera's rate.
pub const SCORE_PERIOD_US: u64 = 33_000;

/// How many of `particles` lie inside the container `shape` standing at `pose`: within its
/// hollow (a container's within its inner radius, between its base and its rim; an open box's
/// inner box), a particle's radius above the rim allowed; a solid's own volume for a solid.
pub fn particles_inside(
    particles: &[Point3<f64>],
    shape: &ShapeSpec,
    pose: &nalgebra::Isometry3<f64>,
) -> usize {
    let inv = pose.inverse();
    let round = matches!(
        shape.outer(),
        ShapeSpec::Cylinder { .. } | ShapeSpec::Sphere { .. }
    );
    let (lo, hi) = shape.hollow().unwrap_or_else(|| {
        let (r, h) = shape.extent();
        ([-r, -r, -h / 2.0], [r, r, h / 2.0])
    });
    particles
        .iter()
        .map(|p| inv * p)
        .filter(|q| {
            let across = if round {
                q.x.hypot(q.y) <= hi[0]
            } else {
                (lo[0]..=hi[0]).contains(&q.x) && (lo[1]..=hi[1]).contains(&q.y)
            };
            across && q.z >= lo[2] - 0.01 && q.z <= hi[2] + 0.01
        })
        .count()
}

impl<'a> Scorer<'a> {
    /// A scorer for `criteria` on `spec` following `script`.
    pub fn new(
        criteria: &'a [Criterion],
        spec: &RobotSpec,
        script: &'a ResolvedScript,
        scene: &'a Scene,
    ) -> Self {
        let after_s = criteria
            .iter()
            .find_map(|c| match c {
                Criterion::Tracking { after_s, .. } => Some(*after_s),
                _ => None,
            })
            .unwrap_or(0.0);
        Self {
            criteria,
            script,
            names: spec.model.dof_names().map(str::to_owned).collect(),
            reference: vec![0.0; spec.dof_count()],
            after_s,
            max_err: 0.0,
            worst: 0,
            sq_sum: 0.0,
            samples: 0,
            tilted_in_region: vec![false; criteria.len()],
            first_moved: Vec::new(),
            scene,
            start: Vec::new(),
            sessions: Vec::new(),
        }
    }

    /// The experimenter's verdicts on its trials, session by session, for the trial criteria
    /// ([`trial_criterion`]).
    pub fn set_sessions(&mut self, sessions: Vec<SessionTrials>) {
        self.sessions = sessions;
    }

    /// Observes the world after a tick, every [`SCORE_PERIOD_US`] of simulated time (its own
    /// clock: the camera's rate is a setting and scoring must not follow it).
    pub fn observe<H: Hardware + SimTruth>(&mut self, tick: &Tick, hw: &H) {
        if !tick.now.us().is_multiple_of(SCORE_PERIOD_US) {
            return;
        }
        if self.start.is_empty() {
            self.start = self
                .scene
                .objects
                .iter()
                .filter_map(|o| Some((o.name.clone(), hw.object_pose(&o.name)?)))
                .collect();
        }
        let t = tick.now.secs();
        if t >= self.after_s {
            self.script.at(t, &mut self.reference);
            for (d, (&q, &r)) in hw.true_positions().iter().zip(&self.reference).enumerate() {
                // `total_cmp`: a NaN (its sign cleared by `abs`) is the largest error of all,
                // so a simulation gone to NaN fails the tracking instead of passing it.
                let e = (q - r).abs();
                if e.total_cmp(&self.max_err).is_gt() {
                    self.max_err = e;
                    self.worst = d;
                }
                self.sq_sum += e * e;
                self.samples += 1;
            }
        }
        for (name, a) in &self.start {
            if self.first_moved.iter().any(|(n, _)| n == name) {
                continue;
            }
            let Some(b) = hw.object_pose(name) else {
                continue;
            };
            let d = (b.translation.vector - a.translation.vector - self.moved_by(name, t)).norm();
            if d > FIRST_MOVED_M {
                self.first_moved.push((name.clone(), t));
            }
        }
        for (i, c) in self.criteria.iter().enumerate() {
            if let Criterion::ObjectTiltedInRegion {
                object,
                min_tilt_deg,
                min,
                max,
            } = c
                && let Some(pose) = hw.object_pose(object)
            {
                let p = Point3::from(pose.translation.vector);
                if tilt_deg(&pose) >= *min_tilt_deg && inside(&p, min, max) {
                    self.tilted_in_region[i] = true;
                }
            }
        }
    }

    /// The shape of the scene object `name`.
    fn shape_of(&self, name: &str) -> Option<&ShapeSpec> {
        self.scene
            .objects
            .iter()
            .find(|o| o.name == name)
            .map(|o| &o.shape)
    }

    /// How far the experimenter has moved object `name` by time `t` (`[[scene.moves]]`).
    fn moved_by(&self, name: &str, t: f64) -> nalgebra::Vector3<f64> {
        self.scene
            .moves
            .iter()
            .filter(|m| m.object == name && m.at_s <= t)
            .map(|m| nalgebra::Vector3::from(m.by))
            .sum()
    }

    /// The verdicts and the tracking summary at the end of the run.
    pub fn finish<H: Hardware + SimTruth>(
        &self,
        hw: &H,
        faults: usize,
    ) -> (Vec<CriterionResult>, TrackingSummary) {
        let tracking = TrackingSummary {
            max_error_rad: self.max_err,
            rms_error_rad: if self.samples > 0 {
                (self.sq_sum / self.samples as f64).sqrt()
            } else {
                0.0
            },
            worst_joint: self.names.get(self.worst).cloned().unwrap_or_default(),
            reference: "the task's script",
        };
        let results = self
            .criteria
            .iter()
            .enumerate()
            .map(|(i, c)| {
                if let Some(r) = trial_criterion(c, &self.sessions) {
                    return r;
                }
                let (kind, passed, detail) = match c {
                    Criterion::Tracking { max_error_rad, after_s } => (
                        "tracking",
                        self.samples > 0 && tracking.max_error_rad <= *max_error_rad,
                        format!(
                            "largest error {:.4} rad ({}) after {after_s} s, allowed {max_error_rad} rad; rms {:.4} rad",
                            tracking.max_error_rad, tracking.worst_joint, tracking.rms_error_rad
                        ),
                    ),
                    Criterion::FinalPose { tolerance_rad } => {
                        let (worst, err) = hw
                            .true_positions()
                            .iter()
                            .zip(self.script.final_pose())
                            .map(|(q, r)| (q - r).abs())
                            .enumerate()
                            .fold((0, 0.0), |acc, (d, e)| if e.total_cmp(&acc.1).is_gt() { (d, e) } else { acc });
                        (
                            "final-pose",
                            err <= *tolerance_rad,
                            format!(
                                "largest final error {err:.4} rad ({}), allowed {tolerance_rad} rad",
                                self.names.get(worst).map_or("", String::as_str)
                            ),
                        )
                    }
                    Criterion::ObjectInRegion { object, min, max } => {
                        let pose = hw.object_pose(object);
                        let ok = pose.is_some_and(|p| inside(&Point3::from(p.translation.vector), min, max));
                        (
                            "object-in-region",
                            ok,
                            match pose {
                                Some(p) => format!("{object} ended at {:.3?}", p.translation.vector.as_slice()),
                                None => format!("{object} is not in the world"),
                            },
                        )
                    }
                    Criterion::ObjectTiltedInRegion { object, min_tilt_deg, .. } => (
                        "object-tilted-in-region",
                        self.tilted_in_region[i],
                        format!(
                            "{object} {} tilted at least {min_tilt_deg} degrees inside the region",
                            if self.tilted_in_region[i] { "was" } else { "was never" }
                        ),
                    ),
                    Criterion::ObjectUpright { object, max_tilt_deg } => {
                        let tilt = hw.object_pose(object).map(|p| tilt_deg(&p));
                        (
                            "object-upright",
                            tilt.is_some_and(|t| t <= *max_tilt_deg),
                            format!("{object} ends tilted {:.1} degrees, allowed {max_tilt_deg}", tilt.unwrap_or(f64::NAN)),
                        )
                    }
                    Criterion::ParticlesIn { container, min_fraction } => {
                        let particles = hw.particle_positions();
                        let shape = self.scene.objects.iter().find(|o| &o.name == container).map(|o| &o.shape);
                        let n = match (shape, hw.object_pose(container)) {
                            (Some(s), Some(p)) => particles_inside(&particles, s, &p),
                            _ => 0,
                        };
                        let fraction = if particles.is_empty() { 0.0 } else { n as f64 / particles.len() as f64 };
                        (
                            "particles-in",
                            !particles.is_empty() && fraction >= *min_fraction,
                            format!(
                                "{n} of {} particles in {container} ({:.0} %), at least {:.0} % needed",
                                particles.len(),
                                fraction * 100.0,
                                min_fraction * 100.0
                            ),
                        )
                    }
                    Criterion::ObjectBackInPlace { object, max_distance_m, max_tilt_deg } => {
                        let start = self.start.iter().find(|(n, _)| n == object).map(|(_, p)| *p);
                        let now = hw.object_pose(object);
                        // Where the experimenter moved it is where it started from.
                        let by = self.moved_by(object, f64::INFINITY);
                        let (d, tilt) = match (start, now) {
                            (Some(a), Some(b)) => ((b.translation.vector - a.translation.vector - by).norm(), tilt_deg(&b)),
                            _ => (f64::INFINITY, f64::NAN),
                        };
                        (
                            "object-back-in-place",
                            d <= *max_distance_m && tilt <= *max_tilt_deg,
                            format!(
                                "{object} ends {:.1} cm from where it started (allowed {:.1}), tilted {tilt:.1} degrees (allowed {max_tilt_deg})",
                                d * 100.0,
                                max_distance_m * 100.0
                            ),
                        )
                    }
                    Criterion::OthersUndisturbed { except, max_move_m, max_tilt_deg } => {
                        let mut moved = Vec::new();
                        for (name, a) in &self.start {
                            if except.contains(name) {
                                continue;
                            }
                            let Some(b) = hw.object_pose(name) else { continue };
                            // Where the experimenter moved it is where it should be.
                            let by = self.moved_by(name, f64::INFINITY);
                            let d = (b.translation.vector - a.translation.vector - by).norm();
                            let tilt = tilt_deg(&b) - tilt_deg(a);
                            if !(d <= *max_move_m && tilt <= *max_tilt_deg) {
                                let when = self
                                    .first_moved
                                    .iter()
                                    .find(|(n, _)| n == name)
                                    .map(|(_, t)| format!(" (first moved at {t:.2} s)"))
                                    .unwrap_or_default();
                                moved.push(format!("{name} moved {:.1} cm, tilted {tilt:.0} degrees{when}", d * 100.0));
                            }
                        }
                        (
                            "others-undisturbed",
                            moved.is_empty(),
                            if moved.is_empty() {
                                format!("no other object moved more than {:.1} cm or fell over", max_move_m * 100.0)
                            } else {
                                moved.join("; ")
                            },
                        )
                    }
                    Criterion::ObjectInside { object, container } => {
                        let hollow = self.shape_of(container).and_then(ShapeSpec::hollow);
                        let (o, c) = (hw.object_pose(object), hw.object_pose(container));
                        let h = self.shape_of(object).map(|s| s.extent().1);
                        let at = match (o, c, hollow, h) {
                            (Some(o), Some(c), Some((lo, hi)), Some(h)) => {
                                // The object's base: its bottom's middle, along its own axis.
                                let base = o * Point3::new(0.0, 0.0, -h / 2.0);
                                let q = c.inverse() * base;
                                // Resting on the floor of the hollow, the contact sinks it
                                // by up to a few millimetres (as object-on allows).
                                let lo = [lo[0], lo[1], lo[2] - 0.005];
                                Some(((0..3).all(|k| q[k] >= lo[k] && q[k] <= hi[k]), q))
                            }
                            _ => None,
                        };
                        (
                            "object-inside",
                            at.is_some_and(|(ok, _)| ok),
                            match at {
                                Some((true, _)) => format!("{object} ended inside {container}"),
                                Some((false, q)) => format!(
                                    "{object} ended outside {container}: its base at ({:.3}, {:.3}, {:.3}) in its frame",
                                    q.x, q.y, q.z
                                ),
                                None => format!("{object} or {container} is not in the world"),
                            },
                        )
                    }
                    Criterion::ObjectOn { object, support, max_gap_m, max_tilt_deg } => {
                        let (o, s) = (hw.object_pose(object), hw.object_pose(support));
                        let (oh, sh) = (self.shape_of(object).map(ShapeSpec::extent), self.shape_of(support).map(ShapeSpec::extent));
                        let verdict = match (o, s, oh, sh) {
                            (Some(o), Some(s), Some((_, oh)), Some((sr, sh))) => {
                                let gap = (o.translation.z - oh / 2.0) - (s.translation.z + sh / 2.0);
                                let off = (o.translation.vector.xy() - s.translation.vector.xy()).norm();
                                let tilt = tilt_deg(&o);
                                let ok = gap >= -0.005 && gap <= *max_gap_m && off <= sr && tilt <= *max_tilt_deg;
                                (ok, format!(
                                    "{object} ends {:.1} cm above {support}'s top (allowed {:.1}), {:.1} cm from its centre (within {:.1}), tilted {tilt:.0} degrees (allowed {max_tilt_deg})",
                                    gap * 100.0, max_gap_m * 100.0, off * 100.0, sr * 100.0
                                ))
                            }
                            _ => (false, format!("{object} or {support} is not in the world")),
                        };
                        ("object-on", verdict.0, verdict.1)
                    }
                    Criterion::SlidDown { object, min_m } => {
                        let d = hw.slide(object);
                        (
                            "slid-down",
                            d.is_some_and(|d| d >= *min_m),
                            match d {
                                Some(d) => format!("{object}'s carriage ends {:.1} cm down (at least {:.1} needed)", d * 100.0, min_m * 100.0),
                                None => format!("{object} has no carriage in the world"),
                            },
                        )
                    }
                    Criterion::NoFaults => (
                        "no-faults",
                        faults == 0,
                        format!("{faults} fault events"),
                    ),
                    // Judged above, on the trials.
                    Criterion::TrialSuccessRate { .. }
                    | Criterion::PolicySuccessRate { .. }
                    | Criterion::AlternatesAfterThinking { .. } => {
                        ("trial", false, String::new())
                    }
                };
                CriterionResult {
                    kind: kind.to_owned(),
                    passed,
                    detail,
                }
            })
            .collect();
        (results, tracking)
    }
}

/// The trials of one session of an experiment, as the experimenter judged them.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SessionTrials {
    /// Its cue order (ES1's case, or "go").
    pub case: String,
    /// How the robot decided.
    pub policy: SessionPolicy,
    /// Each trial, in order.
    pub verdicts: Vec<TrialVerdict>,
}

impl SessionTrials {
    /// The trials that count: those in which the robot saw the object (one out of view is
    /// reported, and neither learned from nor counted).
    pub fn counted(&self) -> impl Iterator<Item = &TrialVerdict> {
        self.verdicts.iter().filter(|v| v.unseen.is_none())
    }

    /// The share of the counted trials that ended with the experimenter's reward (0 with none).
    pub fn success_rate(&self) -> f64 {
        let (n, ok) = self
            .counted()
            .fold((0, 0), |(n, ok), v| (n + 1, ok + usize::from(v.success)));
        if n == 0 { 0.0 } else { ok as f64 / n as f64 }
    }
}

/// Of each session's counted trials after its first `skip`: how many meet `good`, how many
/// there are, and the share (0 with none).
fn after(
    sessions: &[SessionTrials],
    skip: usize,
    good: impl Fn(&TrialVerdict) -> bool,
) -> (usize, usize, f64) {
    let (n, ok) = sessions
        .iter()
        .flat_map(|s| s.counted().skip(skip))
        .fold((0, 0), |(n, ok), t| (n + 1, ok + usize::from(good(t))));
    (ok, n, if n == 0 { 0.0 } else { ok as f64 / n as f64 })
}

/// Judges a criterion on the experimenter's trials over `sessions`; `None` for a criterion of
/// the world's state.
pub fn trial_criterion(c: &Criterion, sessions: &[SessionTrials]) -> Option<CriterionResult> {
    let result = |kind: &str, passed: bool, detail: String| CriterionResult {
        kind: kind.into(),
        passed,
        detail,
    };
    let all = sessions.iter().map(|s| s.verdicts.len()).sum::<usize>();
    let unseen = all - sessions.iter().map(|s| s.counted().count()).sum::<usize>();
    let unseen_note = if unseen > 0 {
        format!("; {unseen} trials with the object out of view not counted")
    } else {
        String::new()
    };
    Some(match c {
        Criterion::TrialSuccessRate {
            min_rate,
            after_trials,
        } => {
            let (ok, n, rate) = after(sessions, *after_trials, |t| t.success);
            result(
                "trial-success-rate",
                n > 0 && rate >= *min_rate,
                format!(
                    "{ok} of the {n} trials after the first {after_trials} succeeded ({rate:.2}), at least {min_rate} needed; {all} trials in all{unseen_note}"
                ),
            )
        }
        Criterion::PolicySuccessRate {
            policy,
            min_rate,
            max_rate,
        } => {
            let rates: Vec<f64> = sessions
                .iter()
                .filter(|s| s.policy == *policy && s.counted().next().is_some())
                .map(SessionTrials::success_rate)
                .collect();
            let mean = if rates.is_empty() {
                0.0
            } else {
                rates.iter().sum::<f64>() / rates.len() as f64
            };
            result(
                "policy-success-rate",
                !rates.is_empty() && (*min_rate..=*max_rate).contains(&mean),
                format!(
                    "the {} policy's success rate averaged {mean:.3} over {} sessions, within [{min_rate}, {max_rate}] needed{unseen_note}",
                    policy.name(),
                    rates.len()
                ),
            )
        }
        Criterion::AlternatesAfterThinking {
            min_rate,
            after_trials,
        } => {
            let (ok, n, rate) = after(
                sessions,
                *after_trials,
                TrialVerdict::thought_and_alternated,
            );
            result(
                "alternates-after-thinking",
                n > 0 && rate >= *min_rate,
                format!(
                    "in {ok} of the {n} trials after the first {after_trials} the robot remembered the last release and then released into the other container ({rate:.2}), at least {min_rate} needed{unseen_note}"
                ),
            )
        }
        _ => return None,
    })
}
