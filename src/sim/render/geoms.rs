//! What the renderer adds to the scene besides the model's geoms: the capsule skeleton of a
//! model without visible geoms, the backdrop and the end-effector trace.

use std::sync::Arc;

use mujoco_rs::prelude::*;

use super::scene::{Renderer, BACKGROUND, GHOST_ALPHA, GHOST_INFLATE, SKELETON_RGBA, TRACE_RGBA};

/// Where a skeleton segment ends: a joint's anchor, a body's centre of mass or origin.
#[derive(Debug, Clone, Copy)]
enum Point {
    Anchor(usize),
    Com(usize),
    Origin(usize),
}

/// Capsules between the joint anchors of a model without visible geoms on its moving bodies.
#[derive(Debug, Clone)]
pub(super) struct Skeleton {
    segments: Vec<(Point, Point)>,
    radius: f64,
}

/// Whether geom `g` is drawn with the default visibility (groups 0-2, not transparent).
fn geom_visible(model: &MjModel, g: usize) -> bool {
    let group = model.geom_group()[g];
    (0..3).contains(&group) && model.geom_rgba()[g][3] > 0.0
}

/// The skeleton of a model whose moving bodies show no geom (`None` if one does): a capsule
/// from each jointed body's nearest jointed ancestor (or its parent's origin) to its first
/// joint's anchor, and from each jointed leaf to its centre of mass.
pub(super) fn skeleton_of(model: &MjModel, reach: f64) -> Option<Skeleton> {
    let weld = model.body_weldid();
    let moving = |b: usize| weld.get(b).is_some_and(|&w| w != 0);
    let shown = (0..model.ngeom() as usize)
        .any(|g| moving(model.geom_bodyid()[g] as usize) && geom_visible(model, g));
    if shown {
        return None;
    }
    let nbody = model.nbody() as usize;
    let parent = model.body_parentid();
    let first_joint =
        |b: usize| (model.body_jntnum()[b] > 0).then(|| model.body_jntadr()[b] as usize);
    let mut segments = Vec::new();
    let mut has_jointed_child = vec![false; nbody];
    for b in 1..nbody {
        let Some(j) = first_joint(b) else { continue };
        let mut a = parent[b] as usize;
        while a != 0 && first_joint(a).is_none() {
            a = parent[a] as usize;
        }
        let from = match first_joint(a) {
            Some(ja) if a != 0 => Point::Anchor(ja),
            _ => Point::Origin(parent[b] as usize),
        };
        if a != 0 {
            has_jointed_child[a] = true;
        }
        segments.push((from, Point::Anchor(j)));
    }
    for (b, &inner) in has_jointed_child.iter().enumerate().skip(1) {
        if let (Some(j), false) = (first_joint(b), inner) {
            segments.push((Point::Anchor(j), Point::Com(b)));
        }
    }
    (!segments.is_empty()).then_some(Skeleton {
        segments,
        radius: (reach / 40.0).clamp(0.002, 0.1),
    })
}

fn point_of(data: &MjData<Arc<MjModel>>, p: Point) -> [f64; 3] {
    match p {
        Point::Anchor(j) => data.xanchor()[j],
        Point::Com(b) => data.xipos()[b],
        Point::Origin(b) => data.xpos()[b],
    }
}

impl Renderer {
    /// Appends a backdrop: a flat, self-lit box behind the arm, across the whole view, in
    /// [`BACKGROUND`]'s colour. MuJoCo clears to black where there is no skybox (and a
    /// compiled model cannot be given one); a real geom, unlike a post-processed colour, lets
    /// the translucent ghost blend with it and catches the arm's shadow.
    pub(super) fn add_backdrop(&mut self) {
        let d = self.cam.distance;
        let c = self.cam.lookat;
        // Behind the swept volume (the camera looks along +y), far enough not to cut the arm.
        let behind = d.max(0.5);
        let depth = d + behind;
        let fovy = f64::from(self.model.vis().global.fovy).clamp(5.0, 120.0);
        let half_h = 2.0 * depth * (fovy.to_radians() / 2.0).tan();
        let half_w = half_h * f64::from(self.width) / f64::from(self.height);
        // Self-lit at 60 %, the lights add the rest (about the same again under the headlight).
        let rgba = [BACKGROUND[0], BACKGROUND[1], BACKGROUND[2], 1.0];
        // SAFETY: as for the trace: mjv_initGeom's "none" material and texture, not a flex or
        // skin, so the renderer reads no model-indexed array for it.
        let geom = unsafe {
            self.scene.try_create_geom(
                MjtGeom::mjGEOM_BOX,
                Some([half_w, 0.01, half_h]),
                Some([c[0], c[1] + behind, c[2]]),
                None,
                Some(rgba),
            )
        };
        if let Ok(g) = geom {
            g.emission = 0.6;
            g.specular = 0.0;
            g.shininess = 0.0;
        }
    }

    /// Appends the skeleton capsules at the pose in `data` (or the ghost's), with `alpha`.
    pub(super) fn add_skeleton(&mut self, ghost: bool) {
        let Some(sk) = &self.skeleton else { return };
        let data = if ghost { &self.ghost } else { &self.data };
        let mut rgba = SKELETON_RGBA;
        let mut radius = sk.radius;
        if ghost {
            rgba[3] *= GHOST_ALPHA;
            radius *= GHOST_INFLATE;
        }
        for &(a, b) in &sk.segments {
            let (pa, pb) = (point_of(data, a), point_of(data, b));
            let d2: f64 = (0..3).map(|k| (pa[k] - pb[k]).powi(2)).sum();
            if d2 < 1e-12 {
                continue;
            }
            // SAFETY: as for the trace: mjv_initGeom's "none" material and texture, not a
            // flex or skin, so the renderer reads no model-indexed array for it.
            let geom = unsafe {
                self.scene
                    .try_create_geom(MjtGeom::mjGEOM_CAPSULE, None, None, None, Some(rgba))
            };
            match geom {
                Ok(g) => g.connect(radius, pa, pb),
                Err(_) => break,
            }
        }
    }

    /// Appends the trace to the scene as line segments, subsampled to the room left.
    pub(super) fn add_trace(&mut self, trace: &[[f64; 3]]) {
        let points: Vec<[f64; 3]> = trace
            .iter()
            .copied()
            .filter(|p| p.iter().all(|v| v.is_finite()))
            .collect();
        if points.len() < 2 {
            return;
        }
        let room = (self.scene.maxgeom() - self.scene.ngeom()).max(0) as usize;
        let segments = (points.len() - 1).min(room);
        if segments == 0 {
            return;
        }
        let last = points.len() - 1;
        // Evenly spaced indices from pick(0) = points[0] to pick(segments) = points[last].
        let pick = |k: usize| points[(k * last + segments / 2) / segments];
        // Line width [px]: 3 px at 480 rows. (Lines are cheap; capsules cost ~0.7 ms each.)
        let width = (f64::from(self.height) / 160.0).clamp(1.0, 8.0);
        for k in 0..segments {
            let (a, b) = (pick(k), pick(k + 1));
            // SAFETY: the geom keeps mjv_initGeom's "none" material and texture (-1) and is
            // not a flex or skin, so the renderer reads no model-indexed array for it.
            let geom = unsafe {
                self.scene
                    .try_create_geom(MjtGeom::mjGEOM_LINE, None, None, None, Some(TRACE_RGBA))
            };
            match geom {
                Ok(g) => g.connect(width, a, b),
                Err(_) => break,
            }
        }
    }
}
