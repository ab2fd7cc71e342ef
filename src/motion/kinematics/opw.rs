//! Closed-form inverse kinematics of ortho-parallel arms with a spherical wrist (OPW:
//! Brandstötter, Angerer and Hofbaur, "An analytical solution of the inverse kinematics problem
//! of industrial serial manipulators with an ortho-parallel basis and a spherical wrist", 2014).
//! The Staubli TX-40 is one: axes z, y, y, z, y, z from a zero pose pointing straight up.

use nalgebra::{Isometry3, Matrix3, Vector3};

/// The seven OPW parameters (m) and a tool offset along the flange's z axis.
#[derive(Debug, Clone, Copy, PartialEq, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OpwParams {
    /// Shoulder offset along x (0 for the TX-40).
    pub a1: f64,
    /// Elbow offset (0 for the TX-40).
    pub a2: f64,
    /// Lateral shoulder offset along y.
    pub b: f64,
    /// Height of the shoulder above the base.
    pub c1: f64,
    /// Upper arm length.
    pub c2: f64,
    /// Forearm length (elbow to wrist centre).
    pub c3: f64,
    /// Wrist centre to flange.
    pub c4: f64,
    /// Flange to tool tip along the flange's z axis.
    pub tool: f64,
}

impl OpwParams {
    /// Up to eight joint solutions placing the tool tip at `target` (base frame), each wrapped
    /// into (-pi, pi]. Solutions that do not exist (the wrist centre out of reach) are left out.
    pub fn inverse(&self, target: &Isometry3<f64>) -> Vec<[f64; 6]> {
        let r: Matrix3<f64> = target.rotation.to_rotation_matrix().into_inner();
        let z = r.column(2).into_owned();
        let tip = target.translation.vector;
        // Wrist centre: back along the tool axis by tool + c4.
        let c: Vector3<f64> = tip - z * (self.tool + self.c4);
        let (a1, a2, b, c1, c2, c3) = (self.a1, self.a2, self.b, self.c1, self.c2, self.c3);
        let nx1 = (c.x * c.x + c.y * c.y - b * b).max(0.0).sqrt() - a1;
        let tmp1 = c.y.atan2(c.x);
        let tmp2 = b.atan2(nx1 + a1);
        let theta1 = [tmp1 - tmp2, tmp1 + tmp2 - std::f64::consts::PI];
        let tmp3 = c.z - c1;
        let s1_2 = nx1 * nx1 + tmp3 * tmp3;
        let tmp4 = nx1 + 2.0 * a1;
        let s2_2 = tmp4 * tmp4 + tmp3 * tmp3;
        let kappa_2 = a2 * a2 + c3 * c3;
        let c2_2 = c2 * c2;
        let (s1, s2) = (s1_2.sqrt(), s2_2.sqrt());
        let acos_ok = |x: f64| (-1.0 - 1e-12..=1.0 + 1e-12).contains(&x);
        let t5 = (s1_2 + c2_2 - kappa_2) / (2.0 * s1 * c2);
        let t6 = (s2_2 + c2_2 - kappa_2) / (2.0 * s2 * c2);
        let t7 = (s1_2 - c2_2 - kappa_2) / (2.0 * c2 * kappa_2.sqrt());
        let t8 = (s2_2 - c2_2 - kappa_2) / (2.0 * c2 * kappa_2.sqrt());
        let at = a2.atan2(c3);
        let mut arms: Vec<(f64, f64, f64)> = Vec::new();
        if acos_ok(t5) && acos_ok(t7) {
            let a = t5.clamp(-1.0, 1.0).acos();
            let g = t7.clamp(-1.0, 1.0).acos();
            let base = nx1.atan2(tmp3);
            arms.push((theta1[0], -a + base, g - at));
            arms.push((theta1[0], a + base, -g - at));
        }
        if acos_ok(t6) && acos_ok(t8) {
            let a = t6.clamp(-1.0, 1.0).acos();
            let g = t8.clamp(-1.0, 1.0).acos();
            let base = tmp4.atan2(tmp3);
            arms.push((theta1[1], -a - base, g - at));
            arms.push((theta1[1], a - base, -g - at));
        }
        let mut out = Vec::new();
        for (q1, q2, q3) in arms {
            let (s1, c1) = q1.sin_cos();
            let (s23, c23) = (q2 + q3).sin_cos();
            let m = r[(0, 2)] * s23 * c1 + r[(1, 2)] * s23 * s1 + r[(2, 2)] * c23;
            let q4 = (r[(1, 2)] * c1 - r[(0, 2)] * s1)
                .atan2(r[(0, 2)] * c23 * c1 + r[(1, 2)] * c23 * s1 - r[(2, 2)] * s23);
            let q5 = (1.0 - m * m).max(0.0).sqrt().atan2(m);
            let q6 = (r[(0, 1)] * s23 * c1 + r[(1, 1)] * s23 * s1 + r[(2, 1)] * c23)
                .atan2(-r[(0, 0)] * s23 * c1 - r[(1, 0)] * s23 * s1 - r[(2, 0)] * c23);
            for (w4, w5, w6) in [
                (q4, q5, q6),
                (q4 + std::f64::consts::PI, -q5, q6 - std::f64::consts::PI),
            ] {
                let q = [q1, q2, q3, w4, w5, w6].map(wrap);
                if q.iter().all(|v| v.is_finite()) {
                    out.push(q);
                }
            }
        }
        out
    }
}

/// An angle wrapped into (-pi, pi].
pub fn wrap(a: f64) -> f64 {
    let tau = std::f64::consts::TAU;
    let w = a - tau * (a / tau).round();
    if w <= -std::f64::consts::PI {
        w + tau
    } else {
        w
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::parse_urdf;
    use crate::motion::kinematics::chain::{Chain, pose_error};
    use std::path::Path;

    fn tx40_chain() -> Chain {
        let text =
            std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/robots/tx40.urdf"))
                .unwrap();
        let m = parse_urdf(&text, Path::new("tx40.urdf")).unwrap();
        let tip = m.link_by_name("tool_tip").unwrap();
        Chain::from_model(&m, m.root, tip, None, &[0.0; 6]).unwrap()
    }

    #[test]
    fn every_opw_solution_reaches_the_pose_and_one_is_the_original() {
        use rand::{RngExt, SeedableRng};
        let chain = tx40_chain();
        // The TX-40's geometry as its robot file gives it.
        let robots = Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/robots"));
        let spec = crate::robot::load_robot(robots, "tx40").unwrap();
        let opw = spec.arms[0]
            .opw
            .expect("robots/tx40.toml gives the arm's OPW geometry");
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        for _ in 0..200 {
            let q: Vec<f64> = (0..6).map(|_| rng.random_range(-2.0..2.0)).collect();
            let target = chain.fk(&q);
            let sols = opw.inverse(&target);
            assert!(!sols.is_empty(), "no solution for {q:?}");
            let mut found = false;
            for s in &sols {
                let (ep, er) = pose_error(&chain.fk(s), &target);
                assert!(
                    ep.norm() < 1e-9 && er.norm() < 1e-9,
                    "{q:?} -> {s:?}: {ep} {er}"
                );
                let d: f64 = s.iter().zip(&q).map(|(a, b)| wrap(a - b).abs()).sum();
                found |= d < 1e-7;
            }
            assert!(found, "original {q:?} not among {sols:?}");
        }
    }

    #[test]
    fn wrap_keeps_angles_in_range() {
        assert!((wrap(3.0 * std::f64::consts::PI) - std::f64::consts::PI).abs() < 1e-12);
        assert!((wrap(-0.5) + 0.5).abs() < 1e-15);
    }
}
