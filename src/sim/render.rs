//! Offscreen rendering of the arm with MuJoCo's own renderer on a software OpenGL context
//! (OSMesa): single frames ([`Renderer::frame`]) and whole runs as PNG frames, a looping GIF
//! and, when `ffmpeg` is installed, an MP4 ([`render_run`]).
//!
//! Each frame shows the real arm, a translucent "ghost" of the arm at the reference pose, the
//! end-effector path so far and a text overlay (MuJoCo's own font) in the top-left corner.
//! The camera is fixed and looks along +y at the arm's x-z plane (x to the right, z up),
//! framed to fit the arm's reach at `qpos0`, and by [`render_run`] to the volume the arm
//! sweeps over the run and its reference; a flat grey backdrop stands behind the arm.
//!
//! A [`Renderer`] owns an OpenGL context that is current on one thread, so it is neither
//! `Send` nor `Sync`; create it on the thread that renders.

use std::ffi::{c_int, c_uchar, c_uint, c_void};
use std::fs::File;
use std::io::BufWriter;
use std::mem::ManuallyDrop;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::Arc;

use mujoco_rs::mujoco_c::mjv_addGeoms;
use mujoco_rs::prelude::*;
use mujoco_rs::wrappers::mj_model::MjtObjBase;

use crate::closed_loop::RunLog;
use crate::sim::{MujocoPlant, Plant};
use crate::util::error::{Error, Result};
use crate::util::fsguard;
use crate::util::validate::{vector, Kind, Sign};

/// Size and frame rate of a rendered run.
#[derive(Debug, Clone, PartialEq)]
pub struct RenderOptions {
    /// Frame width in pixels; at most the model's `<visual><global offwidth/>`.
    pub width: u32,
    /// Frame height in pixels; at most the model's `<visual><global offheight/>`.
    pub height: u32,
    /// Frames per second of simulated time.
    pub fps: f64,
}

impl Default for RenderOptions {
    fn default() -> Self {
        RenderOptions {
            width: 640,
            height: 480,
            fps: 30.0,
        }
    }
}

/// What [`render_run`] wrote.
#[derive(Debug, Clone, PartialEq)]
pub struct RenderSummary {
    /// Number of frames (PNG files in `dir/frames`, and frames of the GIF).
    pub frames: usize,
    /// The looping GIF.
    pub gif: PathBuf,
    /// The MP4, when an `ffmpeg` executable was found on PATH.
    pub mp4: Option<PathBuf>,
    /// What the renderer drew in place of the model's own geoms, if anything (a model
    /// without visible geoms on its moving bodies gets capsules between its joints).
    pub notice: Option<String>,
}

// ---------------------------------------------------------------------------------------------
// OSMesa
// ---------------------------------------------------------------------------------------------

/// `OSMesaContext` of <GL/osmesa.h>: an opaque pointer.
type OsMesaContext = *mut c_void;
/// `OSMESA_RGBA` (= `GL_RGBA`).
const OSMESA_RGBA: c_uint = 0x1908;
/// `GL_UNSIGNED_BYTE`.
const GL_UNSIGNED_BYTE: c_uint = 0x1401;

// libOSMesa is linked by build.rs.
extern "C" {
    fn OSMesaCreateContextExt(
        format: c_uint,
        depth_bits: c_int,
        stencil_bits: c_int,
        accum_bits: c_int,
        sharelist: OsMesaContext,
    ) -> OsMesaContext;
    fn OSMesaMakeCurrent(
        ctx: OsMesaContext,
        buffer: *mut c_void,
        type_: c_uint,
        width: c_int,
        height: c_int,
    ) -> c_uchar;
    fn OSMesaGetCurrentContext() -> OsMesaContext;
    fn OSMesaDestroyContext(ctx: OsMesaContext);
}

/// An OSMesa context with the client colour buffer it draws into (MuJoCo renders into its own
/// offscreen framebuffer object; the client buffer only backs the default framebuffer).
/// Destroys the context on drop.
struct OsMesa {
    ctx: OsMesaContext,
    /// RGBA8 client buffer of `width x height`; its heap block never moves (never resized).
    buffer: Vec<u8>,
    width: c_int,
    height: c_int,
}

impl OsMesa {
    fn new(width: u32, height: u32) -> Result<Self> {
        let (w, h) = (
            c_int::try_from(width).map_err(|_| too_large(width, height))?,
            c_int::try_from(height).map_err(|_| too_large(width, height))?,
        );
        // SAFETY: plain constructor call with a null share list; a null result is handled.
        let ctx = unsafe { OSMesaCreateContextExt(OSMESA_RGBA, 24, 8, 0, std::ptr::null_mut()) };
        if ctx.is_null() {
            return Err(Error::Model(
                "OSMesa: could not create a context (RGBA, 24-bit depth, 8-bit stencil)".into(),
            ));
        }
        let gl = OsMesa {
            ctx,
            buffer: vec![0; width as usize * height as usize * 4],
            width: w,
            height: h,
        };
        gl.make_current()?;
        Ok(gl)
    }

    /// Makes the context current on this thread.
    fn make_current(&self) -> Result<()> {
        // SAFETY: `ctx` is a live context; `buffer` holds width * height RGBA8 pixels and
        // outlives the context (both are owned by `self`, and the context is destroyed first
        // in `drop`). OSMesa writes through the pointer, so the const-to-mut cast is only a
        // formality of the C signature: nothing in Rust reads or borrows the buffer.
        let ok = unsafe {
            OSMesaMakeCurrent(
                self.ctx,
                self.buffer.as_ptr() as *mut c_void,
                GL_UNSIGNED_BYTE,
                self.width,
                self.height,
            )
        };
        if ok == 0 {
            return Err(Error::Model(format!(
                "OSMesa: could not make the context current on a {}x{} buffer",
                self.width, self.height
            )));
        }
        Ok(())
    }
}

impl Drop for OsMesa {
    fn drop(&mut self) {
        // SAFETY: `ctx` is live and destroyed exactly once, here. It is first released from
        // this thread if it is current, so no thread keeps a dangling current context.
        unsafe {
            if OSMesaGetCurrentContext() == self.ctx {
                OSMesaMakeCurrent(std::ptr::null_mut(), std::ptr::null_mut(), 0, 0, 0);
            }
            OSMesaDestroyContext(self.ctx);
        }
    }
}

fn too_large(width: u32, height: u32) -> Error {
    Error::Config(format!("render size {width}x{height} is too large"))
}

// ---------------------------------------------------------------------------------------------
// Renderer
// ---------------------------------------------------------------------------------------------

/// Opacity of the reference ghost.
const GHOST_ALPHA: f32 = 0.3;
/// Colour of the end-effector trace.
const TRACE_RGBA: [f32; 4] = [0.85, 0.1, 0.45, 1.0];
/// Geoms the scene reserves for the trace; longer traces are subsampled to fit.
const TRACE_GEOMS: usize = 600;
/// Colour of the capsules drawn for a model whose moving bodies show no geom.
const SKELETON_RGBA: [f32; 4] = [0.35, 0.55, 0.8, 1.0];
/// A frame whose every pixel is this close to its first one in every channel is empty: an
/// error, not an output.
const BLANK_LEVEL: u8 = 8;
/// Radius factor of the ghost's round geoms, so that a ghost that coincides with the arm
/// shows as a translucent sheath instead of flickering through it.
const GHOST_INFLATE: f64 = 1.15;
/// Most frames one [`render_run`] writes.
const MAX_FRAMES: u64 = fsguard::MAX_FRAMES;
/// Background: a light neutral grey instead of MuJoCo's black, so that a dark arm, the
/// translucent ghost and the trace all stand out.
const BACKGROUND: [f32; 3] = [0.55, 0.57, 0.6];
/// Largest side a URDF plant's offscreen buffer is raised to (a URDF cannot declare one).
const MAX_URDF_BUFFER: u32 = 4096;
/// Margin around the arm's swept volume in the frame (1 = touching the edges).
const FRAME_MARGIN: f64 = 1.12;
/// Camera azimuth in degrees: looking along +y, so x points right and z up.
const CAMERA_AZIMUTH: f64 = 90.0;
/// Camera elevation in degrees: slightly from above.
const CAMERA_ELEVATION: f64 = -8.0;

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
    scene: MjvScene,
    cam: MjvCamera,
    opt: MjvOption,
    pert: MjvPerturb,
    data: MjData<Arc<MjModel>>,
    ghost: MjData<Arc<MjModel>>,
    model: Arc<MjModel>,
    qpos_adr: Vec<usize>,
    tip: Tip,
    /// Segments (parent point, child point) of a capsule skeleton, when the model's moving
    /// bodies show no geom of their own.
    skeleton: Option<Skeleton>,
    width: u32,
    height: u32,
    rgb: Vec<u8>,
}

/// Where a skeleton segment ends: a joint's anchor, a body's centre of mass or origin.
#[derive(Debug, Clone, Copy)]
enum Point {
    Anchor(usize),
    Com(usize),
    Origin(usize),
}

/// Capsules between the joint anchors of a model without visible geoms on its moving bodies.
#[derive(Debug, Clone)]
struct Skeleton {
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
fn skeleton_of(model: &MjModel, reach: f64) -> Option<Skeleton> {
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

    /// Appends a backdrop: a flat, self-lit box behind the arm, across the whole view, in
    /// [`BACKGROUND`]'s colour. MuJoCo clears to black where there is no skybox (and a
    /// compiled model cannot be given one); a real geom, unlike a post-processed colour, lets
    /// the translucent ghost blend with it and catches the arm's shadow.
    fn add_backdrop(&mut self) {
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
    fn add_skeleton(&mut self, ghost: bool) {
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

    /// Points the camera at the volume the arm sweeps through `poses` (joint positions, e.g.
    /// the logged and the reference trajectory) so that the arm fills the frame wherever it
    /// goes, instead of framing its reach at `qpos0` (a small figure for a long arm that
    /// stays folded). The volume is the box around the bodies' frames, centres of mass and
    /// geoms (their own boxes turned into the world); the camera keeps its viewing direction.
    /// Poses with non-finite entries are skipped; without a usable pose nothing changes.
    pub fn fit_camera(&mut self, poses: &[&[f64]]) {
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

    /// Appends the trace to the scene as line segments, subsampled to the room left.
    fn add_trace(&mut self, trace: &[[f64; 3]]) {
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
fn set_pose(data: &mut MjData<Arc<MjModel>>, qpos_adr: &[usize], q: &[f64]) {
    let qpos = data.qpos_mut();
    for (j, &adr) in qpos_adr.iter().enumerate() {
        if let Some(slot) = qpos.get_mut(adr) {
            *slot = q.get(j).copied().unwrap_or(0.0);
        }
    }
}

/// A free camera looking along +y at the arm: centred a little in front of and below the
/// first joint, at a distance that fits the arm's reach in every pose.
fn side_camera(model: &MjModel, data: &MjData<Arc<MjModel>>) -> MjvCamera {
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

// ---------------------------------------------------------------------------------------------
// Runs
// ---------------------------------------------------------------------------------------------

/// Renders a run: samples the log at `opts.fps`, writes `dir/frames/frame_00000.png` ...,
/// `dir/animation.gif` (looping), and `dir/animation.mp4` when an `ffmpeg` executable is on
/// PATH (skip silently otherwise). Each frame shows the real arm, the reference ghost, the
/// end-effector trace so far, and the time and the tracking error (max |e| over joints, deg).
///
/// Frame k shows the last logged step at or before `t_0 + k / fps`, up to the log's last
/// time. Frames `frame_*.png` left in `dir/frames` by an earlier render are removed first.
/// The GIF's frame delays are rounded to its 10 ms unit (the rounding does not accumulate).
/// An `ffmpeg` that is found but fails is an error.
pub fn render_run(
    plant: &MujocoPlant,
    log: &RunLog,
    opts: &RenderOptions,
    dir: &Path,
) -> Result<RenderSummary> {
    let n = plant.dof();
    check_log(log, n)?;
    if !(opts.fps.is_finite() && opts.fps > 0.0) {
        return Err(Error::Config(format!(
            "render fps = {}: must be a positive number",
            opts.fps
        )));
    }
    let (gw, gh) = match (u16::try_from(opts.width), u16::try_from(opts.height)) {
        (Ok(w), Ok(h)) => (w, h),
        _ => {
            return Err(Error::Config(format!(
                "render size {}x{}: a GIF is at most 65535 pixels on a side",
                opts.width, opts.height
            )))
        }
    };
    let steps = log.len();
    let t0 = log.t[0];
    let span = log.t[steps - 1] - t0;
    let count = (span * opts.fps + 1e-9).floor() + 1.0;
    if count > MAX_FRAMES as f64 {
        return Err(Error::Config(format!(
            "rendering {span} s at {} fps would write {count} frames (at most {MAX_FRAMES})",
            opts.fps
        )));
    }
    let count = count as usize;
    let mut r = Renderer::new(plant, opts.width, opts.height)?;
    // The swept volume from at most ~400 poses of the run and of the reference.
    let every = steps.div_ceil(200).max(1);
    let poses: Vec<&[f64]> = (0..steps)
        .step_by(every)
        .chain(std::iter::once(steps - 1))
        .flat_map(|k| [&log.q[k * n..(k + 1) * n], &log.q_ref[k * n..(k + 1) * n]])
        .collect();
    r.fit_camera(&poses);

    let frames_dir = dir.join("frames");
    // Never recreate a staging folder that a signal's cleanup has just removed.
    fsguard::critical(|| {
        if fsguard::stopping() {
            return Err(Error::msg("interrupted"));
        }
        std::fs::create_dir_all(&frames_dir).map_err(|e| write_err(&frames_dir, e))
    })?;
    remove_old_frames(&frames_dir)?;

    // End-effector path, at most ~4000 points over the whole run.
    let stride = steps.div_ceil(4000).max(1);
    let path: Vec<[f64; 3]> = (0..steps)
        .step_by(stride)
        .map(|k| r.tip_position(&log.q[k * n..(k + 1) * n]))
        .collect();

    let gif_path = dir.join("animation.gif");
    let file = File::create(&gif_path).map_err(|e| write_err(&gif_path, e))?;
    let gif_err = |e: gif::EncodingError| write_err(&gif_path, std::io::Error::other(e));
    let mut gif = gif::Encoder::new(BufWriter::new(file), gw, gh, &[]).map_err(gif_err)?;
    gif.set_repeat(gif::Repeat::Infinite).map_err(gif_err)?;

    let mut trace = Vec::with_capacity(path.len() + 1);
    for f in 0..count {
        if fsguard::stopping() {
            return Err(Error::msg("interrupted"));
        }
        let tf = t0 + f as f64 / opts.fps;
        let k = log.t.partition_point(|&t| t <= tf + 1e-9).saturating_sub(1);
        let (q, q_ref) = (&log.q[k * n..(k + 1) * n], &log.q_ref[k * n..(k + 1) * n]);
        let e_max = q
            .iter()
            .zip(q_ref)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max)
            .to_degrees();

        trace.clear();
        trace.extend_from_slice(&path[..=k / stride]);
        trace.push(r.tip_position(q));
        let text = format!(
            "t = {:.2} s   |e| = {e_max:.2} deg\nsolid: plant   ghost: reference",
            log.t[k]
        );
        let rgb = r.frame(q, Some(q_ref), &trace, &text)?;

        let png_path = frames_dir.join(format!("frame_{f:05}.png"));
        write_png(&png_path, opts.width, opts.height, &rgb)?;

        let mut frame = gif::Frame::from_rgb_speed(gw, gh, &rgb, 10);
        let centis = |i: usize| (i as f64 * 100.0 / opts.fps).round();
        frame.delay = (centis(f + 1) - centis(f)).clamp(1.0, f64::from(u16::MAX)) as u16;
        gif.write_frame(&frame).map_err(gif_err)?;
    }
    gif.into_inner()
        .map_err(gif_err)?
        .into_inner()
        .map_err(|e| write_err(&gif_path, e.into_error()))?;

    let mp4 = match find_ffmpeg() {
        Some(ffmpeg) => Some(encode_mp4(&ffmpeg, &frames_dir, opts.fps, count, dir)?),
        None => None,
    };
    Ok(RenderSummary {
        frames: count,
        gif: gif_path,
        mp4,
        notice: r.notice(),
    })
}

/// Checks that the log is non-empty, has `n` joints, consistent lengths and ordered times.
fn check_log(log: &RunLog, n: usize) -> Result<()> {
    if log.is_empty() {
        return Err(Error::Config("cannot render an empty run log".into()));
    }
    if log.n != n {
        return Err(Error::Config(format!(
            "the run log has {} joints but the plant has {n}",
            log.n
        )));
    }
    let steps = log.len();
    for (what, sig) in [("q", &log.q), ("q_ref", &log.q_ref)] {
        if sig.len() != steps * n {
            return Err(Error::Config(format!(
                "the run log's {what} has {} entries, expected {steps} steps x {n} joints",
                sig.len()
            )));
        }
    }
    vector("t", &log.t, None, Sign::Any, Kind::State)?;
    if let Some(k) = log.t.windows(2).position(|w| w[1] < w[0]) {
        return Err(Error::Config(format!(
            "the run log's times decrease at step {} ({} after {})",
            k + 1,
            log.t[k + 1],
            log.t[k]
        )));
    }
    Ok(())
}

fn write_err(path: &Path, source: std::io::Error) -> Error {
    Error::Write {
        path: path.to_path_buf(),
        source,
    }
}

/// Removes `frame_<digits>.png` files of an earlier render.
fn remove_old_frames(dir: &Path) -> Result<()> {
    let entries = std::fs::read_dir(dir).map_err(|e| Error::io(dir, e))?;
    for entry in entries {
        let entry = entry.map_err(|e| Error::io(dir, e))?;
        let name = entry.file_name();
        let name = name.to_string_lossy();
        let old = name
            .strip_prefix("frame_")
            .and_then(|s| s.strip_suffix(".png"))
            .is_some_and(|d| !d.is_empty() && d.bytes().all(|b| b.is_ascii_digit()));
        if old {
            let p = entry.path();
            std::fs::remove_file(&p).map_err(|e| write_err(&p, e))?;
        }
    }
    Ok(())
}

fn write_png(path: &Path, width: u32, height: u32, rgb: &[u8]) -> Result<()> {
    let err = |e: png::EncodingError| write_err(path, std::io::Error::other(e));
    let file = File::create(path).map_err(|e| write_err(path, e))?;
    let mut enc = png::Encoder::new(BufWriter::new(file), width, height);
    enc.set_color(png::ColorType::Rgb);
    enc.set_depth(png::BitDepth::Eight);
    let mut w = enc.write_header().map_err(err)?;
    w.write_image_data(rgb).map_err(err)?;
    w.finish().map_err(err)
}

/// An executable file named `ffmpeg` in a PATH folder.
fn find_ffmpeg() -> Option<PathBuf> {
    let path = std::env::var_os("PATH")?;
    std::env::split_paths(&path)
        .map(|d| d.join("ffmpeg"))
        .find(|p| is_executable(p))
}

#[cfg(unix)]
fn is_executable(p: &Path) -> bool {
    use std::os::unix::fs::PermissionsExt;
    std::fs::metadata(p).is_ok_and(|m| m.is_file() && m.permissions().mode() & 0o111 != 0)
}

#[cfg(not(unix))]
fn is_executable(p: &Path) -> bool {
    p.is_file()
}

/// Encodes the PNG frames into `dir/animation.mp4` (H.264 when ffmpeg has it).
fn encode_mp4(
    ffmpeg: &Path,
    frames_dir: &Path,
    fps: f64,
    count: usize,
    dir: &Path,
) -> Result<PathBuf> {
    let mp4 = dir.join("animation.mp4");
    let out = Command::new(ffmpeg)
        .args(["-y", "-loglevel", "error", "-framerate"])
        .arg(format!("{fps}"))
        .arg("-i")
        .arg(frames_dir.join("frame_%05d.png"))
        .args(["-frames:v", &count.to_string()])
        // Even sizes for yuv420p.
        .args([
            "-vf",
            "pad=ceil(iw/2)*2:ceil(ih/2)*2",
            "-pix_fmt",
            "yuv420p",
        ])
        .arg(&mp4)
        .output()
        .map_err(|e| write_err(&mp4, e))?;
    if !out.status.success() {
        return Err(write_err(
            &mp4,
            std::io::Error::other(format!(
                "{} failed ({}): {}",
                ffmpeg.display(),
                out.status,
                String::from_utf8_lossy(&out.stderr).trim()
            )),
        ));
    }
    Ok(mp4)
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
