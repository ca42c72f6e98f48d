//! The limits on what the tool reads and on the counts the user gives, and the checks of
//! those counts.

use super::GuardError;

/// Most bytes of a scenario file: 4 MiB. Hand-written TOML is a few KiB; a waypoint
/// reference of 50,000 points still fits.
pub const MAX_SCENARIO_BYTES: u64 = 4 << 20;
/// Most bytes of a model file (MJCF or URDF): 64 MiB, room for inline meshes.
pub const MAX_MODEL_BYTES: u64 = 64 << 20;
/// Most bytes of a model together with every file it makes MuJoCo open (includes, meshes,
/// textures, height fields, skins, sub-models): 256 MiB. A detailed arm's meshes are tens of
/// MiB; MuJoCo holds several times a mesh's bytes while compiling it.
pub const MAX_MODEL_TOTAL_BYTES: u64 = 256 << 20;
/// Most joints of a model (MJCF `<joint>`/`<freejoint>`, URDF `<joint>`, fixed ones
/// included): a humanoid with two hands has about 60.
pub const MAX_JOINTS: u64 = 256;
/// Most bodies of a model (MJCF `<body>`, URDF `<link>`; the world not counted).
pub const MAX_BODIES: u64 = 1024;
/// Most geoms of an MJCF model.
pub const MAX_GEOMS: u64 = 10_000;
/// Most bytes of a small state file the tool reads back (gains.toml, tolerances.toml, a
/// golden file, shard.json, sweep.toml, an output manifest): 16 MiB.
pub const MAX_SMALL_STATE_BYTES: u64 = 16 << 20;
/// Most bytes of a large state file (a learning or sweep checkpoint, a shard's
/// samples.csv): 1 GiB.
pub const MAX_STATE_BYTES: u64 = 1 << 30;

/// Most worker threads (`sweep --threads`).
pub const MAX_THREADS: u64 = 1024;
/// Most learning iterations (`learn --iterations`, `learning.iterations`).
pub const MAX_ITERATIONS: u64 = 1_000_000;
/// Most frames per second of simulated time (`render --fps`).
pub const MAX_FPS: f64 = 1000.0;
/// Most pixels on a side of a rendered frame (`render --width`, `--height`).
pub const MAX_IMAGE_SIDE: u64 = 8192;
/// Most repetitions of a timing (`bench --repeat`).
pub const MAX_REPEAT: u64 = 1000;
/// Most frames of one render (`render`: duration x fps).
pub const MAX_FRAMES: u64 = 100_000;
/// Most samples of a sweep (`sweep --samples`, over all shards).
pub const MAX_SAMPLES: u64 = 1_000_000_000;
/// Longest controller name [bytes]: it names the file `NAME.csv` of a run's output.
pub const MAX_NAME_LEN: usize = MAX_NAME_BYTES - ".csv".len();

/// Longest file name most file systems take [bytes].
pub(super) const MAX_NAME_BYTES: usize = 255;

/// Caps a count the user gives: `value` itself, or an error naming the flag and the limit.
pub fn cap_count(flag: &str, value: u64, max: u64) -> Result<u64, GuardError> {
    if value > max {
        return Err(GuardError::Count {
            flag: flag.into(),
            value: value.to_string(),
            max: max.to_string(),
        });
    }
    Ok(value)
}

/// Caps a worker-thread count the user gives (the `threads` option) at [`MAX_THREADS`].
pub(crate) fn cap_threads(threads: usize) -> Result<(), GuardError> {
    cap_count(
        &crate::util::opt::Opt::Threads.to_string(),
        threads as u64,
        MAX_THREADS,
    )
    .map(|_| ())
}

/// Caps a rate the user gives (frames per second, ...): finite, > 0 and at most `max`.
pub(crate) fn cap_positive_f64(flag: &str, value: f64, max: f64) -> Result<f64, GuardError> {
    if !(value.is_finite() && value > 0.0 && value <= max) {
        return Err(GuardError::Rate {
            flag: flag.into(),
            value,
            max,
        });
    }
    Ok(value)
}
