//! Loading a [`RobotModel`] from URDF, with errors that name the file, the line and the problem.
//!
//! Parsing happens in three passes: quick-xml checks that the file is well-formed XML (so a syntax
//! error gets its line and column), urdf-rs reads the URDF schema, and this module checks what a
//! schema cannot: unique names, a single tree, sane limits and inertias.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use nalgebra::{Isometry3, Matrix3, Unit, Vector3};

use super::tree::{
    Geometry, Inertial, Joint, JointKind, JointLimit, Link, RobotModel, ShapeInstance, isometry,
};

/// Why a URDF could not be loaded.
#[derive(Debug, thiserror::Error)]
pub enum UrdfError {
    /// The file could not be read.
    #[error("{path}: cannot read: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// The file is not well-formed XML.
    #[error("{path}:{line}:{column}: malformed XML: {message}")]
    Xml {
        path: PathBuf,
        line: usize,
        column: usize,
        message: String,
    },
    /// The XML does not follow the URDF schema.
    #[error("{path}: not a valid URDF: {message}")]
    Schema { path: PathBuf, message: String },
    /// The URDF is well-formed but describes something robotd cannot use.
    #[error("{path}:{line}: {message}")]
    Invalid {
        path: PathBuf,
        line: usize,
        message: String,
    },
}

/// Loads and validates the URDF file at `path`.
pub fn load_urdf(path: &Path) -> Result<RobotModel, UrdfError> {
    let text = crate::persist::read_text(path).map_err(|source| UrdfError::Io {
        path: path.to_owned(),
        source,
    })?;
    parse_urdf(&text, path)
}

/// Parses and validates URDF text; `path` is only used in error messages.
pub fn parse_urdf(text: &str, path: &Path) -> Result<RobotModel, UrdfError> {
    check_well_formed(text, path)?;
    let robot = urdf_rs::read_from_string(text).map_err(|e| UrdfError::Schema {
        path: path.to_owned(),
        message: e.to_string(),
    })?;
    build_model(&robot, text, path)
}

fn line_col(text: &str, byte: usize) -> (usize, usize) {
    let byte = byte.min(text.len());
    let before = &text[..byte];
    let line = before.matches('\n').count() + 1;
    let column = byte - before.rfind('\n').map_or(0, |p| p + 1) + 1;
    (line, column)
}

fn check_well_formed(text: &str, path: &Path) -> Result<(), UrdfError> {
    use quick_xml::events::Event;
    let mut reader = quick_xml::Reader::from_str(text);
    reader.config_mut().check_end_names = true;
    let mut depth = 0usize;
    loop {
        match reader.read_event() {
            Ok(Event::Start(_)) => depth += 1,
            Ok(Event::End(_)) => depth = depth.saturating_sub(1),
            Ok(Event::Eof) => {
                if depth != 0 {
                    let (line, column) = line_col(text, text.len());
                    return Err(UrdfError::Xml {
                        path: path.to_owned(),
                        line,
                        column,
                        message: format!("{depth} element(s) not closed at end of file"),
                    });
                }
                return Ok(());
            }
            Ok(_) => {}
            Err(e) => {
                let (line, column) = line_col(text, reader.error_position() as usize);
                return Err(UrdfError::Xml {
                    path: path.to_owned(),
                    line,
                    column,
                    message: e.to_string(),
                });
            }
        }
    }
}

/// The line on which an element with `name="…"` is declared (for error messages).
fn line_of(text: &str, tag: &str, name: &str) -> usize {
    let needle = format!("name=\"{name}\"");
    let mut offset = 0;
    while let Some(p) = text[offset..].find(&needle) {
        let at = offset + p;
        if let Some(open) = text[..at].rfind('<')
            && text[open + 1..].starts_with(tag)
        {
            return line_col(text, at).0;
        }
        offset = at + needle.len();
    }
    1
}

fn build_model(robot: &urdf_rs::Robot, text: &str, path: &Path) -> Result<RobotModel, UrdfError> {
    let invalid = |tag: &str, name: &str, message: String| UrdfError::Invalid {
        path: path.to_owned(),
        line: line_of(text, tag, name),
        message,
    };
    if robot.links.is_empty() {
        return Err(UrdfError::Invalid {
            path: path.to_owned(),
            line: 1,
            message: "the robot has no links".into(),
        });
    }

    let mut link_index = HashMap::new();
    let mut links = Vec::with_capacity(robot.links.len());
    for l in &robot.links {
        if link_index.insert(l.name.clone(), links.len()).is_some() {
            return Err(invalid(
                "link",
                &l.name,
                format!("link '{}' is defined twice", l.name),
            ));
        }
        let inertial = convert_inertial(&l.inertial)
            .map_err(|m| invalid("link", &l.name, format!("link '{}': {m}", l.name)))?;
        let mut collisions = Vec::new();
        for c in &l.collision {
            let geometry = convert_geometry(&c.geometry)
                .map_err(|m| invalid("link", &l.name, format!("link '{}': {m}", l.name)))?;
            collisions.push(ShapeInstance {
                origin: checked_origin(&c.origin).map_err(|m| {
                    invalid("link", &l.name, format!("link '{}': collision {m}", l.name))
                })?,
                geometry,
            });
        }
        links.push(Link {
            name: l.name.clone(),
            parent_joint: None,
            child_joints: Vec::new(),
            inertial,
            collisions,
        });
    }

    let mut joints = Vec::with_capacity(robot.joints.len());
    let mut joint_names = HashMap::new();
    let mut dofs = Vec::new();
    for j in &robot.joints {
        let bad = |m: String| invalid("joint", &j.name, format!("joint '{}': {m}", j.name));
        if joint_names.insert(j.name.clone(), joints.len()).is_some() {
            return Err(bad("defined twice".into()));
        }
        let parent = *link_index
            .get(&j.parent.link)
            .ok_or_else(|| bad(format!("parent link '{}' does not exist", j.parent.link)))?;
        let child = *link_index
            .get(&j.child.link)
            .ok_or_else(|| bad(format!("child link '{}' does not exist", j.child.link)))?;
        if links[child].parent_joint.is_some() {
            return Err(bad(format!(
                "link '{}' already has a parent joint: a URDF must be a tree",
                j.child.link
            )));
        }
        let kind = match &j.joint_type {
            urdf_rs::JointType::Revolute => JointKind::Revolute,
            urdf_rs::JointType::Continuous => JointKind::Continuous,
            urdf_rs::JointType::Fixed => JointKind::Fixed,
            urdf_rs::JointType::Prismatic => JointKind::Prismatic,
            other => {
                return Err(bad(format!(
                    "joint type {other:?} is not supported (robotd handles revolute, continuous, prismatic and fixed joints)"
                )));
            }
        };
        let axis = Vector3::from(j.axis.xyz.0);
        if !(axis.iter().all(|v| v.is_finite()) && axis.norm() > 1e-9) {
            return Err(bad("the axis must be a finite, non-zero vector".into()));
        }
        let mut limit = JointLimit {
            lower: j.limit.lower,
            upper: j.limit.upper,
            effort: j.limit.effort,
            velocity: j.limit.velocity,
        };
        let mut dof = None;
        match kind {
            JointKind::Fixed => {}
            JointKind::Revolute | JointKind::Continuous | JointKind::Prismatic => {
                if kind == JointKind::Continuous {
                    limit.lower = f64::NEG_INFINITY;
                    limit.upper = f64::INFINITY;
                } else if !(limit.lower.is_finite()
                    && limit.upper.is_finite()
                    && limit.lower <= limit.upper)
                {
                    return Err(bad(format!(
                        "position limits [{}, {}] must be finite with lower <= upper",
                        limit.lower, limit.upper
                    )));
                }
                if !(limit.effort.is_finite() && limit.effort > 0.0) {
                    return Err(bad(format!(
                        "effort limit {} must be positive: robotd drives every movable joint",
                        limit.effort
                    )));
                }
                if !(limit.velocity.is_finite() && limit.velocity > 0.0) {
                    return Err(bad(format!(
                        "velocity limit {} must be positive",
                        limit.velocity
                    )));
                }
                dof = Some(dofs.len());
                dofs.push(joints.len());
            }
        }
        let (damping, friction) = j
            .dynamics
            .as_ref()
            .map_or((0.0, 0.0), |d| (d.damping, d.friction));
        if !(damping.is_finite() && damping >= 0.0 && friction.is_finite() && friction >= 0.0) {
            return Err(bad(
                "dynamics damping and friction must be finite and >= 0".into()
            ));
        }
        let origin = checked_origin(&j.origin).map_err(bad)?;
        links[child].parent_joint = Some(joints.len());
        links[parent].child_joints.push(joints.len());
        joints.push(Joint {
            name: j.name.clone(),
            kind,
            parent,
            child,
            origin,
            axis: Unit::new_normalize(axis),
            limit,
            damping,
            friction,
            dof,
        });
    }

    let roots: Vec<usize> = (0..links.len())
        .filter(|&l| links[l].parent_joint.is_none())
        .collect();
    if roots.len() != 1 {
        let names: Vec<&str> = roots.iter().map(|&l| links[l].name.as_str()).collect();
        return Err(UrdfError::Invalid {
            path: path.to_owned(),
            line: roots
                .get(1)
                .map_or(1, |&l| line_of(text, "link", &links[l].name)),
            message: format!(
                "the links must form one tree with one root; roots found: {}",
                if names.is_empty() {
                    "none (a cycle)".to_string()
                } else {
                    names.join(", ")
                }
            ),
        });
    }
    let root = roots[0];
    let mut order = vec![root];
    let mut i = 0;
    while i < order.len() {
        for &j in &links[order[i]].child_joints {
            order.push(joints[j].child);
        }
        i += 1;
    }
    if order.len() != links.len() {
        return Err(UrdfError::Invalid {
            path: path.to_owned(),
            line: 1,
            message: "some links are not connected to the root (a cycle in the joints)".into(),
        });
    }
    Ok(RobotModel {
        name: robot.name.clone(),
        links,
        joints,
        root,
        order,
        dofs,
    })
}

/// The largest distance an `<origin>` may place a frame from its parent (m).
pub const MAX_ORIGIN_M: f64 = 100.0;
/// The heaviest link robotd accepts (kg).
pub const MAX_MASS_KG: f64 = 10_000.0;
/// The largest moment of inertia robotd accepts (kg m^2).
pub const MAX_INERTIA: f64 = 10_000.0;

/// An `<origin>` as a pose: finite, within [`MAX_ORIGIN_M`] of its parent (a NaN there would
/// fill the simulation with NaN).
fn checked_origin(o: &urdf_rs::Pose) -> Result<Isometry3<f64>, String> {
    let (xyz, rpy) = (o.xyz.0, o.rpy.0);
    if xyz.iter().chain(&rpy).any(|v| !v.is_finite()) {
        return Err(format!(
            "origin xyz {xyz:?} rpy {rpy:?} must be finite numbers"
        ));
    }
    if Vector3::from(xyz).norm() > MAX_ORIGIN_M {
        return Err(format!(
            "origin xyz {xyz:?} is more than {MAX_ORIGIN_M} m from its parent"
        ));
    }
    Ok(isometry(xyz, rpy))
}

fn convert_inertial(i: &urdf_rs::Inertial) -> Result<Inertial, String> {
    let m = i.mass.value;
    if !(m.is_finite() && (0.0..=MAX_MASS_KG).contains(&m)) {
        return Err(format!("mass {m} must be within 0 to {MAX_MASS_KG} kg"));
    }
    let t = &i.inertia;
    let local = Matrix3::new(
        t.ixx, t.ixy, t.ixz, //
        t.ixy, t.iyy, t.iyz, //
        t.ixz, t.iyz, t.izz,
    );
    if local
        .iter()
        .any(|v| !v.is_finite() || v.abs() > MAX_INERTIA)
    {
        return Err(format!(
            "inertia must be finite, each entry within {MAX_INERTIA} kg m^2"
        ));
    }
    let eig = local.symmetric_eigenvalues();
    if eig.iter().any(|&e| e < -1e-12) {
        return Err("inertia tensor is not positive semi-definite".into());
    }
    let (a, b, c) = (eig[0], eig[1], eig[2]);
    let tol = 1e-9 * (a + b + c).abs().max(1e-12);
    if a + b < c - tol || a + c < b - tol || b + c < a - tol {
        return Err("inertia violates the triangle inequality (not a physical body)".into());
    }
    let origin = checked_origin(&i.origin).map_err(|m| format!("inertial {m}"))?;
    let r = origin.rotation.to_rotation_matrix();
    Ok(Inertial {
        mass: m,
        com: origin.translation.vector,
        inertia: r.matrix() * local * r.matrix().transpose(),
    })
}

fn convert_geometry(g: &urdf_rs::Geometry) -> Result<Geometry, String> {
    let positive = |v: f64, what: &str| {
        if v.is_finite() && v > 0.0 {
            Ok(v)
        } else {
            Err(format!("{what} {v} must be positive"))
        }
    };
    Ok(match g {
        urdf_rs::Geometry::Box { size } => Geometry::Box {
            half_extents: Vector3::new(
                positive(size.0[0], "box size")? / 2.0,
                positive(size.0[1], "box size")? / 2.0,
                positive(size.0[2], "box size")? / 2.0,
            ),
        },
        urdf_rs::Geometry::Cylinder { radius, length } => Geometry::Cylinder {
            radius: positive(*radius, "cylinder radius")?,
            length: positive(*length, "cylinder length")?,
        },
        urdf_rs::Geometry::Capsule { radius, length } => Geometry::Capsule {
            radius: positive(*radius, "capsule radius")?,
            length: positive(*length, "capsule length")?,
        },
        urdf_rs::Geometry::Sphere { radius } => Geometry::Sphere {
            radius: positive(*radius, "sphere radius")?,
        },
        urdf_rs::Geometry::Mesh { filename, .. } => {
            return Err(format!(
                "mesh collision geometry ('{filename}') is not supported yet: use primitives"
            ));
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    const TWO_LINK: &str = r#"<robot name="t">
  <link name="base"/>
  <link name="arm">
    <inertial><origin xyz="0 0 0.5"/><mass value="1"/>
      <inertia ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.01"/></inertial>
  </link>
  <joint name="j1" type="revolute">
    <parent link="base"/><child link="arm"/><origin xyz="0 0 1"/><axis xyz="0 1 0"/>
    <limit lower="-1" upper="1" effort="10" velocity="2"/>
  </joint>
</robot>"#;

    #[test]
    fn parses_a_two_link_robot() {
        let m = parse_urdf(TWO_LINK, Path::new("t.urdf")).unwrap();
        assert_eq!(m.dof_count(), 1);
        assert_eq!(m.links[m.root].name, "base");
        let poses = m.link_poses(&[std::f64::consts::FRAC_PI_2]);
        let arm = m.link_by_name("arm").unwrap();
        let tip = poses[arm] * nalgebra::Point3::new(0.0, 0.0, 1.0);
        // Rotating +90 degrees about y takes +z to +x.
        assert!((tip - nalgebra::Point3::new(1.0, 0.0, 1.0)).norm() < 1e-12);
    }

    #[test]
    fn malformed_xml_names_the_line() {
        let broken = TWO_LINK.replace("</joint>", "</joint");
        let e = parse_urdf(&broken, Path::new("t.urdf")).unwrap_err();
        match e {
            UrdfError::Xml { line, .. } => assert!(line >= 9, "line {line}"),
            other => panic!("expected an XML error, got {other}"),
        }
    }

    #[test]
    fn unknown_parent_link_is_reported_on_its_line() {
        let bad = TWO_LINK.replace(r#"<parent link="base"/>"#, r#"<parent link="nope"/>"#);
        let e = parse_urdf(&bad, Path::new("t.urdf")).unwrap_err();
        let msg = e.to_string();
        assert!(msg.contains("t.urdf:7:") && msg.contains("'nope'"), "{msg}");
    }

    #[test]
    fn inverted_limits_are_rejected() {
        let bad = TWO_LINK.replace(r#"lower="-1" upper="1""#, r#"lower="1" upper="-1""#);
        let msg = parse_urdf(&bad, Path::new("t.urdf"))
            .unwrap_err()
            .to_string();
        assert!(msg.contains("position limits"), "{msg}");
    }

    #[test]
    fn unphysical_inertia_is_rejected() {
        let bad = TWO_LINK.replace(r#"izz="0.01""#, r#"izz="0.5""#);
        let msg = parse_urdf(&bad, Path::new("t.urdf"))
            .unwrap_err()
            .to_string();
        assert!(msg.contains("triangle"), "{msg}");
    }

    #[test]
    fn non_finite_and_absurd_numbers_are_rejected_naming_the_joint_or_link() {
        for (from, to, says) in [
            (
                r#"<origin xyz="0 0 1"/>"#,
                r#"<origin xyz="nan 0 1"/>"#,
                "joint 'j1': origin",
            ),
            (
                r#"<origin xyz="0 0 1"/>"#,
                r#"<origin xyz="0 0 1" rpy="0 inf 0"/>"#,
                "must be finite",
            ),
            (
                r#"<origin xyz="0 0 1"/>"#,
                r#"<origin xyz="0 0 1000"/>"#,
                "more than 100 m",
            ),
            (
                r#"<mass value="1"/>"#,
                r#"<mass value="1e30"/>"#,
                "mass 1000000000000000000000000000000 must be within",
            ),
            (
                r#"<origin xyz="0 0 0.5"/>"#,
                r#"<origin xyz="0 nan 0.5"/>"#,
                "link 'arm': inertial origin",
            ),
        ] {
            assert!(TWO_LINK.contains(from), "{from}");
            let bad = TWO_LINK.replacen(from, to, 1);
            let msg = parse_urdf(&bad, Path::new("t.urdf"))
                .unwrap_err()
                .to_string();
            assert!(msg.contains(says) && msg.contains("t.urdf:"), "{to}: {msg}");
        }
    }
}
