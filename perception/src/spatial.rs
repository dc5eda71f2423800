//! Spatial relations between the 3D nodes of a frame graph, and the paper's resolution of
//! relation proposals that come with an interaction box.
//!
//! Geometric inference (world frame z up; left/right and in-front/behind from the camera's point
//! of view), with the thresholds in [`SpatialConfig`]:
//! - `on(a, b)`: a's bottom within `contact_tol` of b's top, a's centre over b's footprint;
//! - `inside(a, b)`: at least `inside_fraction` of a's box volume lies in b's box, and a is smaller;
//! - `next_to(a, b)`: footprints closer than `near_gap` (and neither on nor inside the other);
//! - `left_of` / `right_of`, `in_front_of` / `behind`: for pairs closer than `view_range`, the
//!   centroid offset in the camera frame beyond `view_margin` along x (image right) or z (depth).

use glam::Vec3;
use serde::{Deserialize, Serialize};

use crate::Pose;

/// A spatial relation `subject relation object`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Relation {
    /// Resting on top of.
    On,
    /// Contained in.
    Inside,
    /// Beside, close.
    NextTo,
    /// Left of, as the camera sees it.
    LeftOf,
    /// Right of, as the camera sees it.
    RightOf,
    /// Nearer the camera than.
    InFrontOf,
    /// Farther from the camera than.
    Behind,
}

/// Thresholds of the geometric inference.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct SpatialConfig {
    /// Vertical tolerance for `on` (m).
    pub contact_tol: f32,
    /// Footprint slack for `on` (m).
    pub footprint_slack: f32,
    /// Volume fraction for `inside`.
    pub inside_fraction: f32,
    /// Largest footprint gap for `next_to` (m).
    pub near_gap: f32,
    /// Pairs farther apart than this get no view relations (m).
    pub view_range: f32,
    /// Smallest camera-frame offset for a view relation (m).
    pub view_margin: f32,
}

impl Default for SpatialConfig {
    fn default() -> Self {
        Self {
            contact_tol: 0.02,
            footprint_slack: 0.01,
            inside_fraction: 0.7,
            near_gap: 0.10,
            view_range: 0.5,
            view_margin: 0.03,
        }
    }
}

/// An axis-aligned 3D box (centre, full size).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Box3 {
    /// Centre (m).
    pub centre: Vec3,
    /// Full extents (m).
    pub size: Vec3,
}

impl Box3 {
    fn min(&self) -> Vec3 {
        self.centre - self.size / 2.0
    }
    fn max(&self) -> Vec3 {
        self.centre + self.size / 2.0
    }
    fn volume(&self) -> f32 {
        self.size.x * self.size.y * self.size.z
    }
    fn overlap_volume(&self, o: &Box3) -> f32 {
        let d = (self.max().min(o.max()) - self.min().max(o.min())).max(Vec3::ZERO);
        d.x * d.y * d.z
    }
    /// Horizontal gap between footprints (0 when they overlap).
    fn footprint_gap(&self, o: &Box3) -> f32 {
        let dx = (self.min().x - o.max().x)
            .max(o.min().x - self.max().x)
            .max(0.0);
        let dy = (self.min().y - o.max().y)
            .max(o.min().y - self.max().y)
            .max(0.0);
        (dx * dx + dy * dy).sqrt()
    }
}

/// The relations of `a` to `b` (a is the subject).
pub fn relations(
    a: &Box3,
    b: &Box3,
    world_from_camera: &Pose,
    cfg: &SpatialConfig,
) -> Vec<Relation> {
    let mut out = Vec::new();
    let on = (a.min().z - b.max().z).abs() <= cfg.contact_tol
        && a.centre.x >= b.min().x - cfg.footprint_slack
        && a.centre.x <= b.max().x + cfg.footprint_slack
        && a.centre.y >= b.min().y - cfg.footprint_slack
        && a.centre.y <= b.max().y + cfg.footprint_slack;
    let inside = a.volume() < b.volume()
        && a.volume() > 0.0
        && a.overlap_volume(b) >= cfg.inside_fraction * a.volume();
    if inside {
        out.push(Relation::Inside);
    } else if on {
        out.push(Relation::On);
    }
    let b_in_a = b.volume() < a.volume()
        && b.volume() > 0.0
        && b.overlap_volume(a) >= cfg.inside_fraction * b.volume();
    if !inside && !on && !b_in_a && a.footprint_gap(b) < cfg.near_gap {
        out.push(Relation::NextTo);
    }
    if a.centre.distance(b.centre) <= cfg.view_range {
        let cam = world_from_camera.inverse();
        let (pa, pb) = (cam.transform_point(a.centre), cam.transform_point(b.centre));
        if pa.x < pb.x - cfg.view_margin {
            out.push(Relation::LeftOf);
        } else if pa.x > pb.x + cfg.view_margin {
            out.push(Relation::RightOf);
        }
        if pa.z < pb.z - cfg.view_margin {
            out.push(Relation::InFrontOf);
        } else if pa.z > pb.z + cfg.view_margin {
            out.push(Relation::Behind);
        }
    }
    out
}

/// An image box (u_min, v_min, u_max, v_max) in pixels, continuous coordinates.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Box2(pub [f32; 4]);

impl Box2 {
    /// Area (px²).
    pub fn area(&self) -> f32 {
        let [a, b, c, d] = self.0;
        (c - a).max(0.0) * (d - b).max(0.0)
    }
    /// The smallest box containing both.
    pub fn union(&self, o: &Box2) -> Box2 {
        let ([a, b, c, d], [e, f, g, h]) = (self.0, o.0);
        Box2([a.min(e), b.min(f), c.max(g), d.max(h)])
    }
    /// Intersection over union.
    pub fn iou(&self, o: &Box2) -> f32 {
        let ([a, b, c, d], [e, f, g, h]) = (self.0, o.0);
        let inter = Box2([a.max(e), b.max(f), c.min(g), d.min(h)]).area();
        let u = self.area() + o.area() - inter;
        if u > 0.0 { inter / u } else { 0.0 }
    }
    /// Centre.
    pub fn centre(&self) -> (f32, f32) {
        let [a, b, c, d] = self.0;
        ((a + c) / 2.0, (b + d) / 2.0)
    }
    /// Diagonal length.
    pub fn diag(&self) -> f32 {
        let [a, b, c, d] = self.0;
        ((c - a).powi(2) + (d - b).powi(2)).sqrt()
    }
}

/// Weights of the relation-resolution cost.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ResolveWeights {
    /// w_iou.
    pub iou: f32,
    /// w_area.
    pub area: f32,
    /// w_ctr.
    pub centre: f32,
}

impl Default for ResolveWeights {
    fn default() -> Self {
        Self {
            iou: 1.0,
            area: 0.5,
            centre: 1.0,
        }
    }
}

/// The paper's cost of explaining interaction zone `z` by the pair whose union box is `u`:
/// w_iou·(1 − IoU(u, z)) + w_area·|log(A(u)/A(z))| + w_ctr·‖ctr(u) − ctr(z)‖ / diag(z).
pub fn resolution_cost(u: &Box2, z: &Box2, w: &ResolveWeights) -> f32 {
    let (cu, cz) = (u.centre(), z.centre());
    let d = ((cu.0 - cz.0).powi(2) + (cu.1 - cz.1).powi(2)).sqrt();
    let area = (u.area().max(1e-6) / z.area().max(1e-6)).ln().abs();
    w.iou * (1.0 - u.iou(z)) + w.area * area + w.centre * d / z.diag().max(1e-6)
}

/// Among candidate partners of `subject` for a relation proposed with interaction zone `zone`,
/// the one whose pair (union with the subject's box) has the unique minimum cost; `None` when there
/// is no candidate or the minimum is tied (within `1e-6`).
pub fn resolve(
    subject: &Box2,
    candidates: &[Box2],
    zone: &Box2,
    w: &ResolveWeights,
) -> Option<usize> {
    let costs: Vec<f32> = candidates
        .iter()
        .map(|c| resolution_cost(&subject.union(c), zone, w))
        .collect();
    let (best, &c) = costs.iter().enumerate().min_by(|a, b| a.1.total_cmp(b.1))?;
    let tied = costs
        .iter()
        .enumerate()
        .any(|(i, x)| i != best && (x - c).abs() < 1e-6);
    (!tied).then_some(best)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn b(c: [f32; 3], s: [f32; 3]) -> Box3 {
        Box3 {
            centre: Vec3::from(c),
            size: Vec3::from(s),
        }
    }

    /// A camera at (2, 0, 0.5) looking along −x: image right is world +y, depth is −x.
    fn cam() -> Pose {
        Pose::look_at(Vec3::new(2.0, 0.0, 0.5), Vec3::new(0.0, 0.0, 0.5), Vec3::Z).unwrap()
    }

    #[test]
    fn geometric_relations_on_hand_made_boxes() {
        let cfg = SpatialConfig::default();
        let tray = b([0.0, 0.0, 0.006], [0.3, 0.2, 0.012]);
        let mug = b([0.05, 0.0, 0.0595], [0.08, 0.08, 0.095]);
        assert!(relations(&mug, &tray, &cam(), &cfg).contains(&Relation::On));
        let bowl = b([0.0, 0.5, 0.05], [0.16, 0.16, 0.1]);
        let apple = b([0.0, 0.5, 0.04], [0.07, 0.07, 0.07]);
        let r = relations(&apple, &bowl, &cam(), &cfg);
        assert!(
            r.contains(&Relation::Inside) && !r.contains(&Relation::NextTo),
            "{r:?}"
        );
        // Two cans 4 cm apart along y: next to; the one at larger y is to the camera's right.
        let c1 = b([0.0, 0.0, 0.06], [0.066, 0.066, 0.12]);
        let c2 = b([0.0, 0.106, 0.06], [0.066, 0.066, 0.12]);
        let r = relations(&c2, &c1, &cam(), &cfg);
        assert!(
            r.contains(&Relation::NextTo) && r.contains(&Relation::RightOf),
            "{r:?}"
        );
        assert!(relations(&c1, &c2, &cam(), &cfg).contains(&Relation::LeftOf));
        // One 20 cm nearer the camera (larger x): in front.
        let c3 = b([0.2, 0.0, 0.06], [0.066, 0.066, 0.12]);
        assert!(relations(&c3, &c1, &cam(), &cfg).contains(&Relation::InFrontOf));
        assert!(relations(&c1, &c3, &cam(), &cfg).contains(&Relation::Behind));
        // Far apart: nothing.
        let far = b([0.0, 2.0, 0.06], [0.066, 0.066, 0.12]);
        assert!(relations(&far, &c1, &cam(), &cfg).is_empty());
    }

    #[test]
    fn the_resolution_cost_on_hand_computed_values() {
        let w = ResolveWeights::default();
        let z = Box2([0.0, 0.0, 10.0, 10.0]);
        // Identical boxes cost nothing.
        assert!(resolution_cost(&z, &z, &w).abs() < 1e-6);
        // u = [0,0,20,10]: IoU = 100/200 = 0.5; |log 2| = 0.6931; centre offset 5 / diag 14.142.
        let u = Box2([0.0, 0.0, 20.0, 10.0]);
        let want = 1.0 * 0.5 + 0.5 * 2f32.ln() + 1.0 * 5.0 / 200f32.sqrt();
        assert!((resolution_cost(&u, &z, &w) - want).abs() < 1e-5);
    }

    #[test]
    fn ambiguous_partners_resolve_to_the_unique_best_pair() {
        let w = ResolveWeights::default();
        // "the orange next to the hand": hand at [100,100,140,140], oranges left and far right.
        let hand = Box2([100.0, 100.0, 140.0, 140.0]);
        let near = Box2([60.0, 105.0, 95.0, 140.0]);
        let far = Box2([300.0, 105.0, 335.0, 140.0]);
        let zone = Box2([60.0, 100.0, 140.0, 140.0]);
        assert_eq!(resolve(&hand, &[far, near], &zone, &w), Some(1));
        // Two candidates mirrored about the zone centre tie: no unique answer.
        let left = Box2([60.0, 100.0, 100.0, 140.0]);
        let right = Box2([140.0, 100.0, 180.0, 140.0]);
        let zone = Box2([60.0, 100.0, 180.0, 140.0]);
        assert_eq!(resolve(&hand, &[left, right], &zone, &w), None);
        assert_eq!(resolve(&hand, &[], &zone, &w), None);
    }
}
