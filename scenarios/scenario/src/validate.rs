//! Validating a scenario file: every field in range and every name known, with an error at the
//! field's line and column; the objects placed (resting ones on the table, clear of each other),
//! the link and the settings checked, and the events compiled once with the file's own link.

use std::path::Path;

use stovsg_sim::Scene;
use stovsg_sim::scene::NewObject;
use toml::Spanned;

use crate::ScenarioError;
use crate::scenario::{EventKind, EventSpec, Scenario, ScenarioFile};

impl Scenario {
    /// Checks the loaded file, step by step, and keeps the scene with its objects placed and the
    /// link with its traces read.
    pub(crate) fn validate(&mut self) -> Result<(), ScenarioError> {
        let f = self.file.clone();
        let mut scene = self.scene.clone();
        self.check_header(&f, &mut scene)?;
        self.place_objects(&f, &mut scene)?;
        let known = |n: &str| scene.objects.iter().any(|p| p.name == n);
        for (k, e) in f.event.iter().enumerate() {
            self.check_event(k, e, &known)?;
        }
        self.check_operator(&f, &known)?;
        self.scene = scene;
        self.check_settings(&f)?;
        // Events must give a valid timeline with the file's own link.
        let (down, up) = (
            self.file.link.downlink.get_ref().clone(),
            self.file.link.uplink.get_ref().clone(),
        );
        self.build(&down, &up)?;
        Ok(())
    }

    /// `[scenario]`: the camera rate (into the scene) and the timeout.
    fn check_header(&self, f: &ScenarioFile, scene: &mut Scene) -> Result<(), ScenarioError> {
        if let Some(rate) = &f.scenario.camera_rate {
            let r = *rate.get_ref();
            if !(r.is_finite() && r > 0.0 && r <= 120.0) {
                return Err(self.error(
                    rate.span(),
                    "scenario.camera_rate",
                    format!("must be in (0, 120] Hz, got {r}"),
                ));
            }
            scene.camera.rate_hz = r;
        }
        let t = *f.scenario.timeout.get_ref();
        if !(t.is_finite() && t > 0.0 && t <= 600.0) {
            return Err(self.error(
                f.scenario.timeout.span(),
                "scenario.timeout",
                format!("must be in (0, 600] s, got {t}"),
            ));
        }
        Ok(())
    }

    /// `[[object]]`: each placed into the scene, its name new, its kind in the libraries, a
    /// resting one on the table and clear of the others.
    fn place_objects(&self, f: &ScenarioFile, scene: &mut Scene) -> Result<(), ScenarioError> {
        for (k, o) in f.object.iter().enumerate() {
            let field = format!("object[{k}]");
            let name = o.name.get_ref();
            if scene.objects.iter().any(|p| &p.name == name) {
                return Err(self.error(
                    o.name.span(),
                    &format!("{field}.name"),
                    format!("instance name `{name}` is used twice"),
                ));
            }
            if scene.library.get(o.kind.get_ref()).is_none() {
                let known: Vec<&str> = scene.library.iter().map(|k| k.name.as_str()).collect();
                return Err(self.error(
                    o.kind.span(),
                    &format!("{field}.kind"),
                    format!(
                        "unknown object `{}` (the libraries have: {})",
                        o.kind.get_ref(),
                        known.join(", ")
                    ),
                ));
            }
            let placed = scene
                .place_object(
                    &self.source,
                    &field,
                    &NewObject {
                        name,
                        kind: o.kind.get_ref(),
                        position: o.position.get_ref(),
                        rpy: o.rpy,
                        body: o.body,
                    },
                )
                .map_err(|e| {
                    self.error(o.position.span(), &format!("{field}.position"), e.detail())
                })?;
            if o.position.get_ref().len() == 2 {
                self.check_resting(scene, &placed, o.position.span(), &field)?;
            }
            scene.objects.push(placed);
        }
        Ok(())
    }

    /// `[[event]]` `k`: its object known, only the fields of its type, each in range.
    fn check_event(
        &self,
        k: usize,
        e: &EventSpec,
        known: &dyn Fn(&str) -> bool,
    ) -> Result<(), ScenarioError> {
        let obj = &e.object;
        if !known(obj.get_ref()) {
            return Err(self.error(
                obj.span(),
                &format!("event[{k}].object"),
                format!("no object `{}` in the scene or the scenario", obj.get_ref()),
            ));
        }
        let at = &e.at;
        if !at.get_ref().is_finite() {
            return Err(self.error(at.span(), &format!("event[{k}].at"), "must be finite"));
        }
        let field = |n: &str| format!("event[{k}].{n}");
        let not_for = |name: &str, present: bool| -> Result<(), ScenarioError> {
            if present {
                Err(self.error(
                    obj.span(),
                    &field(name),
                    format!("`{name}` does not apply to a `{:?}` event", e.kind).to_lowercase(),
                ))
            } else {
                Ok(())
            }
        };
        if e.kind != EventKind::Move {
            not_for("path", e.path.is_some())?;
            not_for("speed", e.speed.is_some())?;
            not_for("turn", e.turn.is_some())?;
        }
        if e.kind != EventKind::Push {
            not_for("velocity", e.velocity.is_some())?;
        } else {
            not_for("duration", e.duration.is_some())?;
            let Some(v) = &e.velocity else {
                return Err(self.error(
                    obj.span(),
                    &field("velocity"),
                    "a push event needs the `velocity` change [vx, vy, vz] (m/s)",
                ));
            };
            let [x, y, z] = *v.get_ref();
            let n = (x * x + y * y + z * z).sqrt();
            if !(n.is_finite() && n <= 10.0) {
                return Err(self.error(
                    v.span(),
                    &field("velocity"),
                    format!("must be finite and at most 10 m/s, got {n} m/s"),
                ));
            }
        }
        if e.kind != EventKind::Occlude {
            not_for("target", e.target.is_some())?;
            not_for("fraction", e.fraction.is_some())?;
            not_for("side", e.side.is_some())?;
            not_for("shift", e.shift.is_some())?;
        }
        for (name, v) in [("shift", &e.shift), ("turn", &e.turn)] {
            if let Some(v) = v
                && !(v.get_ref().is_finite() && v.get_ref().abs() <= 10.0)
            {
                return Err(self.error(
                    v.span(),
                    &field(name),
                    format!("must be finite and at most 10 in size, got {}", v.get_ref()),
                ));
            }
        }
        if let Some(d) = &e.duration {
            let v = *d.get_ref();
            if !(v.is_finite() && v > 0.0 && v <= 60.0) {
                return Err(self.error(
                    d.span(),
                    &field("duration"),
                    format!("must be in (0, 60] s, got {v}"),
                ));
            }
        }
        match e.kind {
            EventKind::Occlude => {
                let Some(target) = &e.target else {
                    return Err(self.error(
                        obj.span(),
                        &field("target"),
                        "an occlude event needs the `target` it hides",
                    ));
                };
                if !known(target.get_ref()) {
                    return Err(self.error(
                        target.span(),
                        &field("target"),
                        format!(
                            "no object `{}` in the scene or the scenario",
                            target.get_ref()
                        ),
                    ));
                }
                if let Some(fr) = &e.fraction {
                    let v = *fr.get_ref();
                    if !(v > 0.0 && v < 1.0) {
                        return Err(self.error(
                            fr.span(),
                            &field("fraction"),
                            format!("must be in (0, 1), got {v}"),
                        ));
                    }
                }
            }
            EventKind::Move => {
                match &e.path {
                    Some(p) if !p.get_ref().is_empty() => {}
                    Some(p) => {
                        return Err(self.error(
                            p.span(),
                            &field("path"),
                            "needs at least one waypoint",
                        ));
                    }
                    None => {
                        return Err(self.error(
                            obj.span(),
                            &field("path"),
                            "a move event needs a `path` of waypoints",
                        ));
                    }
                }
                match (&e.speed, &e.duration) {
                    (Some(v), None) => {
                        let x = *v.get_ref();
                        if !(x.is_finite() && x > 0.0) {
                            return Err(self.error(
                                v.span(),
                                &field("speed"),
                                format!("must be > 0 m/s, got {x}"),
                            ));
                        }
                    }
                    (None, Some(_)) => {}
                    _ => {
                        return Err(self.error(
                            obj.span(),
                            &field("speed"),
                            "give exactly one of `speed` (> 0 m/s) or `duration` (> 0 s)",
                        ));
                    }
                }
            }
            EventKind::Appear | EventKind::Remove | EventKind::Push => {}
        }
        Ok(())
    }

    /// `[operator]`: an instruction, a known target and destination, exactly one of `issue_time`
    /// and `seen_for`.
    fn check_operator(
        &self,
        f: &ScenarioFile,
        known: &dyn Fn(&str) -> bool,
    ) -> Result<(), ScenarioError> {
        let op = &f.operator;
        if op.instruction.trim().is_empty() {
            return Err(self.error(0..0, "operator.instruction", "is empty"));
        }
        if !known(op.target.get_ref()) {
            return Err(self.error(
                op.target.span(),
                "operator.target",
                format!(
                    "the target `{}` is not in the scene or the scenario",
                    op.target.get_ref()
                ),
            ));
        }
        if let Some(d) = &op.destination
            && !known(d.get_ref())
        {
            return Err(self.error(
                d.span(),
                "operator.destination",
                format!(
                    "the destination `{}` is not in the scene or the scenario",
                    d.get_ref()
                ),
            ));
        }
        match (&op.issue_time, &op.seen_for) {
            (Some(t), None) | (None, Some(t)) => {
                if !(t.get_ref().is_finite() && *t.get_ref() >= 0.0) {
                    let which = if op.issue_time.is_some() {
                        "operator.issue_time"
                    } else {
                        "operator.seen_for"
                    };
                    return Err(self.error(
                        t.span(),
                        which,
                        format!("must be ≥ 0 s, got {}", t.get_ref()),
                    ));
                }
            }
            _ => {
                return Err(self.error(
                0..0,
                "operator.issue_time",
                "give exactly one of `issue_time` (τ_u, s) or `seen_for` (s after the first frames arrive)",
            ));
            }
        }
        Ok(())
    }

    /// `[link]` (its traces read relative to the file), `[compute]`, `[clocks]` and `[success]`.
    fn check_settings(&mut self, f: &ScenarioFile) -> Result<(), ScenarioError> {
        let base = self.source.parent().unwrap_or(Path::new(".")).to_path_buf();
        let mut link = f.link.clone();
        for (name, m) in [
            ("link.downlink", &mut link.downlink),
            ("link.uplink", &mut link.uplink),
        ] {
            let span = m.span();
            let resolved = m
                .get_ref()
                .resolve(&base)
                .map_err(|e| self.error(span.clone(), name, e.to_string()))?;
            resolved
                .validate()
                .map_err(|e| self.error(span.clone(), name, e.to_string()))?;
            *m = Spanned::new(span, resolved);
        }
        self.file.link = link;
        if !(f.link.jitter.is_finite() && f.link.jitter >= 0.0) {
            return Err(self.error(
                0..0,
                "link.jitter",
                format!("must be ≥ 0 s, got {}", f.link.jitter),
            ));
        }
        if let Err(e) = f.compute.validate() {
            return Err(self.latency_error("compute", e));
        }
        if let Err(e) = f.clocks.validate() {
            return Err(self.latency_error("clocks", e));
        }
        let tol = &f.success;
        for (name, v) in [
            ("success.grounding", tol.grounding),
            ("success.size", tol.size),
            ("success.placement", tol.placement),
            ("success.settle", tol.settle),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(self.error(0..0, name, format!("must be ≥ 0, got {v}")));
            }
        }
        Ok(())
    }
}
