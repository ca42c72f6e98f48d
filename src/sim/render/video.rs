//! Whole runs: PNG frames, a looping GIF and, when `ffmpeg` is installed, an MP4.

use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};
use std::process::Command;

use super::{RenderOptions, RenderSummary, Renderer};
use crate::closed_loop::RunLog;
use crate::sim::{MujocoPlant, Plant};
use crate::util::error::{Error, Result};
use crate::util::fsguard;
use crate::util::validate::{vector, Kind, Sign};

/// Most frames one [`render_run`] writes.
const MAX_FRAMES: u64 = fsguard::MAX_FRAMES;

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
