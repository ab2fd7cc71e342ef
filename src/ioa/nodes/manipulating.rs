//! The behaviours with an object in the hand, as the behaviour generation carries them out
//! (iOA Table 2, section 3.2):
//!
//! - **move**: the held object carried upright, its bottom `[motion.carry] clearance_m` over
//!   the perceived aimed object's top, along a path checked against the perceived scene
//!   ([`crate::motion::carry`]);
//! - **put down** (the put-down procedure's move): carried back to where it was taken, set down,
//!   the hand opened until it lets go, and drawn back;
//! - **tilt** and **pour**: the demonstrated pour (the GMR mean of `tasks/motions/pour`) in two
//!   phases, each morphed from where the bottle is over the perceived bowl by the learned
//!   displacement to the learned tilt: tilt tips the bottle to the pour's steepest, pour holds
//!   it there and rights it ([`LearnedMotion::morph_part`]).
//!
//! The held object is where the arm's measured joints put it, given how the grasp took it
//! ([`Holding`]); nothing here reads the simulator. The arm's base is taken where it stands
//! when a behaviour begins: the waist is not turned while the hand holds something.

use nalgebra::{Rotation3, Unit, Vector3};

use super::grasping::{Grasp, perceived_scene};
use crate::config::{CarryConfig, PourConfig};
use crate::motion::Chain;
use crate::motion::Validity;
use crate::motion::carry::{self, CarryError, CarryPath, Held, tilt_of, tipped};
use crate::motion::learned::LearnedMotion;
use crate::motion::learned::profile::min_jerk;
use crate::motion::planning::arm::{ArmProblem, arm_chain};
use crate::msg::{GripState, TrackedObject};
use crate::robot::{ArmSpec, RobotSpec};

/// An object in a hand, since the grasp that took it.
#[derive(Debug, Clone)]
pub struct Holding {
    /// The hand.
    pub hand: String,
    /// Its arm.
    pub arm: ArmSpec,
    /// How it holds the object.
    pub held: Held,
    /// The object's class, as perceived.
    pub class: String,
    /// Its radius, as seen (m).
    pub radius: f64,
    /// Where its top was seen before it was taken (world, m).
    pub origin: Vector3<f64>,
}

impl Holding {
    /// What the hand of `grasp` holds once it has closed.
    pub fn from_grasp(grasp: &Grasp) -> Self {
        let (held, origin) = grasp.held();
        Self {
            hand: grasp.hand.clone(),
            arm: grasp.arm().clone(),
            held,
            class: grasp.class.clone(),
            radius: grasp.radius,
            origin,
        }
    }

    /// The arm's joints out of a full configuration.
    pub fn arm_q(&self, q_full: &[f64]) -> Vec<f64> {
        self.arm.dofs.iter().map(|&d| q_full[d]).collect()
    }

    /// The chain to the held object's top, the robot at `spec`'s base pose with its joints at
    /// `q_full`.
    pub fn top_chain(&self, spec: &RobotSpec, q_full: &[f64]) -> Result<Chain, String> {
        Ok(self.held.top_chain(&arm_chain(spec, &self.arm, q_full)?))
    }

    /// Where the joints `q_full` put the held object's top, and its axis (world).
    pub fn estimate(
        &self,
        spec: &RobotSpec,
        q_full: &[f64],
    ) -> Result<(Vector3<f64>, Vector3<f64>), String> {
        let tip = self.top_chain(spec, q_full)?.fk(&self.arm_q(q_full));
        Ok((
            tip.translation.vector,
            tip.rotation * self.held.geometry.axis_in_palm,
        ))
    }
}

/// Why a manipulation could not begin.
#[derive(Debug, Clone, PartialEq)]
pub struct CannotBegin {
    /// What the behaviour reports.
    pub why: String,
    /// The goal cannot be reached from where the robot stands (beyond the arm's reach, or
    /// only through the body): trying again from here cannot help, from elsewhere it may.
    pub out_of_reach: bool,
}

impl From<String> for CannotBegin {
    fn from(why: String) -> Self {
        Self {
            why,
            out_of_reach: false,
        }
    }
}

impl From<&str> for CannotBegin {
    fn from(why: &str) -> Self {
        why.to_string().into()
    }
}

/// What a manipulation does this cycle.
#[derive(Debug, Clone, PartialEq)]
pub enum Act {
    /// Command the arm to these joint positions.
    Arm(Vec<f64>),
    /// Open the hand (and hold the arm).
    Open,
    /// It is done, with what it did.
    Done(String),
    /// It failed, and why.
    Failed(String),
}

/// Where a carry is.
enum CarryPhase {
    /// Following the path.
    Carrying,
    /// The hand opening, since `t0`.
    Opening { t0: f64 },
    /// The open hand drawing back, since `t0`, from the palm point `from`.
    Withdrawing { t0: f64, from: Vector3<f64> },
}

/// A move or a put down being carried out.
pub struct Carry {
    path: CarryPath,
    t0: f64,
    phase: CarryPhase,
    /// Put the object down at the end (and let go, and draw the hand back).
    release: bool,
    palm: Chain,
    /// The way the open hand draws back (world).
    back: Vector3<f64>,
    q: Vec<f64>,
    goal: Vector3<f64>,
}

/// A put down within this of where the object was taken puts it back (m).
const SAME_PLACE_M: f64 = 0.03;

/// How much wider than seen the other objects are kept clear of by the held one (m).
const CLEARANCE_M: f64 = 0.01;

/// A carry whose goal lies within this of straight above or below its start goes straight
/// there, without first rising (m).
const STRAIGHT_M: f64 = 0.05;

impl Carry {
    /// Plans the carry of `holding`'s object, its top to `goal` (world), from the measured
    /// joints `q_full`, around the perceived `table` and `others`; with `release` it is put
    /// down there. `dt` is the link cycle.
    #[allow(clippy::too_many_arguments)]
    pub fn begin(
        holding: &Holding,
        spec: &RobotSpec,
        q_full: &[f64],
        goal: Vector3<f64>,
        config: &CarryConfig,
        scene: (&[[f64; 3]], &[&TrackedObject]),
        release: bool,
        (t, dt): (f64, f64),
    ) -> Result<Self, CannotBegin> {
        let (table, others) = scene;
        let q0 = holding.arm_q(q_full);
        // A goal beyond the arm's reach, held object and all, is refused with where it is.
        let top_chain = holding
            .held
            .top_chain(&arm_chain(spec, &holding.arm, q_full)?);
        let (shoulder, reach) = (top_chain.root_point(), top_chain.reach());
        let far = (goal - shoulder).norm();
        if far > reach {
            return Err(CannotBegin {
                why: format!(
                    "the {}'s top would have to be at ({:.2}, {:.2}, {:.2}), {far:.2} m from \
                     the {} shoulder, and the arm holding it reaches {reach:.2} m",
                    holding.class, goal.x, goal.y, goal.z, holding.arm.name
                ),
                out_of_reach: true,
            });
        }
        let h = holding.held.height();
        // The held object, upright below its top at `p`: its base or middle within the seen
        // extent of `o` (and a clearance).
        let held_hits = |p: &Vector3<f64>, o: &TrackedObject| {
            [p - Vector3::z() * h, p - Vector3::z() * (h / 2.0)]
                .iter()
                .any(|p| {
                    let r = o.half_extents[1].max(o.half_extents[2]) + holding.radius;
                    let top = o.position[2] + o.half_extents[0];
                    let d = (p.xy() - Vector3::from(o.position).xy()).norm();
                    d < r + CLEARANCE_M && p.z < top + CLEARANCE_M
                })
        };
        // An object the arm or the held object already touches as perceived (its seen extent
        // is generous) cannot be kept clear of: the path is checked against the rest, and
        // leads away from it.
        let start_top = top_chain.fk(&q0).translation.vector;
        let mut clear_of = Vec::new();
        for o in others {
            let alone = perceived_scene(&[], &[*o]);
            if ArmProblem::new(spec, &holding.arm, q_full, &alone)?
                .checker
                .is_valid(&q0)
                && !held_hits(&start_top, o)
            {
                clear_of.push(*o);
            } else {
                tracing::info!(object = %o.class, "the carry starts touching it as perceived");
            }
        }
        let others = &clear_of[..];
        let planning = perceived_scene(table, others);
        let problem = ArmProblem::new(spec, &holding.arm, q_full, &planning)?;
        let from = start_top;
        // The path rises to clear what stands between; straight over (or under) its goal, it
        // goes straight there. Where the arm cannot rise so high (it holds the object near the
        // top of its reach already: a tall one carried over a tall one), it rises half as much,
        // then not at all; every such path is still checked clear of the scene.
        let across = (goal - from).xy().norm();
        let rises: &[f64] = if across < STRAIGHT_M {
            &[0.0]
        } else {
            &[1.0, 0.5, 0.0]
        };
        let clear = |q: &[f64], p: &Vector3<f64>| -> Option<String> {
            if !problem.checker.is_valid(q) {
                return Some(format!(
                    "the arm would collide: {}",
                    problem.checker.explain(q).join(", ")
                ));
            }
            // The held object against what it is carried over.
            others
                .iter()
                .find(|o| held_hits(p, o))
                .map(|o| format!("the held {} would hit the {}", holding.class, o.class))
        };
        let plan = |rise: f64| {
            let height = (from.z + rise * config.lift).max(goal.z);
            let points = carry::waypoints(&from, &goal, height);
            carry::plan(
                &top_chain,
                &holding.held.geometry.axis_in_palm,
                &q0,
                &points,
                config.speed,
                dt,
                &clear,
            )
        };
        let mut planned = plan(rises[0]);
        for &rise in &rises[1..] {
            match planned {
                Err(CarryError::Unreachable { .. }) => planned = plan(rise),
                _ => break,
            }
        }
        let path = planned
            // Either way it cannot be done from this stance: out of the arm's reach, or only
            // through the robot's own body or what stands beside the goal; from elsewhere it may
            // (the right hand carrying across the body to a goal on the left, say).
            .map_err(|e| CannotBegin {
                out_of_reach: true,
                why: e.to_string(),
            })?;
        let palm = problem.chain.clone();
        let back = if release {
            let end = path.q.last().cloned().unwrap_or_else(|| q0.clone());
            withdrawal(spec, holding, q_full, &end, &planning, config.withdraw_m)?
        } else {
            Vector3::zeros()
        };
        Ok(Self {
            path,
            t0: t,
            phase: CarryPhase::Carrying,
            release,
            palm,
            back,
            q: q0,
            goal,
        })
    }

    /// How long the path takes (s).
    pub fn duration(&self) -> f64 {
        self.path.duration()
    }

    /// Whether it puts the object down (and lets go).
    pub fn releases(&self) -> bool {
        self.release
    }

    /// The next step at time `t`; `holding` is the hand, `grip` what the body reports it holds.
    pub fn step(
        &mut self,
        t: f64,
        holding: &Holding,
        grip: Option<&GripState>,
        config: &CarryConfig,
    ) -> Act {
        match self.phase {
            CarryPhase::Carrying => {
                if t - self.t0 <= self.path.duration() {
                    self.q = self.path.at(t - self.t0).to_vec();
                    return Act::Arm(self.q.clone());
                }
                let g = self.goal;
                if !self.release {
                    return Act::Done(format!(
                        "the {} held upright with its top at ({:.2}, {:.2}, {:.2})",
                        holding.class, g.x, g.y, g.z
                    ));
                }
                self.phase = CarryPhase::Opening { t0: t };
                Act::Open
            }
            CarryPhase::Opening { t0 } => {
                let holds = grip.is_some_and(|g| g.holding.iter().any(|(h, _)| *h == holding.hand));
                if !holds {
                    let from = self.palm.fk(&self.q).translation.vector;
                    self.phase = CarryPhase::Withdrawing { t0: t, from };
                    return Act::Arm(self.q.clone());
                }
                if t - t0 > config.release_timeout_s {
                    return Act::Failed(format!(
                        "the {} hand opened and still holds the {}",
                        holding.hand, holding.class
                    ));
                }
                Act::Arm(self.q.clone())
            }
            CarryPhase::Withdrawing { t0, from } => {
                let u = min_jerk((t - t0) / config.withdraw_s);
                let p = from + self.back * u;
                let axis = holding.held.geometry.axis_in_palm;
                let (q, _, _) =
                    self.palm
                        .ik_point_axis(&p, &axis, &Vector3::z(), &self.q, 30, 0.02);
                self.q = q;
                if u >= 1.0 {
                    let (o, g) = (holding.origin, self.goal);
                    let back = (g.xy() - o.xy()).norm() < SAME_PLACE_M;
                    return Act::Done(format!(
                        "the {} set down {}, at ({:.2}, {:.2}), and let go",
                        holding.class,
                        if back {
                            "where it was taken"
                        } else {
                            "on the aimed object"
                        },
                        g.x,
                        g.y
                    ));
                }
                Act::Arm(self.q.clone())
            }
        }
    }
}

/// The way the open hand draws back `by` (m) from an object it has set down, with the arm at
/// `q_end` (its other joints as in `q_full`): straight back from the object, else back and up,
/// else up, the first of them along which the open hand stays clear of the perceived `scene`
/// (checked at five points, by IK for the palm); straight back if none is.
fn withdrawal(
    spec: &RobotSpec,
    holding: &Holding,
    q_full: &[f64],
    q_end: &[f64],
    scene: &crate::motion::collision::scene::PlanningScene,
    by: f64,
) -> Result<Vector3<f64>, String> {
    let mut q_open = q_full.to_vec();
    for (&d, &v) in holding.arm.dofs.iter().zip(q_end) {
        q_open[d] = v;
    }
    if let Some(hand) = spec.hands.iter().find(|h| h.name == holding.hand) {
        for &d in &hand.dofs {
            q_open[d] = spec.model.dof_joint(d).limit.lower;
        }
    }
    let open = ArmProblem::new(spec, &holding.arm, &q_open, scene)?;
    let palm = &open.chain;
    let closing = palm.fk(q_end).rotation * holding.held.geometry.closing;
    let back = -Vector3::new(closing.x, closing.y, 0.0)
        .try_normalize(1e-6)
        .unwrap_or_else(Vector3::x);
    let ways = [back, (back + Vector3::z()).normalize(), Vector3::z()];
    let from = palm.fk(q_end).translation.vector;
    let axis = holding.held.geometry.axis_in_palm;
    let clear = |way: &Vector3<f64>| {
        let mut q = q_end.to_vec();
        (1..=5).all(|k| {
            let p = from + way * (by * k as f64 / 5.0);
            let (qn, miss, _) = palm.ik_point_axis(&p, &axis, &Vector3::z(), &q, 30, 0.02);
            q = qn;
            miss < 0.01 && open.checker.is_valid(&q)
        })
    };
    let way = ways.iter().find(|w| clear(w)).copied().unwrap_or_else(|| {
        tracing::warn!(hand = %holding.hand, "no way back is clear of the scene as perceived");
        back
    });
    Ok(way * by)
}

/// The phases of the learned pour, as rows of its GMR mean: where the bottle begins to tip,
/// where it is steepest, and the end.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PourPhases {
    /// The last row before the tipping, upright.
    pub tip: usize,
    /// The steepest row.
    pub steepest: usize,
    /// The last row.
    pub end: usize,
}

/// The tilt (rad) below which the learned bottle counts as upright, for finding where it
/// begins to tip.
const UPRIGHT_RAD: f64 = 0.05;

impl PourPhases {
    /// The phases of `motion`, whose columns are (x, y, z, tilt); `None` if it never tips.
    pub fn of(motion: &LearnedMotion) -> Option<Self> {
        let tilt: Vec<f64> = motion
            .mean
            .iter()
            .map(|r| r.get(3).copied())
            .collect::<Option<_>>()?;
        let steepest = (0..tilt.len()).max_by(|&a, &b| tilt[a].total_cmp(&tilt[b]))?;
        let tip = (0..steepest).rev().find(|&i| tilt[i] < UPRIGHT_RAD)?;
        let end = tilt.len() - 1;
        (steepest >= tip + 2 && end >= steepest + 2).then_some(Self { tip, steepest, end })
    }
}

/// One phase of the learned pour being played.
pub struct Pour {
    rows: Vec<Vec<f64>>,
    dt: f64,
    t0: f64,
    /// The perceived bowl, and the stance's turn: the demonstrations' frame faces +x.
    bowl: Vector3<f64>,
    turn: Rotation3<f64>,
    /// The axis the bottle tips about.
    about: Unit<Vector3<f64>>,
    top: Chain,
    axis: Vector3<f64>,
    q: Vec<f64>,
    /// How far short of the bowl's centre the tipped mouth is held (m), and the tilt by which
    /// it is (rad): see [`Pour::aim`].
    lead: f64,
    lead_tilt: f64,
}

/// How a pour tips the bottle: chosen as its tipping phase begins, kept to its end.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tipping {
    /// The axis the bottle tips about (world, horizontal).
    pub about: Unit<Vector3<f64>>,
    /// How far short of the learned place the tipped mouth is held, the way it tips (m).
    pub lead: f64,
}

/// Where a phase learned from row `a` to row `b` ends when it starts at `start`: the learned
/// displacement from there (the move brought the bottle over the perceived bowl), and the
/// learned tilt. (A goal at the learned place itself would scale the phase's few millimetres of
/// drift across into centimetres: DMP spatial scaling multiplies a dimension by the ratio of
/// the new displacement to the learned one.)
fn learned_goal(start: &[f64], a: &[f64], b: &[f64]) -> [f64; 4] {
    [
        start[0] + b[0] - a[0],
        start[1] + b[1] - a[1],
        start[2] + b[2] - a[2],
        b[3],
    ]
}

/// A miss following a pour: by how much the top (m) and the bottle's axis (rad) miss, at which
/// row, and where the top should have been.
type Miss = (f64, f64, usize, Vector3<f64>);

/// How far a miss is beyond what is still played, as a multiple of it (the worse of the top's
/// and the axis's).
fn beyond(m: &Miss) -> f64 {
    (m.0 / POUR_MISS_M).max(m.1 / POUR_TURN_MISS_RAD)
}

/// The fractions of the stream's lead a pour tries, most first, until the arm can follow one.
const LEAD_FRACTIONS: [f64; 5] = [1.0, 0.75, 0.5, 0.25, 0.0];

/// Largest miss of the tracking inverse kinematics along a morphed pour that is still played
/// (m): tipped near the wrist's limit, tracking from the measured joints, it misses by up to 3 cm.
const POUR_MISS_M: f64 = 0.035;

/// Largest miss of the bottle's axis along a morphed pour that is still played (rad): a wrist
/// at its limit holds the mouth where it should be and the bottle less tipped than learned,
/// and then nothing pours (a plan that does not tip the bottle moves the arm least of all).
const POUR_TURN_MISS_RAD: f64 = 0.15;

impl Pour {
    /// Morphs rows `from..=to` of `motion` from where the held bottle is (joints `q_full`),
    /// relative to `bowl` (world) for a robot facing `yaw`, by the learned displacement to the
    /// learned tilt at row `to`, its mouth aimed so that the stream lands at the bowl
    /// ([`Pour::aim`], `config.lead_m`), and checks that the arm can follow it; `tipping` is
    /// how a tipped bottle tips (chosen here, if it is not tipped yet), so that the arm can
    /// follow this phase and then rows `then` (the righting after the tipping). It starts at
    /// `t`, paced and settled as `config` says.
    #[allow(clippy::too_many_arguments)]
    pub fn begin(
        holding: &Holding,
        spec: &RobotSpec,
        q_full: &[f64],
        motion: &LearnedMotion,
        (from, to): (usize, usize),
        (bowl, yaw): (Vector3<f64>, f64),
        tipping: Option<Tipping>,
        then: Option<(usize, usize)>,
        (t, config): (f64, &PourConfig),
    ) -> Result<Self, CannotBegin> {
        let (settle, pace) = (config.settle_s, config.pace);
        let top = holding.top_chain(spec, q_full)?;
        let q = holding.arm_q(q_full);
        let tip = top.fk(&q);
        let axis = holding.held.geometry.axis_in_palm;
        let turn = Rotation3::from_axis_angle(&Vector3::z_axis(), yaw);
        let (Some(a), Some(b)) = (motion.mean.get(from), motion.mean.get(to)) else {
            return Err("the learned pour is too short".into());
        };
        // The steepest the phase tips the bottle, and whether it rights it again (a tilt of its
        // own, tipping and righting in one).
        let peak = motion
            .mean
            .get(from..=to)
            .unwrap_or_default()
            .iter()
            .filter_map(|r| r.get(3).copied())
            .fold(a[3], f64::max);
        let in_place = peak > a[3] + UPRIGHT_RAD && b[3] < UPRIGHT_RAD;
        let mut pour = Self {
            rows: Vec::new(),
            // DMP temporal scaling: the same path, `pace` times as fast.
            dt: motion.dt / pace,
            t0: t,
            bowl,
            turn,
            about: Vector3::x_axis(),
            top,
            axis,
            q,
            lead: config.lead_m,
            // Tipping, the lead comes in as the mouth goes down to horizontal (where the stream
            // begins), or to the phase's steepest tilt if it stays above, and a phase that
            // rights the bottle after tipping it (a tilt of its own) takes it out again; a
            // phase that only rights it keeps it whole. (Kept whole all along, the lead would
            // shift the whole phase, start and all, and so not move the mouth at all.)
            lead_tilt: if peak > a[3] {
                peak.min(std::f64::consts::FRAC_PI_2)
            } else {
                0.0
            },
        };
        // The axis to tip about: the one given (the tipping phase chose it), else of the
        // horizontal directions along and across the forearm, either way. The lead: the one
        // given, else the stream's whole lead if the arm can follow it, or as much of it as
        // it can (the stream then lands that much nearer the bowl's near rim). Of these, the
        // most lead, then the axis the arm follows most smoothly (the smallest largest joint
        // step), within reach throughout.
        let candidates: Vec<Tipping> = match tipping {
            Some(t) => vec![t],
            None => {
                let f = tip.rotation * Vector3::z();
                let f = Vector3::new(f.x, f.y, 0.0);
                let f = if f.norm() > 1e-6 {
                    f.normalize()
                } else {
                    Vector3::x()
                };
                let across = Vector3::z().cross(&f);
                LEAD_FRACTIONS
                    .iter()
                    .flat_map(|&k| {
                        [f, -f, across, -across].map(|a| Tipping {
                            about: Unit::new_unchecked(a),
                            lead: k * config.lead_m,
                        })
                    })
                    .collect()
            }
        };
        // (tipping, rows, largest joint step)
        type Followed = (Tipping, Vec<Vec<f64>>, f64);
        let mut best: Option<Followed> = None;
        let mut worst_miss: Option<Miss> = None;
        for c in candidates {
            if best.as_ref().is_some_and(|b| b.0.lead > c.lead) {
                break;
            }
            pour.about = c.about;
            pour.lead = c.lead;
            // Where the bottle is, in the learned place's terms (its aim taken out).
            let tilt = tilt_of(&(tip.rotation * axis));
            let here = turn.inverse() * (tip.translation.vector - bowl - pour.aim(tilt));
            let start = [here.x, here.y, here.z, tilt];
            // Tipped and righted in one, the bottle ends where it began: what the learned rows
            // drift across the whole phase (a centimetre or two, up) is the demonstrator's
            // hand wandering, and it would end the bottle higher than the arm can hold it
            // upright when it began near the top of its reach.
            let goal = if in_place {
                [start[0], start[1], start[2], b[3]]
            } else {
                learned_goal(&start, a, b)
            };
            pour.rows = motion
                .morph_part(from, to, &start, &goal, settle)
                .map_err(|e| format!("the learned pour cannot be morphed: {e}"))?;
            let followed = pour.follow().and_then(|(step, q_end)| match then {
                None => Ok(step),
                Some(next) => pour
                    .next_follows(motion, next, settle, q_end)
                    .map(|s| s.max(step)),
            });
            match followed {
                Ok(step) => {
                    if best.as_ref().is_none_or(|b| step < b.2) {
                        best = Some((c, std::mem::take(&mut pour.rows), step));
                    }
                }
                Err(m) => {
                    if worst_miss.as_ref().is_none_or(|w| beyond(&m) < beyond(w)) {
                        worst_miss = Some(m);
                    }
                }
            }
        }
        let Some((c, rows, _)) = best else {
            let Some((miss, turn, i, p)) = worst_miss else {
                return Err("no axis to tip the bottle about".into());
            };
            return Err(CannotBegin {
                why: format!(
                    "the morphed pour is out of the {} arm's reach: at {:.2} s the bottle's \
                     top should be at ({:.3}, {:.3}, {:.3}) and stops {miss:.3} m from it, the \
                     bottle tipped {:.0} deg off the learned tilt",
                    holding.arm.name,
                    i as f64 * pour.dt,
                    p.x,
                    p.y,
                    p.z,
                    turn.to_degrees()
                ),
                out_of_reach: true,
            });
        };
        pour.rows = rows;
        pour.about = c.about;
        pour.lead = c.lead;
        Ok(pour)
    }

    /// Follows the whole phase kinematically (the tracking IK, from the arm where it is): the
    /// largest joint step between rows (rad) and the arm at the end, or the first miss beyond
    /// [`POUR_MISS_M`] (m) or [`POUR_TURN_MISS_RAD`], its row and where the top should have
    /// been.
    fn follow(&self) -> Result<(f64, Vec<f64>), Miss> {
        let mut q = self.q.clone();
        let mut largest: f64 = 0.0;
        for (i, r) in self.rows.iter().enumerate() {
            let (p, d) = self.place(r);
            let (qn, miss, turn) = self.top.ik_point_axis(&p, &self.axis, &d, &q, 60, 0.02);
            if miss > POUR_MISS_M || turn > POUR_TURN_MISS_RAD {
                return Err((miss, turn, i, p));
            }
            let step = qn
                .iter()
                .zip(&q)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max);
            largest = largest.max(step);
            q = qn;
        }
        Ok((largest, q))
    }

    /// Follows rows `from..=to` of `motion`, morphed on from where this phase ends, with the
    /// arm at `q_end` there (as [`Pour::follow`]): the largest joint step.
    fn next_follows(
        &mut self,
        motion: &LearnedMotion,
        (from, to): (usize, usize),
        settle: f64,
        q_end: Vec<f64>,
    ) -> Result<f64, Miss> {
        let unreachable = || (f64::INFINITY, f64::INFINITY, 0, Vector3::zeros());
        let (Some(last), Some(a), Some(b)) =
            (self.rows.last(), motion.mean.get(from), motion.mean.get(to))
        else {
            return Err(unreachable());
        };
        let goal = learned_goal(last, a, b);
        let rows = motion
            .morph_part(from, to, last, &goal, settle)
            .map_err(|_| unreachable())?;
        let saved = (
            std::mem::replace(&mut self.rows, rows),
            std::mem::replace(&mut self.q, q_end),
            std::mem::replace(&mut self.lead_tilt, 0.0),
        );
        let followed = self.follow().map(|(step, _)| step);
        (self.rows, self.q, self.lead_tilt) = saved;
        followed
    }

    /// A row's top position (world) and bottle axis.
    fn place(&self, row: &[f64]) -> (Vector3<f64>, Vector3<f64>) {
        let p = self.bowl + self.turn * Vector3::new(row[0], row[1], row[2]);
        (p + self.aim(row[3]), tipped(row[3], &self.about))
    }

    /// How this pour tips the bottle.
    pub fn tipping(&self) -> Tipping {
        Tipping {
            about: self.about,
            lead: self.lead,
        }
    }

    /// Where the mouth is held from the learned place at `tilt` (world, m): short of it by the
    /// stream's lead, the way the bottle tips, blended in as it tips up to `lead_tilt` (kept
    /// whole while it rights, `lead_tilt` 0). What
    /// pours out of a tipped bottle leaves it moving, and lands beyond the mouth; the
    /// demonstrator held the mouth over the bowl's centre, and the stream landed 5.7 cm past
    /// it. (Open choice, stated: the lead is a measured setting, `[motion.pour] lead_m`, not
    /// learned from where the demonstrations' balls fell.)
    fn aim(&self, tilt: f64) -> Vector3<f64> {
        carry::pour_aim(tilt, self.lead, self.lead_tilt, &self.about)
    }

    /// How long the phase takes (s).
    pub fn duration(&self) -> f64 {
        self.dt * (self.rows.len() - 1) as f64
    }

    /// The next step at time `t`.
    pub fn step(&mut self, t: f64) -> Act {
        let s = (t - self.t0) / self.dt;
        if s > (self.rows.len() - 1) as f64 {
            let last = &self.rows[self.rows.len() - 1];
            let (p, _) = self.place(last);
            let here = self.turn.inverse() * (p - self.bowl);
            return Act::Done(format!(
                "the bottle's top at ({:.2}, {:.2}, {:.2}) from the bowl, tilted {:.0} deg",
                here.x,
                here.y,
                here.z,
                last[3].to_degrees()
            ));
        }
        let i = (s.floor() as usize).min(self.rows.len() - 1);
        let j = (i + 1).min(self.rows.len() - 1);
        let u = s - i as f64;
        let row: Vec<f64> = (0..4)
            .map(|k| self.rows[i][k] + (self.rows[j][k] - self.rows[i][k]) * u)
            .collect();
        let (p, d) = self.place(&row);
        let (q, _, _) = self
            .top
            .ik_point_axis(&p, &self.axis, &d, &self.q, 30, 0.02);
        self.q = q;
        Act::Arm(self.q.clone())
    }
}

/// Push down being carried out (section 2.2's behaviours; the toast's lever): the closed hand,
/// held as for a grasp (the palm's x axis upright), goes over the object's top, comes down onto
/// it and presses it `[motion.push] depth_m` down, then rises again. Its palm point follows
/// straight segments, each along a minimum-jerk profile, solved by IK for the point with the
/// axis upright each cycle from the arm's last command.
///
/// **Simplification.** The segments are not planned around the perceived scene: they rise
/// from where the hand is to above the object's top and go straight down onto it, which is
/// clear of a table top and of what stands lower than the object.
pub struct Press {
    /// The arm's chain to its palm point, and the arm.
    palm: Chain,
    /// The arm that presses.
    pub arm: ArmSpec,
    /// The palm point's waypoints (world) and when each is reached (s from `t0`).
    points: Vec<(f64, Vector3<f64>)>,
    t0: f64,
    q: Vec<f64>,
    /// Where the hand meets the object's top, and how far it presses it (m).
    contact: Vector3<f64>,
    depth: f64,
}

/// The palm point above the lowest point of a hand held upright (m): half the palm's 8 cm along
/// its x axis (`robots/mybot-ksr.urdf`).
const PALM_BELOW_M: f64 = 0.04;

/// Largest miss of the push's IK that still presses (m).
const PRESS_MISS_M: f64 = 0.015;

impl Press {
    /// Plans the press of the object whose top is at `top` (world) with `arm`, from the measured
    /// joints `q_full`, as `config` says, from time `t`. Refuses a top the hand cannot reach
    /// from where the robot stands (approaching helps then).
    pub fn begin(
        spec: &RobotSpec,
        arm: &ArmSpec,
        q_full: &[f64],
        top: Vector3<f64>,
        config: &crate::config::PushConfig,
        t: f64,
    ) -> Result<Self, CannotBegin> {
        let palm = arm_chain(spec, arm, q_full)?;
        let q0: Vec<f64> = arm.dofs.iter().map(|&d| q_full[d]).collect();
        let from = palm.fk(&q0).translation.vector;
        let contact = top + Vector3::z() * PALM_BELOW_M;
        let over = contact + Vector3::z() * config.above_m;
        let above = Vector3::new(from.x, from.y, from.z.max(over.z));
        let pressed = contact - Vector3::z() * config.depth_m;
        // Each waypoint reached within the miss, solved from the one before. The hand rises
        // where it is before it crosses over the top; where it cannot rise so high there (it
        // has just let go of what it now presses, and is drawn back beside it), it rises as
        // it crosses.
        let axis = Vector3::x();
        let rises = palm
            .ik_point_axis(&above, &axis, &Vector3::z(), &q0, 60, 0.02)
            .1
            <= PRESS_MISS_M;
        let route: Vec<Vector3<f64>> = if rises {
            vec![from, above, over, contact, pressed, over]
        } else {
            vec![from, over, contact, pressed, over]
        };
        let mut q = q0.clone();
        for p in &route[1..] {
            let (qn, miss, _) = palm.ik_point_axis(p, &axis, &Vector3::z(), &q, 60, 0.02);
            if miss > PRESS_MISS_M {
                return Err(CannotBegin {
                    why: format!(
                        "the {} hand cannot press at ({:.2}, {:.2}, {:.2}): it misses by {:.1} cm \
                         from where the robot stands",
                        arm.name,
                        p.x,
                        p.y,
                        p.z,
                        miss * 100.0
                    ),
                    out_of_reach: true,
                });
            }
            q = qn;
        }
        let mut points = vec![(0.0, from)];
        for w in route.windows(2) {
            let d = (w[1] - w[0]).norm();
            let last = points.last().map_or(0.0, |p| p.0);
            points.push((last + (d / config.speed).max(0.2), w[1]));
        }
        Ok(Self {
            palm,
            arm: arm.clone(),
            points,
            t0: t,
            q: q0,
            contact,
            depth: config.depth_m,
        })
    }

    /// How long it takes (s).
    pub fn duration(&self) -> f64 {
        self.points.last().map_or(0.0, |p| p.0)
    }

    /// The next step at time `t`.
    pub fn step(&mut self, t: f64) -> Act {
        let u = t - self.t0;
        let Some(i) = self.points.iter().position(|(at, _)| *at >= u) else {
            let c = self.contact;
            return Act::Done(format!(
                "pressed {:.1} cm down on the top at ({:.2}, {:.2}, {:.2})",
                self.depth * 100.0,
                c.x,
                c.y,
                c.z - PALM_BELOW_M
            ));
        };
        let p = if i == 0 {
            self.points[0].1
        } else {
            let ((t0, a), (t1, b)) = (self.points[i - 1], self.points[i]);
            a + (b - a) * min_jerk((u - t0) / (t1 - t0))
        };
        let (q, _, _) =
            self.palm
                .ik_point_axis(&p, &Vector3::x(), &Vector3::z(), &self.q, 30, 0.02);
        self.q = q;
        Act::Arm(self.q.clone())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ioa::skill::{Skill, load_demos};

    fn learned_pour() -> LearnedMotion {
        let tasks = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tasks");
        let demos = load_demos(&tasks, Skill::Pour).unwrap();
        LearnedMotion::learn(&demos, None, 200, 0).unwrap()
    }

    /// The learned pour's phases: upright, then tipping to its steepest (past 120 degrees),
    /// then righted; a motion that never tips has none.
    #[test]
    fn the_pour_has_a_tipping_and_a_righting_phase() {
        let motion = learned_pour();
        let ph = PourPhases::of(&motion).unwrap();
        assert!(ph.tip < ph.steepest && ph.steepest < ph.end);
        assert!(motion.mean[ph.tip][3] < UPRIGHT_RAD);
        assert!(motion.mean[ph.steepest][3] > 120f64.to_radians());
        assert!(motion.mean[ph.end][3] < 0.2);
        let mut flat = motion.clone();
        for r in &mut flat.mean {
            r[3] = 0.0;
        }
        assert_eq!(PourPhases::of(&flat), None);
    }

    /// A phase morphed from elsewhere keeps the learned displacement and reaches the learned
    /// tilt: from 3 cm off, the tipping phase ends 3 cm off the learned place, tipped as
    /// learned. (A goal at the learned place from there is what DMP spatial scaling would blow
    /// up: see `Pour::begin`.)
    #[test]
    fn a_morphed_phase_keeps_the_learned_displacement_and_tilt() {
        let motion = learned_pour();
        let ph = PourPhases::of(&motion).unwrap();
        let (a, b) = (&motion.mean[ph.tip], &motion.mean[ph.steepest]);
        let start = [a[0] + 0.03, a[1] - 0.02, a[2], a[3]];
        let goal = [start[0] + b[0] - a[0], start[1] + b[1] - a[1], b[2], b[3]];
        let rows = motion
            .morph_part(ph.tip, ph.steepest, &start, &goal, 0.3)
            .unwrap();
        let end = rows.last().unwrap();
        // Within a centimetre, and two degrees of tilt (the primitive is still converging).
        for (k, tol) in [0.01, 0.01, 0.01, 0.035].into_iter().enumerate() {
            assert!(
                (end[k] - goal[k]).abs() < tol,
                "{k}: {} vs {}",
                end[k],
                goal[k]
            );
        }
        // On the way the tilt rises as learned, not beyond it.
        let peak = rows.iter().map(|r| r[3]).fold(f64::MIN, f64::max);
        assert!(peak < b[3] + 0.1, "{peak}");
    }
}
