//! Rigid-body physics of the pile (rapier3d): dropping objects into the bin one by one and letting
//! them settle until at rest.
//!
//! The world is rebuilt from the scene for every call (the scene is the single source of truth), so a
//! pile read back from a dataset settles exactly like the one that was generated. Rapier runs
//! single-threaded and is deterministic: the same inputs give the same poses bit for bit.
//!
//! Settings: a small `length_unit` (5 cm) so that rapier's allowed penetration is a quarter of a
//! millimetre (its default of 1 m would allow 5 mm, as thick as a mayonnaise packet), a 5 mm
//! speculative contact margin, contacts recomputed every step (no recycling); a
//! 120 Hz step with CCD so that 1 mm ribbons do not tunnel; no restitution (food and packets do not
//! bounce); light damping, standing in for the energy a real pile loses to deformation.

use parry3d::math::{Pose, Vector};
use parry3d::shape::SharedShape;
use rapier3d::prelude::{ColliderBuilder, PhysicsWorld, RigidBodyBuilder, RigidBodyHandle};

use super::bin::BinSpec;
use super::objects::mass_properties_of;
use super::scene::ObjectProps;

/// One dynamic body to simulate.
pub(crate) struct DynBody<'a> {
    /// Its shape.
    pub shape: &'a SharedShape,
    /// Mass, centre of mass, friction.
    pub props: &'a ObjectProps,
    /// Initial pose.
    pub pose: Pose,
}

/// How a settling run ended.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SettleReport {
    /// Simulated time (s).
    pub time: f32,
    /// Whether every object ended below the rest velocities (otherwise the time limit was hit).
    pub at_rest: bool,
}

/// A rapier world holding the bin and the dynamic bodies.
pub(crate) struct World {
    world: PhysicsWorld,
    handles: Vec<RigidBodyHandle>,
    bin: BinSpec,
}

impl World {
    /// A world with the bin's static environment and no objects.
    pub(crate) fn new(bin: &BinSpec) -> World {
        let mut world = PhysicsWorld::new();
        world.gravity = Vector::new(0.0, 0.0, -9.81);
        world.integration_parameters.dt = bin.settle.dt;
        world.integration_parameters.length_unit = 0.05;
        // 5 mm of speculative contact margin: a body falling at 1 m/s moves 8 mm per step, and
        // contacts must exist before thin parts (1 mm ribbons, 2 mm hinge leaves) pass each other.
        world.integration_parameters.normalized_prediction_distance = 0.1;
        world.integration_parameters.num_solver_iterations = 6;
        // No contact recycling: rapier would keep a pair's contact points until the pair has moved
        // `normalized_contact_recycle_distance * length_unit` = 2.5 mm, more than a packet's seam
        // or a hinge leaf is thick. Stale points held bodies that a rebuilt world (fresh contacts)
        // then let slide, so a stored pile did not stay at rest when simulated again.
        world.integration_parameters.contact_recycling = false;
        for env in bin.environment() {
            let shape = env.shape.to_shape().expect("bin shapes are valid");
            let pose = env.pose.to_pose().expect("bin poses are valid");
            world.insert(RigidBodyBuilder::fixed().pose(pose), ColliderBuilder::new(shape).friction(bin.friction));
        }
        World { world, handles: Vec::new(), bin: bin.clone() }
    }

    /// Adds a dynamic body and returns its index among the dynamic bodies. A compound becomes one
    /// collider per part on the same rigid body (rapier's usual way; a single compound collider
    /// let long compounds sink into the floor slab), with the whole shape's mass properties.
    pub(crate) fn add(&mut self, body: &DynBody) -> usize {
        let mp = body.props.mass_properties.unwrap_or_else(|| mass_properties_of(body.shape, body.props.mass));
        let rb = RigidBodyBuilder::dynamic()
            .pose(body.pose)
            .linear_damping(0.2)
            .angular_damping(0.8)
            .ccd_enabled(true)
            // No sleeping: a sleeping body is frozen even where it would still slide, and the pile
            // must be at rest by its velocities, so that a rebuilt world (after a pick, or from a
            // stored scene) does not start moving again.
            .can_sleep(false)
            .additional_mass_properties(mp);
        let h = self.world.insert_body(rb);
        let parts: Vec<(Pose, SharedShape)> = match body.shape.as_compound() {
            Some(c) => c.shapes().to_vec(),
            None => vec![(Pose::IDENTITY, body.shape.clone())],
        };
        for (pose, shape) in parts {
            let collider =
                ColliderBuilder::new(shape).position(pose).friction(body.props.friction).restitution(0.0).density(0.0);
            self.world.insert_collider(collider, Some(h));
        }
        self.handles.push(h);
        self.handles.len() - 1
    }

    /// Highest point of any dynamic body (z of its world AABB top), or the floor if there are none.
    pub(crate) fn top(&self) -> f32 {
        self.handles
            .iter()
            .flat_map(|h| self.world.bodies[*h].colliders().iter())
            .map(|c| self.world.colliders[*c].compute_aabb().maxs.z)
            .fold(0.0, f32::max)
    }

    /// Advances the simulation by `seconds` (rounded up to whole steps).
    pub(crate) fn run(&mut self, seconds: f32) {
        let steps = (seconds / self.bin.settle.dt).ceil() as usize;
        for _ in 0..steps {
            self.world.step();
        }
    }

    /// Whether every dynamic body is slower than the rest thresholds.
    pub(crate) fn at_rest(&self) -> bool {
        let s = &self.bin.settle;
        self.handles.iter().all(|h| {
            let b = &self.world.bodies[*h];
            b.is_sleeping()
                || (b.linvel().length() < s.rest_linear_velocity && b.angvel().length() < s.rest_angular_velocity)
        })
    }

    /// Steps until at rest on three checks in a row (checked every 1/20 s, and only after 0.2 s, so
    /// that nothing is caught at the top of a bounce or the start of a slide) or until `max_time`.
    pub(crate) fn settle(&mut self, max_time: f32) -> SettleReport {
        let dt = self.bin.settle.dt;
        let check_every = ((0.05 / dt).round() as usize).max(1);
        let max_steps = (max_time / dt).ceil() as usize;
        let min_steps = (0.2 / dt).ceil() as usize;
        let mut calm = 0;
        for step in 1..=max_steps {
            self.world.step();
            if step >= min_steps && step % check_every == 0 {
                calm = if self.at_rest() { calm + 1 } else { 0 };
                if calm == 3 {
                    return SettleReport { time: step as f32 * dt, at_rest: true };
                }
            }
        }
        SettleReport { time: max_steps as f32 * dt, at_rest: self.at_rest() }
    }

    /// Current poses of the dynamic bodies, in insertion order.
    pub(crate) fn poses(&self) -> Vec<Pose> {
        self.handles.iter().map(|h| *self.world.bodies[*h].position()).collect()
    }
}
