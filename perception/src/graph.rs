//! The spatio-temporal graph: the sequence of frame graphs with their latency tags, and the
//! queries the planner needs to recover what the operator saw.

use glam::Vec3;
use serde::{Deserialize, Serialize};

use crate::detector::Aliases;
use crate::frame_graph::{FrameGraph, Node};
use crate::lifting::Footprint;
use crate::tracking::{TemporalEdge, TrackId, TrackerConfig};

/// Frame graphs in capture order, with the tracker settings they were built with (the
/// thresholds behind their temporal edges, which the evaluator and the planners read from here).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct SceneGraph {
    /// The frame graphs M_n.
    pub frames: Vec<FrameGraph>,
    /// The tracker settings (the defaults for graphs saved without them).
    #[serde(default)]
    pub tracker: TrackerConfig,
    /// The detector's class vocabulary: each label with the other words that mean it.
    #[serde(default, skip_serializing_if = "std::collections::BTreeMap::is_empty")]
    pub aliases: Aliases,
}

/// One observation of a track.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct HistoryEntry {
    /// Frame index.
    pub frame: u64,
    /// Observation time τ_n + Δt_n (s).
    pub observed_at: f64,
    /// Centroid then (m).
    pub centroid: Vec3,
    /// Label then.
    pub label: String,
}

/// How far back (s) the scene someone is looking at reaches for tracks the detector missed in
/// the frame they see (see [`SceneGraph::scene_around`]).
pub const MISS_WINDOW: f64 = 0.25;

/// Frames in a row whose depth must show a track's place empty (or out of view) before a planner
/// takes it as gone (see [`SceneGraph::gone_by`]).
pub const GONE_FRAMES: usize = 2;

/// Views of a track whose median volume a comparison of sizes takes (see
/// [`SceneGraph::typical_volume`]).
pub const SIZE_VIEWS: usize = 10;

/// How much two boxes may stick out of each other and still be views of the same place (m):
/// above the extent noise and the visible-surface bias of a lifted box (a clipped view of a
/// lemon sticks out of its full view by up to 2 cm), at most the grounding tolerance.
pub const VIEW_CONTAIN_TOL: f32 = 0.03;
/// Share of a track's full box volume (the 80th percentile of its views') at which a view counts
/// as full, not clipped: above the volume noise of a lifted box (about ±10 %).
pub const FULL_VIEW_SHARE: f32 = 0.9;

/// A track's current state as [`SceneGraph::current_view`] finds it.
#[derive(Clone, Debug, PartialEq)]
pub struct CurrentView {
    /// The node to act on (a copy; completed when the source says so).
    pub node: Node,
    /// Where it came from.
    pub source: ViewSource,
}

/// Which view a [`CurrentView`] is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ViewSource {
    /// The latest view, full.
    Latest,
    /// An earlier full view of the same place (the latest ones are clipped).
    Earlier {
        /// Its frame.
        frame: u64,
    },
    /// The latest, clipped view with the full size from an earlier frame.
    Completed {
        /// The frame of the full size.
        size_from: u64,
    },
}

impl std::fmt::Display for ViewSource {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            ViewSource::Latest => write!(f, "its latest view"),
            ViewSource::Earlier { frame } => {
                write!(f, "its full view in frame {frame} (later views clipped)")
            }
            ViewSource::Completed { size_from } => write!(
                f,
                "its latest view, completed with its full size from frame {size_from}"
            ),
        }
    }
}

/// Whether one box holds the other within [`VIEW_CONTAIN_TOL`] (views of the same place).
fn consistent(a: &Node, b: &Node) -> bool {
    let inside = |x: &Node, y: &Node| {
        let (xl, xh) = (x.centroid - x.size / 2.0, x.centroid + x.size / 2.0);
        let (yl, yh) = (y.centroid - y.size / 2.0, y.centroid + y.size / 2.0);
        (xl - (yl - Vec3::splat(VIEW_CONTAIN_TOL))).min_element() >= 0.0
            && ((yh + Vec3::splat(VIEW_CONTAIN_TOL)) - xh).min_element() >= 0.0
    };
    inside(a, b) || inside(b, a)
}

/// How much lower (m) than a track's full height a view with its whole footprint may be and still
/// count as full (see [`SceneGraph::current_view`]): the height noise of a lifted box.
pub const FULL_HEIGHT_NOISE: f32 = 0.004;

/// Views of an object standing in place whose median centre [`SceneGraph::current_view`] takes.
pub const STILL_VIEWS: usize = 10;
/// Largest distance (m) of a view's centre from the chosen view's for it to count as the object
/// standing in the same place.
pub const STILL_VIEWS_TOL: f32 = 0.02;

/// Share of a clipped view's footprint box that must lie within a full view's for the clipped
/// view to be of the object in the same place: what is left visible of an object hidden in part
/// (the far rim of a bowl above a board) can smear along the line of sight past the full box,
/// but an object that moved away before it was hidden shares nothing with its old place.
pub const CLIPPED_OVERLAP: f32 = 0.3;

/// How far back (s) from a full view [`SceneGraph::current_view`] looks to tell whether the
/// object was moving when it was taken.
pub const MOVING_WINDOW: f64 = 0.8;
/// Horizontal speed (m/s) of a least-squares line through a track's centres over
/// [`MOVING_WINDOW`] above which it was moving: below the generator's slowest moves (4 cm/s),
/// above what a centimetre of scatter gives over that window.
pub const MOVING_SPEED: f32 = 0.03;

/// Whether centres (newest first) step one way across the table by more than a quarter of
/// [`STILL_VIEWS_TOL`] in all: a drifting object; noise does not step one way. Horizontally: a
/// box centre that sinks or rises as an occluder clips the object from below is no motion.
fn steps_one_way(c: &[Vec3]) -> bool {
    let flat = |v: Vec3| Vec3::new(v.x, v.y, 0.0);
    c.len() >= 2 && {
        let d = flat(c[0] - c[c.len() - 1]);
        d.length() > STILL_VIEWS_TOL / 4.0 && c.windows(2).all(|w| flat(w[0] - w[1]).dot(d) > 0.0)
    }
}

/// The horizontal speed (m/s) at `frame` of a track with `views` (newest first): a least-squares
/// line through the centres of its views that `keep` keeps (whole in the image) over the
/// [`MOVING_WINDOW`] up to it; 0 with fewer than three.
fn speed_at(views: &[(u64, &Node)], frame: u64, keep: &dyn Fn(&Node) -> bool) -> f32 {
    let Some(t0) = views
        .iter()
        .find(|(f, _)| *f == frame)
        .map(|(_, n)| n.observed_at)
    else {
        return 0.0;
    };
    let pts: Vec<(f64, Vec3)> = views
        .iter()
        .skip_while(|(f, _)| *f != frame)
        .take_while(|(_, n)| t0 - n.observed_at <= MOVING_WINDOW + 1e-9)
        .filter(|(_, n)| keep(n))
        .map(|(_, n)| (n.observed_at - t0, n.centroid))
        .collect();
    if pts.len() < 3 {
        return 0.0;
    }
    let k = pts.len() as f64;
    let mt = pts.iter().map(|p| p.0).sum::<f64>() / k;
    let var = pts.iter().map(|p| (p.0 - mt).powi(2)).sum::<f64>();
    if var <= 1e-12 {
        return 0.0;
    }
    let slope = |a: usize| {
        let m = pts.iter().map(|p| p.1[a] as f64).sum::<f64>() / k;
        pts.iter()
            .map(|p| (p.0 - mt) * (p.1[a] as f64 - m))
            .sum::<f64>()
            / var
    };
    slope(0).hypot(slope(1)) as f32
}

/// The share of `clipped`'s footprint box (x–y) that lies within `full`'s.
fn footprint_overlap(clipped: &Node, full: &Node) -> f32 {
    let lo = |n: &Node| n.centroid - n.size / 2.0;
    let hi = |n: &Node| n.centroid + n.size / 2.0;
    let (a0, a1, b0, b1) = (lo(clipped), hi(clipped), lo(full), hi(full));
    let ix = (a1.x.min(b1.x) - a0.x.max(b0.x)).max(0.0);
    let iy = (a1.y.min(b1.y) - a0.y.max(b0.y)).max(0.0);
    let area = (clipped.size.x * clipped.size.y).max(1e-9);
    ix * iy / area
}

/// A footprint counts as showing which way an object lies when its sides differ by this factor
/// (as lifting's own test for an elongated view): a can lying (12 × 6.6 cm) does; a cube's, a
/// ball's or a standing can's, completed along the line of sight, does not.
pub const ELONGATED: f32 = 1.6;
/// Angle (rad) between the longer sides of two elongated views of an object beyond which it
/// turned between them: above the 2.5° steps and the scatter of the footprint search.
pub const TURNED: f32 = 0.35;

/// The yaw of a footprint's longer side (rad, in [0, π)), when it is elongated ([`ELONGATED`]).
fn long_side_yaw(f: &Footprint) -> Option<f32> {
    let [a, b] = f.extents;
    if a.max(b) < ELONGATED * a.min(b) {
        return None;
    }
    let yaw = if a >= b {
        f.yaw
    } else {
        f.yaw + std::f32::consts::FRAC_PI_2
    };
    Some(yaw.rem_euclid(std::f32::consts::PI))
}

/// The angle between two long-side yaws modulo a half turn (rad, 0..=π/2).
fn half_turn_gap(a: f32, b: f32) -> f32 {
    let d = (a - b).rem_euclid(std::f32::consts::PI);
    d.min(std::f32::consts::PI - d)
}

/// The shape of a track (`shape`, its footprint from a full view) turned to lie along a view's
/// longer side (`long_yaw`, from [`long_side_yaw`]), with its world-axis box extents (x, y) then.
fn turned_shape(shape: Footprint, long_yaw: f32) -> (Footprint, [f32; 2]) {
    let [a, b] = shape.extents;
    let (long, short) = (a.max(b), a.min(b));
    let q = std::f32::consts::FRAC_PI_2;
    // Yaws are kept in [0, π/2): past a quarter turn, the longer side is the second axis.
    let f = if long_yaw < q {
        Footprint {
            yaw: long_yaw,
            extents: [long, short],
        }
    } else {
        Footprint {
            yaw: long_yaw - q,
            extents: [short, long],
        }
    };
    let (s, c) = f.yaw.sin_cos();
    let [a, b] = f.extents;
    (f, [c.abs() * a + s.abs() * b, s.abs() * a + c.abs() * b])
}

impl SceneGraph {
    /// A graph from frame graphs (in capture order) built with the default tracker settings.
    pub fn new(frames: Vec<FrameGraph>) -> Self {
        Self::with_tracker(frames, TrackerConfig::default())
    }

    /// A graph from frame graphs built with the tracker settings `tracker`.
    pub fn with_tracker(frames: Vec<FrameGraph>, tracker: TrackerConfig) -> Self {
        Self {
            frames,
            tracker,
            aliases: Aliases::new(),
        }
    }

    /// The words that mean `label` (itself first, then its aliases).
    pub fn words_for<'a>(&'a self, label: &'a str) -> Vec<&'a str> {
        let mut w = vec![label];
        if let Some(a) = self.aliases.get(label) {
            w.extend(a.iter().map(String::as_str));
        }
        w
    }

    /// Displacement (m) below which a track counts as having stayed put: the tracker's moved
    /// threshold.
    pub fn still(&self) -> f32 {
        self.tracker.moved_threshold as f32
    }

    /// The frame graph the operator was seeing at local time `t`: the latest n with
    /// τ_n + Δt_n ≤ t (frames arrive in capture order but latencies vary, so all are checked).
    pub fn seen_at(&self, t: f64) -> Option<&FrameGraph> {
        self.frames
            .iter()
            .filter(|g| g.capture_time + g.latency <= t)
            .max_by(|a, b| a.capture_time.total_cmp(&b.capture_time))
    }

    /// The newest frame graph captured by time `t` on the robot's side (no link in between):
    /// what the robot sees at `t`.
    pub fn captured_by(&self, t: f64) -> Option<&FrameGraph> {
        self.frames
            .iter()
            .filter(|g| g.capture_time <= t)
            .max_by(|a, b| a.capture_time.total_cmp(&b.capture_time))
    }

    /// Every observation of a track, oldest first.
    pub fn history(&self, track: TrackId) -> Vec<HistoryEntry> {
        self.frames
            .iter()
            .flat_map(|g| {
                g.nodes
                    .iter()
                    .filter(move |n| n.track == track)
                    .map(move |n| HistoryEntry {
                        frame: g.frame,
                        observed_at: n.observed_at,
                        centroid: n.centroid,
                        label: n.label.clone(),
                    })
            })
            .collect()
    }

    /// The label a track is known by: the one its detections gave most often (first seen wins a
    /// tie), so a detector's occasional synonym or confusion in one frame does not rename it.
    pub fn track_label(&self, track: TrackId) -> Option<String> {
        let mut counts: Vec<(String, usize)> = Vec::new();
        for g in &self.frames {
            for n in g.nodes.iter().filter(|n| n.track == track) {
                match counts.iter_mut().find(|(l, _)| *l == n.label) {
                    Some((_, c)) => *c += 1,
                    None => counts.push((n.label.clone(), 1)),
                }
            }
        }
        let best = counts.iter().map(|(_, c)| *c).max()?;
        counts.into_iter().find(|(_, c)| *c == best).map(|(l, _)| l)
    }

    /// Where a track is now and how big it is, from its views rather than from a radius: the
    /// newest full view among those consistent with its latest one, or the latest view completed
    /// with the track's full size.
    ///
    /// - Two views are *consistent* (the object did not move between them) when one's box holds
    ///   the other's, within [`VIEW_CONTAIN_TOL`]: a view clipped by an occluder (from the
    ///   bottom, as by a box standing in front, or from a side, as by a board) lies inside the full
    ///   view of the same place, while a moved object's box does not.
    /// - A view is *full* when its box volume and its image box's area are both at least
    ///   [`FULL_VIEW_SHARE`] of the track's (the 80th percentile of its views'); for an elongated
    ///   track (most views [`ELONGATED`]) the volume is its oriented footprint's area times its
    ///   height, which turning does not change as it does the world box's.
    /// - The chosen full view's centre is the median of it and the views just before it that
    ///   show it whole in the image within [`STILL_VIEWS_TOL`] (up to [`STILL_VIEWS`]): an object
    ///   standing still.
    /// - A clipped latest view (not full) whose footprint box lies at least [`CLIPPED_OVERLAP`]
    ///   within the newest full view's is of the object in place, too (what is left visible can
    ///   smear past the full box along the line of sight).
    /// - The newest full view is taken if it is consistent with the latest view: for an object
    ///   occluded in place, its last full view (clipped views in between, whatever side they are
    ///   clipped from, are passed over); for a visible object, drifting or not, its latest view
    ///   (never an older one behind it).
    /// - A full view taken while the object was moving (its views before it drifting one way, or
    ///   a step beyond [`STILL_VIEWS_TOL`] from the full view before it) is never taken over the
    ///   clipped views at rest since: an object that slid and was then hidden in part is where
    ///   its latest view is, not where it was passing when last seen whole.
    /// - When the newest full view is not consistent with the latest (the object moved, then was
    ///   clipped), or was taken on the move, the latest view is completed: the track's full size, the latest footprint
    ///   centre, and the latest top (a view clipped from the bottom keeps its top).
    /// - Shape from the track, orientation from the view: an object turned where it lies (the
    ///   latest view shows its longer side whole, more than [`TURNED`] away from the full
    ///   view's), or whose full view was taken while it turned, is completed from its latest view
    ///   too; when the track's shape and the latest view are both [`ELONGATED`] and lie more than
    ///   [`TURNED`] apart, the completed footprint is the track's extents with the longer side
    ///   along the latest view's longer side, so a can lying turned end-on is grasped across its
    ///   diameter.
    pub fn current_view(&self, track: TrackId) -> Option<CurrentView> {
        let views: Vec<(u64, &Node)> = self
            .frames
            .iter()
            .rev()
            .filter_map(|g| {
                g.nodes
                    .iter()
                    .find(|n| n.track == track)
                    .map(|n| (g.frame, n))
            })
            .collect();
        let (latest_frame, latest) = *views.first()?;
        // An elongated object's (most of its views elongated) volume and footprint area are its
        // oriented footprints', not its world boxes': a can lying turned by 45° has a larger box
        // than lying square, and is no more whole for it. A compact one's box is as good, and
        // its footprint, completed along the line of sight, is longer than the object; one view
        // of it clipped to a sliver is elongated, and says nothing of its shape.
        let elongated = 2 * views
            .iter()
            .filter(|v| v.1.footprint.is_some_and(|f| long_side_yaw(&f).is_some()))
            .count()
            > views.len();
        let area = |n: &Node| match n.footprint {
            Some(f) if elongated => f.extents[0] * f.extents[1],
            _ => n.size.x * n.size.y,
        };
        let volume = |n: &Node| area(n) * n.size.z;
        let largest = views
            .iter()
            .max_by(|a, b| volume(a.1).total_cmp(&volume(b.1)))
            .map(|v| v.1)?;
        // The track's full volume, robust to one oversized view: the 80th percentile.
        let mut volumes: Vec<f32> = views.iter().map(|v| volume(v.1)).collect();
        volumes.sort_by(f32::total_cmp);
        let reference = volumes[(volumes.len() - 1) * 4 / 5];
        // And in the image: what is left of a clipped object can smear in depth to a full
        // volume, but its pixels cover less than the whole object's. Image areas are compared at
        // one distance (times the squared distance from the camera, where every frame says where
        // the camera was): an object that came nearer the camera, or went away from it, is no
        // more or less whole for it.
        let range2: Option<std::collections::HashMap<*const Node, f32>> = self
            .frames
            .iter()
            .filter_map(|g| {
                let n = g.nodes.iter().find(|n| n.track == track)?;
                Some(
                    g.camera
                        .map(|c| (n as *const Node, c.distance_squared(n.centroid))),
                )
            })
            .collect();
        let pixels = |n: &Node| {
            let [u0, v0, u1, v1] = n.bbox;
            let area = (u1.saturating_sub(u0) as f32) * (v1.saturating_sub(v0) as f32);
            range2
                .as_ref()
                .and_then(|r| r.get(&(n as *const Node)))
                .map_or(area, |d2| area * d2)
        };
        let mut areas: Vec<f32> = views.iter().map(|v| pixels(v.1)).collect();
        areas.sort_by(f32::total_cmp);
        let reference_area = areas[(areas.len() - 1) * 4 / 5];
        // A flat object's height is a few millimetres of noise on a centimetre: a view whose
        // footprint is whole and whose height is short by no more than FULL_HEIGHT_NOISE is
        // full too, whatever its volume says.
        let footprint = area;
        let mut footprints: Vec<f32> = views.iter().map(|v| footprint(v.1)).collect();
        footprints.sort_by(f32::total_cmp);
        let reference_footprint = footprints[(footprints.len() - 1) * 4 / 5];
        let mut heights: Vec<f32> = views.iter().map(|v| v.1.size.z).collect();
        heights.sort_by(f32::total_cmp);
        let reference_height = heights[(heights.len() - 1) * 4 / 5];
        let whole = |n: &Node| pixels(n) >= FULL_VIEW_SHARE * reference_area;
        let full = |n: &Node| {
            (volume(n) >= FULL_VIEW_SHARE * reference
                || (footprint(n) >= FULL_VIEW_SHARE * reference_footprint
                    && n.size.z >= reference_height - FULL_HEIGHT_NOISE))
                && pixels(n) >= FULL_VIEW_SHARE * reference_area
        };
        // The latest view completed: the track's full size, the latest footprint centre and the
        // latest top (a view clipped from the bottom keeps its top). Its shape is the track's
        // (the largest view's extents), its orientation the latest view's when both are
        // elongated and lie apart (an object turned where it lies, seen end-on).
        let completed = |latest: &Node, latest_frame: u64| {
            let mut node = latest.clone();
            let top = latest.centroid.z + latest.size.z / 2.0;
            node.size = largest.size;
            node.centroid.z = top - largest.size.z / 2.0;
            // Elongated both, and lying another way now: the shape turned, to this yaw.
            let turned_to = largest
                .footprint
                .zip(latest.footprint)
                .and_then(|(shape, view)| long_side_yaw(&shape).zip(long_side_yaw(&view)))
                .filter(|(a, b)| half_turn_gap(*a, *b) > TURNED)
                .map(|(_, b)| b);
            node.footprint = match (largest.footprint, latest.footprint, turned_to) {
                (Some(shape), _, Some(yaw)) => {
                    let (f, [x, y]) = turned_shape(shape, yaw);
                    node.size.x = x;
                    node.size.y = y;
                    Some(f)
                }
                (Some(shape), Some(mut view), None) => {
                    view.extents = shape.extents;
                    Some(view)
                }
                (_, view, _) => view,
            };
            CurrentView {
                node,
                source: ViewSource::Completed {
                    size_from: views
                        .iter()
                        .find(|v| std::ptr::eq(v.1, largest))
                        .map_or(latest_frame, |v| v.0),
                },
            }
        };
        let turned = |full: &Node, latest: &Node| {
            let (Some(f), Some(l)) = (full.footprint, latest.footprint) else {
                return false;
            };
            let long = |f: Footprint| f.extents[0].max(f.extents[1]);
            let (fl, ll) = (long(f), long(l));
            // Its longer side seen whole says which way it lies (the shorter one, half hidden,
            // may be seen thinner).
            let whole = ll >= FULL_VIEW_SHARE * fl;
            match (long_side_yaw(&f), long_side_yaw(&l)) {
                (Some(a), Some(b)) => whole && half_turn_gap(a, b) > TURNED,
                _ => false,
            }
        };
        // The newest full view, if the object has not moved since (else it is completed below).
        if let Some(&(frame, n)) = views.iter().find(|(_, n)| full(n))
            && (consistent(n, latest)
                || (!full(latest) && footprint_overlap(latest, n) >= CLIPPED_OVERLAP))
        {
            let source = if frame == latest_frame {
                ViewSource::Latest
            } else {
                ViewSource::Earlier { frame }
            };
            // One view's centre scatters by a centimetre for a small object; the views before it
            // of the object standing there (whole in the image, consecutive, centres within
            // STILL_VIEWS_TOL) give the median.
            let mut node = n.clone();
            let still: Vec<Vec3> = views
                .iter()
                .skip_while(|(f, _)| *f != frame)
                .take_while(|(_, m)| {
                    pixels(m) >= FULL_VIEW_SHARE * reference_area
                        && m.centroid.distance(n.centroid) <= STILL_VIEWS_TOL
                })
                .take(STILL_VIEWS)
                .map(|(_, m)| m.centroid)
                .collect();
            // A drifting object (its views stepping the same way, newest first) is not averaged
            // behind itself; noise does not step one way.
            let drifting = steps_one_way(&still);
            // A full view taken while the object was moving (three or more full views before it
            // drifting one way by over a centimetre, or its views whole in the image moving
            // faster than MOVING_SPEED over the MOVING_WINDOW before it) is not where it came to
            // rest: when only clipped views followed, the latest place completed (below) is, not
            // a point on the way. The drift is of full views only: an occluder sliding in front
            // of an object in place shifts its part-hidden views' centres one way, but the
            // object does not move.
            let full_before: Vec<Vec3> = views
                .iter()
                .skip_while(|(f, _)| *f != frame)
                .take_while(|(_, m)| full(m) && m.centroid.distance(n.centroid) <= STILL_VIEWS_TOL)
                .take(STILL_VIEWS)
                .map(|(_, m)| m.centroid)
                .collect();
            let drifted = full_before.len() >= 3
                && steps_one_way(&full_before)
                && full_before[0]
                    .truncate()
                    .distance(full_before[full_before.len() - 1].truncate())
                    > STILL_VIEWS_TOL / 2.0;
            // ... or turning: an elongated view within MOVING_WINDOW before it lying more than
            // TURNED away from it (a can turned where it lies, seen whole on the way round).
            let turning = n
                .footprint
                .and_then(|f| long_side_yaw(&f))
                .is_some_and(|yaw| {
                    views
                        .iter()
                        .skip_while(|(f, _)| *f != frame)
                        .take_while(|(_, m)| n.observed_at - m.observed_at <= MOVING_WINDOW + 1e-9)
                        .filter_map(|(_, m)| m.footprint.and_then(|f| long_side_yaw(&f)))
                        .any(|y| half_turn_gap(y, yaw) > TURNED)
                });
            let moving = drifted || turning || speed_at(&views, frame, &whole) > MOVING_SPEED;
            if frame != latest_frame && moving {
                return Some(completed(latest, latest_frame));
            }
            // Turned where it lies: the latest view shows the longer side whole (within
            // FULL_VIEW_SHARE of the full view's), more than TURNED away from the full view's.
            // Where it is and which way it lies are the latest view's; its shape is the track's.
            if frame != latest_frame && turned(n, latest) {
                return Some(completed(latest, latest_frame));
            }
            if still.len() >= 3 && !drifting {
                let median = |a: usize| {
                    let mut v: Vec<f32> = still.iter().map(|c| c[a]).collect();
                    v.sort_by(f32::total_cmp);
                    v[v.len() / 2]
                };
                node.centroid = Vec3::new(median(0), median(1), median(2));
            }
            return Some(CurrentView { node, source });
        }
        // Moved and clipped: the latest place with the full size.
        Some(completed(latest, latest_frame))
    }

    /// The median box volume (m³) of a track's last `views` views captured by `t`: its size as
    /// a comparison of sizes ("the small block") should see it, not one frame's noisy box.
    pub fn typical_volume(&self, track: TrackId, t: f64, views: usize) -> Option<f32> {
        let mut v: Vec<f32> = self
            .frames
            .iter()
            .rev()
            .filter(|g| g.capture_time <= t)
            .filter_map(|g| g.nodes.iter().find(|n| n.track == track))
            .take(views.max(1))
            .map(|n| n.size.x * n.size.y * n.size.z)
            .collect();
        if v.is_empty() {
            return None;
        }
        v.sort_by(f32::total_cmp);
        Some(v[v.len() / 2])
    }

    /// The latest node of a track (its current state; possibly from before an occlusion) and
    /// whether it is in the newest frame.
    pub fn current(&self, track: TrackId) -> Option<(&Node, bool)> {
        let newest = self.frames.last()?.frame;
        self.frames.iter().rev().find_map(|g| {
            g.nodes
                .iter()
                .find(|n| n.track == track)
                .map(|n| (n, g.frame == newest))
        })
    }

    /// Whether the robot, with the frames captured by `t`, has evidence that `track` left the place
    /// it was last seen: it was not detected since, and the depth in the last frame that
    /// classified it, and in `frames` of the last `frames + 1` (at least `frames` of them), saw
    /// through its place or had it out of view (see [`crate::visibility`]). An occluded track is
    /// not gone however long it stays hidden.
    pub fn gone_by(&self, track: TrackId, t: f64, frames: usize) -> bool {
        let mut recent = Vec::new();
        for g in self.frames.iter().rev().filter(|g| g.capture_time <= t) {
            if g.nodes.iter().any(|n| n.track == track) {
                break;
            }
            if let Some(u) = g.unseen.iter().find(|u| u.track == track) {
                recent.push(u.visibility);
            }
        }
        // The newest says gone, and `frames` of the newest `frames + 1` do: one frame's mixed
        // evidence (a large object's place half covered) does not outvote the rest.
        frames > 0
            && recent.len() >= frames
            && recent[0].is_gone()
            && recent
                .iter()
                .take(frames + 1)
                .filter(|v| v.is_gone())
                .count()
                >= frames
    }

    /// The scene someone looking at `frame` has in mind: its nodes, and the tracks of the frames
    /// captured up to [`MISS_WINDOW`] before it that the detector missed in it (their newest node
    /// there, with its spatial edges to the rest) unless its depth shows them gone. A referent
    /// described relative to others ("the small block") is then compared with all of them, not
    /// only with those one frame's detector happened to report.
    pub fn scene_around(&self, frame: &FrameGraph) -> FrameGraph {
        let mut scene = frame.clone();
        let gone = |t: TrackId| {
            frame
                .unseen
                .iter()
                .any(|u| u.track == t && u.visibility.is_gone())
        };
        let mut origin: Vec<(TrackId, &FrameGraph)> = Vec::new();
        for g in self.frames.iter().rev().filter(|g| {
            g.capture_time < frame.capture_time
                && g.capture_time >= frame.capture_time - MISS_WINDOW
        }) {
            for n in &g.nodes {
                if !gone(n.track) && !scene.nodes.iter().any(|m| m.track == n.track) {
                    scene.nodes.push(n.clone());
                    origin.push((n.track, g));
                }
            }
        }
        for (t, g) in origin {
            for e in &g.spatial {
                let ends = [e.subject, e.object];
                if ends.contains(&t)
                    && ends
                        .iter()
                        .all(|x| scene.nodes.iter().any(|n| n.track == *x))
                    && !scene.spatial.iter().any(|f| {
                        f.subject == e.subject && f.object == e.object && f.relation == e.relation
                    })
                {
                    scene.spatial.push(e.clone());
                }
            }
        }
        scene
    }

    /// The tracks someone looking at `frame` had in view: those of the frames captured up to
    /// [`MISS_WINDOW`] before it, and its own.
    pub fn seen_around(&self, frame: &FrameGraph) -> Vec<TrackId> {
        let mut t: Vec<TrackId> = self
            .frames
            .iter()
            .filter(|g| {
                g.capture_time <= frame.capture_time
                    && g.capture_time >= frame.capture_time - MISS_WINDOW
            })
            .flat_map(|g| g.nodes.iter().map(|n| n.track))
            .chain(frame.nodes.iter().map(|n| n.track))
            .collect();
        t.sort();
        t.dedup();
        t
    }

    /// Whether `track` has moved: a moved edge in `frame`, or two consecutive observations
    /// farther apart than [`Self::still`] anywhere in its history.
    pub fn has_moved(&self, track: TrackId, frame: &FrameGraph) -> bool {
        frame
            .temporal
            .iter()
            .any(|e| e.track == track && e.label == crate::tracking::TemporalLabel::Moved)
            || self
                .history(track)
                .windows(2)
                .any(|w| w[0].centroid.distance(w[1].centroid) > self.still())
    }

    /// Temporal edges of frames observed in (t0, t1].
    pub fn changes_between(&self, t0: f64, t1: f64) -> Vec<&TemporalEdge> {
        self.frames
            .iter()
            .filter(|g| {
                let t = g.capture_time + g.latency;
                t > t0 && t <= t1
            })
            .flat_map(|g| g.temporal.iter())
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tracking::TemporalLabel;

    fn node(track: u64, x: f32, at: f64) -> Node {
        Node {
            track: TrackId(track),
            label: "mug".into(),
            score: 1.0,
            bbox: [0; 4],
            centroid: Vec3::new(x, 0.0, 0.0),
            size: Vec3::splat(0.08),
            footprint: None,
            points: vec![],
            f_img: vec![],
            colour: None,
            f_txt: vec![],
            observed_at: at,
            gt_id: None,
        }
    }

    fn frame(
        n: u64,
        tau: f64,
        dt: f64,
        nodes: Vec<Node>,
        temporal: Vec<TemporalEdge>,
    ) -> FrameGraph {
        FrameGraph {
            frame: n,
            capture_time: tau,
            latency: dt,
            nodes,
            temporal,
            spatial: vec![],
            skipped: vec![],
            unseen: vec![],
            camera: None,
        }
    }

    #[test]
    fn latency_aligned_queries() {
        let moved = TemporalEdge {
            track: TrackId(1),
            from_frame: 1,
            to_frame: 2,
            label: TemporalLabel::Moved,
            displacement: 0.2,
        };
        // Frames at τ = 0, 0.1, 0.2 with 0.5 s of latency: frame 2 reaches the operator at 0.7 s.
        let g = SceneGraph::new(vec![
            frame(
                0,
                0.0,
                0.5,
                vec![node(1, 0.0, 0.5), node(2, 1.0, 0.5)],
                vec![],
            ),
            frame(1, 0.1, 0.5, vec![node(1, 0.0, 0.6)], vec![]),
            frame(2, 0.2, 0.5, vec![node(1, 0.2, 0.7)], vec![moved.clone()]),
        ]);
        assert!(g.seen_at(0.4).is_none());
        assert_eq!(g.seen_at(0.65).unwrap().frame, 1);
        assert_eq!(g.seen_at(10.0).unwrap().frame, 2);
        let h = g.history(TrackId(1));
        assert_eq!(h.iter().map(|e| e.frame).collect::<Vec<_>>(), vec![0, 1, 2]);
        assert_eq!(h[2].centroid.x, 0.2);
        let (n, now) = g.current(TrackId(2)).unwrap();
        assert_eq!((n.centroid.x, now), (1.0, false));
        assert_eq!(g.changes_between(0.6, 0.7), vec![&moved]);
        assert!(g.changes_between(0.0, 0.6).is_empty());
    }

    #[test]
    fn a_track_is_gone_only_on_repeated_free_space_evidence() {
        use crate::visibility::{Unseen, Visibility};
        let unseen = |v: Visibility| Unseen {
            track: TrackId(1),
            visibility: v,
        };
        let mut frames = vec![frame(0, 0.0, 0.0, vec![node(1, 0.0, 0.0)], vec![])];
        for (k, v) in [
            Visibility::Occluded,
            Visibility::Vacated,
            Visibility::Vacated,
        ]
        .into_iter()
        .enumerate()
        {
            let mut f = frame(k as u64 + 1, 0.1 * (k + 1) as f64, 0.0, vec![], vec![]);
            f.unseen.push(unseen(v));
            frames.push(f);
        }
        let g = SceneGraph::new(frames.clone());
        // Two vacated frames in a row, the newest first.
        assert!(g.gone_by(TrackId(1), 1.0, 2));
        // By 0.25 s only one vacated frame had been captured; by 0.15 s it was occluded.
        assert!(!g.gone_by(TrackId(1), 0.25, 2));
        assert!(!g.gone_by(TrackId(1), 0.15, 1));
        // Occluded in the newest frame: not gone.
        let mut f = frame(4, 0.4, 0.0, vec![], vec![]);
        f.unseen.push(unseen(Visibility::Occluded));
        frames.push(f);
        assert!(!SceneGraph::new(frames.clone()).gone_by(TrackId(1), 1.0, 2));
        // Gone again in the newest: two of the last three, the newest among them.
        let mut again = frames.clone();
        let mut f = frame(5, 0.5, 0.0, vec![], vec![]);
        f.unseen.push(unseen(Visibility::Vacated));
        again.push(f);
        assert!(SceneGraph::new(again).gone_by(TrackId(1), 1.0, 2));
        // ... but not with one gone frame among the last three.
        let mut once = frames.clone();
        for (k, v) in [(5u64, Visibility::Occluded), (6, Visibility::Vacated)] {
            let mut f = frame(k, 0.1 * k as f64, 0.0, vec![], vec![]);
            f.unseen.push(unseen(v));
            once.push(f);
        }
        assert!(!SceneGraph::new(once).gone_by(TrackId(1), 1.0, 2));
        // Seen again afterwards: not gone.
        frames.push(frame(5, 0.5, 0.0, vec![node(1, 0.0, 0.5)], vec![]));
        assert!(!SceneGraph::new(frames).gone_by(TrackId(1), 1.0, 1));
        // A track never classified is not gone either.
        assert!(!g.gone_by(TrackId(7), 1.0, 1));
    }

    /// A can (6.6 cm across, 12.2 cm tall) at `x`, seen down to `bottom` (clipped from below).
    fn can(frame_no: u64, x: f32, bottom: f32) -> FrameGraph {
        let (top, half) = (0.122f32, 0.033f32);
        let mut n = node(1, x, frame_no as f64 * 0.1);
        n.centroid = Vec3::new(x, 0.0, (top + bottom) / 2.0);
        n.size = Vec3::new(2.0 * half, 2.0 * half, top - bottom);
        frame(frame_no, frame_no as f64 * 0.1, 0.0, vec![n], vec![])
    }

    #[test]
    fn the_current_view_follows_the_object_not_a_radius() {
        // A box slid in front hides the can from the bottom up: the clipped views' centres rise
        // by up to 5 cm, but they lie inside the full view, which is what to act on.
        let mut frames: Vec<FrameGraph> = (0..5).map(|k| can(k, 0.5, 0.0)).collect();
        frames.extend((5..9).map(|k| can(k, 0.5, 0.02 * (k - 4) as f32)));
        let v = SceneGraph::new(frames.clone())
            .current_view(TrackId(1))
            .unwrap();
        assert_eq!(v.source, ViewSource::Earlier { frame: 4 });
        assert!((v.node.centroid.z - 0.061).abs() < 1e-6 && (v.node.size.z - 0.122).abs() < 1e-6);
        // Fully visible and drifting 1 cm a frame: its latest view, never one behind it.
        let drift: Vec<FrameGraph> = (0..6).map(|k| can(k, 0.5 + 0.01 * k as f32, 0.0)).collect();
        let v = SceneGraph::new(drift).current_view(TrackId(1)).unwrap();
        assert_eq!(v.source, ViewSource::Latest);
        assert!((v.node.centroid.x - 0.55).abs() < 1e-6);
        // Standing still with its centre scattering by a centimetre: the median of its views.
        let noisy: Vec<FrameGraph> = [0.01f32, -0.01, 0.004, -0.006, 0.012]
            .iter()
            .enumerate()
            .map(|(k, e)| can(k as u64, 0.5 + e, 0.0))
            .collect();
        let v = SceneGraph::new(noisy).current_view(TrackId(1)).unwrap();
        assert!(
            (v.node.centroid.x - 0.504).abs() < 1e-6,
            "{}",
            v.node.centroid.x
        );
        // Moved 10 cm, then clipped from below: the latest place, completed with the full size
        // and its visible top.
        frames.truncate(5);
        frames.push(can(5, 0.6, 0.06));
        let v = SceneGraph::new(frames.clone())
            .current_view(TrackId(1))
            .unwrap();
        assert_eq!(v.source, ViewSource::Completed { size_from: 0 });
        assert!((v.node.centroid.x - 0.6).abs() < 1e-6);
        assert!((v.node.size.z - 0.122).abs() < 1e-6);
        assert!(
            (v.node.centroid.z - 0.061).abs() < 1e-5,
            "{}",
            v.node.centroid.z
        );
        // Views clipped from different sides between the full view and now are passed over.
        let mut sides = frames[..5].to_vec();
        for (k, dy) in [(5u64, 0.01f32), (6, -0.012)] {
            let mut g = can(k, 0.5, 0.0);
            g.nodes[0].centroid.y = dy;
            g.nodes[0].size.y = 0.066 - 2.0 * dy.abs();
            sides.push(g);
        }
        let v = SceneGraph::new(sides).current_view(TrackId(1)).unwrap();
        assert_eq!(v.source, ViewSource::Earlier { frame: 4 });
        // A bowl hidden but for its far rim by a board: what is left smears 8 cm past the full
        // box along the line of sight, but lies 39 % within it: still the bowl in place.
        let bowl = |k: u64, x: f32, sx: f32| {
            let mut g = can(k, x, 0.0);
            g.nodes[0].size = Vec3::new(sx, if sx > 0.15 { 0.154 } else { 0.149 }, 0.055);
            g
        };
        let mut rim: Vec<FrameGraph> = (0..5).map(|k| bowl(k, 0.364, 0.162)).collect();
        rim.extend((5..8).map(|k| bowl(k, 0.268, 0.133)));
        let v = SceneGraph::new(rim).current_view(TrackId(1)).unwrap();
        assert_eq!(v.source, ViewSource::Earlier { frame: 4 });
        assert!((v.node.centroid.x - 0.364).abs() < 1e-6);
        // Smeared to the full volume but covering a third of the pixels: still clipped.
        let mut smear: Vec<FrameGraph> = (0..5).map(|k| bowl(k, 0.364, 0.162)).collect();
        smear.extend((5..8).map(|k| bowl(k, 0.30, 0.165)));
        for (k, g) in smear.iter_mut().enumerate() {
            g.nodes[0].bbox = if k < 5 {
                [300, 250, 380, 300]
            } else {
                [300, 250, 380, 267]
            };
        }
        let v = SceneGraph::new(smear).current_view(TrackId(1)).unwrap();
        assert_eq!(v.source, ViewSource::Earlier { frame: 4 });
        assert!(SceneGraph::new(vec![]).current_view(TrackId(1)).is_none());
    }

    /// A full view from mid-move is never taken over the clipped views at rest since: the target
    /// (a can clipped from below) and a destination (a bowl clipped from the side, as by the
    /// target standing in front of it) each slid, then stopped partly hidden.
    #[test]
    fn a_full_view_on_the_move_is_not_where_the_object_rests() {
        // At rest at 0.5 m, then sliding 3 cm a frame (fast: each full view a step from the
        // last) to rest at 0.68 m, clipped from below.
        let mut fast: Vec<FrameGraph> = (0..3).map(|k| can(k, 0.5, 0.0)).collect();
        fast.extend((3..8).map(|k| can(k, 0.5 + 0.03 * (k - 2) as f32, 0.0)));
        fast.extend((8..11).map(|k| can(k, 0.68, 0.06)));
        let v = SceneGraph::new(fast.clone())
            .current_view(TrackId(1))
            .unwrap();
        assert_eq!(v.source, ViewSource::Completed { size_from: 0 });
        assert!(
            (v.node.centroid.x - 0.68).abs() < 1e-6,
            "{}",
            v.node.centroid.x
        );
        assert!((v.node.size.z - 0.122).abs() < 1e-6);
        // Sliding 1 cm a frame (slow: full views drifting one way), then resting clipped.
        let mut slow: Vec<FrameGraph> = (0..3).map(|k| can(k, 0.5, 0.0)).collect();
        slow.extend((3..8).map(|k| can(k, 0.5 + 0.01 * (k - 2) as f32, 0.0)));
        slow.extend((8..11).map(|k| can(k, 0.56, 0.06)));
        let v = SceneGraph::new(slow).current_view(TrackId(1)).unwrap();
        assert_eq!(v.source, ViewSource::Completed { size_from: 0 });
        assert!((v.node.centroid.x - 0.56).abs() < 1e-6);
        // Had it rested whole for 0.9 s before being clipped, that view is taken.
        let mut rested = fast[..8].to_vec();
        rested.extend((8..17).map(|k| can(k, 0.68, 0.0)));
        rested.extend((17..19).map(|k| can(k, 0.68, 0.06)));
        let v = SceneGraph::new(rested).current_view(TrackId(1)).unwrap();
        assert_eq!(v.source, ViewSource::Earlier { frame: 16 });
        assert!((v.node.centroid.x - 0.68).abs() < 1e-6);
        // Sliding 5 mm a frame (5 cm/s) with 4 mm of scatter, so its steps go both ways: still
        // moving, by its speed over the last 0.8 s.
        let scatter = [
            0.004f32, -0.004, 0.003, -0.003, 0.004, -0.004, 0.002, -0.002, 0.0,
        ];
        let mut crawl: Vec<FrameGraph> = (0..9)
            .map(|k| can(k, 0.5 + 0.005 * k as f32 + scatter[k as usize], 0.0))
            .collect();
        crawl.extend((9..12).map(|k| can(k, 0.55, 0.06)));
        let v = SceneGraph::new(crawl).current_view(TrackId(1)).unwrap();
        assert_eq!(v.source, ViewSource::Completed { size_from: 0 });
        // A tray (31 × 21 × 1.5 cm) slid and at rest, its height scattering by 4 mm: its later
        // views are full though their volume is 79 % of the tallest ones'; the latest is taken.
        let tray = |k: u64, x: f32, z: f32| {
            let mut g = can(k, x, 0.0);
            g.nodes[0].size = Vec3::new(0.31, 0.21, z);
            g
        };
        let mut slid: Vec<FrameGraph> = (0..3).map(|k| tray(k, 0.34, 0.019)).collect();
        slid.extend((3..6).map(|k| tray(k, 0.34 + 0.04 * (k - 2) as f32, 0.019)));
        slid.extend((6..10).map(|k| tray(k, 0.54, 0.015)));
        let v = SceneGraph::new(slid).current_view(TrackId(1)).unwrap();
        assert_eq!(v.source, ViewSource::Latest);
        assert!((v.node.centroid.x - 0.54).abs() < 1e-6);
        // A bowl (16 cm across) slid 4 cm a frame, then hidden on its near side: the clipped
        // views' footprint lies within the last moving view's, which is still not taken.
        let bowl = |k: u64, x: f32, sx: f32| {
            let mut g = can(k, x, 0.0);
            g.nodes[0].size = Vec3::new(sx, 0.16, 0.055);
            g
        };
        let mut dest: Vec<FrameGraph> = (0..3).map(|k| bowl(k, 0.30, 0.16)).collect();
        dest.extend((3..7).map(|k| bowl(k, 0.30 + 0.04 * (k - 2) as f32, 0.16)));
        dest.extend((7..10).map(|k| bowl(k, 0.50, 0.10)));
        let v = SceneGraph::new(dest).current_view(TrackId(1)).unwrap();
        assert!(
            matches!(v.source, ViewSource::Completed { .. }),
            "{:?}",
            v.source
        );
        assert!((v.node.centroid.x - 0.50).abs() < 1e-6);
        assert!((v.node.size.x - 0.16).abs() < 1e-6);
    }

    #[test]
    fn an_object_turned_where_it_lies_keeps_its_shape_and_takes_the_new_orientation() {
        // A can lying (0.122 × 0.066 m), seen whole for ten frames; then turned a quarter turn
        // where it lies, 1 cm off, and seen lower (its volume short of full, as when seen
        // end-on): the latest views are not full, but they show the whole footprint, turned.
        let lying = |k: u64, x: f32, yaw: f32, height: f32| {
            let mut n = node(1, x, k as f64 * 0.1);
            let (s, c) = yaw.sin_cos();
            let (a, b) = (0.122f32, 0.066f32);
            n.size = Vec3::new(c.abs() * a + s.abs() * b, s.abs() * a + c.abs() * b, height);
            n.centroid.z = height / 2.0;
            n.footprint = Some(Footprint {
                yaw,
                extents: [a, b],
            });
            frame(k, k as f64 * 0.1, 0.0, vec![n], vec![])
        };
        let mut frames: Vec<FrameGraph> = (0..10).map(|k| lying(k, 0.5, 0.1, 0.066)).collect();
        // Turned: the footprint search reports the longer side as its second axis.
        for k in 10..14 {
            let mut g = lying(k, 0.51, 0.1, 0.045);
            let n = &mut g.nodes[0];
            n.footprint = Some(Footprint {
                yaw: 0.1,
                extents: [0.066, 0.12],
            });
            n.size = Vec3::new(n.size.y, n.size.x, n.size.z);
            frames.push(g);
        }
        let g = SceneGraph::new(frames.clone());
        let v = g.current_view(TrackId(1)).unwrap();
        assert!(
            matches!(v.source, ViewSource::Completed { .. }),
            "{:?}",
            v.source
        );
        let f = v.node.footprint.unwrap();
        let long = long_side_yaw(&f).unwrap();
        assert!(
            half_turn_gap(long, 0.1 + std::f32::consts::FRAC_PI_2) < 1e-4,
            "{f:?}"
        );
        let [a, b] = f.extents;
        assert_eq!((a.max(b), a.min(b)), (0.122, 0.066));
        assert!((v.node.centroid.x - 0.51).abs() < 1e-6);
        // The world box turned with it: longer along y now.
        assert!(
            v.node.size.y > 0.11 && v.node.size.x < 0.08,
            "{:?}",
            v.node.size
        );
        // Not turned (the same low views, the longer side where it was): the full view, as an
        // object clipped in place.
        for g in &mut frames[10..] {
            let n = &mut g.nodes[0];
            n.footprint = Some(Footprint {
                yaw: 0.1,
                extents: [0.12, 0.066],
            });
            n.size = Vec3::new(n.size.y, n.size.x, n.size.z);
        }
        let v = SceneGraph::new(frames).current_view(TrackId(1)).unwrap();
        assert_eq!(v.source, ViewSource::Earlier { frame: 9 }, "{v:?}");
    }

    #[test]
    fn an_object_moved_away_from_the_camera_is_whole_at_its_smaller_image() {
        // A ball 8 cm across seen from a camera at (1.5, 0, 1): ten frames 1.13 m away (a 30 × 30
        // px box), then slid to 1.39 m away, where the same ball is a 24 × 24 px box.
        let camera = Vec3::new(1.5, 0.0, 1.0);
        let view = |k: u64, x: f32, px: u32| {
            let mut n = node(1, x, k as f64 * 0.1);
            n.centroid.z = 0.04;
            n.bbox = [0, 0, px, px];
            let mut g = frame(k, k as f64 * 0.1, 0.0, vec![n], vec![]);
            g.camera = Some(camera);
            g
        };
        let mut frames: Vec<FrameGraph> = (0..10).map(|k| view(k, 0.9, 30)).collect();
        frames.extend((10..20).map(|k| view(k, 0.5, 24)));
        let v = SceneGraph::new(frames.clone())
            .current_view(TrackId(1))
            .unwrap();
        assert_eq!(v.source, ViewSource::Latest, "{v:?}");
        // Without the camera's place, its smaller image would look clipped.
        for g in &mut frames {
            g.camera = None;
        }
        let v = SceneGraph::new(frames).current_view(TrackId(1)).unwrap();
        assert_ne!(v.source, ViewSource::Latest, "{v:?}");
    }

    #[test]
    fn a_box_centre_sinking_in_place_is_no_motion() {
        // A ball seen whole, its full views' box centres sinking 3.5 mm a frame (as they do
        // when an occluder starts to clip it from below), then hidden but for a sliver in place:
        // it did not move on the table, so its last full view is where it is.
        let mut frames: Vec<FrameGraph> = (0..6u64)
            .map(|k| {
                let mut n = node(1, 0.5, k as f64 * 0.1);
                n.centroid.z = 0.05 - 0.0035 * k as f32;
                frame(k, k as f64 * 0.1, 0.0, vec![n], vec![])
            })
            .collect();
        let mut sliver = node(1, 0.505, 0.6);
        sliver.size = Vec3::new(0.03, 0.02, 0.03);
        sliver.centroid.z = 0.03;
        frames.push(frame(6, 0.6, 0.0, vec![sliver], vec![]));
        let v = SceneGraph::new(frames).current_view(TrackId(1)).unwrap();
        assert_eq!(v.source, ViewSource::Earlier { frame: 5 }, "{v:?}");
    }
}
