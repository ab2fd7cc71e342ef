//! The rapier3d simulation backend of [`Hardware`], for either robot, at either fidelity.
//!
//! Each tick: the link runs its cycle (CAN frames or controller exchange), every joint's servo
//! computes a torque from the true joint state (the encoders), the plant advances the joints by
//! one DSP period, and rapier steps the contact world: at the DSP period for full dynamics, at
//! `sim.physics_step_us` for the actuator model, whose link poses drive kinematic bodies.

mod actuator;
pub mod camera;
mod convert;
pub mod hand;
mod link;
pub mod microphone;
mod multibody;
pub mod voice;
mod world;

use nalgebra::Isometry3;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

pub use actuator::ActuatorPlant;
pub use link::SimLink;
pub use multibody::MultibodyPlant;
pub use world::{LinkBodies, SimWorld};

use crate::clock::{LoopKind, SimTime, Tick};
use crate::config::BodyConfig;
use crate::hardware::dsp::JointServo;
use crate::hardware::{
    FaultEvent, Hardware, HardwareError, JointState, JointTargets, LinkStats, SensorFrame,
};
use crate::model::LinkId;
use crate::msg::{
    AudioChunk, CameraFrame, CameraImage, ColorFrame, Contact, GripState, HandCommand,
};
use crate::robot::{Fidelity, RobotSpec};
use crate::task::Scene;

/// What the simulator knows and the brain must not: used to score runs, never to control.
pub trait SimTruth {
    /// True joint positions (rad).
    fn true_positions(&self) -> &[f64];
    /// True joint velocities (rad/s).
    fn true_velocities(&self) -> &[f64];
    /// A scene object's pose in the world.
    fn object_pose(&self, name: &str) -> Option<Isometry3<f64>>;
    /// Where every particle of the scene's fills is (world frame, m).
    fn particle_positions(&self) -> Vec<nalgebra::Point3<f64>>;
    /// Bodies rapier is simulating (awake).
    fn active_bodies(&self) -> usize;
    /// How far a slotted object's carriage (a toaster's) has slid down (m); `None` for an
    /// object with none.
    fn slide(&self, _name: &str) -> Option<f64> {
        None
    }
    /// Wall time the simulator has spent so far (for the run report's time per stage; never
    /// in the event log).
    fn wall_times(&self) -> SimWallTimes {
        SimWallTimes::default()
    }
}

/// Where the simulator's wall time went (s).
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SimWallTimes {
    /// Rendering the camera's frames.
    pub render_s: f64,
    /// The plant: the actuator model and rapier's contact world, or the multibody dynamics.
    pub physics_s: f64,
}

#[derive(Debug)]
enum Plant {
    Actuator(Box<ActuatorPlant>),
    Multibody(MultibodyPlant),
}

/// A simulated robot in its scene.
#[derive(Debug)]
pub struct SimHardware {
    /// The scene the world was built from (for the camera's renderer).
    scene: Scene,
    /// The experimenter's moves still to come, soonest first.
    moves: Vec<crate::task::SceneMove>,
    /// Wall time spent rendering and stepping the plant.
    wall: SimWallTimes,
    /// Objects held: (object, link, pose of the object in the link frame, holder: the hand's
    /// name, or the link's for a scripted grasp).
    held: Vec<(String, LinkId, Isometry3<f64>, String)>,
    /// For each hand's last hold: (hand, object, the finger links whose touch earned it).
    grasped_with: Vec<(String, String, Vec<LinkId>)>,
    /// The hands' controllers.
    hands: Vec<hand::SimHand>,
    /// The microphone, if the body hears.
    microphone: Option<microphone::Microphone>,
    spec: RobotSpec,
    fidelity: Fidelity,
    world: SimWorld,
    plant: Plant,
    servos: Vec<JointServo>,
    link: SimLink,
    sensors: SensorFrame,
    faults: Vec<FaultEvent>,
    tau: Vec<f64>,
    dt: f64,
    /// The world as the camera saw it at its last tick.
    shot: Option<CameraShot>,
    /// The camera's noise, and the seed its frames are drawn from.
    camera_noise: camera::CameraNoise,
    seed: u64,
    /// The sequence number of the last frame [`Hardware::camera_frame`] delivered.
    delivered: Option<u64>,
    /// The camera's intrinsics as read (binned).
    intrinsics: camera::Intrinsics,
}

/// The world at one camera tick: what that frame shows, kept so that the frame can be rendered
/// when it is read (rendering costs milliseconds; frames nobody reads are never rendered).
#[derive(Debug, Clone)]
struct CameraShot {
    seq: u64,
    stamp_s: f64,
    camera: Isometry3<f64>,
    objects: Vec<(String, Isometry3<f64>)>,
    /// The robot's links (world), so that the camera sees the robot's own body.
    links: Vec<Isometry3<f64>>,
}

/// A camera frame of the 33 ms schedule: its sequence number (counting camera ticks from 0), the
/// simulated time it was taken and the RGB-D image of the world at that time.
#[derive(Debug, Clone)]
pub struct StampedFrame {
    /// Camera ticks before this one.
    pub seq: u64,
    /// Simulated time of the exposure (s).
    pub stamp_s: f64,
    /// The image.
    pub frame: camera::RgbdFrame,
}

/// Builds a [`SimHardware`].
#[derive(Debug, Clone)]
pub struct SimBuilder {
    spec: RobotSpec,
    scene: Scene,
    config: BodyConfig,
    seed: u64,
    fidelity: Option<Fidelity>,
    start: Option<Vec<f64>>,
    camera_noise: camera::CameraNoise,
    camera_binning: u32,
}

impl SimBuilder {
    /// A builder for `spec` with the body's sections of `config` (`[sim]`, `[schedule]`,
    /// `[can]`, `[faults]`; pass a whole [`crate::config::Config`] and the builder keeps only
    /// those).
    pub fn new(spec: RobotSpec, config: impl Into<BodyConfig>) -> Self {
        Self {
            spec,
            scene: Scene::default(),
            config: config.into(),
            seed: 0,
            fidelity: None,
            start: None,
            camera_noise: camera::CameraNoise::default(),
            camera_binning: 1,
        }
    }

    /// Reads the camera `b` x `b` binned (1: full resolution).
    pub fn camera_binning(mut self, b: u32) -> Self {
        self.camera_binning = b.max(1);
        self
    }

    /// The camera's noise (default: [`camera::CameraNoise::default`]).
    pub fn camera_noise(mut self, noise: camera::CameraNoise) -> Self {
        self.camera_noise = noise;
        self
    }

    /// The world around the robot.
    pub fn scene(mut self, scene: &Scene) -> Self {
        self.scene = scene.clone();
        self
    }

    /// The seed of every random draw in the simulation.
    pub fn seed(mut self, seed: u64) -> Self {
        self.seed = seed;
        self
    }

    /// Overrides the fidelity chosen by the config.
    pub fn fidelity(mut self, f: Fidelity) -> Self {
        self.fidelity = Some(f);
        self
    }

    /// Starts the joints at `q` instead of the home posture (clamped into the limits).
    pub fn start(mut self, q: Vec<f64>) -> Self {
        self.start = Some(q);
        self
    }

    /// Builds the simulation.
    pub fn build(self) -> SimHardware {
        let c = &self.config;
        let spec = self.spec;
        let fidelity = self
            .fidelity
            .unwrap_or_else(|| c.sim.fidelity.resolve(spec.default_fidelity));
        let mut q0 = self.start.unwrap_or_else(|| spec.home.clone());
        q0.resize(spec.dof_count(), 0.0);
        for (d, q) in q0.iter_mut().enumerate() {
            *q = spec.model.dof_joint(d).limit.clamp(*q);
        }
        let mut rng = ChaCha8Rng::seed_from_u64(self.seed);
        let dt = c.schedule.dsp_period_us as f64 * 1e-6;
        let (bodies, world_dt, substeps) = match fidelity {
            Fidelity::Actuator => (
                LinkBodies::Kinematic,
                c.sim.physics_step_us as f64 * 1e-6,
                c.sim.solver_iterations,
            ),
            Fidelity::FullDynamics => (
                LinkBodies::Dynamic,
                dt,
                c.sim.full_dynamics_solver_iterations,
            ),
        };
        let mut world = SimWorld::new(
            &spec.model,
            spec.base_pose,
            &q0,
            &self.scene,
            bodies,
            c.sim.gravity,
            world_dt,
            substeps,
            c.sim.contact_prediction_m,
            &mut rng,
        );
        let plant = match fidelity {
            Fidelity::Actuator => Plant::Actuator(Box::new(ActuatorPlant::new(
                &spec,
                &q0,
                c.sim.gravity,
                c.sim.inertial_coupling,
            ))),
            Fidelity::FullDynamics => Plant::Multibody(MultibodyPlant::new(&spec, &mut world, &q0)),
        };
        let link = SimLink::new(&spec, c, self.seed, &q0);
        let interp = match link.cycle_loop() {
            LoopKind::CanCycle => c.schedule.can_cycle_us,
            _ => c.schedule.controller_period_us,
        } as f64
            * 1e-6;
        let servos = (0..spec.dof_count())
            .map(|d| {
                JointServo::new(
                    spec.actuators[d],
                    spec.model.dof_joint(d).limit,
                    q0[d],
                    interp,
                )
            })
            .collect();
        let camera_pose = spec.base_pose * spec.model.link_pose(&q0, spec.camera_link);
        let sensors = SensorFrame {
            stamp: SimTime(0),
            joints: q0
                .iter()
                .map(|&p| JointState {
                    position: p,
                    velocity: 0.0,
                })
                .collect(),
            camera_pose,
        };
        let n = spec.dof_count();
        let spec_camera = spec.camera.clone();
        let mut moves = self.scene.moves.clone();
        moves.sort_by(|a, b| a.at_s.total_cmp(&b.at_s));
        SimHardware {
            scene: self.scene,
            moves,
            wall: SimWallTimes::default(),
            held: Vec::new(),
            grasped_with: Vec::new(),
            hands: spec
                .hands
                .iter()
                .map(|h| hand::SimHand::new(h, &spec.model))
                .collect(),
            microphone: spec
                .microphone
                .map(|m| microphone::Microphone::new(m.sample_rate_hz)),
            spec,
            fidelity,
            world,
            plant,
            servos,
            link,
            sensors,
            faults: Vec::new(),
            tau: vec![0.0; n],
            dt,
            shot: None,
            camera_noise: self.camera_noise,
            seed: self.seed,
            delivered: None,
            intrinsics: camera::Intrinsics::of(&spec_camera).binned(self.camera_binning),
        }
    }
}

impl SimHardware {
    /// Grasps `object` with `link`: from now on the object follows the link rigidly, at the
    /// relative pose it has now (a simplification of grasping: no contact forces hold it, it
    /// cannot slip). Errors if there is no such object or link.
    pub fn grasp(&mut self, object: &str, link: &str) -> Result<(), String> {
        let l = self
            .spec
            .model
            .link_by_name(link)
            .ok_or_else(|| format!("no link '{link}'"))?;
        let obj = self
            .world
            .object_pose(object)
            .ok_or_else(|| format!("no object '{object}' in the scene"))?;
        self.attach(object, l, obj, link.to_owned());
        Ok(())
    }

    /// Holds `object` (now at `pose`) by link `l` for `holder`.
    fn attach(&mut self, object: &str, l: LinkId, pose: Isometry3<f64>, holder: String) {
        let lp = self.link_world_pose(l);
        // A hand has it now: the experimenter lets go.
        self.world.set_held_in_place(object, false);
        self.world.set_object_held(object, true);
        self.held.retain(|(o, ..)| o != object);
        self.held
            .push((object.to_owned(), l, lp.inverse() * pose, holder));
    }

    /// Plays `samples` (at the microphone's sample rate) into the room from now: the simulated
    /// experimenter speaking. Errors if the body has no microphone.
    pub fn play(&mut self, samples: Vec<i16>) -> Result<(), String> {
        let now = self.sensors.stamp.us();
        let mic = self
            .microphone
            .as_mut()
            .ok_or_else(|| format!("robot '{}' has no [microphone]", self.spec.name))?;
        mic.play(now, samples);
        Ok(())
    }

    /// Whether sound played into the room has not reached the microphone's output yet.
    pub fn sound_pending(&self) -> bool {
        self.microphone.as_ref().is_some_and(|m| m.pending())
    }

    /// One DSP tick of the hands: holds and releases now, and the finger targets that take
    /// over from the joint commands.
    fn step_hands(&mut self) -> Vec<(usize, crate::hardware::JointTarget)> {
        if self.hands.iter().all(|h| !h.active()) {
            return Vec::new();
        }
        let contacts = if self.hands.iter().any(|h| h.closing()) {
            self.world.link_contacts()
        } else {
            Vec::new()
        };
        let q = self.true_positions().to_vec();
        let mut events = Vec::new();
        let mut fingers = Vec::new();
        for (i, h) in self.hands.iter_mut().enumerate() {
            let (targets, event) = h.tick(&q, &contacts);
            fingers.extend(targets);
            events.push((i, event));
        }
        for (i, event) in events {
            let name = self.hands[i].name().to_owned();
            match event {
                hand::HandEvent::None => {}
                hand::HandEvent::Hold(object) => {
                    let links = self.hands[i].touching(&contacts, &object);
                    self.grasped_with.retain(|(h, ..)| *h != name);
                    self.grasped_with
                        .push((name.clone(), object.clone(), links));
                    if let Some(pose) = self.world.object_pose(&object) {
                        let palm = self.hands[i].palm();
                        self.attach(&object, palm, pose, name);
                    }
                }
                hand::HandEvent::Release => self.release_held_by(&name),
            }
        }
        fingers
    }

    /// Releases whatever `holder` holds.
    fn release_held_by(&mut self, holder: &str) {
        let objects: Vec<String> = self
            .held
            .iter()
            .filter(|(.., h)| h == holder)
            .map(|(o, ..)| o.clone())
            .collect();
        for o in objects {
            self.release(&o);
        }
    }

    /// The latest frame of the camera's schedule (`[schedule] camera_period_us`, 33 ms): the
    /// world as it was at the last camera tick, rendered now with `noise` (seeded by the frame's
    /// sequence number and `seed`); `None` before the first camera tick. Without `depth` (a
    /// colour camera) the frame's `depth_mm` is empty.
    pub fn stamped_frame(
        &self,
        noise: &camera::CameraNoise,
        seed: u64,
        depth: bool,
    ) -> Option<StampedFrame> {
        let shot = self.shot.as_ref()?;
        let k = self.intrinsics;
        let mut scene = camera::RenderScene::from_scene(&self.scene, &|name| {
            shot.objects
                .iter()
                .find(|(n, _)| n == name)
                .map(|(_, p)| *p)
        });
        scene.add_robot(&self.spec.model, &shot.links, Some(&shot.camera));
        Some(StampedFrame {
            seq: shot.seq,
            stamp_s: shot.stamp_s,
            frame: {
                let seed = seed.wrapping_mul(0x9E37_79B9).wrapping_add(shot.seq);
                if depth {
                    scene.render(&shot.camera, &k, noise, seed)
                } else {
                    scene.render_color(&shot.camera, &k, noise, seed)
                }
            },
        })
    }

    /// The camera's RGB-D view of the world now (the floor, the table, the objects where the
    /// simulation has them, the robot's own body), with `noise`, seeded by `seed`, off the
    /// camera's schedule (see [`SimHardware::camera_frame`]). Rendering costs about 20 ms for
    /// 640 x 480.
    pub fn render_camera(&self, noise: &camera::CameraNoise, seed: u64) -> camera::RgbdFrame {
        let k = camera::Intrinsics::of(&self.spec.camera);
        let pose = self.link_world_pose(self.spec.camera_link);
        self.world_scene(Some(&pose)).render(&pose, &k, noise, seed)
    }

    /// The world now as a camera that is not the robot's sees it, in colour (no depth): the
    /// view of `camera` (optical frame in the world) with intrinsics `k`, the robot in it (the
    /// run report's third-person view, Fig. 8's top row; never a sensor of the brain's).
    pub fn render_view(
        &self,
        camera: &Isometry3<f64>,
        k: &camera::Intrinsics,
        noise: &camera::CameraNoise,
        seed: u64,
    ) -> camera::RgbdFrame {
        self.world_scene(None).render_color(camera, k, noise, seed)
    }

    /// The scene's shapes where the simulation has them now, with the robot's links; a camera
    /// on the robot at `camera` leaves its own housing out.
    fn world_scene(&self, camera: Option<&Isometry3<f64>>) -> camera::RenderScene {
        let mut scene =
            camera::RenderScene::from_scene(&self.scene, &|name| self.world.object_pose(name));
        scene.add_robot(&self.spec.model, &self.link_world_poses(), camera);
        scene
    }

    /// Every link's pose in the world, from the true joint positions.
    fn link_world_poses(&self) -> Vec<Isometry3<f64>> {
        let mut poses = self.spec.model.link_poses(self.true_positions());
        for p in &mut poses {
            *p = self.spec.base_pose * *p;
        }
        poses
    }

    /// Moves the robot's root link (Mybot-KSR's pelvis) to `pose` in the world: a kinematic
    /// floating base, for walking. The actuator model's load torques stay those of a fixed
    /// base. Only the actuator fidelity can move its base (its links are kinematic).
    pub fn set_base_pose(&mut self, pose: Isometry3<f64>) -> Result<(), String> {
        if self.fidelity != Fidelity::Actuator {
            return Err("a moving base needs the actuator fidelity (--fidelity actuator)".into());
        }
        self.spec.base_pose = pose;
        self.world.set_base_pose(pose);
        Ok(())
    }

    /// Holds a scene object still where it is (an experimenter presenting it): it becomes
    /// kinematic and stays put until a hand grasps it or it is released, and the robot's links
    /// pass through it (their touches measured by distance; see `SimWorld::set_held_in_place`).
    /// Errors if there is no such object.
    pub fn hold_in_place(&mut self, object: &str) -> Result<(), String> {
        self.world
            .set_held_in_place(object, true)
            .ok_or_else(|| format!("no object '{object}' in the scene"))
    }

    /// Lets go of an object held in place (the experimenter's hand opens): it is dynamic
    /// again, and falls or rests where it is. Errors if there is no such object.
    pub fn let_go_in_place(&mut self, object: &str) -> Result<(), String> {
        self.world
            .set_held_in_place(object, false)
            .ok_or_else(|| format!("no object '{object}' in the scene"))
    }

    /// Moves an object held in place (the experimenter's hand) to `pose` for the next physics
    /// step. Errors if there is no such object.
    pub fn move_held_in_place(&mut self, object: &str, pose: Isometry3<f64>) -> Result<(), String> {
        self.world
            .object_pose(object)
            .ok_or_else(|| format!("no object '{object}' in the scene"))?;
        self.world.pose_held_object(object, &pose);
        Ok(())
    }

    /// Puts an object held in place (the experimenter's hand) at `pose` at once, without
    /// sweeping through what lies between. Errors if there is no such object.
    pub fn place_held_in_place(
        &mut self,
        object: &str,
        pose: Isometry3<f64>,
    ) -> Result<(), String> {
        self.world
            .object_pose(object)
            .ok_or_else(|| format!("no object '{object}' in the scene"))?;
        self.world.place_held_object(object, &pose);
        Ok(())
    }

    /// Releases a grasped object: it is dynamic again, at rest where it is.
    pub fn release(&mut self, object: &str) {
        if self.held.iter().any(|(o, ..)| o == object) {
            self.held.retain(|(o, ..)| o != object);
            self.world.set_object_held(object, false);
        }
    }

    fn link_world_pose(&self, link: LinkId) -> Isometry3<f64> {
        self.spec.base_pose * self.spec.model.link_pose(self.true_positions(), link)
    }

    /// Where the held objects go next (from the joint positions before this tick's step: at
    /// most one DSP tick, 0.5 ms, behind).
    /// Carries out the scene's moves (`[[scene.moves]]`) that fall due by `now`, each once: an
    /// object a hand holds is not moved (and the fault log says so).
    fn experimenter_moves(&mut self, now: f64) {
        while let Some(m) = self.moves.first() {
            if m.at_s > now {
                break;
            }
            let m = self.moves.remove(0);
            if self.held.iter().any(|(o, ..)| *o == m.object) {
                tracing::warn!(object = %m.object, "the scene's move is skipped: the object is held");
                continue;
            }
            let extent = self
                .scene
                .objects
                .iter()
                .find(|o| o.name == m.object)
                .map_or((0.0, 0.0), |o| o.shape.extent());
            tracing::info!(object = %m.object, by = ?m.by, t_s = now, "the experimenter moves an object");
            self.world
                .shift_object(&m.object, &nalgebra::Vector3::from(m.by), extent);
        }
    }

    fn held_poses(&self) -> Vec<(String, Isometry3<f64>)> {
        self.held
            .iter()
            .map(|(name, l, rel, _)| (name.clone(), self.link_world_pose(*l) * rel))
            .collect()
    }

    /// The robot as simulated (its base where it stands now).
    pub fn spec(&self) -> &RobotSpec {
        &self.spec
    }

    /// The scene as it was loaded (the objects' shapes; where they are now is
    /// [`SimTruth::object_pose`]'s).
    pub fn scene_spec(&self) -> &Scene {
        &self.scene
    }

    /// The fidelity in use.
    pub fn fidelity(&self) -> Fidelity {
        self.fidelity
    }

    /// The loop on which the link exchanges targets and states (CAN cycle or controller).
    pub fn link_loop(&self) -> LoopKind {
        self.link.cycle_loop()
    }

    /// The loops this simulation needs in the schedule, with their periods from `config`.
    pub fn schedule_loops(&self, config: impl Into<BodyConfig>) -> Vec<(LoopKind, u64)> {
        let config: BodyConfig = config.into();
        let s = &config.schedule;
        let physics = match self.fidelity {
            Fidelity::Actuator => config.sim.physics_step_us,
            Fidelity::FullDynamics => s.dsp_period_us,
        };
        let mut loops = vec![
            (LoopKind::Dsp, s.dsp_period_us),
            (LoopKind::Physics, physics),
            (LoopKind::Camera, s.camera_period_us),
        ];
        match self.link.cycle_loop() {
            LoopKind::CanCycle => loops.push((LoopKind::CanCycle, s.can_cycle_us)),
            _ => {
                loops.push((LoopKind::Controller, s.controller_period_us));
                loops.push((LoopKind::Servo, s.servo_period_us));
            }
        }
        loops
    }

    /// The torques the servos commanded in the last DSP period (N m).
    pub fn torques(&self) -> &[f64] {
        &self.tau
    }

    /// The world (for inspection).
    pub fn world(&self) -> &SimWorld {
        &self.world
    }
}

impl Hardware for SimHardware {
    fn spec(&self) -> &RobotSpec {
        &self.spec
    }

    fn sensors(&self) -> &SensorFrame {
        &self.sensors
    }

    fn command(&mut self, targets: &JointTargets) -> Result<(), HardwareError> {
        let n = self.spec.dof_count();
        if targets.len() != n {
            return Err(HardwareError::WrongLength {
                expected: n,
                got: targets.len(),
            });
        }
        self.link
            .command(targets, self.sensors.stamp.us(), &mut self.faults);
        Ok(())
    }

    fn step(&mut self, tick: &Tick) {
        self.experimenter_moves(tick.now.secs());
        let fingers = if tick.fires(LoopKind::Dsp) {
            self.step_hands()
        } else {
            Vec::new()
        };
        let (q, qd) = match &self.plant {
            Plant::Actuator(p) => (p.q(), p.qd()),
            Plant::Multibody(p) => (p.q(), p.qd()),
        };
        self.link.on_tick(
            tick,
            &mut self.servos,
            q,
            qd,
            &mut self.sensors,
            &mut self.faults,
        );
        for (d, t) in fingers {
            self.servos[d].set_target(t);
        }
        if tick.fires(LoopKind::Dsp) {
            let held = self.held_poses();
            for (d, s) in self.servos.iter_mut().enumerate() {
                self.tau[d] = s.update(q[d], qd[d], self.dt);
            }
            let t0 = std::time::Instant::now();
            match &mut self.plant {
                Plant::Actuator(p) => {
                    p.step(&self.tau, self.dt);
                    if tick.fires(LoopKind::Physics) {
                        self.world.pose_kinematic_links(p.link_poses());
                        for (name, pose) in &held {
                            self.world.pose_held_object(name, pose);
                        }
                        self.world.step();
                    }
                }
                Plant::Multibody(p) => {
                    for (name, pose) in &held {
                        self.world.pose_held_object(name, pose);
                    }
                    p.step(&self.tau, &mut self.world);
                }
            }
            self.wall.physics_s += t0.elapsed().as_secs_f64();
        }
        if tick.fires(self.spec.camera.rate.loop_kind()) {
            let q = self.true_positions();
            self.sensors.camera_pose =
                self.spec.base_pose * self.spec.model.link_pose(q, self.spec.camera_link);
            let objects = self
                .scene
                .objects
                .iter()
                .filter_map(|o| Some((o.name.clone(), self.world.object_pose(&o.name)?)))
                .collect();
            self.shot = Some(CameraShot {
                seq: self.shot.as_ref().map_or(0, |s| s.seq + 1),
                stamp_s: tick.now.secs(),
                camera: self.sensors.camera_pose,
                objects,
                links: self.link_world_poses(),
            });
        }
    }

    fn drain_faults(&mut self) -> Vec<FaultEvent> {
        std::mem::take(&mut self.faults)
    }

    fn link_stats(&self) -> LinkStats {
        self.link.stats()
    }

    fn camera_frame(&mut self) -> Option<CameraFrame> {
        let seq = self.shot.as_ref()?.seq;
        if self.delivered == Some(seq) {
            return None;
        }
        self.delivered = Some(seq);
        let t0 = std::time::Instant::now();
        let f = self.stamped_frame(&self.camera_noise, self.seed, self.spec.camera.depth);
        self.wall.render_s += t0.elapsed().as_secs_f64();
        let f = f?;
        let image = if self.spec.camera.depth {
            CameraImage::Rgbd(f.frame)
        } else {
            CameraImage::Color(ColorFrame {
                intrinsics: f.frame.intrinsics,
                rgb: f.frame.rgb,
            })
        };
        Some(CameraFrame {
            seq: f.seq,
            stamp_us: (f.stamp_s * 1e6).round() as u64,
            image,
        })
    }

    fn audio(&mut self) -> Option<AudioChunk> {
        let now = self.sensors.stamp.us();
        self.microphone.as_mut()?.read(now)
    }

    fn command_hand(&mut self, cmd: &HandCommand) -> Result<(), HardwareError> {
        let Some(i) = self.hands.iter().position(|h| h.name() == cmd.hand) else {
            let names: Vec<&str> = self.hands.iter().map(|h| h.name()).collect();
            return Err(HardwareError::Unsupported(if names.is_empty() {
                format!("robot '{}' has no hand or gripper", self.spec.name)
            } else {
                format!(
                    "robot '{}' has no hand '{}'; its hands: {}",
                    self.spec.name,
                    cmd.hand,
                    names.join(", ")
                )
            }));
        };
        if let hand::HandEvent::Release = self.hands[i].command(cmd.action) {
            let name = cmd.hand.clone();
            self.release_held_by(&name);
        }
        Ok(())
    }

    fn grip_state(&self) -> GripState {
        let name = |l: LinkId| self.spec.model.links[l].name.clone();
        GripState {
            stamp_us: self.sensors.stamp.us(),
            contacts: self
                .world
                .link_contacts()
                .into_iter()
                .map(|(l, object)| Contact {
                    link: name(l),
                    object,
                })
                .collect(),
            holding: self
                .held
                .iter()
                .map(|(o, _, _, holder)| (holder.clone(), o.clone()))
                .collect(),
            grasped_with: self
                .grasped_with
                .iter()
                .filter(|(h, o, _)| self.held.iter().any(|x| x.0 == *o && x.3 == *h))
                .flat_map(|(_, o, links)| {
                    links.iter().map(|&l| Contact {
                        link: name(l),
                        object: o.clone(),
                    })
                })
                .collect(),
        }
    }

    fn base_pose(&self) -> Option<Isometry3<f64>> {
        Some(self.spec.base_pose)
    }

    fn command_base(&mut self, pose: &Isometry3<f64>) -> Result<(), HardwareError> {
        self.set_base_pose(*pose)
            .map_err(HardwareError::Unsupported)
    }
}

impl SimTruth for SimHardware {
    fn true_positions(&self) -> &[f64] {
        match &self.plant {
            Plant::Actuator(p) => p.q(),
            Plant::Multibody(p) => p.q(),
        }
    }

    fn true_velocities(&self) -> &[f64] {
        match &self.plant {
            Plant::Actuator(p) => p.qd(),
            Plant::Multibody(p) => p.qd(),
        }
    }

    fn object_pose(&self, name: &str) -> Option<Isometry3<f64>> {
        self.world.object_pose(name)
    }

    fn particle_positions(&self) -> Vec<nalgebra::Point3<f64>> {
        self.world.particle_positions()
    }

    fn active_bodies(&self) -> usize {
        self.world.active_bodies()
    }

    fn slide(&self, name: &str) -> Option<f64> {
        self.world.slide(name)
    }

    fn wall_times(&self) -> SimWallTimes {
        self.wall
    }
}

impl<H: SimTruth + Hardware> SimTruth for crate::hardware::SafetyLimits<H> {
    fn true_positions(&self) -> &[f64] {
        self.inner().true_positions()
    }
    fn true_velocities(&self) -> &[f64] {
        self.inner().true_velocities()
    }
    fn object_pose(&self, name: &str) -> Option<Isometry3<f64>> {
        self.inner().object_pose(name)
    }
    fn particle_positions(&self) -> Vec<nalgebra::Point3<f64>> {
        self.inner().particle_positions()
    }
    fn active_bodies(&self) -> usize {
        self.inner().active_bodies()
    }
    fn slide(&self, name: &str) -> Option<f64> {
        self.inner().slide(name)
    }
    fn wall_times(&self) -> SimWallTimes {
        self.inner().wall_times()
    }
}
