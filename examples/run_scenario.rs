//! Runs a bundled scenario through the library and prints one metric per controller: the
//! steady-state max |e| of joint 1. Usage: `cargo run --release --example run_scenario
//! [SCENARIO]` (default: scenarios/paper_sine.toml).

use cobot_track::scenario::Scenario;

fn main() -> Result<(), cobot_track::Error> {
    let path = std::env::args().nth(1).unwrap_or_else(|| {
        concat!(env!("CARGO_MANIFEST_DIR"), "/scenarios/paper_sine.toml").into()
    });
    // Parameters and state apart: the scenario holds the plant, the nominal model, the
    // reference and the controllers; each run resets the plant.
    let mut sc = Scenario::from_file(path.as_ref())?;
    for run in sc.run_all()? {
        let m = &run.metrics[0];
        println!(
            "{}: joint 1 steady-state max |e| = {:.5} deg{}",
            run.name,
            m.ss_max_abs_deg,
            if run.diverged.is_some() {
                " (diverged)"
            } else {
                ""
            }
        );
    }
    Ok(())
}
