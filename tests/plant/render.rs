//! The offscreen renderer: frames of different poses are non-blank and differ; a short run
//! becomes PNG frames and a looping GIF.

use std::collections::HashSet;
use std::path::PathBuf;

use cobot_track::closed_loop::RunLog;
use cobot_track::scenario::Scenario;
use cobot_track::sim::render::{render_run, RenderOptions, Renderer};
use cobot_track::sim::MujocoPlant;
use cobot_track::Error;

const W: u32 = 160;
const H: u32 = 120;

fn plant() -> MujocoPlant {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("scenarios/paper_sine.toml");
    Scenario::from_file(&path).unwrap().plant
}

fn distinct_pixels(img: &[u8]) -> usize {
    img.chunks_exact(3)
        .map(|p| [p[0], p[1], p[2]])
        .collect::<HashSet<_>>()
        .len()
}

fn differing_fraction(a: &[u8], b: &[u8]) -> f64 {
    let differ = a
        .chunks_exact(3)
        .zip(b.chunks_exact(3))
        .filter(|(p, q)| p.iter().zip(q.iter()).any(|(x, y)| x.abs_diff(*y) > 8))
        .count();
    differ as f64 / (a.len() / 3) as f64
}

#[test]
fn two_poses_render_to_different_non_blank_images() {
    let plant = plant();
    let mut r = Renderer::new(&plant, W, H).unwrap();
    let a = r.frame(&[0.0, 0.0], None, &[], "").unwrap();
    let b = r.frame(&[0.8, -0.6], None, &[], "").unwrap();
    for img in [&a, &b] {
        assert_eq!(img.len(), (W * H * 3) as usize);
        let distinct = distinct_pixels(img);
        assert!(distinct > 50, "only {distinct} distinct colours");
    }
    let f = differing_fraction(&a, &b);
    assert!(f > 0.01, "only {:.2} % of the pixels differ", 100.0 * f);

    // The ghost, the trace and the overlay each change the picture.
    let tip0 = r.tip_position(&[0.0, 0.0]);
    let tip1 = r.tip_position(&[0.8, -0.6]);
    assert!(
        (tip0[0] - 0.588).abs() < 1e-9 && (tip0[2] - 1.0).abs() < 1e-9,
        "{tip0:?}"
    );
    let trace: Vec<[f64; 3]> = (0..=50)
        .map(|i| {
            let s = i as f64 / 50.0;
            [0, 1, 2].map(|k| tip0[k] + s * (tip1[k] - tip0[k]))
        })
        .collect();
    let full = r
        .frame(&[0.8, -0.6], Some(&[0.0, 0.0]), &trace, "t = 1.20 s")
        .unwrap();
    let g = differing_fraction(&b, &full);
    assert!(
        g > 0.005,
        "ghost, trace and text change only {:.2} %",
        100.0 * g
    );
}

#[test]
fn bad_input_is_an_error() {
    let plant = plant();
    assert!(matches!(
        Renderer::new(&plant, 4000, 100),
        Err(Error::Config(m)) if m.contains("offwidth")
    ));
    assert!(Renderer::new(&plant, 0, 100).is_err());
    let mut r = Renderer::new(&plant, W, H).unwrap();
    assert!(r.frame(&[0.0], None, &[], "").is_err());
    assert!(r.frame(&[0.0, f64::NAN], None, &[], "").is_err());
    assert!(r.frame(&[0.0, 0.0], Some(&[1.0]), &[], "").is_err());
    // Non-ASCII text, non-finite trace points and very long traces are fine.
    let long: Vec<[f64; 3]> = (0..20_000)
        .map(|i| {
            [
                0.5 * (i as f64 * 1e-3).cos(),
                0.0,
                1.0 + 0.5 * (i as f64 * 1e-3).sin(),
            ]
        })
        .chain([[f64::NAN, 0.0, 0.0]])
        .collect();
    let img = r.frame(&[0.3, 0.3], None, &long, "|e| = 0.3°").unwrap();
    assert_eq!(img.len(), (W * H * 3) as usize);
}

#[test]
fn render_run_writes_png_frames_and_a_gif() {
    let plant = plant();
    let mut log = RunLog::new(2);
    let dt = 0.01;
    for k in 0..=100 {
        let t = k as f64 * dt;
        let qd = 0.5 * (std::f64::consts::PI * t).sin();
        log.t.push(t);
        log.q_ref.extend([qd, -qd]);
        log.q.extend([0.9 * qd, -0.8 * qd]);
    }
    let dir = tempfile::tempdir().unwrap();
    let opts = RenderOptions {
        width: W,
        height: H,
        fps: 4.0,
    };
    let summary = render_run(&plant, &log, &opts, dir.path()).unwrap();
    assert_eq!(summary.frames, 5); // t = 0, 0.25, 0.5, 0.75, 1.0
    assert_eq!(summary.gif, dir.path().join("animation.gif"));
    let gif = std::fs::read(&summary.gif).unwrap();
    assert!(gif.starts_with(b"GIF89a"), "{:?}", &gif[..6.min(gif.len())]);
    for f in 0..summary.frames {
        let png = dir.path().join(format!("frames/frame_{f:05}.png"));
        let bytes = std::fs::read(&png).unwrap();
        assert!(bytes.starts_with(b"\x89PNG\r\n\x1a\n"), "{}", png.display());
    }
    assert!(!dir.path().join("frames/frame_00005.png").exists());
    if let Some(mp4) = &summary.mp4 {
        assert!(mp4.is_file());
    }

    // An inconsistent log is an error, not a panic.
    let mut bad = log.clone();
    bad.q.pop();
    assert!(render_run(&plant, &bad, &opts, dir.path()).is_err());
    let zero_fps = RenderOptions { fps: 0.0, ..opts };
    assert!(render_run(&plant, &log, &zero_fps, dir.path()).is_err());
}

fn plant_of(model: &str) -> MujocoPlant {
    use cobot_track::sim::config::PerturbationConfig;
    use cobot_track::sim::PlantConfig;
    let cfg = PlantConfig {
        model: model.into(),
        seed: 1,
        timestep: None,
        integrator: None,
        control_period: None,
        sampling: Default::default(),
        perturbation: PerturbationConfig::default(),
    };
    cfg.build(&PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/models"))
        .unwrap()
}

#[test]
fn a_model_without_geoms_is_drawn_as_capsules_between_its_joints() {
    let bare = plant_of("no_geoms.xml");
    let mut r = Renderer::new(&bare, W, H).unwrap();
    assert!(r.notice().unwrap().contains("capsules"));
    let a = r.frame(&[0.0, 0.0, 0.0], None, &[], "").unwrap();
    let b = r.frame(&[0.9, -0.7, 0.5], None, &[], "").unwrap();
    // Lit capsules on a dark background: many colours, and the pose shows.
    for img in [&a, &b] {
        let distinct = distinct_pixels(img);
        assert!(distinct > 20, "only {distinct} distinct colours");
    }
    let f = differing_fraction(&a, &b);
    assert!(f > 0.01, "only {:.2} % of the pixels differ", 100.0 * f);
    // The ghost gets its skeleton too.
    let g = r
        .frame(&[0.9, -0.7, 0.5], Some(&[0.0, 0.0, 0.0]), &[], "")
        .unwrap();
    assert!(differing_fraction(&b, &g) > 0.005);
    // A model with geoms gets no skeleton and no notice.
    assert!(Renderer::new(&plant(), W, H).unwrap().notice().is_none());
}

#[test]
fn an_unlit_black_arm_shows_as_a_silhouette_on_the_neutral_background() {
    // No light and a black geom: on MuJoCo's black void this frame was empty; on the grey
    // background the arm shows as a dark figure.
    let plant = plant_of("black.xml");
    let mut r = Renderer::new(&plant, W, H).unwrap();
    let img = r.frame(&[0.3], None, &[], "").unwrap();
    let dark = img
        .chunks_exact(3)
        .filter(|p| p.iter().all(|&v| v < 40))
        .count();
    let light = img
        .chunks_exact(3)
        .filter(|p| p.iter().all(|&v| v > 60))
        .count();
    let total = (W * H) as usize;
    assert!(dark > total / 200, "{dark} dark pixels of {total}");
    assert!(light > total / 2, "{light} background pixels of {total}");
}

#[test]
fn hidden_collision_geoms_do_not_trigger_the_capsule_fallback() {
    // Visual geoms in group 2, collision geoms in group 3 (hidden): the visual geoms are drawn
    // (orange), not capsules (blue), and there is no notice.
    let plant = plant_of("visual_collision_groups.xml");
    let mut r = Renderer::new(&plant, W, H).unwrap();
    assert!(r.notice().is_none(), "{:?}", r.notice());
    let img = r.frame(&[0.2, -0.4], None, &[], "").unwrap();
    let rgb = |p: &[u8]| (i32::from(p[0]), i32::from(p[1]), i32::from(p[2]));
    let orange = img
        .chunks_exact(3)
        .map(rgb)
        .filter(|&(r, g, b)| r > 120 && r > b + 60 && g + 20 < r)
        .count();
    let green = img
        .chunks_exact(3)
        .map(rgb)
        .filter(|&(r, g, b)| g > r + 60 && g > b + 60)
        .count();
    assert!(orange > 50, "{orange} orange pixels");
    assert_eq!(green, 0, "the hidden collision geoms were drawn");
}

#[test]
fn a_urdf_plant_renders_above_640x480_and_an_mjcf_keeps_its_buffer() {
    let urdf = plant_of("arm7.urdf");
    let r = Renderer::new(&urdf, 800, 600).unwrap();
    assert_eq!((r.width(), r.height()), (800, 600));
    assert!(Renderer::new(&urdf, 5000, 600)
        .err()
        .is_some_and(|e| e.to_string().contains("4096x4096")));
    // The MJCF arm declares no buffer: MuJoCo's 640x480 stands, and the error says where to
    // raise it.
    let mjcf = plant_of("arm7.xml");
    let e = Renderer::new(&mjcf, 800, 600).err().unwrap().to_string();
    assert!(e.contains("offwidth"), "{e}");
}
