//! Soak: a 10,000-iteration learning run with a fresh random disturbance every iteration keeps
//! its memory flat (nothing per step is kept across iterations) and never produces a
//! non-finite gain. Its own test binary, so the resident-set readings are this run's alone.

use crate::common::root;
use cobot_track::learning::Learner;
use cobot_track::scenario::ScenarioConfig;

/// Resident set size of this process [kB], from /proc.
fn rss_kb() -> u64 {
    let s = std::fs::read_to_string("/proc/self/status").unwrap();
    s.lines()
        .find(|l| l.starts_with("VmRSS:"))
        .and_then(|l| l.split_whitespace().nth(1))
        .and_then(|v| v.parse().ok())
        .unwrap()
}

#[test]
#[ignore = "slow tier: run by .ci/run (cargo test --release -- --ignored)"]
fn ten_thousand_iterations_with_random_disturbances_stay_bounded_and_finite() {
    let text = std::fs::read_to_string(root("scenarios/paper_learn.toml"))
        .unwrap()
        .replace("duration = 4.0 ", "duration = 0.05 ")
        .replace("steady_state_window = 1.0", "steady_state_window = 0.025")
        .replace("iterations = 500 ", "iterations = 10000 ")
        .replace(
            "[reference]",
            "[[plant.perturbation.disturbance]]\nkind = \"noise\"\njoint = \"joint1\"\nstd = 0.5\ncutoff_hz = 20.0\n\n[reference]",
        )
        .replace("checkpoint_every = 50", "checkpoint_every = 50\nvary_seed = true");
    let mut cfg: ScenarioConfig = toml::from_str(&text).unwrap();
    cfg.name = "soak".into();
    let sc = cfg.build(&root("scenarios")).unwrap();
    let mut l = Learner::new(sc).unwrap();
    let mut rss_1k = 0;
    // The same gains cost differently after each iteration: each draws a new disturbance.
    let probe = cobot_track::control::FeedbackGains {
        kp: vec![10.0, 10.0],
        kd: vec![5.0, 5.0],
    };
    let mut costs = vec![l.evaluate(&probe).unwrap().unwrap()];
    while l.done() < 10_000 {
        let row = l.step().unwrap();
        assert!(
            row.gains.iter().chain(&row.theta).all(|v| v.is_finite()),
            "iteration {}: {:?}",
            row.iteration,
            row
        );
        assert!(row.cost.is_finite() && row.cost > 0.0);
        if l.done() <= 3 {
            costs.push(l.evaluate(&probe).unwrap().unwrap());
        }
        if l.done() == 1_000 {
            rss_1k = rss_kb();
        }
    }
    let rss_10k = rss_kb();
    let growth = rss_10k.saturating_sub(rss_1k);
    println!("soak: 10000 iterations ({} simulated steps), RSS {rss_1k} kB at 1000 -> {rss_10k} kB at 10000", 10_000 * 50);
    // 9000 iterations of per-step logs would be 450,000 rows (over 100 MB); the learning rows
    // themselves take about 1 MB.
    assert!(growth < 4 * 1024, "memory grew by {growth} kB");
    let g = l.gains_file();
    assert!(g
        .final_gains
        .kp
        .iter()
        .chain(&g.final_gains.kd)
        .all(|k| k.is_finite() && *k > 0.0));
    let distinct: std::collections::BTreeSet<u64> = costs.iter().map(|c| c.to_bits()).collect();
    assert_eq!(
        distinct.len(),
        4,
        "the disturbance must change between iterations: {costs:?}"
    );
}
