//! The renderer: its model, OpenGL context and scene, and one frame of the arm, its ghost,
//! trace and overlay.

use std::mem::ManuallyDrop;
use std::sync::Arc;

use mujoco_rs::mujoco_c::mjv_addGeoms;
use mujoco_rs::prelude::*;
use mujoco_rs::wrappers::mj_model::MjtObjBase;

use super::camera::side_camera;
use super::geoms::{skeleton_of, Skeleton};
use super::osmesa::OsMesa;
use crate::sim::MujocoPlant;
use crate::util::error::{Error, Result};
use crate::util::validate::{vector, Kind, Sign};

/// Opacity of the reference ghost.
pub(super) const GHOST_ALPHA: f32 = 0.3;
/// Colour of the end-effector trace.
pub(super) const TRACE_RGBA: [f32; 4] = [0.85, 0.1, 0.45, 1.0];
/// Geoms the scene reserves for the trace; longer traces are subsampled to fit.
const TRACE_GEOMS: usize = 600;
/// Colour of the capsules drawn for a model whose moving bodies show no geom.
pub(super) const SKELETON_RGBA: [f32; 4] = [0.35, 0.55, 0.8, 1.0];
/// A frame whose every pixel is this close to its first one in every channel is empty: an
/// error, not an output.
const BLANK_LEVEL: u8 = 8;
/// Radius factor of the ghost's round geoms, so that a ghost that coincides with the arm
/// shows as a translucent sheath instead of flickering through it.
pub(super) const GHOST_INFLATE: f64 = 1.15;
/// Background: a light neutral grey instead of MuJoCo's black, so that a dark arm, the
/// translucent ghost and the trace all stand out.
pub(super) const BACKGROUND: [f32; 3] = [0.55, 0.57, 0.6];
/// Largest side a URDF plant's offscreen buffer is raised to (a URDF cannot declare one).
const MAX_URDF_BUFFER: u32 = 4096;

/// Where the end effector is.
#[derive(Debug, Clone, Copy)]
enum Tip {
    Site(usize),
    Body(usize),
}

/// An offscreen renderer of one model (owns the OSMesa context, MjrContext, scene, camera,
/// option).
pub struct Renderer {
    // Field order matters: `con` holds GL objects of `gl`'s context, so it is released (in
    // `Drop`, with that context current) before `gl` is dropped and destroys the context.
    con: ManuallyDrop<MjrContext>,
    gl: OsMesa,
    pub(super) scene: MjvScene,
    pub(super) cam: MjvCamera,
    opt: MjvOption,
    pert: MjvPerturb,
    pub(super) data: MjData<Arc<MjModel>>,
    pub(super) ghost: MjData<Arc<MjModel>>,
    pub(super) model: Arc<MjModel>,
    pub(super) qpos_adr: Vec<usize>,
    tip: Tip,
    /// Segments (parent point, child point) of a capsule skeleton, when the model's moving
    /// bodies show no geom of their own.
    pub(super) skeleton: Option<Skeleton>,
    pub(super) width: u32,
    pub(super) height: u32,
    rgb: Vec<u8>,
}

impl Renderer {
    /// Creates a renderer of `plant`'s model for frames of `width x height` pixels, which
    /// must not exceed the model's offscreen buffer (`<visual><global offwidth offheight/>`).
    ///
    /// MuJoCo ends the process if the OpenGL driver cannot allocate that offscreen buffer or
    /// the shadow map (`<visual><quality shadowsize/>`), i.e. when one exceeds the driver's
    /// maximum renderbuffer size.
    pub fn new(plant: &MujocoPlant, width: u32, height: u32) -> Result<Self> {
        let model = buffer_model(plant, width, height);
        let (offw, offh) = {
            let g = &model.vis().global;
            (g.offwidth, g.offheight)
        };
        if width == 0 || height == 0 {
            return Err(Error::Config(format!(
                "render size {width}x{height}: width and height must be at least 1 pixel"
            )));
        }
        if i64::from(width) > i64::from(offw) || i64::from(height) > i64::from(offh) {
            let hint = buffer_hint(plant.path());
            return Err(Error::Config(if hint.starts_with("a URDF") {
                format!(
                    "render size {width}x{height}: {hint} ({})",
                    plant.path().display()
                )
            } else {
                format!(
                    "render size {width}x{height} exceeds the offscreen buffer of {} ({offw}x{offh}); {hint}",
                    plant.path().display()
                )
            }));
        }
        let gl = OsMesa::new(width, height)?;
        // SAFETY: `gl` was just made current on this thread, and `Renderer` (which is !Send
        // because of its raw pointer and MjrContext) keeps the context alive and makes it
        // current again before every use of `con` and before freeing it. If this function
        // returns early below, `con` is dropped before `gl` (reverse declaration order) while
        // the context is still current.
        let mut con = unsafe { MjrContext::new(&model) };
        con.offscreen();
        if i64::from(con.off_width()) < i64::from(width)
            || i64::from(con.off_height()) < i64::from(height)
        {
            return Err(Error::Model(format!(
                "OSMesa: the offscreen buffer is {}x{}, smaller than the requested {width}x{height}",
                con.off_width(),
                con.off_height()
            )));
        }
        con.change_font(if height < 240 {
            MjtFontScale::mjFONTSCALE_50
        } else if height < 720 {
            MjtFontScale::mjFONTSCALE_100
        } else {
            MjtFontScale::mjFONTSCALE_150
        });

        let ngeom = model.ngeom() as usize;
        let nsite = model.nsite() as usize;
        // The arm twice (real and ghost) with its sites, decorations, and the trace.
        let scene = MjvScene::new(&model, 2 * (ngeom + nsite) + 64 + TRACE_GEOMS);

        let mut data = MjData::new(model.clone());
        data.fwd_position();
        let cam = side_camera(&model, &data);
        let skeleton = skeleton_of(&model, cam.distance / 3.05);
        let ghost = MjData::new(model.clone());

        let tip = match model.name_to_id(MjtObjBase::mjOBJ_SITE, "tip") {
            Some(id) => Tip::Site(id),
            None => Tip::Body((model.nbody() as usize).saturating_sub(1)),
        };
        Ok(Renderer {
            con: ManuallyDrop::new(con),
            gl,
            scene,
            cam,
            opt: MjvOption::default(),
            pert: MjvPerturb::default(),
            data,
            ghost,
            qpos_adr: plant.qpos_addresses().to_vec(),
            model,
            tip,
            skeleton,
            width,
            height,
            rgb: vec![0; width as usize * height as usize * 3],
        })
    }

    /// What is drawn in place of the model's own geoms, if anything.
    pub fn notice(&self) -> Option<String> {
        self.skeleton.as_ref().map(|_| {
            "the model shows no geom on its moving bodies: the arm is drawn as capsules \
             between its joints"
                .to_string()
        })
    }

    /// Frame width in pixels.
    pub fn width(&self) -> u32 {
        self.width
    }

    /// Frame height in pixels.
    pub fn height(&self) -> u32 {
        self.height
    }

    /// Renders the arm at joint positions `q`; when `q_ref` is given, a translucent "ghost"
    /// copy of the arm at the reference pose is drawn in the same scene; `trace` is a list of
    /// world points (the end-effector path so far) drawn as a line; `overlay`
    /// is text (e.g. "t = 1.20 s   |e| = 0.31 deg") drawn in a corner of the frame.
    /// Returns tightly packed RGB8, top row first.
    ///
    /// The ghost has the arm's colours at 30 % opacity, its round geoms slightly thickened so
    /// that it shows as a sheath where it coincides with the arm. The trace is a line through
    /// consecutive points; a trace longer than the scene's room (several hundred segments) is
    /// subsampled evenly, keeping its ends, and non-finite points are skipped. The overlay is drawn in the top-left corner; lines are
    /// separated by `\n`, and characters outside printable ASCII are shown as `?`.
    pub fn frame(
        &mut self,
        q: &[f64],
        q_ref: Option<&[f64]>,
        trace: &[[f64; 3]],
        overlay: &str,
    ) -> Result<Vec<u8>> {
        let n = self.qpos_adr.len();
        vector("q", q, Some(n), Sign::Any, Kind::State)?;
        if let Some(r) = q_ref {
            vector("q_ref", r, Some(n), Sign::Any, Kind::State)?;
        }
        self.gl.make_current()?;

        set_pose(&mut self.data, &self.qpos_adr, q);
        self.data.fwd_position();
        self.scene
            .update(&mut self.data, &self.opt, &self.pert, &mut self.cam);
        self.add_backdrop();
        self.add_skeleton(false);

        if let Some(r) = q_ref {
            set_pose(&mut self.ghost, &self.qpos_adr, r);
            self.ghost.fwd_position();
            let first = self.scene.ngeom() as usize;
            // SAFETY: model, data, option, perturbation and scene are live and belong to the
            // same model (the scene was made for it; `ghost` was made from it). mjv_addGeoms
            // appends at most maxgeom - ngeom geoms (it warns and stops when full).
            unsafe {
                mjv_addGeoms(
                    self.model.ffi(),
                    self.ghost.ffi_mut(),
                    &self.opt,
                    &self.pert,
                    MjtCatBit::mjCAT_DYNAMIC as i32,
                    self.scene.ffi_mut(),
                );
            }
            // SAFETY: only the colours and radii of the geoms just added are changed; no
            // index the renderer reads (matid, texid, objid) is touched.
            let geoms = unsafe { self.scene.geoms_mut() };
            for g in geoms.iter_mut().skip(first) {
                g.rgba[3] *= GHOST_ALPHA;
                let round = [
                    MjtGeom::mjGEOM_SPHERE,
                    MjtGeom::mjGEOM_CAPSULE,
                    MjtGeom::mjGEOM_CYLINDER,
                ];
                if round.iter().any(|&t| g.type_ == t as i32) {
                    g.size[0] *= GHOST_INFLATE as f32;
                }
            }
            self.add_skeleton(true);
        }

        self.add_trace(trace);

        let vp = MjrRectangle::new(0, 0, self.width as i32, self.height as i32);
        self.con.offscreen();
        self.scene.render(&vp, &self.con);
        let text = printable(overlay);
        if !text.trim().is_empty() {
            self.con.overlay(
                MjtFont::mjFONT_NORMAL,
                MjtGridPos::mjGRID_TOPLEFT,
                vp,
                &text,
                None,
            );
        }
        self.con
            .read_pixels(Some(&mut self.rgb), None, &vp)
            .map_err(|e| Error::Model(format!("OSMesa: reading the frame failed: {e}")))?;
        // One colour everywhere (black, or the backdrop alone): nothing of the arm is seen.
        let first = [self.rgb[0], self.rgb[1], self.rgb[2]];
        let blank = self
            .rgb
            .chunks_exact(3)
            .all(|px| (0..3).all(|k| px[k].abs_diff(first[k]) < BLANK_LEVEL));
        if blank {
            return Err(Error::Model(
                "the rendered frame is empty: nothing of the model is lit or visible from the \
                 camera (check the model's <light> and <visual> settings and geom groups)"
                    .into(),
            ));
        }
        Ok(flip_rows(&self.rgb, self.width as usize * 3))
    }

    /// World position of the end effector at `q` (the site named "tip" if the model has one,
    /// else the origin of the last body). Joints without an entry in `q` are at 0 and extra
    /// entries are ignored; a non-finite `q` gives a non-finite position.
    pub fn tip_position(&mut self, q: &[f64]) -> [f64; 3] {
        set_pose(&mut self.data, &self.qpos_adr, q);
        self.data.kinematics();
        match self.tip {
            Tip::Site(id) => self.data.site_xpos()[id],
            Tip::Body(id) => self.data.xpos()[id],
        }
    }
}

impl Drop for Renderer {
    fn drop(&mut self) {
        // mjr_freeContext deletes GL objects of this renderer's context, so that context must
        // be current. If it cannot be made current, the MjrContext is leaked instead (its GL
        // objects go away with the OSMesa context, which `gl` destroys right after this).
        if self.gl.make_current().is_ok() {
            // SAFETY: `con` is dropped exactly once, here, with its own GL context current;
            // it is not used afterwards.
            unsafe { ManuallyDrop::drop(&mut self.con) };
        }
    }
}

/// The plant's model with an offscreen buffer for `width x height`: a URDF cannot declare
/// one (MuJoCo's default is 640x480), so a URDF plant's buffer is raised to the requested
/// size (up to [`MAX_URDF_BUFFER`] a side) on a copy of the model, before the render
/// context is made from it. An MJCF keeps the buffer its file declares: the file is the
/// user's statement of what their GPU or driver may allocate, and the error says where to
/// raise it.
fn buffer_model(plant: &MujocoPlant, width: u32, height: u32) -> Arc<MjModel> {
    let model = plant.model_handle();
    let urdf = plant
        .path()
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("urdf"));
    let g = &model.vis().global;
    let (w, h) = (
        i32::try_from(width.min(MAX_URDF_BUFFER)).unwrap_or(0),
        i32::try_from(height.min(MAX_URDF_BUFFER)).unwrap_or(0),
    );
    if !urdf || (w <= g.offwidth && h <= g.offheight) {
        return model;
    }
    let mut m = (*model).clone();
    // SAFETY: only two plain integers of the copy's visual settings are written; nothing
    // indexes by them and no render context exists for the copy yet.
    unsafe {
        let global = &mut m.ffi_mut().vis.global;
        global.offwidth = global.offwidth.max(w);
        global.offheight = global.offheight.max(h);
    }
    Arc::new(m)
}

/// Writes the arm's joint positions into `data.qpos` (joints without an entry get 0).
pub(super) fn set_pose(data: &mut MjData<Arc<MjModel>>, qpos_adr: &[usize], q: &[f64]) {
    let qpos = data.qpos_mut();
    for (j, &adr) in qpos_adr.iter().enumerate() {
        if let Some(slot) = qpos.get_mut(adr) {
            *slot = q.get(j).copied().unwrap_or(0.0);
        }
    }
}

/// The overlay text as MuJoCo's font can draw it: printable ASCII and newlines.
fn printable(s: &str) -> String {
    s.chars()
        .map(|c| {
            if c == '\n' || (' '..='~').contains(&c) {
                c
            } else {
                '?'
            }
        })
        .collect()
}

/// Reverses the row order of an image with rows of `stride` bytes (OpenGL reads bottom-up).
fn flip_rows(img: &[u8], stride: usize) -> Vec<u8> {
    let mut out = Vec::with_capacity(img.len());
    for row in img.chunks_exact(stride).rev() {
        out.extend_from_slice(row);
    }
    out
}

/// How to get a larger offscreen buffer, in the terms of the plant's file format: an MJCF
/// declares it in `<visual><global>`; a URDF has no such element (MuJoCo reads only
/// `<compiler>` and `<option>` from a URDF's `<mujoco>` block).
fn buffer_hint(path: &std::path::Path) -> &'static str {
    let urdf = path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("urdf"));
    if urdf {
        "a URDF plant renders at most 4096x4096"
    } else {
        "raise <visual><global offwidth=\"..\" offheight=\"..\"/> in the model"
    }
}
