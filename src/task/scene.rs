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
    /// An open box (a box with no lid, a tray): a base and four walls `wall` thick, the outer
    /// half extents given.
    Tray {
        half_extents: [f64; 3],
        #[serde(default = "default_wall")]
        wall: f64,
    },
    /// A box with a slot in its top and a carriage in the slot on a sprung slide, as a
    /// toaster has: the outer half extents; the slot's half sizes along x and y; how far below
    /// the top the raised carriage sits (`depth`); how far it slides down (`travel`). Pushed
    /// down past `latch` it stays down, as a toaster's lever does; `latch` 0 springs back.
    Slotted {
        half_extents: [f64; 3],
        slot: [f64; 2],
        depth: f64,
        travel: f64,
        #[serde(default)]
        latch: f64,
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
    /// The experimenter's moves during the run (robustness scenarios: the bowl moved while the
    /// robot walks).
    #[serde(default)]
    pub moves: Vec<SceneMove>,
    /// Where the objects are placed, drawn from the run's seed: anywhere in an area of the table
    /// top, apart. Without it each object stands at its `position`, shifted by its `jitter`.
    #[serde(default)]
    pub placement: Option<Placement>,
}

/// Objects placed by the seed anywhere in an area of the table top, each at least `min_gap_m`
/// from every other (their footprints' circles apart), their heights as their `position`s give.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Placement {
    /// The area's corners, (x, y) low and high (m, world): where an object's centre may be.
    pub area: [[f64; 2]; 2],
    /// How far apart the objects' footprints stay (m).
    pub min_gap_m: f64,
}

/// How many draws placing one object may take before the placement is refused.
const PLACEMENT_DRAWS: usize = 10_000;

impl Placement {
    /// Each object's centre (x, y) drawn in the area from `rng`, in the scene's order, each
    /// one's footprint (a circle of `radii`) at least `min_gap_m` from those placed before it
    /// and, with a `table`, within the table top. The error says which object found no room.
    pub fn draw(
        &self,
        names: &[&str],
        radii: &[f64],
        table: Option<&Table>,
        rng: &mut impl rand::Rng,
    ) -> Result<Vec<[f64; 2]>, String> {
        use rand::RngExt;
        let [[x0, y0], [x1, y1]] = self.area;
        let mut placed: Vec<([f64; 2], f64)> = Vec::with_capacity(radii.len());
        for (name, &r) in names.iter().zip(radii) {
            // The area, within the table top by the object's radius.
            let (mut lo, mut hi) = ([x0, y0], [x1, y1]);
            if let Some(t) = table {
                for k in 0..2 {
                    lo[k] = lo[k].max(t.center[k] - t.half_extents[k] + r);
                    hi[k] = hi[k].min(t.center[k] + t.half_extents[k] - r);
                }
            }
            if lo[0] > hi[0] || lo[1] > hi[1] {
                return Err(format!(
                    "[scene.placement]: '{name}' ({r:.3} m across its footprint's radius) does \
                     not fit in the area on the table"
                ));
            }
            let spot = (0..PLACEMENT_DRAWS)
                .map(|_| {
                    [
                        rng.random_range(lo[0]..=hi[0]),
                        rng.random_range(lo[1]..=hi[1]),
                    ]
                })
                .find(|p| {
                    placed
                        .iter()
                        .all(|(q, rq)| (p[0] - q[0]).hypot(p[1] - q[1]) >= r + rq + self.min_gap_m)
                })
                .ok_or_else(|| {
                    format!(
                        "[scene.placement]: no room left for '{name}' {} m from the others in \
                         the area",
                        self.min_gap_m
                    )
                })?;
            placed.push((spot, r));
        }
        Ok(placed.into_iter().map(|(p, _)| p).collect())
    }

    fn validate(&self) -> Result<(), String> {
        let [[x0, y0], [x1, y1]] = self.area;
        let ok = [x0, y0, x1, y1]
            .iter()
            .all(|v| v.is_finite() && v.abs() <= 100.0)
            && x0 <= x1
            && y0 <= y1
            && self.min_gap_m.is_finite()
            && (0.0..=1.0).contains(&self.min_gap_m);
        if ok {
            Ok(())
        } else {
            Err(
                "[scene.placement] needs area = [[x0, y0], [x1, y1]] with x0 <= x1, y0 <= y1, \
                 finite, and min_gap_m within [0, 1] m"
                    .into(),
            )
        }
    }
}

/// An object the experimenter moves during a run: at `at_s` it is shifted by `by`, with the
/// particles inside it. (A teleport, not a push: see docs/simulated.md.) An
/// object a hand holds then is not moved.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct SceneMove {
    /// The object's name.
    pub object: String,
    /// When (s of simulated time).
    pub at_s: f64,
    /// By how much (m, world frame).
    pub by: [f64; 3],
}

impl Scene {
    /// Checks sizes, masses and names.
    pub fn validate(&self) -> Result<(), String> {
        const MAX_SIZE_M: f64 = 10.0;
        const MAX_MASS_KG: f64 = 10_000.0;
        const MAX_REACH_M: f64 = 100.0;
        const MAX_PARTICLES: u32 = 10_000;
        let finite = |v: &[f64]| v.iter().all(|x| x.is_finite());
        if let Some(t) = &self.table
            && (!finite(&t.center)
                || !t
                    .half_extents
                    .iter()
                    .all(|&h| h.is_finite() && h > 0.0 && h <= MAX_SIZE_M))
        {
            return Err(format!(
                "[scene.table] needs a finite center and half_extents within (0, {MAX_SIZE_M}] m"
            ));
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
                ShapeSpec::Tray { half_extents, wall } => {
                    if !half_extents.iter().all(|h| *wall < *h) {
                        return Err(format!(
                            "scene object '{}': the wall ({wall} m) must be thinner than each \
                             half extent",
                            o.name
                        ));
                    }
                    half_extents.iter().copied().chain([*wall]).collect()
                }
                ShapeSpec::Slotted {
                    half_extents: h,
                    slot,
                    depth,
                    travel,
                    latch,
                } => {
                    // The slot inside the box's top, with a wall of at least 5 mm round it, and
                    // the carriage's slide and a base of at least 1 cm below it.
                    if !(slot[0] + 0.005 <= h[0]
                        && slot[1] + 0.005 <= h[1]
                        && depth + travel + 0.02 <= 2.0 * h[2]
                        && latch.is_finite()
                        && (0.0..=*travel).contains(latch))
                    {
                        return Err(format!(
                            "scene object '{}': the slot ({}, {}) must fit in the top with 5 mm \
                             of wall, depth + travel + 2 cm within the height, and the latch \
                             within [0, travel]",
                            o.name, slot[0], slot[1]
                        ));
                    }
                    h.iter()
                        .copied()
                        .chain(*slot)
                        .chain([*depth, *travel])
                        .collect()
                }
            };
            if !sizes
                .iter()
                .all(|&s| s.is_finite() && s > 0.0 && s <= MAX_SIZE_M)
            {
                return Err(format!(
                    "scene object '{}': sizes must be positive, at most {MAX_SIZE_M} m",
                    o.name
                ));
            }
            if !(o.mass.is_finite() && o.mass > 0.0 && o.mass <= MAX_MASS_KG) {
                return Err(format!(
                    "scene object '{}': mass {} must be positive, at most {MAX_MASS_KG} kg",
                    o.name, o.mass
                ));
            }
            if !(finite(&o.position)
                && o.position.iter().all(|p| p.abs() <= MAX_REACH_M)
                && finite(&o.rpy)
                && o.jitter >= 0.0
                && o.jitter < 1.0)
            {
                return Err(format!(
                    "scene object '{}': position must be finite and within {MAX_REACH_M} m, rpy \
                     finite, jitter within [0, 1) m",
                    o.name
                ));
            }
            if !o
                .color
                .iter()
                .all(|c| c.is_finite() && (0.0..=1.0).contains(c))
            {
                return Err(format!(
                    "scene object '{}': color {:?}: red, green and blue each in [0, 1]",
                    o.name, o.color
                ));
            }
        }
        if let Some(p) = &self.placement {
            p.validate()?;
        } else {
            self.check_overlaps()?;
        }
        for m in &self.moves {
            if !self.objects.iter().any(|o| o.name == m.object) {
                return Err(format!(
                    "[[scene.moves]]: there is no scene object '{}' to move",
                    m.object
                ));
            }
            let far = m.by.iter().map(|v| v * v).sum::<f64>().sqrt();
            if !(m.at_s.is_finite() && m.at_s >= 0.0 && finite(&m.by) && far <= 2.0) {
                return Err(format!(
                    "[[scene.moves]] of '{}': at_s must be finite and >= 0, by finite and at \
                     most 2 m",
                    m.object
                ));
            }
        }
        self.check_moves()?;
        for f in &self.particles {
            let positive = |v: f64| v.is_finite() && v > 0.0;
            if !((1..=MAX_PARTICLES).contains(&f.count) && positive(f.radius) && positive(f.mass)) {
                return Err(format!(
                    "[[scene.particles]] in '{}': count (1 to {MAX_PARTICLES}), radius and mass \
                     must be positive",
                    f.inside
                ));
            }
            f.start_in(self)?;
        }
        Ok(())
    }
}

impl ShapeSpec {
    /// The radius and height of the upright cylinder around the shape.
    pub fn extent(&self) -> (f64, f64) {
        match self.outer() {
            ShapeSpec::Box {
                half_extents: [x, y, z],
            } => (x.hypot(y), 2.0 * z),
            ShapeSpec::Cylinder { radius, height } => (radius, height),
            ShapeSpec::Sphere { radius } => (radius, 2.0 * radius),
            _ => unreachable!("outer() is a box, a cylinder or a sphere"),
        }
    }

    /// The closed shape the object fills from outside: a container's cylinder, a tray's or a
    /// slotted box's box; the shape itself for the others.
    pub fn outer(&self) -> ShapeSpec {
        match *self {
            ShapeSpec::Container { radius, height, .. } => ShapeSpec::Cylinder { radius, height },
            ShapeSpec::Tray { half_extents, .. } | ShapeSpec::Slotted { half_extents, .. } => {
                ShapeSpec::Box { half_extents }
            }
            ref s => s.clone(),
        }
    }

    /// Where something put inside the object may rest, in its frame (its centre at the
    /// origin, z up): the inner box of an open container, as (min, max) corners; `None` for a
    /// solid. A slotted box's is its slot, from the carriage at its lowest up to the top.
    pub fn hollow(&self) -> Option<([f64; 3], [f64; 3])> {
        match *self {
            ShapeSpec::Container {
                radius,
                height,
                wall,
            } => {
                let r = radius - wall;
                Some(([-r, -r, -height / 2.0 + wall], [r, r, height / 2.0]))
            }
            ShapeSpec::Tray {
                half_extents: h,
                wall,
            } => Some((
                [-h[0] + wall, -h[1] + wall, -h[2] + wall],
                [h[0] - wall, h[1] - wall, h[2]],
            )),
            ShapeSpec::Slotted {
                half_extents: h,
                slot,
                depth,
                travel,
                ..
            } => Some((
                [-slot[0], -slot[1], h[2] - depth - travel],
                [slot[0], slot[1], h[2]],
            )),
            _ => None,
        }
    }
}

/// An object's footprint for the overlap check: a circle (cylinders, containers, spheres, and
/// anything turned out of axis) or an axis-aligned rectangle (an unturned box), with its
/// vertical extent.
enum Footprint {
    Circle { r: f64 },
    Rect { hx: f64, hy: f64 },
}

impl SceneObject {
    /// The radius of the circle its footprint stands in (m).
    pub fn footprint_radius(&self) -> f64 {
        match self.footprint().0 {
            Footprint::Circle { r } => r,
            Footprint::Rect { hx, hy } => hx.hypot(hy),
        }
    }

    /// Its footprint and its vertical extent (bottom, top), where it is placed (before jitter).
    fn footprint(&self) -> (Footprint, f64, f64) {
        let z = self.position[2];
        let turned = self.rpy.iter().any(|a| a.abs() > 1e-9);
        let (f, h) = match self.shape.outer() {
            ShapeSpec::Box {
                half_extents: [x, y, hz],
            } if !turned => (Footprint::Rect { hx: x, hy: y }, hz),
            ShapeSpec::Box { half_extents } => {
                let r = half_extents.iter().map(|v| v * v).sum::<f64>().sqrt();
                (Footprint::Circle { r }, r)
            }
            ShapeSpec::Cylinder { radius, height }
            | ShapeSpec::Container { radius, height, .. } => {
                if turned {
                    let r = radius.hypot(height / 2.0);
                    (Footprint::Circle { r }, r)
                } else {
                    (Footprint::Circle { r: radius }, height / 2.0)
                }
            }
            ShapeSpec::Sphere { radius } => (Footprint::Circle { r: radius }, radius),
            _ => unreachable!("outer() is a box, a cylinder or a sphere"),
        };
        (f, z - h, z + h)
    }
}

/// Objects closer than this count as overlapping (m): a millimetre of contact is a placement,
/// not an overlap.
const OVERLAP_M: f64 = 1e-3;

impl Scene {
    /// Refuses a move that puts its object into another, where the objects were placed
    /// (moves in time order, each from where the earlier ones left it): a teleport into an
    /// object would shove that one away, which is not what a moved object stands for.
    fn check_moves(&self) -> Result<(), String> {
        let mut order: Vec<&SceneMove> = self.moves.iter().collect();
        order.sort_by(|a, b| a.at_s.total_cmp(&b.at_s));
        let mut moved = self.clone();
        for m in order {
            if let Some(o) = moved.objects.iter_mut().find(|o| o.name == m.object) {
                for (p, d) in o.position.iter_mut().zip(m.by) {
                    *p += d;
                }
            }
            moved.check_overlaps().map_err(|e| {
                format!(
                    "[[scene.moves]] of '{}' at {} s by ({}, {}, {}) m: {e}",
                    m.object, m.at_s, m.by[0], m.by[1], m.by[2]
                )
            })?;
        }
        Ok(())
    }

    /// Refuses two objects placed into each other (at their stated positions, before jitter).
    fn check_overlaps(&self) -> Result<(), String> {
        for (i, a) in self.objects.iter().enumerate() {
            for b in &self.objects[..i] {
                let (fa, a0, a1) = a.footprint();
                let (fb, b0, b1) = b.footprint();
                if a0.max(b0) >= a1.min(b1) - OVERLAP_M {
                    continue;
                }
                let dx = a.position[0] - b.position[0];
                let dy = a.position[1] - b.position[1];
                // How far the footprints reach into each other (> 0: they overlap).
                let depth = match (fa, fb) {
                    (Footprint::Circle { r: ra }, Footprint::Circle { r: rb }) => {
                        ra + rb - dx.hypot(dy)
                    }
                    (Footprint::Rect { hx: ax, hy: ay }, Footprint::Rect { hx: bx, hy: by }) => {
                        (ax + bx - dx.abs()).min(ay + by - dy.abs())
                    }
                    (Footprint::Circle { r }, Footprint::Rect { hx, hy })
                    | (Footprint::Rect { hx, hy }, Footprint::Circle { r }) => {
                        let ex = (dx.abs() - hx).max(0.0);
                        let ey = (dy.abs() - hy).max(0.0);
                        r - ex.hypot(ey)
                    }
                };
                if depth > OVERLAP_M {
                    return Err(format!(
                        "scene objects '{}' and '{}' overlap: placed at ({:.3}, {:.3}, {:.3}) and \
                         ({:.3}, {:.3}, {:.3}), they reach {:.1} cm into each other",
                        b.name,
                        a.name,
                        b.position[0],
                        b.position[1],
                        b.position[2],
                        a.position[0],
                        a.position[1],
                        a.position[2],
                        depth * 100.0
                    ));
                }
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Objects placed into each other are refused, naming both; side by side, or one on top of
    /// the other, they are not.
    #[test]
    fn overlapping_objects_are_refused() {
        let mut s = scene(BOTTLE, 30);
        let mut other = s.objects[0].clone();
        other.name = "mustard".into();
        other.shape = ShapeSpec::Box {
            half_extents: [0.03, 0.045, 0.09],
        };
        other.position = [0.45, 0.0, 0.8];
        s.objects.push(other);
        let e = s.validate().unwrap_err();
        assert!(
            e.contains("'bottle' and 'mustard' overlap") && e.contains("1.3 cm"),
            "{e}"
        );
        // Side by side: 0.033 + 0.03 apart and more.
        s.objects[1].position = [0.4 + 0.033 + 0.03 + 0.002, 0.0, 0.8];
        s.validate().unwrap();
        // On top of it.
        s.objects[1].position = [0.4, 0.0, 0.8 + 0.11 + 0.09 + 0.002];
        s.validate().unwrap();
    }

    /// A move that puts its object into another is refused, naming the move and both objects;
    /// one that stops short passes, and a later move back out of the way counts from there.
    #[test]
    fn a_move_into_another_object_is_refused() {
        let mut s = scene(BOTTLE, 30);
        let mut other = s.objects[0].clone();
        other.name = "bowl".into();
        other.position = [0.55, 0.0, 0.8];
        s.objects.push(other);
        let step = |at_s: f64, dx: f64| SceneMove {
            object: "bowl".into(),
            at_s,
            by: [dx, 0.0, 0.0],
        };
        s.moves = vec![step(10.0, -0.1)];
        let e = s.validate().unwrap_err();
        assert!(
            e.contains("[[scene.moves]] of 'bowl' at 10 s")
                && e.contains("'bottle' and 'bowl' overlap"),
            "{e}"
        );
        s.moves = vec![step(10.0, -0.08)];
        s.validate().unwrap();
        // The second move counts from where the first left the bowl.
        s.moves = vec![step(12.0, -0.04), step(10.0, 0.05)];
        s.validate().unwrap();
        s.moves = vec![step(12.0, -0.04), step(10.0, -0.05)];
        assert!(s.validate().unwrap_err().contains("at 12 s"));
    }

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
            moves: Vec::new(),
            placement: None,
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
