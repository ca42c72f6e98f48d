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

mod camera;
mod geoms;
mod osmesa;
mod scene;
mod video;

use std::path::PathBuf;

pub use scene::Renderer;
pub use video::render_run;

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
