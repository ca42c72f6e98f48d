//! The fixed side camera, and its framing of the volume the arm sweeps over a run.

use std::sync::Arc;

use mujoco_rs::prelude::*;

use super::scene::{set_pose, Renderer};

/// Margin around the arm's swept volume in the frame (1 = touching the edges).
const FRAME_MARGIN: f64 = 1.12;
/// Camera azimuth in degrees: looking along +y, so x points right and z up.
const CAMERA_AZIMUTH: f64 = 90.0;
/// Camera elevation in degrees: slightly from above.
const CAMERA_ELEVATION: f64 = -8.0;

impl Renderer {
    /// Points the camera at the volume the arm sweeps through `poses` (joint positions, e.g.
    /// the logged and the reference trajectory) so that the arm fills the frame wherever it
    /// goes, instead of framing its reach at `qpos0` (a small figure for a long arm that
    /// stays folded). The volume is the box around the bodies' frames, centres of mass and
    /// geoms (their own boxes turned into the world); the camera keeps its viewing direction.
    /// Poses with non-finite entries are skipped; without a usable pose nothing changes.
    pub(crate) fn fit_camera(&mut self, poses: &[&[f64]]) {
        // Every body but the world: the arm's base counts (a floor or a room in the worldbody
        // does not).
        let moving = |b: usize| b != 0;
        let (mut lo, mut hi) = ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]);
        let mut grow = |p: &[f64; 3], h: [f64; 3]| {
            for k in 0..3 {
                lo[k] = lo[k].min(p[k] - h[k]);
                hi[k] = hi[k].max(p[k] + h[k]);
            }
        };
        for q in poses.iter().filter(|q| q.iter().all(|v| v.is_finite())) {
            set_pose(&mut self.data, &self.qpos_adr, q);
            self.data.kinematics();
            for b in (0..self.model.nbody() as usize).filter(|&b| moving(b)) {
                grow(&self.data.xpos()[b], [0.0; 3]);
                grow(&self.data.xipos()[b], [0.0; 3]);
            }
            // Each geom's own box (centre, half-sizes in its frame) turned into the world: a
            // long thin link counts by its extent, not by its bounding sphere.
            for (g, &b) in self.model.geom_bodyid().iter().enumerate() {
                let bx = self.model.geom_aabb()[g];
                if !moving(b as usize) || bx.iter().any(|v| !v.is_finite() || v.abs() > 1e3) {
                    continue;
                }
                let (x, m) = (self.data.geom_xpos()[g], self.data.geom_xmat()[g]);
                let c: [f64; 3] = std::array::from_fn(|k| {
                    x[k] + (0..3).map(|j| m[3 * k + j] * bx[j]).sum::<f64>()
                });
                let h: [f64; 3] =
                    std::array::from_fn(|k| (0..3).map(|j| m[3 * k + j].abs() * bx[3 + j]).sum());
                grow(&c, h);
            }
            if let Some(a) = self.data.xanchor().first() {
                grow(a, [0.0; 3]);
            }
        }
        if !(0..3).all(|k| hi[k] >= lo[k] && (hi[k] - lo[k]).is_finite()) {
            return;
        }
        let half = |k: usize| ((hi[k] - lo[k]) / 2.0).max(0.02);
        let fovy = f64::from(self.model.vis().global.fovy).clamp(5.0, 120.0);
        let t = (fovy.to_radians() / 2.0).tan();
        let aspect = f64::from(self.width) / f64::from(self.height);
        // The camera looks along +y: x is across the frame, z up it, y is depth.
        let fit = (half(2) / t).max(half(0) / (t * aspect));
        self.cam.lookat = [
            (lo[0] + hi[0]) / 2.0,
            (lo[1] + hi[1]) / 2.0,
            (lo[2] + hi[2]) / 2.0,
        ];
        self.cam.distance = FRAME_MARGIN * fit + half(1);
    }
}

/// A free camera looking along +y at the arm: centred a little in front of and below the
/// first joint, at a distance that fits the arm's reach in every pose.
pub(super) fn side_camera(model: &MjModel, data: &MjData<Arc<MjModel>>) -> MjvCamera {
    let shoulder = data.xanchor().first().copied().unwrap_or([0.0, 0.0, 1.0]);
    // Reach: the farthest point of a moving geom (or site) from the shoulder at qpos0.
    let weld = model.body_weldid();
    let mut reach: f64 = 0.0;
    let dist = |p: &[f64; 3]| {
        ((p[0] - shoulder[0]).powi(2) + (p[1] - shoulder[1]).powi(2) + (p[2] - shoulder[2]).powi(2))
            .sqrt()
    };
    for (g, &body) in model.geom_bodyid().iter().enumerate() {
        if weld.get(body as usize).is_some_and(|&w| w != 0) {
            reach = reach.max(dist(&data.geom_xpos()[g]) + model.geom_rbound()[g]);
        }
    }
    for (s, &body) in model.site_bodyid().iter().enumerate() {
        if weld.get(body as usize).is_some_and(|&w| w != 0) {
            reach = reach.max(dist(&data.site_xpos()[s]));
        }
    }
    // Bodies too: a model without geoms still has its frames and centres of mass.
    for b in 0..model.nbody() as usize {
        if weld.get(b).is_some_and(|&w| w != 0) {
            reach = reach.max(dist(&data.xpos()[b])).max(dist(&data.xipos()[b]));
        }
    }
    if !(reach.is_finite() && reach > 1e-3) {
        reach = 0.6;
    }
    let mut cam = MjvCamera::new_free(model);
    cam.lookat = [
        shoulder[0] + 0.35 * reach,
        shoulder[1],
        shoulder[2] - 0.17 * reach,
    ];
    cam.distance = 3.05 * reach;
    cam.azimuth = CAMERA_AZIMUTH;
    cam.elevation = CAMERA_ELEVATION;
    cam
}
