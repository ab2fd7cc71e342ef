//! The world a task happens in: a floor (always), a table and objects.

use serde::{Deserialize, Serialize};

/// A table: a fixed box.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Table {
    /// Centre of the box (m, world frame).
    pub center: [f64; 3],
    /// Half extents (m).
    pub half_extents: [f64; 3],
}

/// The shape of an object.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(tag = "type", rename_all = "kebab-case", deny_unknown_fields)]
pub enum ShapeSpec {
    /// A box with these half extents (m).
    Box { half_extents: [f64; 3] },
    /// An upright cylinder (axis along world z when rpy is zero).
    Cylinder { radius: f64, height: f64 },
    /// A sphere.
    Sphere { radius: f64 },
}

/// A movable object on the table.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct SceneObject {
    /// Unique name.
    pub name: String,
    /// Object class as perception names it ("red bottle", "bowl", ...).
    pub class: String,
    /// Shape.
    pub shape: ShapeSpec,
    /// Mass (kg).
    pub mass: f64,
    /// Centre position (m, world frame).
    pub position: [f64; 3],
    /// Orientation, roll pitch yaw (rad).
    #[serde(default)]
    pub rpy: [f64; 3],
    /// Colour, RGB in [0, 1].
    #[serde(default = "grey")]
    pub color: [f64; 3],
    /// Half-width of the seeded random shift of the placement in x and y (m).
    #[serde(default)]
    pub jitter: f64,
}

fn grey() -> [f64; 3] {
    [0.5, 0.5, 0.5]
}

/// The world of a task.
#[derive(Debug, Clone, PartialEq, Default, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Scene {
    /// The table, if any.
    #[serde(default)]
    pub table: Option<Table>,
    /// Objects.
    #[serde(default)]
    pub objects: Vec<SceneObject>,
}

impl Scene {
    /// Checks sizes, masses and names.
    pub fn validate(&self) -> Result<(), String> {
        let finite = |v: &[f64]| v.iter().all(|x| x.is_finite());
        if let Some(t) = &self.table {
            if !finite(&t.center) || !t.half_extents.iter().all(|&h| h.is_finite() && h > 0.0) {
                return Err("[scene.table] needs a finite center and positive half_extents".into());
            }
        }
        let mut names = std::collections::BTreeSet::new();
        for o in &self.objects {
            if !names.insert(&o.name) {
                return Err(format!("scene object '{}' is defined twice", o.name));
            }
            let sizes: Vec<f64> = match &o.shape {
                ShapeSpec::Box { half_extents } => half_extents.to_vec(),
                ShapeSpec::Cylinder { radius, height } => vec![*radius, *height],
                ShapeSpec::Sphere { radius } => vec![*radius],
            };
            if !sizes.iter().all(|&s| s.is_finite() && s > 0.0) {
                return Err(format!("scene object '{}': sizes must be positive", o.name));
            }
            if !(o.mass.is_finite() && o.mass > 0.0) {
                return Err(format!("scene object '{}': mass must be positive", o.name));
            }
            if !(finite(&o.position) && finite(&o.rpy) && o.jitter >= 0.0 && o.jitter < 1.0) {
                return Err(format!(
                    "scene object '{}': position and rpy must be finite, jitter within [0, 1) m",
                    o.name
                ));
            }
        }
        Ok(())
    }
}
