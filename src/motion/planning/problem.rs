//! Benchmark planning problems as data (the format of `shared/bench/tx40-tabletop.toml`): the
//! kinematics of a 6-axis z-y-y-z-y-z arm, joint limits, a sphere model of the arm, box
//! obstacles and a start/goal query.

use std::path::Path;

use nalgebra::{Isometry3, Matrix3, Vector3};
use serde::Deserialize;

use crate::motion::collision::spheres::{AaBox, ChainPoint, Segment, SphereModel};
use crate::motion::kinematics::chain::{Chain, ChainJoint};
use crate::motion::kinematics::opw::OpwParams;
use crate::motion::planning::space::Space;

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct ProblemFile {
    kinematics: Kinematics,
    limits: Limits,
    segments: Vec<SegmentSpec>,
    collision: CollisionSpec,
    #[serde(default)]
    boxes: Vec<BoxSpec>,
    query: Query,
    #[serde(default)]
    #[allow(dead_code)]
    report: Option<toml::Table>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct Kinematics {
    shoulder_offset: f64,
    base_height: f64,
    upper_arm: f64,
    forearm: f64,
    flange: f64,
    tool: f64,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct Limits {
    lower: Vec<f64>,
    upper: Vec<f64>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct SegmentSpec {
    name: String,
    radius: f64,
    spheres: usize,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct SelfPairs {
    first: [usize; 2],
    second: [usize; 2],
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct CollisionSpec {
    #[serde(default)]
    ignore_sphere_box: Vec<[usize; 2]>,
    self_pairs: Option<SelfPairs>,
    edge_resolution_fraction: f64,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct BoxSpec {
    name: String,
    center: [f64; 3],
    half_extents: [f64; 3],
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct Query {
    start: Vec<f64>,
    goal: Vec<f64>,
}

/// A loaded benchmark problem.
#[derive(Debug, Clone)]
pub struct Problem {
    /// The joint space and its motion-check resolution.
    pub space: Space,
    /// The collision model.
    pub model: SphereModel,
    /// Start configuration.
    pub start: Vec<f64>,
    /// Goal configuration.
    pub goal: Vec<f64>,
    /// The arm's OPW parameters (for closed-form IK of goal poses).
    pub opw: OpwParams,
}

/// Why a problem file could not be loaded.
#[derive(Debug, thiserror::Error)]
#[error("{path}: {message}")]
pub struct ProblemError {
    /// The file.
    pub path: String,
    /// What is wrong, with the key or line.
    pub message: String,
}

impl Problem {
    /// Reads and validates a problem file.
    pub fn load(path: &Path) -> Result<Self, ProblemError> {
        let err = |message: String| ProblemError {
            path: path.display().to_string(),
            message,
        };
        let text = crate::persist::read_text(path).map_err(|e| err(format!("cannot read: {e}")))?;
        Self::parse(&text).map_err(err)
    }

    /// Parses a problem from TOML text.
    pub fn parse(text: &str) -> Result<Self, String> {
        let de = toml::Deserializer::parse(text).map_err(|e| e.to_string())?;
        let f: ProblemFile = serde_path_to_error::deserialize(de)
            .map_err(|e| format!("at {}: {}", e.path(), e.inner().message()))?;
        let k = &f.kinematics;
        for (name, v) in [
            ("shoulder_offset", k.shoulder_offset),
            ("base_height", k.base_height),
            ("upper_arm", k.upper_arm),
            ("forearm", k.forearm),
            ("flange", k.flange),
            ("tool", k.tool),
        ] {
            if !v.is_finite() || v < 0.0 {
                return Err(format!("[kinematics] {name} = {v} must be a length >= 0"));
            }
        }
        if f.limits.lower.len() != 6 || f.limits.upper.len() != 6 {
            return Err("[limits] lower and upper need 6 values each".into());
        }
        for i in 0..6 {
            let (l, u) = (f.limits.lower[i], f.limits.upper[i]);
            if !(l.is_finite() && u.is_finite() && l < u) {
                return Err(format!(
                    "[limits] joint {} has lower {l} >= upper {u}",
                    i + 1
                ));
            }
        }
        let z = Vector3::z();
        let y = Vector3::y();
        let offs = [
            (Vector3::zeros(), z),
            (Vector3::new(0.0, k.shoulder_offset, k.base_height), y),
            (Vector3::new(0.0, 0.0, k.upper_arm), y),
            (Vector3::new(0.0, 0.0, k.forearm), z),
            (Vector3::zeros(), y),
            (Vector3::new(0.0, 0.0, k.flange), z),
        ];
        let joints = offs
            .iter()
            .enumerate()
            .map(|(i, (p, a))| ChainJoint {
                name: format!("joint_{}", i + 1),
                origin_rot: Matrix3::identity(),
                origin_pos: *p,
                axis: *a,
                lower: f.limits.lower[i],
                upper: f.limits.upper[i],
                velocity: f64::INFINITY,
            })
            .collect();
        let chain = Chain {
            joints,
            base: Isometry3::identity(),
            tip: Isometry3::translation(0.0, 0.0, k.tool),
            dofs: (0..6).collect(),
        };
        let mut segments = Vec::new();
        for s in &f.segments {
            let (from, to) = match s.name.as_str() {
                "upper_arm" => (ChainPoint::Joint(1), ChainPoint::Joint(2)),
                "forearm" => (ChainPoint::Joint(2), ChainPoint::Joint(3)),
                "wrist" => (ChainPoint::Joint(3), ChainPoint::Joint(5)),
                "tool" => (ChainPoint::Joint(5), ChainPoint::Tip),
                other => {
                    return Err(format!(
                        "[[segments]] name '{other}' is not one of upper_arm, forearm, wrist, tool"
                    ));
                }
            };
            if !(s.radius.is_finite() && s.radius > 0.0) {
                return Err(format!("[[segments]] '{}' radius must be > 0", s.name));
            }
            segments.push(Segment {
                name: s.name.clone(),
                from,
                to,
                radius: s.radius,
                spheres: s.spheres,
            });
        }
        let boxes = f
            .boxes
            .iter()
            .map(|b| {
                if b.half_extents.iter().any(|h| !(h.is_finite() && *h > 0.0))
                    || b.center.iter().any(|c| !c.is_finite())
                {
                    return Err(format!(
                        "[[boxes]] '{}' needs positive half_extents",
                        b.name
                    ));
                }
                Ok(AaBox {
                    name: b.name.clone(),
                    center: Vector3::from(b.center),
                    half_extents: Vector3::from(b.half_extents),
                })
            })
            .collect::<Result<Vec<_>, _>>()?;
        let self_pairs = f
            .collision
            .self_pairs
            .iter()
            .map(|p| ((p.first[0], p.first[1]), (p.second[0], p.second[1])))
            .collect();
        let ignore = f
            .collision
            .ignore_sphere_box
            .iter()
            .map(|p| (p[0], p[1]))
            .collect();
        let model = SphereModel::new(chain, segments, boxes, ignore, self_pairs)?;
        let frac = f.collision.edge_resolution_fraction;
        if !(frac.is_finite() && frac > 0.0 && frac < 1.0) {
            return Err(format!(
                "[collision] edge_resolution_fraction = {frac} must be in (0, 1)"
            ));
        }
        let space = Space::with_resolution_fraction(f.limits.lower, f.limits.upper, frac);
        for (name, q) in [("start", &f.query.start), ("goal", &f.query.goal)] {
            if q.len() != 6 || q.iter().any(|v| !v.is_finite()) {
                return Err(format!("[query] {name} needs 6 finite joint values"));
            }
        }
        let opw = OpwParams {
            a1: 0.0,
            a2: 0.0,
            b: k.shoulder_offset,
            c1: k.base_height,
            c2: k.upper_arm,
            c3: k.forearm,
            c4: k.flange,
            tool: k.tool,
        };
        Ok(Self {
            space,
            model,
            start: f.query.start,
            goal: f.query.goal,
            opw,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::motion::planning::space::{Validity, distance};

    fn bench() -> Problem {
        Problem::load(Path::new(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/tests/data/tx40-tabletop.toml"
        )))
        .unwrap()
    }

    #[test]
    fn the_benchmark_loads_with_its_documented_numbers() {
        let p = bench();
        assert_eq!(p.model.sphere_count(), 15);
        // "the straight line (1.3148 rad) collides"
        assert!((distance(&p.start, &p.goal) - 1.3148).abs() < 1e-4);
        assert!(
            p.model.is_valid(&p.start),
            "{:?}",
            p.model.explain(&p.start)
        );
        assert!(p.model.is_valid(&p.goal), "{:?}", p.model.explain(&p.goal));
        assert!(!p.space.motion_valid(&p.model, &p.start, &p.goal));
        // The resolution: 0.005 of the bounds' diagonal.
        assert!((p.space.resolution - 0.005 * p.space.max_extent()).abs() < 1e-12);
    }

    #[test]
    fn the_sphere_model_follows_the_documented_kinematics() {
        let p = bench();
        let q = [0.4, 0.7, -0.3, 0.9, 0.5, 0.1];
        let c = p.model.centres(&q);
        let rz = |a: f64| nalgebra::Rotation3::from_axis_angle(&Vector3::z_axis(), a);
        let ry = |a: f64| nalgebra::Rotation3::from_axis_angle(&Vector3::y_axis(), a);
        let shoulder = rz(q[0]) * Vector3::new(0.0, 0.035, 0.320);
        let elbow = shoulder + rz(q[0]) * ry(q[1]) * Vector3::new(0.0, 0.0, 0.225);
        let wrist = elbow + rz(q[0]) * ry(q[1]) * ry(q[2]) * Vector3::new(0.0, 0.0, 0.225);
        let r5 = rz(q[0]) * ry(q[1]) * ry(q[2]) * rz(q[3]) * ry(q[4]);
        let flange = wrist + r5 * Vector3::new(0.0, 0.0, 0.065);
        let tip = flange + r5 * Vector3::new(0.0, 0.0, 0.1);
        for (i, want) in [
            (0, shoulder),
            (4, elbow),
            (5, elbow),
            (9, wrist),
            (10, wrist),
            (11, flange),
            (12, flange),
            (14, tip),
        ] {
            assert!((c[i] - want).norm() < 1e-12, "sphere {i}");
        }
        assert!((c[13] - (flange + tip) * 0.5).norm() < 1e-12);
    }

    #[test]
    fn collisions_are_named() {
        let p = bench();
        // Arm folded forward through the divider wall.
        let q = [0.0, 2.0, 0.0, 0.0, 0.0, 0.0];
        let why = p.model.explain(&q);
        assert!(why.iter().any(|w| w.contains("'divider_wall'")), "{why:?}");
        // Folded backwards, down into the table.
        let q = [3.0, 2.1, 1.0, 0.0, 0.0, 0.0];
        let why = p.model.explain(&q);
        assert!(why.iter().any(|w| w.contains("'table'")), "{why:?}");
        let q = [0.0, 0.0, 0.0, 0.0, 0.0, 9.0];
        assert!(p.model.explain(&q)[0].contains("joint_6"));
    }

    #[test]
    fn bad_problem_files_are_explained() {
        let text = std::fs::read_to_string(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/tests/data/tx40-tabletop.toml"
        ))
        .unwrap();
        let e = Problem::parse(&text.replace("forearm = 0.225", "forearm = -1")).unwrap_err();
        assert!(e.contains("forearm"), "{e}");
        let e = Problem::parse(&text.replace("name = \"wrist\"", "name = \"hand\"")).unwrap_err();
        assert!(e.contains("hand"), "{e}");
        let e = Problem::parse(&text.replace("spheres = 3", "spherez = 3")).unwrap_err();
        assert!(e.contains("spherez"), "{e}");
    }
}
