//! Collision checking: the planning scene (boxes, spheres, cylinders, meshes in the world),
//! robot links against it through parry (`shapes`), and the sphere model of an arm against
//! boxes (`spheres`, the benchmark's checker).

pub mod scene;
pub mod shapes;
pub mod spheres;
