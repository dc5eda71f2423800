//! Which links of articulated chains are near a collider, measured again only when the motion
//! since the last measurement could have closed the gap.
//!
//! A link's distance to everything it can collide with changes by at most how far the link and
//! the others moved. So after a measurement finds a lower bound `d` on a link's clearance (the
//! gap between world boxes where that is already more than the threshold `near`, else parry's
//! shape-to-shape distance), the link stays farther than `near` for as long as the bound on
//! everything's motion since then is below `d − near`. The bound on a collider's motion between
//! two refreshes is `|Δt| + 2·r·sin(θ/2)`: its origin's travel plus the chord that its turn by θ
//! sweeps at `r`, the farthest point of its shape from that origin. The decisions are those of
//! measuring every link against every collider on every step (a test holds the cache to that),
//! as long as parry reports no more than [`PARRY_DISTANCE_TOLERANCE`] above the true distance;
//! only the measurements that cannot change them are skipped. A collider's shape is taken as
//! fixed (stovsg never replaces one); a new collider, or one enabled or regrouped, counts as
//! having moved without bound.
//!
//! parry's BVH and Rapier's broad phase are not used here: their boxes are those of the last
//! collision detection, and the bound needs the boxes of the poses now.

use glam::{Quat, Vec3};
use rapier3d::prelude::*;

/// How much farther than the threshold (m) a measurement looks, so that a link far from
/// everything is measured again only after the scene has moved about this much.
pub const CLEARANCE_SLACK: f32 = 0.05;

/// Added to every collider's motion bound (m) each refresh, so that rounding in the bound cannot
/// let a link come within the threshold unmeasured.
const ROUNDING: f32 = 1e-5;

/// How much more than the true distance (m) parry's shape-to-shape distance may report. Its GJK
/// stops once its bounds agree to about `sqrt(10·ε) ≈ 1.1e-3` of the shapes' extent, and it
/// reports the upper one (a real pair of points): 0.3 mm too far was seen between an arm link and
/// a can lying down (issue 19's twelfth pass in BENCHMARKS.md). A measured distance gives a
/// budget only after this is taken off; a decision at a measurement uses the distance as parry
/// reports it, as measuring on every step does.
pub const PARRY_DISTANCE_TOLERANCE: f32 = 0.003;

/// A collider as the last refresh saw it.
#[derive(Clone, Copy, Debug)]
struct Tracked {
    handle: ColliderHandle,
    translation: Vec3,
    rotation: Quat,
    /// How far its shape reaches from its origin (m).
    reach: f32,
    enabled: bool,
    groups: InteractionGroups,
    /// Its world box, kept while its pose stays the same.
    aabb: Option<Aabb>,
    /// For a link: how much motion (m) may still happen before it could be within the
    /// threshold of something; `None`: measure.
    budget: Option<f32>,
}

/// The clearance cache of a world's articulated-chain links (see the module docs).
#[derive(Debug, Default)]
pub struct ChainClearance {
    /// Every collider as the last refresh saw it, by its handle's index.
    tracked: Vec<Option<Tracked>>,
    /// How far each collider moved since the last refresh, at most (m), by handle index.
    moved: Vec<f32>,
    /// Shape-to-shape measurements taken (for tests and benchmarks).
    measurements: u64,
}

fn slot(h: ColliderHandle) -> usize {
    h.into_raw_parts().0 as usize
}

impl ChainClearance {
    /// An empty cache: the first refresh measures every link.
    pub fn new() -> ChainClearance {
        ChainClearance::default()
    }

    /// Shape-to-shape clearance measurements taken so far (each covers one link collider).
    pub fn measurements(&self) -> u64 {
        self.measurements
    }

    /// The dynamic links of articulated chains that touch something (a contact point at the last
    /// collision detection, which includes Rapier's contact prediction distance) or whose shape is
    /// within `near` (m) of an enabled, non-sensor collider of another body it can collide with.
    /// Call once per step: the motion bounds are taken between calls.
    pub fn links_near(&mut self, p: &PhysicsWorld, near: f32) -> Vec<RigidBodyHandle> {
        let dynamic_link = |b: RigidBodyHandle| {
            p.multibody_joints.rigid_body_link(b).is_some()
                && p.bodies.get(b).is_some_and(|b| b.is_dynamic())
        };
        let link_of = |c: &Collider| c.parent().filter(|b| dynamic_link(*b));
        let mut near_links: Vec<RigidBodyHandle> = p
            .narrow_phase
            .contact_pairs()
            .filter(|pair| pair.manifolds().iter().any(|m| !m.points.is_empty()))
            .flat_map(|pair| [pair.collider1, pair.collider2])
            .filter_map(|c| link_of(p.colliders.get(c)?))
            .collect();

        // How far each collider moved since the last refresh, at most (a new one, or one whose
        // enabled state or groups changed, as if from infinitely far); the largest among the
        // links and among everything else; the groups the links are in and look for.
        let (mut links_moved, mut others_moved) = (0.0f32, 0.0f32);
        let (mut link_members, mut link_filters) = (Group::NONE, Group::NONE);
        let slots = p
            .colliders
            .iter()
            .map(|(h, _)| slot(h) + 1)
            .max()
            .unwrap_or(0);
        if self.tracked.len() < slots {
            self.tracked.resize(slots, None);
            self.moved.resize(slots, f32::INFINITY);
        }
        for (h, c) in p.colliders.iter() {
            let i = slot(h);
            let now = c.position();
            // A removed collider's entry stays until its index is reused, with another handle.
            let old = self.tracked[i].filter(|t| t.handle == h);
            // Comparable: the same collider, enabled and grouped as before.
            let comparable =
                old.filter(|t| t.enabled == c.is_enabled() && t.groups == c.collision_groups());
            let same = comparable
                .is_some_and(|t| t.translation == now.translation && t.rotation == now.rotation);
            let moved = match comparable {
                _ if same => 0.0,
                Some(t) => {
                    // A turn by θ moves a point at distance r from the axis's origin by
                    // 2·r·sin(θ/2), and sin(θ/2) is the length of the turn's vector part.
                    let turn = now.rotation * t.rotation.inverse();
                    let sin_half = Vec3::new(turn.x, turn.y, turn.z).length();
                    (now.translation - t.translation).length() + 2.0 * sin_half * t.reach + ROUNDING
                }
                _ => f32::INFINITY,
            };
            self.moved[i] = moved;
            if link_of(c).is_some() {
                links_moved = links_moved.max(moved);
                link_members |= c.collision_groups().memberships;
                link_filters |= c.collision_groups().filter;
            } else if !c.is_sensor() {
                others_moved = others_moved.max(moved);
            }
            let reach = old.map_or_else(
                || {
                    let sphere = c.shape().compute_local_bounding_sphere();
                    sphere.center.length() + sphere.radius
                },
                |t| t.reach,
            );
            self.tracked[i] = Some(Tracked {
                handle: h,
                translation: now.translation,
                rotation: now.rotation,
                reach,
                enabled: c.is_enabled(),
                groups: c.collision_groups(),
                aabb: old.and_then(|t| t.aabb).filter(|_| same),
                budget: old.and_then(|t| t.budget),
            });
        }

        let partner = |c: &Collider, b: RigidBodyHandle, other: &Collider| {
            other.parent() != Some(b)
                && other.is_enabled()
                && !other.is_sensor()
                && c.collision_groups().test(other.collision_groups())
        };
        for (h, c) in p.colliders.iter() {
            let Some(b) = link_of(c) else { continue };
            let i = slot(h);
            if near_links.contains(&b) {
                // Touching: near whatever the distance; measured again once it is not.
                self.set_budget(i, None);
                continue;
            }
            // A link that may collide with other links is bounded by their motion too.
            let groups = c.collision_groups();
            let with_links = !(groups.filter & link_members).is_empty()
                || !(groups.memberships & link_filters).is_empty();
            let others = if with_links {
                others_moved.max(links_moved)
            } else {
                others_moved
            };
            let budget = self.tracked[i].and_then(|t| t.budget).unwrap_or(0.0);
            let left = budget - self.moved[i] - others;
            if left > 0.0 {
                self.set_budget(i, Some(left));
                continue;
            }
            self.measurements += 1;
            let mine = c.compute_aabb();
            // Near if parry puts a partner within `near`; else a lower bound on the link's
            // distance to everything: the boxes' gap where that is already farther than `near`,
            // else parry's distance less its tolerance.
            let mut clearance = near + CLEARANCE_SLACK;
            let mut is_near = false;
            for (o, other) in p.colliders.iter() {
                if !partner(c, b, other) {
                    continue;
                }
                let gap = aabb_gap(&mine, &self.aabb(o, other));
                if gap > near {
                    clearance = clearance.min(gap);
                    continue;
                }
                // A pair of shapes parry cannot measure counts as touching.
                let d = rapier3d::parry::query::distance(
                    c.position(),
                    c.shape(),
                    other.position(),
                    other.shape(),
                )
                .map_or(0.0, |d| d.distance);
                if d <= near {
                    is_near = true;
                    break;
                }
                clearance = clearance.min(d - PARRY_DISTANCE_TOLERANCE);
            }
            if is_near {
                self.set_budget(i, None);
                if !near_links.contains(&b) {
                    near_links.push(b);
                }
            } else {
                self.set_budget(i, Some(clearance - near));
            }
        }
        near_links
    }

    fn set_budget(&mut self, i: usize, budget: Option<f32>) {
        if let Some(t) = self.tracked[i].as_mut() {
            t.budget = budget;
        }
    }

    /// A collider's world box, computed once per pose it takes.
    fn aabb(&mut self, h: ColliderHandle, c: &Collider) -> Aabb {
        match self.tracked.get_mut(slot(h)).and_then(|t| t.as_mut()) {
            Some(t) => *t.aabb.get_or_insert_with(|| c.compute_aabb()),
            None => c.compute_aabb(),
        }
    }
}

/// The distance between two boxes (0 where they overlap): never more than that between any two
/// shapes inside them.
fn aabb_gap(a: &Aabb, b: &Aabb) -> f32 {
    (a.mins - b.maxs)
        .max(b.mins - a.maxs)
        .max(Vec3::ZERO)
        .length()
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// A world with a fixed base, one dynamic link on a revolute joint (a cylinder 10 cm from its
    /// collider's origin, so that turns move it), a parentless table, a free dynamic cone (the
    /// "ball"; cylinder and cone take parry's GJK), a sensor, a disabled box and a box in a
    /// group the link ignores. Returns it, the link's collider and the ball's.
    fn world(ball_at: Vec3) -> (PhysicsWorld, ColliderHandle, ColliderHandle) {
        let mut p = PhysicsWorld::new();
        let base = p.insert_body(RigidBodyBuilder::fixed());
        let link = p.insert_body(RigidBodyBuilder::dynamic());
        p.insert_multibody_joint(base, link, RevoluteJointBuilder::new(Vec3::Z))
            .expect("a chain");
        let objects = InteractionGroups::new(Group::GROUP_1, Group::ALL, InteractionTestMode::And);
        let arm = InteractionGroups::new(Group::GROUP_2, Group::GROUP_1, InteractionTestMode::And);
        let link_collider = p.insert_collider(
            ColliderBuilder::compound(vec![(
                Pose::from_translation(Vec3::new(0.0, 0.1, 0.0)),
                SharedShape::cylinder(0.05, 0.02),
            )])
            .collision_groups(arm),
            Some(link),
        );
        p.insert_collider(
            ColliderBuilder::cuboid(0.5, 0.5, 0.02)
                .translation(Vec3::new(0.0, 0.0, -0.2))
                .collision_groups(objects),
            None,
        );
        let ball_body = p.insert_body(RigidBodyBuilder::dynamic());
        let ball = p.insert_collider(
            ColliderBuilder::cone(0.03, 0.03)
                .translation(ball_at)
                .collision_groups(objects),
            Some(ball_body),
        );
        p.insert_collider(
            ColliderBuilder::ball(0.5)
                .sensor(true)
                .collision_groups(objects),
            None,
        );
        p.insert_collider(
            ColliderBuilder::cuboid(0.1, 0.1, 0.1)
                .enabled(false)
                .collision_groups(objects),
            None,
        );
        p.insert_collider(
            ColliderBuilder::cuboid(0.1, 0.1, 0.1).collision_groups(InteractionGroups::new(
                Group::GROUP_3,
                Group::GROUP_3,
                InteractionTestMode::And,
            )),
            None,
        );
        (p, link_collider, ball)
    }

    /// Near as measuring every pair on every refresh decides.
    fn near_by_brute_force(p: &PhysicsWorld, link: ColliderHandle, near: f32) -> bool {
        let c = &p.colliders[link];
        p.colliders.iter().any(|(o, other)| {
            o != link
                && other.is_enabled()
                && !other.is_sensor()
                && c.collision_groups().test(other.collision_groups())
                && rapier3d::parry::query::distance(
                    c.position(),
                    c.shape(),
                    other.position(),
                    other.shape(),
                )
                .map_or(true, |d| d.distance <= near)
        })
    }

    fn moved(pose: &Pose, step: [f32; 6]) -> Pose {
        let turn = Quat::from_scaled_axis(Vec3::new(step[3], step[4], step[5]));
        Pose::from_parts(
            pose.translation + Vec3::new(step[0], step[1], step[2]),
            turn * pose.rotation,
        )
    }

    /// Whatever the link (shifts and turns) and the ball do, the cache decides as measuring on
    /// every refresh does; the walks cross the threshold, so both decisions are taken often.
    #[test]
    fn the_cache_decides_as_measuring_every_step_does() {
        // Each step either turns the link (up to 0.1 rad about each axis, moving its box up to
        // 1.5 cm) or moves the ball (up to 1.5 cm along each axis) and the link a little.
        let walk = proptest::collection::vec(
            (
                any::<bool>(),
                proptest::array::uniform3(-0.1f32..0.1),
                proptest::array::uniform3(-0.015f32..0.015),
            ),
            1..120,
        );
        let decided = std::cell::Cell::new([0usize, 0]);
        let mut runner = proptest::test_runner::TestRunner::new(ProptestConfig::with_cases(256));
        runner
            .run(&walk, |steps| {
                let (mut p, link, ball) = world(Vec3::new(0.08, 0.1, 0.0));
                let mut cache = ChainClearance::new();
                for (turns, turn, shift) in steps {
                    let (link_step, ball_step) = if turns {
                        ([0.0, 0.0, 0.0, turn[0], turn[1], turn[2]], [0.0; 6])
                    } else {
                        let [x, y, z] = shift;
                        (
                            [0.2 * x, 0.2 * y, 0.2 * z, 0.0, 0.0, 0.0],
                            [x, y, z, 0.0, 0.0, 0.0],
                        )
                    };
                    let c = &mut p.colliders[link];
                    let pose = moved(c.position(), link_step);
                    c.set_position(pose);
                    let b = &mut p.colliders[ball];
                    let pose = moved(b.position(), ball_step);
                    b.set_position(pose);
                    let cached = !cache.links_near(&p, 0.025).is_empty();
                    prop_assert_eq!(cached, near_by_brute_force(&p, link, 0.025));
                    let mut d = decided.get();
                    d[cached as usize] += 1;
                    decided.set(d);
                }
                Ok(())
            })
            .unwrap();
        let [far, near] = decided.get();
        assert!(far > 100 && near > 100, "far {far}, near {near}");
    }

    #[test]
    fn a_link_far_from_everything_is_measured_once_until_something_comes_near() {
        let (mut p, link, ball) = world(Vec3::new(0.3, 0.1, 0.0));
        let mut cache = ChainClearance::new();
        for _ in 0..100 {
            assert!(cache.links_near(&p, 0.025).is_empty());
        }
        assert_eq!(cache.measurements(), 1);
        // The ball comes towards the link, 1 cm a refresh, until it is within 2.5 cm.
        let mut refreshes = 0;
        loop {
            let b = &mut p.colliders[ball];
            let pose = moved(b.position(), [-0.01, 0.0, 0.0, 0.0, 0.0, 0.0]);
            b.set_position(pose);
            refreshes += 1;
            if !cache.links_near(&p, 0.025).is_empty() {
                break;
            }
            assert!(refreshes < 40, "the ball never came near");
        }
        assert!(near_by_brute_force(&p, link, 0.025));
        let gap = rapier3d::parry::query::distance(
            p.colliders[link].position(),
            p.colliders[link].shape(),
            p.colliders[ball].position(),
            p.colliders[ball].shape(),
        )
        .expect("measurable");
        assert!(
            gap.distance <= 0.025 && gap.distance > 0.015,
            "{}",
            gap.distance
        );
        // Far, it was measured again only as the slack ran out; near, on every refresh.
        assert!(
            cache.measurements() < 1 + refreshes,
            "{}",
            cache.measurements()
        );
    }

    #[test]
    fn a_collider_enabled_later_is_measured_at_once() {
        let (mut p, link, _) = world(Vec3::new(0.3, 0.1, 0.0));
        let mut cache = ChainClearance::new();
        assert!(cache.links_near(&p, 0.025).is_empty());
        let hidden = p
            .colliders
            .iter()
            .find(|(_, c)| !c.is_enabled())
            .map(|(h, _)| h)
            .expect("the disabled box");
        p.colliders[hidden].set_enabled(true);
        assert!(near_by_brute_force(&p, link, 0.025));
        assert!(!cache.links_near(&p, 0.025).is_empty());
    }

    #[test]
    fn the_gap_between_boxes_is_zero_when_they_overlap_and_euclidean_otherwise() {
        let a = Aabb::new(Vec3::ZERO, Vec3::ONE);
        let overlapping = Aabb::new(Vec3::splat(0.5), Vec3::splat(2.0));
        assert_eq!(aabb_gap(&a, &overlapping), 0.0);
        let beside = Aabb::new(Vec3::new(3.0, 0.0, 0.0), Vec3::new(4.0, 1.0, 1.0));
        assert_eq!(aabb_gap(&a, &beside), 2.0);
        assert_eq!(aabb_gap(&beside, &a), 2.0);
        let corner = Aabb::new(Vec3::new(4.0, 5.0, 1.0), Vec3::new(5.0, 6.0, 2.0));
        assert!((aabb_gap(&a, &corner) - 5.0).abs() < 1e-6);
    }
}
