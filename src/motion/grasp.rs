//! Where an arm must be to grasp an upright object (iOA section 3.2's "grasp" primitive): the
//! hand's palm against the object, the object's axis along the fingers' flexion axis, and a
//! pre-grasp the same hand `standoff` back from it on the side the fingers open to, from which
//! the hand moves in along a straight line.
//!
//! Open choice, stated: a 5-joint arm realises the palm's position and the object's axis (5
//! constraints); the rotation about the axis, which side the palm comes from, is chosen among
//! the solutions damped least squares finds (from the arm's configuration and seeded restarts):
//! the one whose fingers close most nearly along the given approach direction (for Mybot-KSR's
//! right hand at a bottle ahead and to its right, that is from the bottle's right side).

use nalgebra::{Translation3, Vector3};

use super::kinematics::chain::Chain;

/// A test a configuration passes (collision-free, say).
pub type Accepts<'a> = dyn Fn(&[f64]) -> bool + 'a;

/// How a hand holds an upright object.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GraspGeometry {
    /// The held object's centre in the palm-point frame.
    pub centre_in_palm: Vector3<f64>,
    /// The held object's axis in the palm-point frame.
    pub axis_in_palm: Vector3<f64>,
    /// The direction, in the palm-point frame, from the palm to the held object's centre: the
    /// fingers close towards it.
    pub closing: Vector3<f64>,
    /// How far back from the grasp the pre-grasp holds the hand (m).
    pub standoff: f64,
    /// How far above the grasp the pre-grasp holds the hand (m).
    pub lift: f64,
}

/// The arm configurations of a grasp.
#[derive(Debug, Clone, PartialEq)]
pub struct GraspPoses {
    /// The pre-grasp: the open hand before the object.
    pub pregrasp: Vec<f64>,
    /// Where the held object's centre is at the pre-grasp (world).
    pub pregrasp_centre: Vector3<f64>,
    /// The grasp: the palm against the object.
    pub grasp: Vec<f64>,
}

/// Why no grasp was found.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum GraspError {
    /// Every configuration found that holds the object there collides.
    #[error(
        "every arm configuration found that holds the object upright at ({x:.3}, {y:.3}, \
         {z:.3}) collides with the robot or the scene"
    )]
    Collides {
        /// Where the object's centre would have to be (world).
        x: f64,
        y: f64,
        z: f64,
    },
    /// The arm cannot put its hand there.
    #[error(
        "the hand cannot hold the object upright at ({x:.3}, {y:.3}, {z:.3}): the closest pose \
         stops {position_m:.3} m and {axis_rad:.3} rad from it"
    )]
    Unreachable {
        /// Where the object's centre would have to be (world).
        x: f64,
        y: f64,
        z: f64,
        /// Position error (m).
        position_m: f64,
        /// Axis error (rad).
        axis_rad: f64,
    },
}

/// Random restarts of the grasp's inverse kinematics after the start from the current arm, and
/// their seed (fixed: a grasp is reproducible).
const RESTARTS: usize = 12;
const RESTART_SEED: u64 = 0x6a5b;

/// Tolerances of a grasp's inverse kinematics (m, rad).
const TOL_M: f64 = 0.005;
const TOL_RAD: f64 = 0.03;

impl GraspGeometry {
    /// `palm` (a chain whose tip is the palm point, in the world frame) with its tip moved to
    /// the held object's centre.
    pub fn held_chain(&self, palm: &Chain) -> Chain {
        let mut c = palm.clone();
        let o = self.centre_in_palm;
        c.tip *= Translation3::new(o.x, o.y, o.z);
        c
    }

    /// The arm at `q` puts the object's centre where, in the world.
    pub fn centre_at(&self, palm: &Chain, q: &[f64]) -> Vector3<f64> {
        self.held_chain(palm).fk(q).translation.vector
    }

    /// Solves the configuration holding the object's centre at `centre`, upright, from `q0`.
    pub fn hold_at(
        &self,
        palm: &Chain,
        centre: &Vector3<f64>,
        q0: &[f64],
        iterations: usize,
    ) -> Result<Vec<f64>, GraspError> {
        self.hold_at_facing(palm, centre, q0, iterations, None, &|_| true)
    }

    /// As [`Self::hold_at`], keeping only solutions `valid` accepts (collision-free, say); with
    /// `approach`, of every solution found (from `q0` and from each restart) the one whose
    /// fingers close most nearly along `approach`.
    pub fn hold_at_facing(
        &self,
        palm: &Chain,
        centre: &Vector3<f64>,
        q0: &[f64],
        iterations: usize,
        approach: Option<&Vector3<f64>>,
        valid: &dyn Fn(&[f64]) -> bool,
    ) -> Result<Vec<f64>, GraspError> {
        let mut collided = false;
        use rand::{RngExt, SeedableRng};
        let chain = self.held_chain(palm);
        let (lower, upper) = chain.limits();
        // From q0 first, then from seeded random configurations (DLS finds local minima).
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(RESTART_SEED);
        let mut best: Option<(Vec<f64>, f64, f64)> = None;
        let mut found: Option<(Vec<f64>, f64)> = None;
        for k in 0..=RESTARTS {
            let start: Vec<f64> = if k == 0 {
                q0.to_vec()
            } else {
                lower
                    .iter()
                    .zip(&upper)
                    .map(|(l, u)| rng.random_range(l.max(-3.0)..=u.min(3.0)))
                    .collect()
            };
            let (q, ep, ea) = chain.ik_point_axis(
                centre,
                &self.axis_in_palm,
                &Vector3::z(),
                &start,
                iterations,
                0.02,
            );
            if ep <= TOL_M && ea <= TOL_RAD && !valid(&q) {
                collided = true;
                continue;
            }
            if ep <= TOL_M && ea <= TOL_RAD {
                let Some(a) = approach else {
                    return Ok(q);
                };
                let closing = chain.fk(&q).rotation * self.closing;
                let fit = closing.dot(a);
                if found.as_ref().is_none_or(|f| fit > f.1 + 1e-9) {
                    found = Some((q, fit));
                }
                continue;
            }
            if best
                .as_ref()
                .is_none_or(|b| ep + 0.1 * ea < b.1 + 0.1 * b.2)
            {
                best = Some((q, ep, ea));
            }
        }
        if let Some((q, _)) = found {
            return Ok(q);
        }
        if collided {
            return Err(GraspError::Collides {
                x: centre.x,
                y: centre.y,
                z: centre.z,
            });
        }
        let (_, ep, ea) = best.expect("no solution was found, so one was kept");
        Err(GraspError::Unreachable {
            x: centre.x,
            y: centre.y,
            z: centre.z,
            position_m: ep,
            axis_rad: ea,
        })
    }

    /// The grasp and pre-grasp for an upright object centred at `centre` (world), solved from
    /// the arm's configuration `q0`, the fingers closing as nearly along `approach` (world, the
    /// direction the hand comes from the robot in) as the arm allows; the grasp is one `valid`
    /// accepts, the pre-grasp one `clear` accepts (clear of the object too, say).
    pub fn poses(
        &self,
        palm: &Chain,
        centre: &Vector3<f64>,
        q0: &[f64],
        approach: &Vector3<f64>,
        (valid, clear): (&Accepts<'_>, &Accepts<'_>),
    ) -> Result<GraspPoses, GraspError> {
        let grasp = self.hold_at_facing(palm, centre, q0, 500, Some(approach), valid)?;
        // Back, halfway between against the closing direction (as the grasp holds the hand:
        // out of the fingers' way) and towards the robot (away from what stands beyond the
        // object), and up.
        let tip = self.held_chain(palm).fk(&grasp);
        let closing = tip.rotation * self.closing;
        let back = Vector3::new(closing.x, closing.y, 0.0).normalize() + approach;
        let back = if back.norm() > 1e-6 {
            back.normalize()
        } else {
            *approach
        };
        let pregrasp_centre = centre - back * self.standoff + Vector3::z() * self.lift;
        let pregrasp = self.hold_at_facing(palm, &pregrasp_centre, &grasp, 500, None, clear)?;
        Ok(GraspPoses {
            pregrasp,
            pregrasp_centre,
            grasp,
        })
    }
}
