//! The software OpenGL context (OSMesa) the renderer draws on.

use std::ffi::{c_int, c_uchar, c_uint, c_void};

use crate::util::error::{Error, Result};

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
pub(super) struct OsMesa {
    ctx: OsMesaContext,
    /// RGBA8 client buffer of `width x height`; its heap block never moves (never resized).
    buffer: Vec<u8>,
    width: c_int,
    height: c_int,
}

impl OsMesa {
    pub(super) fn new(width: u32, height: u32) -> Result<Self> {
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
    pub(super) fn make_current(&self) -> Result<()> {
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
