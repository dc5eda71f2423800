//! Shared placement helpers of every family: the variant being built (objects placed so far,
//! events, tags), footprints and gaps, free spots found by seeded draws, scripted moves.

use rand::RngExt;
use rand_chacha::ChaCha8Rng;
use stovsg_sim::Scene;

use super::NoFit;
use super::kinds::{
    ALIAS_SHARE, CLASS_ALIASES, EXTRAS, Kind, SLOW_SHARE, TARGETS, TURN_SHARE, X_RANGE, Y_RANGE,
};

/// What the instruction says of the target: its class, and the colour or size word when it has
/// one. Another object matches it when it is of the class and (if a colour is said) that colour.
pub(super) struct Description {
    pub(super) class: &'static str,
    pub(super) colour: Option<&'static str>,
}

impl Description {
    pub(super) fn matches(&self, o: &Kind) -> bool {
        o.class == self.class && self.colour.is_none_or(|c| o.colour == Some(c))
    }
}

pub(super) struct Placed {
    pub(super) name: String,
    pub(super) kind: String,
    pub(super) at: [f32; 2],
    pub(super) yaw: f32,
    pub(super) lying: bool,
    /// Half extents of the footprint's world-axis box (m).
    pub(super) half: [f32; 2],
}

pub(super) struct Builder<'a> {
    pub(super) scene: &'a Scene,
    pub(super) rng: ChaCha8Rng,
    pub(super) placed: Vec<Placed>,
    pub(super) events: Vec<String>,
    /// What the variant exercises (`[scenario] tags`): static ones (the layout), and those of
    /// the events (dropped with the events in a control variant).
    pub(super) tags: Vec<String>,
    pub(super) event_tags: Vec<String>,
}

/// Where an occluder ends up: a box about `centre`, turned by `yaw` about the vertical, of half
/// extents `half` along its turned axes (m).
pub(super) struct Shadow {
    pub(super) centre: glam::Vec3,
    pub(super) yaw: f32,
    pub(super) half: glam::Vec3,
}

impl Shadow {
    /// Whether the sight line from `camera` to `p` passes through the box grown by `grow` (m).
    pub(super) fn hides(&self, camera: glam::Vec3, p: glam::Vec3, grow: f32) -> bool {
        let to_local = glam::Quat::from_rotation_z(-self.yaw);
        (0..=60).any(|s| {
            let q = camera + (p - camera) * (s as f32 / 60.0);
            let l = to_local * (q - self.centre);
            l.abs().cmple(self.half + glam::Vec3::splat(grow)).all()
        })
    }
}

/// Footprint gap between two world-axis boxes (centre, half extents), as the spatial relations
/// measure it.
pub(super) fn box_gap(a: [f32; 2], ha: [f32; 2], b: [f32; 2], hb: [f32; 2]) -> f32 {
    let gx = ((a[0] - b[0]).abs() - ha[0] - hb[0]).max(0.0);
    let gy = ((a[1] - b[1]).abs() - ha[1] - hb[1]).max(0.0);
    gx.hypot(gy)
}

impl Builder<'_> {
    /// A yaw for `kind` (blocks and sponges lie turned; round things and containers do not).
    pub(super) fn yaw_for(&mut self, kind: &str, lying: bool) -> f32 {
        if kind.starts_with("block") || lying {
            self.rng.random_range(-0.6..0.6f32)
        } else if kind == "sponge" {
            // The skills grasp across an axis-aligned footprint: a sponge turned further is wider
            // than the gripper opens.
            self.rng.random_range(-0.12..0.12f32)
        } else {
            0.0
        }
    }

    /// Half extents of the body's shape (m).
    pub(super) fn shape_half(&self, kind: &str) -> glam::Vec3 {
        self.scene
            .library
            .get(kind)
            .map(|k| k.shape.half_extents())
            .unwrap_or(glam::Vec3::splat(0.05))
    }

    pub(super) fn half(&self, kind: &str, yaw: f32, lying: bool) -> [f32; 2] {
        let h = self.shape_half(kind);
        // Lying on its side (pitch 90°): the body's z axis is along x before the yaw.
        let (x, y) = if lying { (h.z, h.y) } else { (h.x, h.y) };
        // A round footprint is the same turned or not.
        let yaw = if !lying && self.round(kind) { 0.0 } else { yaw };
        let (c, s) = (yaw.cos().abs(), yaw.sin().abs());
        [c * x + s * y, s * x + c * y]
    }

    /// Whether `kind` standing has a round footprint (turning it changes nothing on the table).
    pub(super) fn round(&self, kind: &str) -> bool {
        self.scene.library.get(kind).is_some_and(|k| {
            matches!(
                k.shape,
                stovsg_sim::Shape::Sphere { .. } | stovsg_sim::Shape::Cylinder { .. }
            ) || matches!(
                k.interior.map(|i| i.section),
                Some(stovsg_sim::shape::Section::Round { .. })
            )
        })
    }

    /// Whether `kind` (lying or not) fits the destination `dest` with 4 cm to spare: its longest
    /// horizontal side within the container's narrowest inner span (a tray's shorter side), with
    /// room for the 2 cm a placement may be off on either side (a 12 cm can lying does not go in
    /// a 15 cm bowl: its end lands on the rim).
    pub(super) fn fits_in(&self, kind: &str, lying: bool, dest: &str) -> bool {
        let h = self.shape_half(kind);
        let long = 2.0 * if lying { h.z.max(h.y) } else { h.x.max(h.y) };
        let span = match self.scene.library.get(dest).and_then(|d| d.interior) {
            Some(i) => match i.section {
                stovsg_sim::shape::Section::Round { radius } => 2.0 * radius,
                stovsg_sim::shape::Section::Rect { half } => 2.0 * half[0].min(half[1]),
            },
            None => {
                let d = self.shape_half(dest);
                2.0 * d.x.min(d.y)
            }
        };
        long + 0.04 <= span
    }

    /// Whether `k` lies on its side this time (drawn from its share, when it then fits `dest`).
    pub(super) fn draw_lying(&mut self, k: &Kind, dest: Option<&str>) -> bool {
        let lies = k.lies > 0.0 && self.rng.random_bool(k.lies);
        lies && dest.is_none_or(|d| self.fits_in(k.kind, true, d))
    }

    pub(super) fn gap_to(&self, at: [f32; 2], half: [f32; 2], b: &Placed) -> f32 {
        box_gap(at, half, b.at, b.half)
    }

    pub(super) fn clear(
        &self,
        at: [f32; 2],
        half: [f32; 2],
        min_gap: f32,
        except: &[&str],
    ) -> bool {
        self.placed
            .iter()
            .filter(|p| !except.contains(&p.name.as_str()))
            .all(|p| self.gap_to(at, half, p) >= min_gap)
    }

    pub(super) fn inside(at: [f32; 2]) -> bool {
        (X_RANGE.0..=X_RANGE.1).contains(&at[0]) && (Y_RANGE.0..=Y_RANGE.1).contains(&at[1])
    }

    /// A spot for a footprint of half extents `half` where `ok` holds and that is clear of the
    /// rest by `min_gap`.
    // `ok` sees the builder, the candidate centre and its footprint half extents; an alias for
    // it would need a lifetime that only this signature can name.
    #[allow(clippy::type_complexity)]
    pub(super) fn spot_for(
        &mut self,
        half: [f32; 2],
        min_gap: f32,
        except: &[&str],
        ok: &dyn Fn(&Self, [f32; 2], [f32; 2]) -> bool,
    ) -> Option<[f32; 2]> {
        for _ in 0..2000 {
            let at = [
                self.rng.random_range(X_RANGE.0..X_RANGE.1),
                self.rng.random_range(Y_RANGE.0..Y_RANGE.1),
            ];
            if Self::inside(at) && self.clear(at, half, min_gap, except) && ok(self, at, half) {
                return Some(at);
            }
        }
        None
    }

    /// As [`Builder::spot_for`] for `kind` at `yaw`.
    #[allow(clippy::type_complexity)]
    pub(super) fn spot_where(
        &mut self,
        kind: &str,
        yaw: f32,
        lying: bool,
        min_gap: f32,
        except: &[&str],
        ok: &dyn Fn(&Self, [f32; 2], [f32; 2]) -> bool,
    ) -> Option<[f32; 2]> {
        let half = self.half(kind, yaw, lying);
        self.spot_for(half, min_gap, except, ok)
    }

    pub(super) fn find(&self, name: &str) -> &Placed {
        self.placed
            .iter()
            .find(|p| p.name == name)
            .expect("placed before")
    }

    pub(super) fn put(&mut self, name: &str, kind: &str, at: [f32; 2], yaw: f32, lying: bool) {
        let half = self.half(kind, yaw, lying);
        self.placed.push(Placed {
            name: name.into(),
            kind: kind.into(),
            at,
            yaw,
            lying,
            half,
        });
    }

    /// Moves the placed object `name` to `at` (where the scenario file puts it, or where later
    /// placements take it to be).
    pub(super) fn move_to(&mut self, name: &str, at: [f32; 2]) {
        self.placed
            .iter_mut()
            .find(|p| p.name == name)
            .expect("placed before")
            .at = at;
    }

    /// Places `kind` anywhere clear of the rest by `min_gap`.
    pub(super) fn place_or(
        &mut self,
        name: &str,
        kind: &str,
        lying: bool,
        min_gap: f32,
    ) -> Result<(), NoFit> {
        let yaw = self.yaw_for(kind, lying);
        let at = self
            .spot_where(kind, yaw, lying, min_gap, &[], &|_, _, _| true)
            .ok_or_else(|| format!("no free spot for `{name}`"))?;
        self.put(name, kind, at, yaw, lying);
        Ok(())
    }

    /// Places `kind` with a footprint gap in `gap` to `to`, clear of the rest.
    pub(super) fn place_next_to(
        &mut self,
        name: &str,
        kind: &str,
        lying: bool,
        to: &str,
        gap: (f32, f32),
    ) -> Result<(), NoFit> {
        let yaw = self.yaw_for(kind, lying);
        let (c, h) = {
            let o = self.find(to);
            (o.at, o.half)
        };
        let at = self
            .spot_where(kind, yaw, lying, 0.05, &[to], &|_, at, half| {
                let g = box_gap(at, half, c, h);
                g >= gap.0 && g <= gap.1
            })
            .ok_or_else(|| format!("no spot for `{name}` next to `{to}`"))?;
        self.put(name, kind, at, yaw, lying);
        Ok(())
    }

    /// Objects placed (not counting reserved footprints).
    pub(super) fn objects(&self) -> usize {
        self.placed.iter().filter(|p| !p.kind.is_empty()).count()
    }

    /// Keeps a footprint free (a path something moves along) for the objects placed after.
    pub(super) fn reserve(&mut self, at: [f32; 2], half: [f32; 2]) {
        self.placed.push(Placed {
            name: "_reserved".into(),
            kind: String::new(),
            at,
            yaw: 0.0,
            lying: false,
            half,
        });
    }

    /// Keeps free the footprints of half extents `half` at the tenths of a straight move from
    /// `from` to `to` (the end included), for the objects placed after.
    pub(super) fn reserve_path(&mut self, from: [f32; 2], to: [f32; 2], half: [f32; 2]) {
        for s in 1..=10 {
            let f = s as f32 / 10.0;
            self.reserve(
                [
                    from[0] + f * (to[0] - from[0]),
                    from[1] + f * (to[1] - from[1]),
                ],
                half,
            );
        }
    }

    /// The centre of the placed object `name` as it rests (m).
    pub(super) fn centre(&self, name: &str) -> glam::Vec3 {
        let p = self.find(name);
        let h = self.shape_half(&p.kind);
        let z = if p.lying { h.x } else { h.z };
        glam::Vec3::new(p.at[0], p.at[1], z)
    }

    pub(super) fn pick<T: Copy>(&mut self, xs: &[T]) -> T {
        xs[self.rng.random_range(0..xs.len())]
    }

    /// `word`, or 30 % of the time one of its class-level aliases.
    pub(super) fn word_or_alias(&mut self, word: &'static str) -> &'static str {
        let aliases = CLASS_ALIASES
            .iter()
            .find(|(w, _)| *w == word)
            .map_or(&[][..], |(_, a)| *a);
        if !aliases.is_empty() && self.rng.random_bool(ALIAS_SHARE) {
            self.tags.push("words=alias".into());
            self.pick(aliases)
        } else {
            word
        }
    }

    /// A scripted move's speed (m/s), slow or fast, tagged.
    pub(super) fn speed(&mut self) -> f64 {
        if self.rng.random_bool(SLOW_SHARE) {
            self.event_tags.push("speed=slow".into());
            self.rng.random_range(0.04..0.08)
        } else {
            self.event_tags.push("speed=fast".into());
            self.rng.random_range(0.25..0.6)
        }
    }

    /// A `move` of `object` to the resting spot `to`, anchored just after the operator's frame, at
    /// `speed` (m/s), turning by `turn` (rad) when not zero.
    pub(super) fn push_move(&mut self, object: &str, to: [f32; 2], speed: f64, turn: f32) {
        let turn = if turn != 0.0 {
            format!("turn = {turn:.3}\n")
        } else {
            String::new()
        };
        self.events.push(format!(
            "\n[[event]]\ntype = \"move\"\nobject = \"{object}\"\nfrom = \"seen\"\nat = 0.05\npath = [[{:.3}, {:.3}]]\nspeed = {speed:.3}\n{turn}",
            to[0], to[1]
        ));
    }

    /// Tags a move as turning or sliding.
    pub(super) fn tag_move(&mut self, turn: f32) {
        let kind = if turn != 0.0 { "turn" } else { "slide" };
        self.event_tags.push(format!("move={kind}"));
    }

    /// A scripted move's turn (rad, 0 half the time).
    pub(super) fn turn(&mut self) -> f32 {
        if self.rng.random_bool(TURN_SHARE) {
            let side = if self.rng.random_bool(0.5) { 1.0 } else { -1.0 };
            side * self.rng.random_range(0.4..1.2f32)
        } else {
            0.0
        }
    }

    /// Fills the table up to `total` objects (as many as fit, at least 8) of kinds that do not
    /// match `desc`, 4 cm apart.
    pub(super) fn clutter(&mut self, total: usize, desc: &Description) -> Result<(), NoFit> {
        let kinds: Vec<Kind> = TARGETS
            .iter()
            .chain(&EXTRAS)
            .filter(|o| !desc.matches(o))
            .copied()
            .collect();
        let mut j = 0;
        let mut misses = 0;
        while self.objects() < total && misses < 12 {
            let o = self.pick(&kinds);
            let lying = self.draw_lying(&o, None);
            if self
                .place_or(&format!("clutter_{j}"), o.kind, lying, 0.04)
                .is_ok()
            {
                j += 1;
            } else {
                misses += 1;
            }
        }
        if self.objects() < 8 {
            return Err(NoFit(format!(
                "only {} objects fit the clutter",
                self.objects()
            )));
        }
        self.tags.push("clutter".into());
        Ok(())
    }
}
