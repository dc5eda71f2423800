//! The simulated tabletop: a Rapier world stepped at a fixed rate, with scripted kinematic bodies.

use glam::Vec3;
use rapier3d::math::Pose as RPose;
use rapier3d::prelude::*;
use stovsg_core::Pose;

use crate::chain_clearance::ChainClearance;
use crate::error::{SimError, SimResult};
use crate::ground_truth::ObjectState;
use crate::instance::{BodyRole, Instance, InstanceId};
use crate::scene::{BodyKind, Scene};
use crate::shape::Shape;

/// Angular damping of dynamic objects (1/s), standing in for rolling resistance.
pub const ROLLING_DAMPING: f32 = 1.5;

/// How long (s) an articulated chain keeps the full substep count after a link was last near
/// something: a chain pushed against something can bounce clear of it for a step and back.
pub const CHAIN_CONTACT_HOLD: f64 = 0.1;

/// How near (m) an articulated chain's link may come to a collider before the chain takes the
/// full substep count: the end of a grasp's descent, the fingers' closing and opening, and a
/// put-down all happen this close, and are solved as on every substep. (A finger's motor and
/// its mimic coupling answer the substep count too: with only contact points counting, a block
/// grasped by its top landed 13 mm off instead of 8 mm, and with an earlier form of this check
/// at 1 cm it did too; issue 19's eleventh pass in BENCHMARKS.md.)
pub const CHAIN_NEAR: f32 = 0.025;

/// How far below the table top (m) a falling body is taken as lost: it is frozen there and
/// reported by [`SimWorld::lost`] instead of falling forever.
pub const LOST_DEPTH: f32 = 0.5;

/// Converts a perception pose to Rapier's.
pub fn to_rapier(p: &Pose) -> RPose {
    RPose::from_parts(p.translation, p.rotation)
}

/// Converts a Rapier pose to perception's.
pub fn from_rapier(p: &RPose) -> Pose {
    Pose::new(p.translation, p.rotation)
}

/// The world: physics state, instances by id, and the simulation clock.
pub struct SimWorld {
    physics: PhysicsWorld,
    instances: Vec<Instance>,
    time: f64,
    steps: u64,
    dt: f64,
    seed: u64,
    /// Height of the table top (m).
    table_top: f32,
    /// Bodies that fell more than [`LOST_DEPTH`] below the table top, frozen where they were.
    lost: Vec<InstanceId>,
    /// Pushes still to come, in time order.
    pushes: Vec<(InstanceId, crate::scene::Push)>,
    /// Substeps added to Rapier's base count (the free chains' count) for a body in contact:
    /// `solver_iterations − free_chain_iterations` (see [`SimWorld::update_substeps`]).
    contact_extra: usize,
    /// When each articulated chain's link was last near something (s;
    /// [`ChainClearance::links_near`]), for [`CHAIN_CONTACT_HOLD`].
    chain_contact: Vec<(RigidBodyHandle, f64)>,
    /// The step whose contacts `chain_contact` has taken in.
    chain_contact_step: Option<u64>,
    /// The chain links' clearances, measured again only where motion could have closed them.
    clearance: ChainClearance,
}

impl SimWorld {
    /// Builds the world of a scene: the table (id 1) and its objects (ids 2, 3, … in file order).
    pub fn from_scene(scene: &Scene) -> SimResult<SimWorld> {
        let mut physics = PhysicsWorld::new();
        physics.gravity = Vec3::from(scene.physics.gravity);
        physics.integration_parameters.dt = scene.physics.timestep as f32;
        // Rapier's base count is the free chains' one; every other body asks for the rest
        // (`contact_extra`), and a chain asks for it while a link is near something.
        let free = scene.physics.free_chain_substeps();
        physics.integration_parameters.num_solver_iterations = free;
        // Rapier 0.36 predicts contacts 2 cm ahead by default; at tabletop scale that reports
        // (and lets the solver act on) pairs a finger's width apart. 2 mm is plenty at 1/240 s.
        physics
            .integration_parameters
            .normalized_prediction_distance = 0.002;
        physics
            .integration_parameters
            .contact_softness
            .natural_frequency = 120.0;
        physics
            .integration_parameters
            .static_contact_softness
            .natural_frequency = 240.0;
        let mut world = SimWorld {
            physics,
            instances: Vec::new(),
            time: 0.0,
            steps: 0,
            dt: scene.physics.timestep,
            seed: scene.seed,
            table_top: 0.0,
            lost: Vec::new(),
            pushes: Vec::new(),
            contact_extra: scene.physics.solver_iterations.saturating_sub(free),
            chain_contact: Vec::new(),
            chain_contact_step: None,
            clearance: ChainClearance::new(),
        };
        let t = &scene.table;
        let half = Vec3::from(t.size) / 2.0;
        // The table's top face is z = 0 (REP-103 world frame on the table).
        world.table_top = 0.0;
        world
            .add_body(
                InstanceSpec {
                    name: "table".into(),
                    label: "table".into(),
                    synonyms: vec!["desk".into(), "tabletop".into()],
                    shape: Shape::Cuboid { half },
                    colour: t.colour,
                    mass: 1.0,
                    friction: t.friction,
                    body_kind: BodyKind::Fixed,
                    role: BodyRole::Scenery,
                    interior: None,
                },
                Pose::new(
                    Vec3::new(t.centre[0], t.centre[1], -half.z),
                    glam::Quat::IDENTITY,
                ),
                None,
            )
            .map_err(|m| SimError::invalid(&scene.source, "table", m))?;
        for (k, o) in scene.objects.iter().enumerate() {
            let id = world
                .add_body(
                    InstanceSpec {
                        name: o.name.clone(),
                        label: o.kind.label.clone(),
                        synonyms: o.kind.synonyms.clone(),
                        shape: o.kind.shape.clone(),
                        colour: o.kind.colour,
                        mass: o.kind.mass,
                        friction: o.kind.friction,
                        body_kind: o.body,
                        role: BodyRole::Object,
                        interior: o.kind.interior,
                    },
                    o.pose,
                    o.motion.clone(),
                )
                .map_err(|m| SimError::invalid(&scene.source, format!("object[{k}].kind"), m))?;
            world.pushes.extend(o.pushes.iter().map(|p| (id, *p)));
        }
        world
            .pushes
            .sort_by(|a, b| a.1.at.total_cmp(&b.1.at).then(a.0.cmp(&b.0)));
        world.refresh_queries();
        Ok(world)
    }

    /// Adds a body and returns its id. The error is a reason (e.g. a degenerate mesh hull).
    pub fn add_body(
        &mut self,
        spec: InstanceSpec,
        pose: Pose,
        motion: Option<crate::motion::PoseTrack>,
    ) -> Result<InstanceId, String> {
        // A dynamic body with a script rides it kinematically and is released at its end.
        let scripted = spec.body_kind == BodyKind::Dynamic && motion.is_some();
        let builder = match spec.body_kind {
            BodyKind::Dynamic if scripted => {
                RigidBodyBuilder::kinematic_position_based().angular_damping(ROLLING_DAMPING)
            }
            // Rapier has no rolling resistance: a little angular damping stands in for it, so a
            // placed ball or can comes to rest instead of rolling on forever.
            BodyKind::Dynamic => RigidBodyBuilder::dynamic().angular_damping(ROLLING_DAMPING),
            BodyKind::Kinematic => RigidBodyBuilder::kinematic_position_based(),
            BodyKind::Fixed => RigidBodyBuilder::fixed(),
        };
        let collider = spec
            .shape
            .collider(spec.body_kind == BodyKind::Fixed)?
            .mass(spec.mass)
            .friction(spec.friction)
            .restitution(0.0)
            .collision_groups(InteractionGroups::new(
                groups::OBJECTS,
                Group::ALL,
                InteractionTestMode::And,
            ));
        Ok(self.add_custom(spec, builder.pose(to_rapier(&pose)), collider, motion))
    }

    /// Adds a body built by the caller (robot links: multibody members, collision groups, friction
    /// rules). The id is written into the body's and collider's `user_data`.
    pub fn add_custom(
        &mut self,
        spec: InstanceSpec,
        body: RigidBodyBuilder,
        collider: ColliderBuilder,
        motion: Option<crate::motion::PoseTrack>,
    ) -> InstanceId {
        let id = InstanceId(self.instances.len() as u32 + 1);
        let body = self.physics.bodies.insert(body.user_data(id.0 as u128));
        let collider = self.physics.colliders.insert_with_parent(
            collider.user_data(id.0 as u128),
            body,
            &mut self.physics.bodies,
        );
        self.instances.push(Instance {
            id,
            name: spec.name,
            label: spec.label,
            synonyms: spec.synonyms,
            shape: spec.shape,
            colour: spec.colour,
            body_kind: spec.body_kind,
            role: spec.role,
            motion,
            interior: spec.interior,
            body,
            collider,
        });
        id
    }

    /// The Rapier body of an instance.
    pub fn body_handle(&self, id: InstanceId) -> Option<RigidBodyHandle> {
        self.instance(id).map(|i| i.body)
    }

    /// The Rapier collider of an instance.
    pub fn collider_handle(&self, id: InstanceId) -> Option<ColliderHandle> {
        self.instance(id).map(|i| i.collider)
    }

    /// Mutable access to the Rapier state (joints, motors); ids stay valid as long as bodies are
    /// not removed.
    pub fn physics_mut(&mut self) -> &mut PhysicsWorld {
        &mut self.physics
    }

    /// Updates broad and narrow phases without advancing time, so queries see every body now.
    ///
    /// This is a physics step of zero duration: Rapier 0.36's `detect_collisions` would refresh the
    /// queries too, but bodies added before it then never wake up in later steps.
    pub fn refresh_queries(&mut self) {
        let dt = self.physics.integration_parameters.dt;
        self.physics.integration_parameters.dt = 0.0;
        self.physics.step();
        self.physics.integration_parameters.dt = dt;
    }

    /// Advances the clock by one fixed step: kinematic bodies move to their scripted pose at the
    /// end of the step, then physics integrates.
    pub fn step(&mut self) {
        let t_next = (self.steps + 1) as f64 * self.dt;
        let mut movers = Vec::new();
        for inst in &mut self.instances {
            let Some(track) = &inst.motion else { continue };
            let Some(b) = self.physics.bodies.get_mut(inst.body) else {
                continue;
            };
            if inst.body_kind == BodyKind::Dynamic && t_next > track.end_time() + 0.5 * self.dt {
                // The script is over: physics takes the body, at rest where the script left it.
                b.set_body_type(RigidBodyType::Dynamic, true);
                b.set_linvel(Vec3::ZERO, true);
                b.set_angvel(Vec3::ZERO, true);
                inst.motion = None;
            } else {
                let next = to_rapier(&track.sample(t_next));
                let reach = (next.translation - b.translation()).length();
                b.set_next_kinematic_position(next);
                if reach > 0.0 {
                    movers.push((inst.collider, reach));
                }
            }
        }
        self.wake_in_reach(&movers);
        self.apply_pushes(t_next);
        self.update_substeps();
        self.physics.step();
        self.steps += 1;
        self.time = t_next;
        self.freeze_fallen();
    }

    /// Gives every dynamic body its substeps for the step about to be taken: an articulated
    /// chain's link (the arm's multibody) `free_chain_iterations` unless it had a contact point
    /// or came within [`CHAIN_NEAR`] of a collider in the last [`CHAIN_CONTACT_HOLD`]
    /// ([`ChainClearance::links_near`]), every other dynamic body the full `solver_iterations`.
    ///
    /// Substeps are for contacts: they let stiff contacts and grasps converge. A chain moving in
    /// free space only follows its joint motors, which Rapier solves implicitly, and its
    /// per-substep cost (the multibody's mass matrix and its factorisation) is most of a step.
    /// Rapier solves all awake bodies of a scene with a multibody on the largest count any of
    /// them asks for, so the chain gets the full count whenever anything else is awake; the
    /// links' own nearness adds fixed, kinematic and sleeping bodies. Kinematic and fixed bodies
    /// ask for nothing (a scripted body asks once it is released).
    fn update_substeps(&mut self) {
        if self.contact_extra == 0 {
            return;
        }
        self.refresh_chain_contacts();
        let now = self.time;
        let p = &mut self.physics;
        let in_contact = |h: RigidBodyHandle| {
            self.chain_contact
                .iter()
                .any(|(b, t)| *b == h && now - t <= CHAIN_CONTACT_HOLD)
        };
        // Only the bodies whose count changes are touched: a mutable borrow marks a body modified.
        let changes: Vec<(RigidBodyHandle, usize)> = p
            .bodies
            .iter()
            .filter_map(|(h, body)| {
                let free_chain = p.multibody_joints.rigid_body_link(h).is_some() && !in_contact(h);
                let extra = if body.is_dynamic() && !free_chain {
                    self.contact_extra
                } else {
                    0
                };
                (body.additional_solver_iterations() != extra).then_some((h, extra))
            })
            .collect();
        for (h, extra) in changes {
            p.bodies[h].set_additional_solver_iterations(extra);
        }
    }

    /// Records the time for every chain link near something now
    /// ([`ChainClearance::links_near`]), once per step.
    fn refresh_chain_contacts(&mut self) {
        if self.chain_contact_step == Some(self.steps) {
            return;
        }
        self.chain_contact_step = Some(self.steps);
        let now = self.time;
        for b in self.clearance.links_near(&self.physics, CHAIN_NEAR) {
            match self.chain_contact.iter_mut().find(|(h, _)| *h == b) {
                Some((_, t)) => *t = now,
                None => self.chain_contact.push((b, now)),
            }
        }
    }

    /// Shape-to-shape clearance measurements of chain links taken so far
    /// ([`ChainClearance::measurements`]).
    pub fn clearance_measurements(&self) -> u64 {
        self.clearance.measurements()
    }

    /// Substeps per step for a body in contact: the scene's `solver_iterations`.
    pub fn solver_iterations(&self) -> usize {
        self.physics.integration_parameters.num_solver_iterations + self.contact_extra
    }

    /// Substeps Rapier gives the articulated chains in the step about to be taken, as far as
    /// the world knows before it: `solver_iterations` if a chain link is (or was, within
    /// [`CHAIN_CONTACT_HOLD`]) near something or any other dynamic body is awake, else
    /// `free_chain_iterations` (see [`crate::scene::PhysicsSpec::free_chain_iterations`]). A
    /// body the step itself wakes or releases (a push, a script's end) is not foreseen, so that
    /// one step may get more.
    pub fn chain_substeps(&mut self) -> usize {
        let free = self.physics.integration_parameters.num_solver_iterations;
        if self.contact_extra == 0 {
            return free;
        }
        self.refresh_chain_contacts();
        let p = &self.physics;
        let is_link = |h: &RigidBodyHandle| p.multibody_joints.rigid_body_link(*h).is_some();
        let other_awake = p
            .bodies
            .iter()
            .any(|(h, b)| b.is_dynamic() && !b.is_sleeping() && !is_link(&h));
        let now = self.time;
        let near = self
            .chain_contact
            .iter()
            .any(|(_, t)| now - t <= CHAIN_CONTACT_HOLD);
        if other_awake || near {
            free + self.contact_extra
        } else {
            free
        }
    }

    /// Gives every push due by the end of the step about to be taken its velocity change (a
    /// dynamic body only; woken).
    fn apply_pushes(&mut self, t_next: f64) {
        let half = 0.5 * self.dt;
        while let Some(&(id, p)) = self.pushes.first() {
            if p.at > t_next - half {
                break;
            }
            self.pushes.remove(0);
            let Some(inst) = self.instance(id) else {
                continue;
            };
            let handle = inst.body;
            if let Some(b) = self.physics.bodies.get_mut(handle)
                && b.is_dynamic()
            {
                let v = b.linvel() + p.velocity;
                b.set_linvel(v, true);
            }
        }
    }

    /// Wakes every sleeping body within reach of a scripted body about to move (its collider's
    /// box grown by the step's travel and a margin). Rapier does not wake a resting body for a
    /// kinematic one until they overlap deeply, so a scripted board would otherwise pass into a
    /// resting object and fling it.
    fn wake_in_reach(&mut self, movers: &[(ColliderHandle, f32)]) {
        const MARGIN: f32 = 0.01;
        let reach: Vec<_> = movers
            .iter()
            .filter_map(|(c, d)| {
                let c = self.physics.colliders.get(*c)?;
                Some(c.compute_aabb().loosened(d + MARGIN))
            })
            .collect();
        if reach.is_empty() {
            return;
        }
        for inst in &self.instances {
            let (Some(b), Some(c)) = (
                self.physics.bodies.get(inst.body),
                self.physics.colliders.get(inst.collider),
            ) else {
                continue;
            };
            if b.is_dynamic() && b.is_sleeping() {
                let aabb = c.compute_aabb();
                if reach.iter().any(|r| r.intersects(&aabb)) {
                    self.physics.bodies[inst.body].wake_up(true);
                }
            }
        }
    }

    /// Freezes every dynamic body that fell more than [`LOST_DEPTH`] below the table top and
    /// records it as lost.
    fn freeze_fallen(&mut self) {
        let floor = self.table_top - LOST_DEPTH;
        for inst in &self.instances {
            let Some(b) = self.physics.bodies.get_mut(inst.body) else {
                continue;
            };
            if b.is_dynamic() && b.translation().z < floor {
                b.set_linvel(Vec3::ZERO, false);
                b.set_angvel(Vec3::ZERO, false);
                b.set_body_type(RigidBodyType::Fixed, false);
                if !self.lost.contains(&inst.id) {
                    self.lost.push(inst.id);
                }
            }
        }
    }

    /// The bodies lost off the table so far (frozen where they fell past [`LOST_DEPTH`]).
    pub fn lost(&self) -> &[InstanceId] {
        &self.lost
    }

    /// Height of the table top (m, world frame).
    pub fn table_top(&self) -> f32 {
        self.table_top
    }

    /// Steps until the clock reaches `t` (s); does nothing if it is already there.
    pub fn step_until(&mut self, t: f64) {
        let dt = self.dt;
        while self.time + 0.5 * dt < t {
            self.step();
        }
    }

    /// Simulation time (s).
    pub fn time(&self) -> f64 {
        self.time
    }

    /// Number of steps taken.
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// The fixed step (s).
    pub fn timestep(&self) -> f64 {
        self.dt
    }

    /// The scene's seed.
    pub fn seed(&self) -> u64 {
        self.seed
    }

    /// All instances, by id order.
    pub fn instances(&self) -> &[Instance] {
        &self.instances
    }

    /// The table: the scene's first instance (id 1), the support `table_top` is measured on.
    pub fn table(&self) -> InstanceId {
        InstanceId(1)
    }

    /// The instance with this id.
    pub fn instance(&self, id: InstanceId) -> Option<&Instance> {
        id.0.checked_sub(1)
            .and_then(|i| self.instances.get(i as usize))
    }

    /// The instance called `name`.
    pub fn find(&self, name: &str) -> Option<&Instance> {
        self.instances.iter().find(|i| i.name == name)
    }

    /// Current pose of an instance's body (world frame).
    pub fn pose(&self, id: InstanceId) -> Option<Pose> {
        let inst = self.instance(id)?;
        self.physics
            .bodies
            .get(inst.body)
            .map(|b| from_rapier(b.position()))
    }

    /// Ground truth of one instance now.
    pub fn state(&self, id: InstanceId) -> SimResult<ObjectState> {
        let inst = self.instance(id).ok_or(SimError::UnknownInstance(id.0))?;
        let body = &self.physics.bodies[inst.body];
        let collider = &self.physics.colliders[inst.collider];
        let aabb = collider.compute_aabb();
        let contacts = self.contacts(id);
        Ok(ObjectState {
            id,
            name: inst.name.clone(),
            label: inst.label.clone(),
            pose: from_rapier(body.position()),
            aabb_min: aabb.mins,
            aabb_max: aabb.maxs,
            linvel: body.linvel(),
            angvel: body.angvel(),
            contacts,
            sleeping: body.is_sleeping(),
        })
    }

    /// The instances `id` touches now (active contacts), sorted; empty for an unknown id.
    pub fn contacts(&self, id: InstanceId) -> Vec<InstanceId> {
        let Some(collider) = self.collider_handle(id) else {
            return Vec::new();
        };
        let mut contacts: Vec<InstanceId> = self
            .physics
            .narrow_phase
            .contact_pairs_with(collider)
            .filter(|p| p.has_any_active_contact())
            .filter_map(|p| {
                let other = if p.collider1 == collider {
                    p.collider2
                } else {
                    p.collider1
                };
                self.physics
                    .colliders
                    .get(other)
                    .map(|c| InstanceId(c.user_data as u32))
            })
            .collect();
        contacts.sort();
        contacts.dedup();
        contacts
    }

    /// Ground truth of every instance now, by id.
    pub fn states(&self) -> Vec<ObjectState> {
        self.instances
            .iter()
            .filter_map(|i| self.state(i.id).ok())
            .collect()
    }

    /// The first body hit by a ray from `origin` along `dir` (need not be normalised) within
    /// `max_dist` (in units of `dir`'s length): its id and the hit parameter.
    pub fn cast_ray(&self, origin: Vec3, dir: Vec3, max_dist: f32) -> Option<(InstanceId, f32)> {
        let ray = Ray::new(origin, dir);
        self.physics
            .cast_ray(&ray, max_dist, true, QueryFilter::default())
            .and_then(|(h, toi)| {
                self.physics
                    .colliders
                    .get(h)
                    .map(|c| (InstanceId(c.user_data as u32), toi))
            })
    }

    /// Read access to the Rapier state, for advanced queries.
    pub fn physics(&self) -> &PhysicsWorld {
        &self.physics
    }
}

/// Collision-group memberships used across the project.
pub mod groups {
    use rapier3d::prelude::Group;
    /// The table and scene objects.
    pub const OBJECTS: Group = Group::GROUP_1;
    /// Robot links that are not fingers.
    pub const ARM: Group = Group::GROUP_2;
    /// Gripper fingers.
    pub const FINGERS: Group = Group::GROUP_3;
}

/// What [`SimWorld::add_body`] needs to know about a new body.
#[derive(Clone, Debug)]
pub struct InstanceSpec {
    /// Unique instance name.
    pub name: String,
    /// Open-vocabulary label.
    pub label: String,
    /// Synonyms.
    pub synonyms: Vec<String>,
    /// Geometry.
    pub shape: Shape,
    /// Linear RGB colour.
    pub colour: [f32; 3],
    /// Mass (kg).
    pub mass: f32,
    /// Friction coefficient.
    pub friction: f32,
    /// How it moves.
    pub body_kind: BodyKind,
    /// What it is to the scene graph.
    pub role: BodyRole,
    /// The open interior, for containers (body frame).
    pub interior: Option<crate::shape::Interior>,
}
