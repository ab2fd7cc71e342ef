//! Seeded table-top scenes for tests, benchmarks and datasets: the pour task's table with 1 to
//! 6 objects of the tasks' classes, placed without overlap where Mybot-KSR's head camera sees
//! them, with seeded size, yaw and colour variation.

use rand::{RngExt, SeedableRng};

use crate::task::{Scene, SceneObject, ShapeSpec, Table};

/// The object classes and their nominal shape and colour: the tasks' objects (`tasks/*.toml`
/// place them at these sizes). The moving objects (the bottles, the bread, the toy, the
/// watering pot) are upright cylinders of 3.3 to 3.5 cm radius standing 22 cm, as the pour's
/// bottle is: Mybot-KSR's hand closes around a 6.6 cm cylinder, and its arm cannot hold an
/// object upright lower than about 0.13 m above its pelvis, so it takes an object on the table
/// above 0.15 m. The aimed objects stand 12 cm at most (the bowl 6, the dish 2), so that the
/// arm can carry a moving object over them.
pub const CLASSES: &[(&str, ShapeKind, [f64; 3], [f64; 3])] = &[
    // (class, kind, size (see ShapeKind), colour)
    (
        "red bottle",
        ShapeKind::Cylinder,
        [0.033, 0.22, 0.0],
        [0.80, 0.10, 0.10],
    ),
    (
        "yellow bottle",
        ShapeKind::Cylinder,
        [0.033, 0.22, 0.0],
        [0.90, 0.80, 0.10],
    ),
    (
        "mustard",
        ShapeKind::Box,
        [0.03, 0.045, 0.09],
        [0.95, 0.75, 0.05],
    ),
    (
        "bowl",
        ShapeKind::Cylinder,
        [0.075, 0.06, 0.0],
        [0.85, 0.85, 0.90],
    ),
    (
        "bread",
        ShapeKind::Cylinder,
        [0.033, 0.22, 0.0],
        [0.80, 0.60, 0.30],
    ),
    (
        "toy",
        ShapeKind::Cylinder,
        [0.033, 0.22, 0.0],
        [0.20, 0.40, 0.90],
    ),
    (
        "dish",
        ShapeKind::Cylinder,
        [0.10, 0.02, 0.0],
        [0.95, 0.95, 0.95],
    ),
    (
        "box",
        ShapeKind::Tray,
        [0.12, 0.10, 0.06],
        [0.60, 0.45, 0.30],
    ),
    (
        "toaster",
        ShapeKind::Box,
        [0.10, 0.07, 0.06],
        [0.70, 0.70, 0.72],
    ),
    (
        "watering pot",
        ShapeKind::Cylinder,
        [0.035, 0.22, 0.0],
        [0.20, 0.60, 0.30],
    ),
    (
        "flowerpot",
        ShapeKind::Cylinder,
        [0.075, 0.12, 0.0],
        [0.70, 0.35, 0.20],
    ),
];

/// A class's shape family; sizes are (radius, height) for cylinders, half extents for boxes,
/// (radius) for spheres.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ShapeKind {
    /// An upright cylinder.
    Cylinder,
    /// A box.
    Box,
    /// A sphere.
    Sphere,
    /// An open box: half extents, as a box's, its walls 6 mm thick.
    Tray,
}

/// The table all synthetic scenes share (the pour task's).
pub fn table() -> Table {
    Table {
        center: [0.55, 0.0, 0.68],
        half_extents: [0.25, 0.45, 0.02],
    }
}

/// A class's shape at `scale` times its nominal size, with its centre's height above the table
/// top and its footprint's radius (m).
fn shape_of(kind: ShapeKind, size: [f64; 3], scale: f64) -> (ShapeSpec, f64, f64) {
    match kind {
        ShapeKind::Cylinder => (
            ShapeSpec::Cylinder {
                radius: size[0] * scale,
                height: size[1] * scale,
            },
            size[1] * scale / 2.0,
            size[0] * scale,
        ),
        ShapeKind::Box | ShapeKind::Tray => {
            let h = [size[0] * scale, size[1] * scale, size[2] * scale];
            (
                if kind == ShapeKind::Tray {
                    ShapeSpec::Tray {
                        half_extents: h,
                        wall: 0.006,
                    }
                } else {
                    ShapeSpec::Box { half_extents: h }
                },
                h[2],
                (h[0] * h[0] + h[1] * h[1]).sqrt(),
            )
        }
        ShapeKind::Sphere => (
            ShapeSpec::Sphere {
                radius: size[0] * scale,
            },
            size[0] * scale,
            size[0] * scale,
        ),
    }
}

/// An object of `class` (one of [`CLASSES`]) at `scale` times its nominal size, in its nominal
/// colour, turned by `yaw` about the vertical, standing on `table` at (x, y); `None` for a
/// class that is not one of [`CLASSES`].
pub fn class_object(
    class: &str,
    name: &str,
    scale: f64,
    yaw: f64,
    (x, y): (f64, f64),
    t: &Table,
) -> Option<SceneObject> {
    let &(class, kind, size, color) = CLASSES.iter().find(|c| c.0 == class)?;
    let (shape, half_h, _) = shape_of(kind, size, scale);
    Some(SceneObject {
        name: name.into(),
        class: class.into(),
        shape,
        mass: 0.3,
        position: [x, y, t.center[2] + t.half_extents[2] + half_h],
        rpy: [0.0, 0.0, yaw],
        color,
        jitter: 0.0,
    })
}

/// How many spots an object drawn for a [`random_scene`] is tried at.
const PLACE_TRIES: usize = 50;

/// A scene of `n` objects drawn with `seed`.
pub fn random_scene(n: usize, seed: u64) -> Scene {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let t = table();
    let top = t.center[2] + t.half_extents[2];
    let mut objects: Vec<SceneObject> = Vec::new();
    let mut placed: Vec<(f64, f64, f64)> = Vec::new();
    // The classes and sizes first, then the widest placed first, each tried at PLACE_TRIES
    // spots (one that finds none is left out). Drawn and placed one by one, a class redrawn at
    // the first overlap, the wide objects had been rare in the CNN's training data: the box
    // was 1.5 % of its crops, a bottle 12 %.
    let mut drawn: Vec<_> = (0..n)
        .map(|_| {
            let (class, kind, size, color) = CLASSES[rng.random_range(0..CLASSES.len())];
            let scale = rng.random_range(0.85..1.15);
            (class, shape_of(kind, size, scale), color)
        })
        .collect();
    drawn.sort_by(|a, b| (b.1).2.total_cmp(&(a.1).2));
    for (class, (shape, half_h, r_foot), color) in drawn {
        let spot = (0..PLACE_TRIES)
            .map(|_| (rng.random_range(0.36..0.66), rng.random_range(-0.28..0.28)))
            .find(|&(x, y)| {
                placed.iter().all(|&(px, py, pr)| {
                    ((px - x).powi(2) + (py - y).powi(2)).sqrt() >= pr + r_foot + 0.03
                })
            });
        let Some((x, y)) = spot else {
            continue;
        };
        placed.push((x, y, r_foot));
        let tint = |c: f64, rng: &mut rand_chacha::ChaCha8Rng| {
            (c + rng.random_range(-0.05..0.05)).clamp(0.0, 1.0)
        };
        let color = [
            tint(color[0], &mut rng),
            tint(color[1], &mut rng),
            tint(color[2], &mut rng),
        ];
        objects.push(SceneObject {
            name: format!("object{}", objects.len()),
            class: class.into(),
            shape,
            mass: 0.3,
            position: [x, y, top + half_h],
            rpy: [
                0.0,
                0.0,
                rng.random_range(-std::f64::consts::PI..std::f64::consts::PI),
            ],
            color,
            jitter: 0.0,
        });
    }
    Scene {
        particles: Vec::new(),
        moves: Vec::new(),
        placement: None,
        table: Some(t),
        objects,
    }
}
