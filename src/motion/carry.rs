//! Carrying a held object upright (iOA Table 2's "move", and the put down that ends a task):
//! a task-space path for the held object's top, from where it is up to a carrying height,
//! across, and down to its goal, each sample solved by damped least squares for the top's
//! position with the object's axis vertical ([`Chain::ik_point_axis`]), and checked before it
//! is followed.
//!
//! Open choice, stated: the paper's move keeps the bottle upright and does not say how. RRT*
//! plans in joint space, where an upright constraint has measure zero, so the move plans in
//! task space instead: straight segments with a minimum-jerk profile each, the arm's
//! configuration tracked from sample to sample. The check at every sample is the arm's against
//! the planning scene, and the held object's against what it is carried over (`clear`); a path
//! that fails either is not followed.

use nalgebra::{Translation3, Unit, UnitQuaternion, Vector3};

use super::grasp::GraspGeometry;
use super::kinematics::chain::Chain;
use super::learned::profile::min_jerk;

/// An object held as a [`GraspGeometry`] holds it, the hand having taken it `below` metres
/// above its base and `above` metres below its top (along its axis).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Held {
    /// How the hand holds it.
    pub geometry: GraspGeometry,
    /// From its base to where the hand holds it (m).
    pub below: f64,
    /// From where the hand holds it to its top (m).
    pub above: f64,
}

impl Held {
    /// Its top in the palm-point frame.
    pub fn top_in_palm(&self) -> Vector3<f64> {
        self.geometry.centre_in_palm + self.geometry.axis_in_palm * self.above
    }

    /// `palm` (a chain whose tip is the palm point) with its tip moved to the held object's top.
    pub fn top_chain(&self, palm: &Chain) -> Chain {
        let mut c = palm.clone();
        let o = self.top_in_palm();
        c.tip *= Translation3::new(o.x, o.y, o.z);
        c
    }

    /// Its height (m).
    pub fn height(&self) -> f64 {
        self.below + self.above
    }
}

/// The held object's tilt from upright (rad) when its axis is `axis`.
pub fn tilt_of(axis: &Vector3<f64>) -> f64 {
    (axis.z / axis.norm().max(1e-12)).clamp(-1.0, 1.0).acos()
}

/// The axis of an object tipped `tilt` (rad) from upright about the horizontal-ish direction
/// `about` (the forearm, so that the wrist does the tipping).
pub fn tipped(tilt: f64, about: &Unit<Vector3<f64>>) -> Vector3<f64> {
    UnitQuaternion::from_axis_angle(about, tilt) * Vector3::z()
}

/// Where a pour holds the bottle's mouth from the place it learned, tipped `tilt` (rad) about
/// `about`: `lead` (m) short of it the way the bottle tips, so that the stream, which lands
/// beyond the mouth, lands there; blended in as the bottle tips up to `lead_tilt`, whole if
/// `lead_tilt` is 0 (righting, it stays).
pub fn pour_aim(tilt: f64, lead: f64, lead_tilt: f64, about: &Unit<Vector3<f64>>) -> Vector3<f64> {
    let d = tipped(std::f64::consts::FRAC_PI_2, about);
    let Some(h) = Vector3::new(d.x, d.y, 0.0).try_normalize(1e-6) else {
        return Vector3::zeros();
    };
    let blend = if lead_tilt > 0.0 {
        (tilt / lead_tilt).clamp(0.0, 1.0)
    } else {
        1.0
    };
    -h * lead * blend
}

/// Why no carrying path was found.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CarryError {
    /// The arm cannot hold the object's top there upright.
    #[error(
        "the arm cannot hold the object upright with its top at ({x:.3}, {y:.3}, {z:.3}): the \
         closest pose stops {miss_m:.3} m from it"
    )]
    Unreachable {
        /// Where the top would have to be (world).
        x: f64,
        y: f64,
        z: f64,
        /// How far the closest pose stops from it (m).
        miss_m: f64,
    },
    /// The arm, or the object it carries, would collide there.
    #[error("carrying the object's top through ({x:.3}, {y:.3}, {z:.3}), {what}")]
    Collides {
        /// Where the top would be (world).
        x: f64,
        y: f64,
        z: f64,
        /// What collides, in words.
        what: String,
    },
}

/// The waypoints of a carry from `from` to `to` (the held object's top, world): up to `height`,
/// across, down. Segments shorter than a millimetre are left out.
pub fn waypoints(from: &Vector3<f64>, to: &Vector3<f64>, height: f64) -> Vec<Vector3<f64>> {
    let mut w = vec![*from];
    for p in [
        Vector3::new(from.x, from.y, height.max(from.z)),
        Vector3::new(to.x, to.y, height.max(to.z)),
        *to,
    ] {
        if (p - w[w.len() - 1]).norm() > 1e-3 {
            w.push(p);
        }
    }
    w
}

/// A carry's arm configurations, one every `dt` seconds.
#[derive(Debug, Clone, PartialEq)]
pub struct CarryPath {
    /// The arm's joints at each sample.
    pub q: Vec<Vec<f64>>,
    /// The step (s).
    pub dt: f64,
}

impl CarryPath {
    /// The configuration at time `t` from the start (the last one after the end).
    pub fn at(&self, t: f64) -> &[f64] {
        let i = ((t / self.dt).round().max(0.0) as usize).min(self.q.len() - 1);
        &self.q[i]
    }

    /// How long it takes (s).
    pub fn duration(&self) -> f64 {
        self.dt * (self.q.len() - 1) as f64
    }
}

/// What a carry checks at each sample: what collides with the arm at `q` carrying the held
/// object's top at `top`, if anything.
pub type Clearance<'a> = dyn Fn(&[f64], &Vector3<f64>) -> Option<String> + 'a;

/// Largest miss of a sample's inverse kinematics that is still followed (m).
const MISS_M: f64 = 0.01;

/// Plans the carry of the object whose top is `top`'s tip (with its axis `axis_in_tip` there)
/// through `waypoints` from the arm's configuration `q0`, at `speed` (m/s) with a minimum-jerk
/// profile on each segment, sampled every `dt`. `clear(q, top)` says what collides with the arm
/// at `q` carrying the top at `top`, if anything.
pub fn plan(
    top: &Chain,
    axis_in_tip: &Vector3<f64>,
    q0: &[f64],
    waypoints: &[Vector3<f64>],
    speed: f64,
    dt: f64,
    clear: &Clearance<'_>,
) -> Result<CarryPath, CarryError> {
    let mut q = q0.to_vec();
    let mut out = vec![q.clone()];
    for pair in waypoints.windows(2) {
        let (a, b) = (pair[0], pair[1]);
        let duration = ((b - a).norm() / speed.max(1e-6)).max(0.3);
        let n = (duration / dt).ceil().max(1.0) as usize;
        for k in 1..=n {
            let p = a + (b - a) * min_jerk(k as f64 / n as f64);
            let (qn, miss, _) = top.ik_point_axis(&p, axis_in_tip, &Vector3::z(), &q, 30, 0.02);
            if miss > MISS_M {
                return Err(CarryError::Unreachable {
                    x: p.x,
                    y: p.y,
                    z: p.z,
                    miss_m: miss,
                });
            }
            if let Some(what) = clear(&qn, &p) {
                return Err(CarryError::Collides {
                    x: p.x,
                    y: p.y,
                    z: p.z,
                    what,
                });
            }
            q = qn;
            out.push(q.clone());
        }
    }
    Ok(CarryPath { q: out, dt })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn waypoints_rise_cross_and_come_down() {
        let w = waypoints(
            &Vector3::new(0.0, 0.0, 0.9),
            &Vector3::new(0.2, 0.1, 1.0),
            1.05,
        );
        assert_eq!(w.len(), 4);
        assert!((w[1].z - 1.05).abs() < 1e-12 && (w[2].z - 1.05).abs() < 1e-12);
        assert!((w[3] - Vector3::new(0.2, 0.1, 1.0)).norm() < 1e-12);
        // Already at the carrying height: no rise.
        let w = waypoints(
            &Vector3::new(0.0, 0.0, 1.1),
            &Vector3::new(0.2, 0.0, 1.1),
            1.05,
        );
        assert_eq!(w.len(), 2);
    }

    #[test]
    fn tilt_of_a_tipped_axis_is_the_tip() {
        let about = Vector3::x_axis();
        for t in [0.0, 0.4, 1.5, 2.2] {
            assert!((tilt_of(&tipped(t, &about)) - t).abs() < 1e-9);
        }
    }

    /// The mouth is held short of the learned place the way the bottle tips, by the lead once
    /// the mouth is down to horizontal, not at all upright, and by all of it while righting.
    #[test]
    fn the_mouth_is_held_short_of_the_bowl_the_way_the_bottle_tips() {
        let about = Vector3::y_axis();
        let half_pi = std::f64::consts::FRAC_PI_2;
        // Tipping about +y takes the top towards +x: the stream goes +x, the mouth is held -x.
        let tipping_way = tipped(half_pi, &about);
        assert!(tipping_way.x > 0.99, "{tipping_way}");
        let full = pour_aim(half_pi, 0.05, half_pi, &about);
        assert!(
            (full - Vector3::new(-0.05, 0.0, 0.0)).norm() < 1e-9,
            "{full}"
        );
        assert!(pour_aim(0.0, 0.05, half_pi, &about).norm() < 1e-12);
        let half = pour_aim(half_pi / 2.0, 0.05, half_pi, &about);
        assert!((half.norm() - 0.025).abs() < 1e-9, "{half}");
        assert!((pour_aim(2.2, 0.05, half_pi, &about) - full).norm() < 1e-9);
        // Righting (lead_tilt 0): all of it, whatever the tilt.
        assert!((pour_aim(0.1, 0.05, 0.0, &about) - full).norm() < 1e-9);
    }
}
