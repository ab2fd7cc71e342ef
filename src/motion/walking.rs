//! Walking pattern generation for the approach behaviour (iOA section 3.2, "a modifiable
//! walking pattern generator"): footsteps towards a target, the centre of mass by ZMP preview
//! control of the linear inverted pendulum (Kajita, Kanehiro, Kaneko, Fujiwara, Harada, Yokoi
//! and Hirukawa, "Biped walking pattern generation by using preview control of zero-moment
//! point", ICRA 2003; gains after Katayama et al. 1985), and swing-foot trajectories. Step length
//! and period can be changed while walking: steps not yet begun are planned again.
//!
//! The footsteps go to a goal stance (x, y, heading) on the floor: turning in place to face the
//! goal, walking to it, and turning to the goal's heading (each step turning at most
//! [`Gait::max_turn`]); a goal within a short step is stepped to directly, and a goal a little
//! behind (within [`BACKWARD_MAX_M`]) is walked to backwards. The preview control is per world
//! axis, so a turn needs nothing of it but the turned soles' centres in the ZMP reference.
//!
//! The cart-table model, per horizontal axis, sampled every dt:
//!   x(k+1) = A x(k) + B u(k),  x = (c, c', c''),  u = c''' (jerk),
//!   p(k)   = C x(k) = c - (z_c / g) c''   (the ZMP).

use nalgebra::{Matrix3, Matrix4, RowVector4, Vector3, Vector4};

/// A gait change applies to the steps whose weight shift begins at least this long after it (s).
pub const CHANGE_DELAY_S: f64 = 1.0;

/// A goal behind the robot closer than this is walked to backwards rather than turned to (m).
pub const BACKWARD_MAX_M: f64 = 0.6;

/// A goal closer than this is stepped to directly, sideways if need be (m).
pub const SHORT_STEP_M: f64 = 0.06;

/// Gravity (m/s^2).
pub const G: f64 = 9.81;

/// The preview controller's gains.
#[derive(Debug, Clone)]
pub struct PreviewGains {
    /// dt (s).
    pub dt: f64,
    /// CoM height (m).
    pub zc: f64,
    a: Matrix3<f64>,
    b: Vector3<f64>,
    c: nalgebra::RowVector3<f64>,
    /// Integral gain G_i.
    pub gi: f64,
    /// State gain G_x.
    pub gx: nalgebra::RowVector3<f64>,
    /// Preview gains G_p(j), j = 1..N.
    pub gp: Vec<f64>,
}

impl PreviewGains {
    /// Gains for a CoM height `zc`, period `dt`, `preview` seconds of preview, error weight
    /// `qe` and input weight `r` (Kajita 2003 uses Qe = 1, R = 1e-6).
    pub fn new(zc: f64, dt: f64, preview: f64, qe: f64, r: f64) -> Self {
        let a = Matrix3::new(1.0, dt, dt * dt / 2.0, 0.0, 1.0, dt, 0.0, 0.0, 1.0);
        let b = Vector3::new(dt.powi(3) / 6.0, dt * dt / 2.0, dt);
        let c = nalgebra::RowVector3::new(1.0, 0.0, -zc / G);
        // Augmented with the integrated ZMP error: state (e_sum, dx).
        let ca = c * a;
        let cb = (c * b)[0];
        let mut at = Matrix4::zeros();
        at[(0, 0)] = 1.0;
        for j in 0..3 {
            at[(0, j + 1)] = ca[j];
            for i in 0..3 {
                at[(i + 1, j + 1)] = a[(i, j)];
            }
        }
        let bt = Vector4::new(cb, b[0], b[1], b[2]);
        let mut q = Matrix4::zeros();
        q[(0, 0)] = qe;
        // The discrete algebraic Riccati equation, by iteration to a fixed point.
        let mut p = q;
        for _ in 0..10_000 {
            let s = r + (bt.transpose() * p * bt)[0];
            let next = at.transpose() * p * at
                - at.transpose() * p * bt * (bt.transpose() * p * at) / s
                + q;
            let done = (next - p).norm() < 1e-12 * p.norm().max(1.0);
            p = next;
            if done {
                break;
            }
        }
        let s = r + (bt.transpose() * p * bt)[0];
        let k: RowVector4<f64> = (bt.transpose() * p * at) / s;
        let gi = k[0];
        let gx = nalgebra::RowVector3::new(k[1], k[2], k[3]);
        let ac = at - bt * k;
        let n = (preview / dt).round() as usize;
        let i1 = Vector4::new(1.0, 0.0, 0.0, 0.0);
        let mut x = -ac.transpose() * p * i1;
        let mut gp = vec![-gi];
        for _ in 1..n {
            gp.push((bt.transpose() * x)[0] / s);
            x = ac.transpose() * x;
        }
        Self {
            dt,
            zc,
            a,
            b,
            c,
            gi,
            gx,
            gp,
        }
    }

    /// Preview samples.
    pub fn horizon(&self) -> usize {
        self.gp.len()
    }
}

/// One axis of the preview controller.
#[derive(Debug, Clone, Copy, Default)]
struct Axis {
    x: Vector3<f64>,
    e_sum: f64,
}

impl Axis {
    fn step(&mut self, g: &PreviewGains, zmp_ref: &[f64]) -> f64 {
        let p = (g.c * self.x)[0];
        self.e_sum += p - zmp_ref[0];
        let mut u = -g.gi * self.e_sum - (g.gx * self.x)[0];
        for (j, gp) in g.gp.iter().enumerate() {
            let r = zmp_ref
                .get(j + 1)
                .or(zmp_ref.last())
                .copied()
                .unwrap_or(0.0);
            u -= gp * r;
        }
        self.x = g.a * self.x + g.b * u;
        p
    }
}

/// Walking parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Gait {
    /// Longest step (m): the distance between successive footprints of opposite feet along
    /// the walking direction.
    pub step_length: f64,
    /// Duration of one step (s): single support plus double support.
    pub period: f64,
    /// Fraction of the period in double support.
    pub double_support: f64,
    /// Lateral distance of each foot from the walking line (m).
    pub half_width: f64,
    /// Swing-foot lift (m).
    pub step_height: f64,
    /// The most one step turns the walking direction (rad).
    pub max_turn: f64,
}

impl Default for Gait {
    fn default() -> Self {
        Self {
            step_length: 0.2,
            period: 0.8,
            double_support: 0.2,
            half_width: 0.09,
            step_height: 0.04,
            max_turn: 0.3,
        }
    }
}

/// A foot.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Foot {
    /// The left foot (+y).
    Left,
    /// The right foot (-y).
    Right,
}

impl Foot {
    /// +1 for the left foot, -1 for the right: the side of the walking line it stands on.
    pub fn side(self) -> f64 {
        match self {
            Foot::Left => 1.0,
            Foot::Right => -1.0,
        }
    }

    /// The other foot.
    pub fn other(self) -> Self {
        match self {
            Foot::Left => Foot::Right,
            Foot::Right => Foot::Left,
        }
    }
}

/// How far from the straight line to the target the approach's goal may face (rad): a
/// quarter turn either way, enough to face any edge of a table from its side.
pub const HEADING_SPAN: f64 = std::f64::consts::FRAC_PI_2;

/// The step between the headings the approach's goal is looked for at (rad, 15 degrees).
pub const HEADING_STEP: f64 = std::f64::consts::PI / 12.0;

/// Where the robot stands on the floor: the point between its ankles and its heading.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Stance {
    /// x (m).
    pub x: f64,
    /// y (m).
    pub y: f64,
    /// Heading about the vertical, from +x (rad).
    pub yaw: f64,
}

impl Stance {
    /// Standing at (x, y) facing `yaw`.
    pub fn new(x: f64, y: f64, yaw: f64) -> Self {
        Self { x, y, yaw }
    }

    /// The ankle of `foot` in this stance, `half_width` off the walking line.
    fn foot(&self, foot: Foot, half_width: f64) -> (f64, f64) {
        let o = foot.side() * half_width;
        (self.x - o * self.yaw.sin(), self.y + o * self.yaw.cos())
    }

    fn same(&self, o: &Stance) -> bool {
        (self.x - o.x).abs() < 1e-9
            && (self.y - o.y).abs() < 1e-9
            && wrap(self.yaw - o.yaw).abs() < 1e-9
    }
}

impl Stance {
    /// The stance from which a point `target` (x, y on the floor) lies `reach` ahead and to the
    /// side (forward, left; m) of the robot, facing the target from `self` (where the robot
    /// stands now): the approach behaviour's goal, "the area in which the target object is
    /// close enough to grasp" (iOA section 3.2).
    pub fn to_reach(&self, target: [f64; 2], reach: [f64; 2]) -> Stance {
        Stance::placed(
            target,
            reach,
            (target[1] - self.y).atan2(target[0] - self.x),
        )
    }

    /// The approach's goal around a table: of the stances that put `target` `reach` ahead and
    /// to the side, facing headings within [`HEADING_SPAN`] of the straight line from here to
    /// the target (in [`HEADING_STEP`]s), each backed off the `table` as [`Self::clear_of`]
    /// does, the one that leaves the target nearest where `reach` puts it; of those within a
    /// centimetre of it, the one turned least from the straight line. Walking straight at a
    /// target across a table's corner would back the robot off along the diagonal until the
    /// target is out of reach; a heading square to the table's edge stands it close.
    pub fn to_reach_clear_of(
        &self,
        target: [f64; 2],
        reach: [f64; 2],
        table: &[[f64; 2]],
        half_width: f64,
        clearance: f64,
    ) -> Stance {
        let straight = (target[1] - self.y).atan2(target[0] - self.x);
        let n = (HEADING_SPAN / HEADING_STEP).round() as i32;
        let candidates: Vec<(f64, f64, Stance)> = (-n..=n)
            .map(|k| {
                let turn = f64::from(k) * HEADING_STEP;
                let s = Stance::placed(target, reach, straight + turn)
                    .clear_of(table, half_width, clearance);
                let l = s.local(target);
                let off = (l[0] - reach[0]).hypot(l[1] - reach[1]);
                (off, turn.abs(), s)
            })
            .collect();
        let best = candidates.iter().map(|c| c.0).fold(f64::INFINITY, f64::min);
        candidates
            .iter()
            .filter(|c| c.0 <= best + 0.01)
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .map(|c| c.2)
            .unwrap_or_else(|| self.to_reach(target, reach))
    }

    /// The stance facing `yaw` from which `target` lies `reach` ahead and to the side.
    fn placed(target: [f64; 2], reach: [f64; 2], yaw: f64) -> Stance {
        let (c, s) = (yaw.cos(), yaw.sin());
        Stance::new(
            target[0] - c * reach[0] + s * reach[1],
            target[1] - s * reach[0] - c * reach[1],
            yaw,
        )
    }

    /// This stance moved back along its heading until none of `obstacle` (world x, y: points on
    /// a table top, say) within `half_width` to either side lies less than `clearance` ahead.
    /// A stance on the table (points behind it as well as ahead) is moved back off it: the
    /// table is what lies ahead once the robot stands.
    pub fn clear_of(&self, obstacle: &[[f64; 2]], half_width: f64, clearance: f64) -> Stance {
        let nearest = obstacle
            .iter()
            .map(|&p| self.local(p))
            .filter(|l| l[1].abs() <= half_width)
            .map(|l| l[0])
            .fold(f64::INFINITY, f64::min);
        if nearest >= clearance {
            return *self;
        }
        let back = clearance - nearest;
        Stance::new(
            self.x - back * self.yaw.cos(),
            self.y - back * self.yaw.sin(),
            self.yaw,
        )
    }

    /// The point `p` (world x, y) in this stance's frame: ahead, to the left.
    pub fn local(&self, p: [f64; 2]) -> [f64; 2] {
        let (dx, dy) = (p[0] - self.x, p[1] - self.y);
        let (c, s) = (self.yaw.cos(), self.yaw.sin());
        [c * dx + s * dy, -s * dx + c * dy]
    }

    /// The point `p` (world x, y) carried with the robot as it walks from this stance to `to`:
    /// where it is in the world once the robot stands at `to`, held where it is relative to
    /// the body.
    pub fn carried_to(&self, to: &Stance, p: [f64; 2]) -> [f64; 2] {
        let [ahead, left] = self.local(p);
        let (c, s) = (to.yaw.cos(), to.yaw.sin());
        [to.x + c * ahead - s * left, to.y + s * ahead + c * left]
    }

    /// `other` (a stance in the world) in this stance's frame.
    pub fn relative(&self, other: &Stance) -> Stance {
        let [x, y] = self.local([other.x, other.y]);
        Stance::new(x, y, wrap(other.yaw - self.yaw))
    }
}

/// The distance (m) from the point `p` to the segment from `a` to `b` on the floor.
pub fn distance_to_segment(p: [f64; 2], a: [f64; 2], b: [f64; 2]) -> f64 {
    let (ab, ap) = ([b[0] - a[0], b[1] - a[1]], [p[0] - a[0], p[1] - a[1]]);
    let along = ((ap[0] * ab[0] + ap[1] * ab[1]) / (ab[0] * ab[0] + ab[1] * ab[1]).max(1e-12))
        .clamp(0.0, 1.0);
    (ap[0] - along * ab[0]).hypot(ap[1] - along * ab[1])
}

/// An angle wrapped into (-pi, pi].
pub fn wrap(a: f64) -> f64 {
    let t = std::f64::consts::TAU;
    let w = a - t * (a / t).round();
    if w <= -std::f64::consts::PI { w + t } else { w }
}

/// A footprint: where a foot stands (x, y of the ankle, its heading), from when.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Footprint {
    /// Which foot.
    pub foot: Foot,
    /// Ankle position on the floor (m).
    pub x: f64,
    /// Lateral position (m).
    pub y: f64,
    /// The foot's heading about the vertical (rad).
    pub yaw: f64,
    /// When the foot lands (s).
    pub t_land: f64,
    /// The step's period (s): it lifts off `period` before landing, less its double support.
    pub period: f64,
    /// Its double support (s), before lift-off.
    pub double_support: f64,
}

/// One sample of a walk.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct WalkSample {
    /// Time (s).
    pub t: f64,
    /// CoM position (x, y) and height.
    pub com: [f64; 3],
    /// CoM acceleration (x, y).
    pub com_acc: [f64; 2],
    /// ZMP of the cart-table model (x, y).
    pub zmp: [f64; 2],
    /// ZMP reference (x, y).
    pub zmp_ref: [f64; 2],
    /// Left and right ankle positions (x, y, z).
    pub feet: [[f64; 3]; 2],
    /// Left and right feet's headings (rad).
    pub feet_yaw: [f64; 2],
    /// Which feet are on the floor.
    pub support: [bool; 2],
}

/// Why a walk cannot be planned.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum WalkError {
    /// A parameter out of its range.
    #[error("{0}")]
    Parameter(String),
}

/// Half the foot's length and width, and the ankle's offset in it (m): Mybot-KSR's soles.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sole {
    /// Half length along x.
    pub half_length: f64,
    /// Half width along y.
    pub half_width: f64,
    /// The sole centre's x offset from the ankle.
    pub x_offset: f64,
}

impl Default for Sole {
    fn default() -> Self {
        Self {
            half_length: 0.11,
            half_width: 0.055,
            x_offset: 0.03,
        }
    }
}

/// The walking pattern generator: footsteps planned towards a goal stance, the ZMP reference
/// through them, the CoM by preview control.
pub struct WalkingPattern {
    gains: PreviewGains,
    gait: Gait,
    sole: Sole,
    goal: Stance,
    /// Footprints so far and planned; the first two are the initial stance.
    pub steps: Vec<Footprint>,
    ax: [Axis; 2],
    t: f64,
    /// Every sample so far.
    pub samples: Vec<WalkSample>,
}

impl WalkingPattern {
    /// A walk from standing (feet side by side at x = 0) to stand at `target_x`, with the CoM
    /// at height `zc`, sampled every `dt`.
    pub fn new(target_x: f64, gait: Gait, zc: f64, dt: f64) -> Result<Self, WalkError> {
        Self::to(Stance::new(target_x, 0.0, 0.0), gait, zc, dt)
    }

    /// A walk from standing at the origin facing +x to stand at `goal`, turning as it needs.
    pub fn to(goal: Stance, gait: Gait, zc: f64, dt: f64) -> Result<Self, WalkError> {
        check_gait(&gait)?;
        let d = goal.x.hypot(goal.y);
        if !(d.is_finite() && d <= 20.0 && goal.yaw.is_finite()) {
            return Err(WalkError::Parameter(format!(
                "goal ({}, {}) m, heading {} rad: allowed within 20 m, finite",
                goal.x, goal.y, goal.yaw
            )));
        }
        let goal = Stance::new(goal.x, goal.y, wrap(goal.yaw));
        let gains = PreviewGains::new(zc, dt, 1.6, 1.0, 1e-6);
        let mut w = Self {
            gains,
            gait,
            sole: Sole::default(),
            goal,
            steps: Vec::new(),
            ax: [Axis::default(); 2],
            t: 0.0,
            samples: Vec::new(),
        };
        let sx = w.sole.x_offset;
        // The CoM starts over the middle of the soles.
        w.ax[0].x[0] = sx;
        let ds = gait.double_support * gait.period;
        for (foot, y) in [
            (Foot::Left, gait.half_width),
            (Foot::Right, -gait.half_width),
        ] {
            w.steps.push(Footprint {
                foot,
                x: 0.0,
                y,
                yaw: 0.0,
                t_land: -1.0,
                period: gait.period,
                double_support: ds,
            });
        }
        // Stand one preview horizon before the first weight shift, so that the controller
        // starts from rest rather than lurching towards a reference change it sees at once.
        w.plan_from(1.6);
        Ok(w)
    }

    /// Changes step length and period from the next step that has not begun.
    pub fn set_gait(&mut self, gait: Gait) -> Result<(), WalkError> {
        check_gait(&gait)?;
        self.gait = gait;
        // Keep the steps already begun (landed, or lifted off: landing within a period).
        let now = self.t;
        // Steps whose weight shift begins within CHANGE_DELAY_S keep their plan: a sudden
        // change of the ZMP reference that close ahead would make the preview controller lurch
        // (the ZMP then leaves the support polygon).
        let keep = self
            .steps
            .iter()
            .position(|s| s.t_land - s.period > now + CHANGE_DELAY_S)
            .unwrap_or(self.steps.len());
        self.steps.truncate(keep.max(2));
        // The first new step's weight shift (at `from`) begins no sooner than the delay either:
        // standing before the first step, there is no step begun to wait for.
        let from = self
            .steps
            .last()
            .map_or(now, |s| s.t_land)
            .max(now + CHANGE_DELAY_S);
        self.plan_from(from);
        Ok(())
    }

    /// Plans footsteps from the last one to the goal, the first landing one period after
    /// `t0`, ending with both feet side by side at the goal.
    fn plan_from(&mut self, t0: f64) {
        let g = self.gait;
        let mut t = t0;
        // A walk within 20 m ends long before this many steps; the bound only guards the loop.
        for _ in 0..10_000 {
            let n = self.steps.len();
            let (last, prev) = (self.steps[n - 1], self.steps[n - 2]);
            let here = self.line_of(&last);
            if here.same(&self.goal) && self.line_of(&prev).same(&self.goal) {
                break;
            }
            let next = next_stance(&here, &self.goal, &g);
            let foot = last.foot.other();
            let (x, y) = next.foot(foot, g.half_width);
            t += g.period;
            self.steps.push(Footprint {
                foot,
                x,
                y,
                yaw: next.yaw,
                t_land: t,
                period: g.period,
                double_support: g.double_support * g.period,
            });
        }
    }

    /// The point of the walking line a footprint stands beside, with its heading.
    fn line_of(&self, f: &Footprint) -> Stance {
        let o = f.foot.side() * self.gait.half_width;
        Stance::new(f.x + o * f.yaw.sin(), f.y - o * f.yaw.cos(), f.yaw)
    }

    /// The goal stance.
    pub fn goal(&self) -> Stance {
        self.goal
    }

    /// The centre of a footprint's sole on the floor.
    fn sole_centre(&self, f: &Footprint) -> [f64; 2] {
        let sx = self.sole.x_offset;
        [f.x + sx * f.yaw.cos(), f.y + sx * f.yaw.sin()]
    }

    /// When the walk ends: the last landing plus time for the CoM to settle (s).
    pub fn end_time(&self) -> f64 {
        self.steps.last().map_or(0.0, |s| s.t_land.max(0.0)) + 1.5
    }

    /// The ZMP reference at time t: the stance foot's sole centre in single support, moving
    /// linearly from the old to the new stance foot during double support.
    pub fn zmp_ref(&self, t: f64) -> [f64; 2] {
        let centre = |f: &Footprint| self.sole_centre(f);
        let mid = |a: &Footprint, b: &Footprint| {
            let (ca, cb) = (centre(a), centre(b));
            [(ca[0] + cb[0]) / 2.0, (ca[1] + cb[1]) / 2.0]
        };
        // Steps from index 2 are the moving ones: step k shifts its weight during
        // (t_land - period, t_land - period + ds), swings until t_land, and shares the weight
        // with the next during that one's shift.
        let moving = &self.steps[2..];
        if moving.is_empty() || t < moving[0].t_land - moving[0].period {
            return mid(&self.steps[0], &self.steps[1]);
        }
        for (k, s) in moving.iter().enumerate() {
            let i = k + 2;
            let stance = &self.steps[i - 1];
            let lift = s.t_land - s.period;
            let ds = s.double_support;
            if t < lift {
                continue;
            }
            // Before the first lift-off the weight shifts from between the feet.
            if t < lift + ds && k == 0 {
                let u = (t - lift) / ds;
                let a = mid(&self.steps[0], &self.steps[1]);
                let b = centre(stance);
                return [a[0] + (b[0] - a[0]) * u, a[1] + (b[1] - a[1]) * u];
            }
            if t < s.t_land {
                return centre(stance);
            }
            let next = moving
                .get(k + 1)
                .map(|n| (n.t_land - n.period, n.double_support));
            match next {
                Some((nl, nds)) if t < nl + nds => {
                    // Double support: from the old stance to the foot just landed.
                    let u = ((t - s.t_land) / (nl + nds - s.t_land)).clamp(0.0, 1.0);
                    let a = centre(stance);
                    let b = centre(s);
                    return [a[0] + (b[0] - a[0]) * u, a[1] + (b[1] - a[1]) * u];
                }
                Some(_) => continue,
                None => {
                    // The last step: to between the feet over one double support.
                    let u = ((t - s.t_land) / ds.max(1e-9)).clamp(0.0, 1.0);
                    let a = centre(stance);
                    let b = mid(stance, s);
                    return [a[0] + (b[0] - a[0]) * u, a[1] + (b[1] - a[1]) * u];
                }
            }
        }
        let n = self.steps.len();
        mid(&self.steps[n - 2], &self.steps[n - 1])
    }

    /// Where each ankle is at time t (swing: a cycloid forward, a sine lift), each foot's
    /// heading (turning along the same cycloid), and whether the foot is on the floor.
    pub fn feet_at(&self, t: f64) -> ([[f64; 3]; 2], [f64; 2], [bool; 2]) {
        let mut out = [[0.0; 3]; 2];
        let mut yaw = [0.0; 2];
        let mut support = [true; 2];
        for (fi, foot) in [Foot::Left, Foot::Right].into_iter().enumerate() {
            let prints: Vec<&Footprint> = self.steps.iter().filter(|s| s.foot == foot).collect();
            // The last footprint landed by t, and the next one.
            let k = prints.iter().rposition(|s| s.t_land <= t).unwrap_or(0);
            let here = prints[k];
            out[fi] = [here.x, here.y, 0.0];
            yaw[fi] = here.yaw;
            if let Some(next) = prints.get(k + 1) {
                let lift = next.t_land - next.period + next.double_support;
                if t > lift {
                    let u = ((t - lift) / (next.t_land - lift)).clamp(0.0, 1.0);
                    let s = u - (std::f64::consts::TAU * u).sin() / std::f64::consts::TAU;
                    out[fi] = [
                        here.x + (next.x - here.x) * s,
                        here.y + (next.y - here.y) * s,
                        self.gait.step_height * (std::f64::consts::PI * u).sin(),
                    ];
                    yaw[fi] = wrap(here.yaw + wrap(next.yaw - here.yaw) * s);
                    support[fi] = false;
                }
            }
        }
        (out, yaw, support)
    }

    /// Advances one sample; `None` once the walk has ended.
    pub fn step(&mut self) -> Option<WalkSample> {
        if self.t > self.end_time() {
            return None;
        }
        let dt = self.gains.dt;
        let n = self.gains.horizon();
        let mut refs = [Vec::with_capacity(n + 1), Vec::with_capacity(n + 1)];
        for j in 0..=n {
            let r = self.zmp_ref(self.t + j as f64 * dt);
            refs[0].push(r[0]);
            refs[1].push(r[1]);
        }
        let before = [self.ax[0].x, self.ax[1].x];
        let zmp = [
            self.ax[0].step(&self.gains, &refs[0]),
            self.ax[1].step(&self.gains, &refs[1]),
        ];
        let (feet, feet_yaw, support) = self.feet_at(self.t);
        let s = WalkSample {
            t: self.t,
            com: [before[0][0], before[1][0], self.gains.zc],
            com_acc: [before[0][2], before[1][2]],
            zmp,
            zmp_ref: [refs[0][0], refs[1][0]],
            feet,
            feet_yaw,
            support,
        };
        self.samples.push(s);
        self.t += dt;
        Some(s)
    }

    /// Runs to the end.
    pub fn run(&mut self) -> &[WalkSample] {
        while self.step().is_some() {}
        &self.samples
    }

    /// Signed distance (m) of `p` inside the support polygon at sample `s` (negative outside):
    /// the convex hull of the soles on the floor.
    pub fn support_margin(&self, s: &WalkSample, p: [f64; 2]) -> f64 {
        let mut corners = Vec::new();
        for fi in 0..2 {
            if s.support[fi] {
                let (c, sn) = (s.feet_yaw[fi].cos(), s.feet_yaw[fi].sin());
                let [fx, fy, _] = s.feet[fi];
                for (dx, dy) in [(1.0, 1.0), (1.0, -1.0), (-1.0, -1.0), (-1.0, 1.0)] {
                    let lx = self.sole.x_offset + dx * self.sole.half_length;
                    let ly = dy * self.sole.half_width;
                    corners.push([fx + c * lx - sn * ly, fy + sn * lx + c * ly]);
                }
            }
        }
        convex_margin(&corners, p)
    }
}

/// The walking line's next point and heading, from `here` towards `goal`: turn in place to face
/// the goal (or, for a goal a little behind, to back towards it), then step along the heading
/// at most a step length, and at the goal turn to its heading. Each step turns at most
/// `max_turn`; arrivals snap to the goal exactly, so the plan ends.
fn next_stance(here: &Stance, goal: &Stance, g: &Gait) -> Stance {
    let (dx, dy) = (goal.x - here.x, goal.y - here.y);
    let dist = dx.hypot(dy);
    let turn_to = |yaw: f64| here.yaw + wrap(yaw - here.yaw).clamp(-g.max_turn, g.max_turn);
    if dist <= SHORT_STEP_M {
        return Stance::new(goal.x, goal.y, turn_to(goal.yaw));
    }
    let mut heading = dy.atan2(dx);
    let mut sign = 1.0;
    if wrap(heading - here.yaw).abs() > std::f64::consts::FRAC_PI_2 && dist <= BACKWARD_MAX_M {
        heading = wrap(heading + std::f64::consts::PI);
        sign = -1.0;
    }
    let turn = wrap(heading - here.yaw);
    if turn.abs() > g.max_turn {
        return Stance::new(here.x, here.y, turn_to(heading));
    }
    if dist <= g.step_length {
        return Stance::new(goal.x, goal.y, heading);
    }
    let (c, s) = (heading.cos(), heading.sin());
    let l = sign * g.step_length;
    Stance::new(here.x + l * c, here.y + l * s, heading)
}

fn check_gait(g: &Gait) -> Result<(), WalkError> {
    let bad = |m: String| Err(WalkError::Parameter(m));
    if !(g.step_length > 0.0 && g.step_length <= 0.4) {
        return bad(format!("step length {} m: allowed (0, 0.4]", g.step_length));
    }
    if !(g.period >= 0.4 && g.period <= 2.0) {
        return bad(format!("step period {} s: allowed [0.4, 2]", g.period));
    }
    if !(g.max_turn > 0.0 && g.max_turn <= 0.6) {
        return bad(format!(
            "turn per step {} rad: allowed (0, 0.6]",
            g.max_turn
        ));
    }
    if !(g.double_support > 0.05 && g.double_support < 0.6) {
        return bad(format!(
            "double support fraction {}: allowed (0.05, 0.6)",
            g.double_support
        ));
    }
    Ok(())
}

/// Signed distance of `p` inside the convex hull of `pts` (negative outside).
pub fn convex_margin(pts: &[[f64; 2]], p: [f64; 2]) -> f64 {
    // Andrew's monotone chain.
    let mut v = pts.to_vec();
    v.sort_by(|a, b| a[0].total_cmp(&b[0]).then(a[1].total_cmp(&b[1])));
    let cross = |o: [f64; 2], a: [f64; 2], b: [f64; 2]| {
        (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])
    };
    let mut hull: Vec<[f64; 2]> = Vec::new();
    for pass in 0..2 {
        let start = hull.len();
        let iter: Box<dyn Iterator<Item = &[f64; 2]>> = if pass == 0 {
            Box::new(v.iter())
        } else {
            Box::new(v.iter().rev())
        };
        for &q in iter {
            while hull.len() >= start + 2
                && cross(hull[hull.len() - 2], hull[hull.len() - 1], q) <= 0.0
            {
                hull.pop();
            }
            hull.push(q);
        }
        hull.pop();
    }
    let n = hull.len();
    let mut margin = f64::INFINITY;
    for i in 0..n {
        let (a, b) = (hull[i], hull[(i + 1) % n]);
        let len = ((b[0] - a[0]).powi(2) + (b[1] - a[1]).powi(2)).sqrt();
        margin = margin.min(cross(a, b, p) / len);
    }
    margin
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_stance_to_reach_puts_the_target_ahead_and_to_the_side() {
        let here = Stance::new(-1.0, 0.5, 2.0);
        let goal = here.to_reach([0.4, -0.1], [0.3, -0.2]);
        let l = goal.local([0.4, -0.1]);
        assert!(
            (l[0] - 0.3).abs() < 1e-12 && (l[1] + 0.2).abs() < 1e-12,
            "{l:?}"
        );
        let r = here.relative(&goal);
        let back = Stance::new(
            here.x + r.x * here.yaw.cos() - r.y * here.yaw.sin(),
            here.y + r.x * here.yaw.sin() + r.y * here.yaw.cos(),
            here.yaw + r.yaw,
        );
        assert!(back.same(&goal));
    }

    #[test]
    fn a_stance_backs_off_from_a_table_edge() {
        let s = Stance::new(0.0, 0.0, 0.0);
        let table = [[0.2, 0.0], [0.2, 0.3], [0.5, 0.0], [0.1, 2.0]];
        let c = s.clear_of(&table, 0.35, 0.3);
        assert!((c.x + 0.1).abs() < 1e-12 && c.y == 0.0, "{c:?}");
        assert_eq!(s.clear_of(&table, 0.35, 0.15), s);
        // Standing on the table, facing along it at 45 degrees: backed off until the whole
        // table in its strip lies ahead.
        let top: Vec<[f64; 2]> = (0..=10)
            .flat_map(|i| {
                (0..=10).map(move |j| [0.3 + 0.05 * f64::from(i), -0.25 + 0.05 * f64::from(j)])
            })
            .collect();
        let on = Stance::new(0.5, 0.0, std::f64::consts::FRAC_PI_4);
        let off = on.clear_of(&top, 0.2, 0.15);
        assert!(
            top.iter()
                .all(|&p| off.local(p)[1].abs() > 0.2 || off.local(p)[0] >= 0.15 - 1e-9),
            "{off:?}"
        );
        assert!(off.x < 0.3 || off.y < -0.25, "{off:?}");
    }

    #[test]
    fn a_stance_across_a_table_corner_faces_its_edge_to_stay_within_reach() {
        // A table top from x = 0.3 to 0.8, y = -0.45 to 0.45; the robot stands off its left
        // corner and the target is on the right half.
        let table: Vec<[f64; 2]> = (0..=10)
            .flat_map(|i| {
                (0..=18).map(move |j| [0.3 + 0.05 * f64::from(i), -0.45 + 0.05 * f64::from(j)])
            })
            .collect();
        let (here, dish, reach) = (Stance::new(0.08, 0.31, 0.0), [0.44, -0.12], [0.30, -0.20]);
        let off = |s: &Stance| {
            let l = s.local(dish);
            (l[0] - reach[0]).hypot(l[1] - reach[1])
        };
        // Facing the dish straight from here, the table's corner backs the stance off out of
        // reach.
        let straight = here.to_reach(dish, reach).clear_of(&table, 0.30, 0.15);
        assert!(off(&straight) > 0.15, "{straight:?}: {}", off(&straight));
        let goal = here.to_reach_clear_of(dish, reach, &table, 0.30, 0.15);
        assert!(off(&goal) < 0.01, "{goal:?}: {}", off(&goal));
        assert_eq!(goal.clear_of(&table, 0.30, 0.15), goal);
        // Where facing straight needs no backing off, it is what is chosen.
        let open = Stance::new(-1.0, 0.0, 0.0);
        let target = [0.45, 0.0];
        assert!(
            open.to_reach_clear_of(target, reach, &table, 0.30, 0.15)
                .same(&open.to_reach(target, reach).clear_of(&table, 0.30, 0.15))
        );
    }

    #[test]
    fn a_point_carried_to_another_stance_keeps_its_place_on_the_body() {
        let (from, to) = (
            Stance::new(0.0, 0.0, 0.0),
            Stance::new(1.0, 2.0, std::f64::consts::FRAC_PI_2),
        );
        // 0.3 ahead and 0.1 to the left of the first stance: so of the second.
        let p = from.carried_to(&to, [0.3, 0.1]);
        assert!(
            (p[0] - 0.9).abs() < 1e-12 && (p[1] - 2.3).abs() < 1e-12,
            "{p:?}"
        );
        assert!((distance_to_segment([0.5, 1.0], [0.0, 0.0], [1.0, 0.0]) - 1.0).abs() < 1e-12);
        assert!((distance_to_segment([2.0, 0.0], [0.0, 0.0], [1.0, 0.0]) - 1.0).abs() < 1e-12);
        assert!((distance_to_segment([0.0, 3.0], [0.0, 0.0], [0.0, 0.0]) - 3.0).abs() < 1e-12);
    }

    #[test]
    fn convex_margin_of_a_square() {
        let sq = [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0], [0.5, 0.5]];
        assert!((convex_margin(&sq, [0.5, 0.5]) - 0.5).abs() < 1e-12);
        assert!((convex_margin(&sq, [0.5, 1.2]) + 0.2).abs() < 1e-12);
    }

    #[test]
    fn the_zmp_tracks_a_step_in_its_reference() {
        let g = PreviewGains::new(0.8, 0.01, 1.6, 1.0, 1e-6);
        let mut a = Axis::default();
        let refs: Vec<f64> = (0..600).map(|k| if k < 200 { 0.0 } else { 0.1 }).collect();
        let mut last = 0.0;
        for k in 0..400 {
            last = a.step(&g, &refs[k..]);
        }
        assert!((last - 0.1).abs() < 1e-3, "{last}");
        assert!(
            (a.x[0] - 0.1).abs() < 1e-3,
            "the CoM settles over the ZMP: {}",
            a.x[0]
        );
    }
}
