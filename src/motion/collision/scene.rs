//! Planning scenes as data: obstacles (boxes, spheres, cylinders, triangle meshes) in the world
//! frame, read from a TOML file or taken from a task's table and objects.

use std::path::Path;

use nalgebra::{Isometry3, Point3, Vector3};
use serde::Deserialize;

use crate::task::{Scene, ShapeSpec};

/// The shape of an obstacle.
#[derive(Debug, Clone, PartialEq)]
pub enum ObstacleShape {
    /// A box with these half extents (m).
    Box { half_extents: [f64; 3] },
    /// A sphere.
    Sphere { radius: f64 },
    /// A cylinder along its local z axis.
    Cylinder { radius: f64, height: f64 },
    /// The convex hull of points (m, obstacle frame).
    ConvexHull { points: Vec<[f64; 3]> },
    /// A triangle mesh: vertices (m, obstacle frame) and triangles as vertex indices.
    Mesh {
        vertices: Vec<[f64; 3]>,
        triangles: Vec<[u32; 3]>,
    },
}

/// One obstacle.
#[derive(Debug, Clone, PartialEq)]
pub struct Obstacle {
    /// Name, used in collision messages.
    pub name: String,
    /// Position of the obstacle frame (m, world).
    pub position: [f64; 3],
    /// Orientation, roll pitch yaw (rad).
    pub rpy: [f64; 3],
    /// The shape.
    pub shape: ObstacleShape,
}

/// An obstacle as written in a scene file: `type` names the shape, whose own keys follow.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct ObstacleFile {
    name: String,
    #[serde(rename = "type")]
    kind: String,
    #[serde(default)]
    position: [f64; 3],
    #[serde(default)]
    rpy: [f64; 3],
    half_extents: Option<[f64; 3]>,
    radius: Option<f64>,
    height: Option<f64>,
    vertices: Option<Vec<[f64; 3]>>,
    triangles: Option<Vec<[u32; 3]>>,
}

impl ObstacleFile {
    fn into_obstacle(self) -> Result<Obstacle, String> {
        let name = self.name;
        let need = |what: &str| format!("obstacle '{name}' of type '{}' needs {what}", self.kind);
        let shape = match self.kind.as_str() {
            "box" => ObstacleShape::Box {
                half_extents: self.half_extents.ok_or_else(|| need("half_extents"))?,
            },
            "sphere" => ObstacleShape::Sphere {
                radius: self.radius.ok_or_else(|| need("radius"))?,
            },
            "cylinder" => ObstacleShape::Cylinder {
                radius: self.radius.ok_or_else(|| need("radius"))?,
                height: self.height.ok_or_else(|| need("height"))?,
            },
            "mesh" => ObstacleShape::Mesh {
                vertices: self.vertices.ok_or_else(|| need("vertices"))?,
                triangles: self.triangles.ok_or_else(|| need("triangles"))?,
            },
            other => {
                return Err(format!(
                    "obstacle '{name}': type '{other}' is not one of box, sphere, cylinder, mesh"
                ));
            }
        };
        Ok(Obstacle {
            name,
            position: self.position,
            rpy: self.rpy,
            shape,
        })
    }
}

impl Obstacle {
    /// Pose of the obstacle in the world.
    pub fn pose(&self) -> Isometry3<f64> {
        crate::model::isometry_from_xyz_rpy(self.position, self.rpy)
    }
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct SceneFile {
    #[serde(default)]
    obstacles: Vec<ObstacleFile>,
}

/// The obstacles a planner must avoid.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct PlanningScene {
    /// Obstacles, world frame.
    pub obstacles: Vec<Obstacle>,
}

impl PlanningScene {
    /// Reads a scene file; errors name the file and the key.
    pub fn load(path: &Path) -> Result<Self, String> {
        let text = crate::persist::read_text(path)
            .map_err(|e| format!("{}: cannot read: {e}", path.display()))?;
        Self::parse(&text).map_err(|e| format!("{}: {e}", path.display()))
    }

    /// Parses scene TOML and validates every obstacle.
    pub fn parse(text: &str) -> Result<Self, String> {
        let de = toml::Deserializer::parse(text).map_err(|e| e.to_string())?;
        let f: SceneFile = serde_path_to_error::deserialize(de)
            .map_err(|e| format!("at {}: {}", e.path(), e.inner().message()))?;
        let obstacles = f
            .obstacles
            .into_iter()
            .map(ObstacleFile::into_obstacle)
            .collect::<Result<Vec<_>, _>>()?;
        for o in &obstacles {
            o.validate()?;
        }
        Ok(Self { obstacles })
    }

    /// The scene as perception sees it: the table top (points on it, world frame) as the
    /// convex hull of those points and the same points `thickness` lower, and each perceived
    /// object as an upright cylinder standing on the table, `margin` wider than its seen half
    /// extents (the table's normal first) and reaching its seen top. `objects` are (name,
    /// centroid, half extents).
    pub fn from_perceived(
        table: &[[f64; 3]],
        thickness: f64,
        objects: &[(String, [f64; 3], [f64; 3])],
        margin: f64,
    ) -> Self {
        let mut obstacles = Vec::new();
        let top = if table.is_empty() {
            None
        } else {
            Some(table.iter().map(|p| p[2]).sum::<f64>() / table.len() as f64)
        };
        if !table.is_empty() {
            let mut points = table.to_vec();
            points.extend(table.iter().map(|p| [p[0], p[1], p[2] - thickness]));
            obstacles.push(Obstacle {
                name: "table".into(),
                position: [0.0; 3],
                rpy: [0.0; 3],
                shape: ObstacleShape::ConvexHull { points },
            });
        }
        for (name, position, he) in objects {
            let base = top.unwrap_or(position[2] - he[0]);
            let height = (position[2] + he[0] - base).max(2.0 * he[0]).max(0.01);
            obstacles.push(Obstacle {
                name: name.clone(),
                position: [position[0], position[1], base + height / 2.0],
                rpy: [0.0; 3],
                shape: ObstacleShape::Cylinder {
                    radius: he[1].max(he[2]) + margin,
                    height,
                },
            });
        }
        Self { obstacles }
    }

    /// A task's table and objects as obstacles.
    pub fn from_task(scene: &Scene) -> Self {
        let mut obstacles = Vec::new();
        if let Some(t) = &scene.table {
            obstacles.push(Obstacle {
                name: "table".into(),
                position: t.center,
                rpy: [0.0; 3],
                shape: ObstacleShape::Box {
                    half_extents: t.half_extents,
                },
            });
        }
        for o in &scene.objects {
            // A container, a tray or a slotted box is avoided as the closed shape it fills.
            let shape = match o.shape.outer() {
                ShapeSpec::Box { half_extents } => ObstacleShape::Box { half_extents },
                ShapeSpec::Sphere { radius } => ObstacleShape::Sphere { radius },
                ShapeSpec::Cylinder { radius, height }
                | ShapeSpec::Container { radius, height, .. } => {
                    ObstacleShape::Cylinder { radius, height }
                }
                ShapeSpec::Tray { half_extents, .. } | ShapeSpec::Slotted { half_extents, .. } => {
                    ObstacleShape::Box { half_extents }
                }
            };
            obstacles.push(Obstacle {
                name: o.name.clone(),
                position: o.position,
                rpy: o.rpy,
                shape,
            });
        }
        Self { obstacles }
    }
}

impl Obstacle {
    fn validate(&self) -> Result<(), String> {
        let pos = |v: f64| v.is_finite() && v > 0.0;
        let bad = |what: &str| Err(format!("obstacle '{}': {what}", self.name));
        if !self.position.iter().chain(&self.rpy).all(|v| v.is_finite()) {
            return bad("position and rpy must be finite");
        }
        match &self.shape {
            ObstacleShape::Box { half_extents } if !half_extents.iter().all(|h| pos(*h)) => {
                bad("half_extents must be > 0")
            }
            ObstacleShape::Sphere { radius } if !pos(*radius) => bad("radius must be > 0"),
            ObstacleShape::Cylinder { radius, height } if !(pos(*radius) && pos(*height)) => {
                bad("radius and height must be > 0")
            }
            ObstacleShape::Mesh {
                vertices,
                triangles,
            } => {
                if vertices.len() < 3 || triangles.is_empty() {
                    return bad("a mesh needs at least 3 vertices and 1 triangle");
                }
                if let Some(t) = triangles
                    .iter()
                    .find(|t| t.iter().any(|&i| i as usize >= vertices.len()))
                {
                    return bad(&format!(
                        "triangle {t:?} names a vertex beyond the {} given",
                        vertices.len()
                    ));
                }
                if !vertices.iter().flatten().all(|v| v.is_finite()) {
                    return bad("vertices must be finite");
                }
                let degenerate = triangles.iter().any(|t| {
                    let p = t.map(|i| Point3::from(vertices[i as usize]));
                    (p[1] - p[0]).cross(&(p[2] - p[0])).norm() < 1e-12
                });
                if degenerate {
                    return bad("a triangle has no area");
                }
                Ok(())
            }
            _ => Ok(()),
        }
    }

    /// The obstacle's axis-aligned bounds in the world (for messages and quick rejection).
    pub fn center(&self) -> Vector3<f64> {
        Vector3::from(self.position)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_scene_file_with_every_shape_parses() {
        let s = PlanningScene::parse(
            r#"
            [[obstacles]]
            name = "table"
            type = "box"
            position = [0.5, 0, -0.05]
            half_extents = [0.4, 0.6, 0.05]
            [[obstacles]]
            name = "ball"
            type = "sphere"
            position = [0.4, 0.2, 0.3]
            radius = 0.05
            [[obstacles]]
            name = "can"
            type = "cylinder"
            position = [0.4, -0.2, 0.1]
            radius = 0.03
            height = 0.12
            [[obstacles]]
            name = "ramp"
            type = "mesh"
            vertices = [[0, 0, 0], [0.1, 0, 0], [0, 0.1, 0.1]]
            triangles = [[0, 1, 2]]
            "#,
        )
        .unwrap();
        assert_eq!(s.obstacles.len(), 4);
    }

    #[test]
    fn malformed_scenes_are_explained() {
        let e = PlanningScene::parse("[[obstacles]]\nname='x'\ntype='cone'\n").unwrap_err();
        assert!(e.contains("cone"), "{e}");
        let e = PlanningScene::parse(
            "[[obstacles]]\nname='m'\ntype='mesh'\nvertices=[[0,0,0],[1,0,0],[0,1,0]]\ntriangles=[[0,1,5]]\n",
        )
        .unwrap_err();
        assert!(e.contains("'m'") && e.contains("vertex"), "{e}");
        let e = PlanningScene::parse("[[obstacles]]\nname='s'\ntype='sphere'\nradius=-1\n")
            .unwrap_err();
        assert!(e.contains("radius"), "{e}");
    }
}
