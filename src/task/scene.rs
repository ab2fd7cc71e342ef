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
    /// An upright cylindrical container open at the top (a bottle, a bowl): a wall and a base
    /// `wall` thick, the outer radius and height given.
    Container {
        radius: f64,
        height: f64,
        #[serde(default = "default_wall")]
        wall: f64,
    },
}

fn default_wall() -> f64 {
    0.004
}

/// Small balls filling a container from its base: the contents a pour pours (rapier balls with
/// continuous collision detection).
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct ParticleFill {
    /// The container they start in (a scene object of shape `container`).
    pub inside: String,
    /// How many.
    pub count: u32,
    /// Each one's radius (m).
    pub radius: f64,
    /// Each one's mass (kg).
    #[serde(default = "default_particle_mass")]
    pub mass: f64,
}

fn default_particle_mass() -> f64 {
    0.002
}

impl ParticleFill {
    /// Where the particles start in their container's frame, looked up in `scene`; an error
    /// names what is wrong (no such object, not a container, too many balls).
    pub fn start_in(&self, scene: &Scene) -> Result<Vec<[f64; 3]>, String> {
        let o = scene
            .objects
            .iter()
            .find(|o| o.name == self.inside)
            .ok_or_else(|| {
                format!(
                    "[[scene.particles]] inside = '{}': no such scene object",
                    self.inside
                )
            })?;
        let ShapeSpec::Container {
            radius,
            height,
            wall,
        } = o.shape
        else {
            return Err(format!(
                "[[scene.particles]] inside = '{}': particles go in a container \
                 (shape type \"container\")",
                self.inside
            ));
        };
        self.layout(radius, height, wall).ok_or_else(|| {
            format!(
                "[[scene.particles]]: {} balls of radius {} m do not fit in '{}'",
                self.count, self.radius, self.inside
            )
        })
    }

    /// Where the particles start in the container's frame (its centre at the origin, z up):
    /// square layers of balls 1 mm apart, from the base up. `None` if they do not fit.
    pub fn layout(&self, radius: f64, height: f64, wall: f64) -> Option<Vec<[f64; 3]>> {
        let r = self.radius;
        let pitch = 2.0 * r + 0.001;
        let reach = radius - wall - r;
        if reach < 0.0 {
            return None;
        }
        let k = (reach / pitch).floor() as i64 + 1;
        let mut layer = Vec::new();
        for i in -k..=k {
            for j in -k..=k {
                let (x, y) = ((i as f64 + 0.5) * pitch, (j as f64 + 0.5) * pitch);
                if (x * x + y * y).sqrt() <= reach {
                    layer.push((x, y));
                }
            }
        }
        if layer.is_empty() {
            return None;
        }
        let mut out = Vec::with_capacity(self.count as usize);
        let base = -height / 2.0 + wall + r + 0.0005;
        for n in 0..self.count as usize {
            let (x, y) = layer[n % layer.len()];
            let z = base + (n / layer.len()) as f64 * pitch;
            if z + r > height / 2.0 {
                return None;
            }
            out.push([x, y, z]);
        }
        Some(out)
    }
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
    /// Particles filling containers.
    #[serde(default)]
    pub particles: Vec<ParticleFill>,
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
                ShapeSpec::Container {
                    radius,
                    height,
                    wall,
                } => {
                    if !(*wall < *radius && *wall < *height) {
                        return Err(format!(
                            "scene object '{}': the wall ({wall} m) must be thinner than the \
                             radius and the height",
                            o.name
                        ));
                    }
                    vec![*radius, *height, *wall]
                }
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
        for f in &self.particles {
            if f.count == 0
                || !(f.radius.is_finite() && f.radius > 0.0)
                || !(f.mass.is_finite() && f.mass > 0.0)
            {
                return Err(format!(
                    "[[scene.particles]] in '{}': count, radius and mass must be positive",
                    f.inside
                ));
            }
            f.start_in(self)?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scene(shape: ShapeSpec, count: u32) -> Scene {
        Scene {
            table: None,
            objects: vec![SceneObject {
                name: "bottle".into(),
                class: "red bottle".into(),
                shape,
                mass: 0.5,
                position: [0.4, 0.0, 0.8],
                rpy: [0.0; 3],
                color: [0.8, 0.1, 0.1],
                jitter: 0.0,
            }],
            particles: vec![ParticleFill {
                inside: "bottle".into(),
                count,
                radius: 0.006,
                mass: 0.002,
            }],
        }
    }

    const BOTTLE: ShapeSpec = ShapeSpec::Container {
        radius: 0.033,
        height: 0.22,
        wall: 0.004,
    };

    #[test]
    fn particles_fill_a_container_from_its_base_without_touching_its_walls() {
        let s = scene(BOTTLE, 30);
        s.validate().unwrap();
        let at = s.particles[0].layout(0.033, 0.22, 0.004).unwrap();
        assert_eq!(at.len(), 30);
        for (i, p) in at.iter().enumerate() {
            assert!((p[0].hypot(p[1])) + 0.006 <= 0.033 - 0.004 + 1e-12, "{p:?}");
            assert!(p[2] - 0.006 >= -0.11 + 0.004, "{p:?}");
            for q in &at[..i] {
                let d =
                    ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2)).sqrt();
                assert!(d >= 0.012, "{p:?} overlaps {q:?}");
            }
        }
    }

    #[test]
    fn particles_that_do_not_fit_or_have_no_container_are_refused() {
        let e = scene(BOTTLE, 1000).validate().unwrap_err();
        assert!(e.contains("1000 balls") && e.contains("do not fit"), "{e}");
        let e = scene(
            ShapeSpec::Cylinder {
                radius: 0.033,
                height: 0.22,
            },
            30,
        )
        .validate()
        .unwrap_err();
        assert!(e.contains("particles go in a container"), "{e}");
        let mut s = scene(BOTTLE, 30);
        s.particles[0].inside = "jug".into();
        assert!(
            s.validate()
                .unwrap_err()
                .contains("'jug': no such scene object")
        );
    }
}
