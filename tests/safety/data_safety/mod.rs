//! The data-safety suite (issue 14): nothing of the user's is ever lost.
//!
//! Every case drives the binary in a fresh temporary folder. The harness records every entry
//! of that folder (path, type, and a hash of each file's content; symbolic links by their
//! target, never followed) before and after the case, and fails the case when a file that
//! was there before changed or vanished, or when anything new appeared, outside the paths
//! the case declares as the tool's intended output. A refused command therefore must leave
//! the folder exactly as it found it, staging folders included.
//!
//! Every run of the binary has a time limit (the case fails when it is hit; the process is
//! killed) and runs under a 4 GiB address-space limit, so that a hang or a runaway allocation
//! fails the case instead of stalling or exhausting the machine.
//!
//! The cases are grouped by the classes of the issue, one module (`classNN_*.rs`) and one
//! `#[test]` per class; each prints `data safety: N cases tried, M passed` (run with
//! `--nocapture` to see the counts). The harness (running the binary, snapshots, the
//! cases and their judgement, shared fixtures) is `harness.rs`; the registry of the
//! classes is here.

mod harness;

mod class01_outputs_inputs;
mod class02_single_file_outputs;
mod class03_force;
mod class04_caps;
mod class05_input_kinds;
mod class06_staging;
mod class07_resume;
mod class08_state_files;
mod class09_check;
mod class10_nan;
mod class11_divergence_time;
mod class12_meaningless_inputs;
mod class13_messages;
mod class14_staging_markers;
mod class15_repeated_signals;
mod class16_force_hashes;
mod model_files;
mod process_groups;
mod start_poses;
mod sweep_ends;
mod welded_bodies;
mod xacro;

use harness::{repo_text, run_class, Case};

// ---------------------------------------------------------------------------------------
// The tests
// ---------------------------------------------------------------------------------------

fn all_classes() -> Vec<(u8, &'static str, Vec<Case>)> {
    vec![
        (
            1,
            "outputs that are, hold or lie inside an input",
            class01_outputs_inputs::cases(),
        ),
        (
            2,
            "single-file outputs",
            class02_single_file_outputs::cases(),
        ),
        (3, "--force over the user's folders", class03_force::cases()),
        (
            4,
            "counts are capped",
            [class04_caps::cases(), model_files::model_size_cases()]
                .into_iter()
                .flatten()
                .collect(),
        ),
        (
            5,
            "inputs of any size or kind",
            [
                class05_input_kinds::cases(),
                model_files::model_file_cases(),
            ]
            .into_iter()
            .flatten()
            .collect(),
        ),
        (6, "staging on interruption", class06_staging::cases()),
        (
            7,
            "resume after an input changed",
            [
                class07_resume::cases(),
                model_files::model_file_resume_cases(),
            ]
            .into_iter()
            .flatten()
            .collect(),
        ),
        (8, "state files are validated", class08_state_files::cases()),
        (
            9,
            "the regression gate compares everything",
            class09_check::cases(),
        ),
        (10, "NaN is never agreement", class10_nan::cases()),
        (11, "divergence time", class11_divergence_time::cases()),
        (
            12,
            "physically meaningless inputs",
            class12_meaningless_inputs::cases(),
        ),
        (13, "messages", class13_messages::cases()),
        (
            14,
            "staging proved abandoned by its marker",
            class14_staging_markers::cases(),
        ),
        (
            15,
            "repeated signals keep the checkpoint",
            class15_repeated_signals::cases(),
        ),
        (
            16,
            "--force and edited or added files",
            class16_force_hashes::cases(),
        ),
    ]
}

fn class(k: u8) {
    let (n, title, cases) = all_classes()
        .into_iter()
        .find(|(n, _, _)| *n == k)
        .expect("a class");
    run_class(n, title, cases);
}

#[test]
fn every_class_has_cases() {
    let classes = all_classes();
    let total: usize = classes.iter().map(|(_, _, c)| c.len()).sum();
    for (k, title, c) in &classes {
        assert!(!c.is_empty(), "class {k} ({title}) has no case");
    }
    let mut names: Vec<&str> = classes
        .iter()
        .flat_map(|(_, _, c)| c.iter().map(|c| c.what.as_str()))
        .collect();
    names.sort();
    names.dedup();
    assert_eq!(names.len(), total, "two cases share a name");
    println!(
        "data safety: {total} cases defined over {} classes",
        classes.len()
    );
    assert!(total >= 45, "{total} cases");
}

/// `n` as docs/safety.md writes it: thousands separators from 10,000 on.
fn grouped(n: u64) -> String {
    let s = n.to_string();
    if n < 10_000 {
        return s;
    }
    let mut out = String::new();
    for (i, c) in s.chars().enumerate() {
        if i > 0 && (s.len() - i).is_multiple_of(3) {
            out.push(',');
        }
        out.push(c);
    }
    out
}

#[test]
fn docs_safety_states_every_cap() {
    use cobot_track::util::fsguard as g;
    let doc = repo_text("docs/safety.md");
    let mib = |b: u64| format!("{} MiB", b >> 20);
    let mut stated = vec![
        mib(g::MAX_SCENARIO_BYTES),
        mib(g::MAX_MODEL_BYTES),
        mib(g::MAX_SMALL_STATE_BYTES),
        format!("{} GiB", g::MAX_STATE_BYTES >> 30),
        format!("{} bytes", g::MAX_NAME_LEN),
        format!("{}", g::MAX_FPS),
    ];
    for n in [
        g::MAX_THREADS,
        g::MAX_SAMPLES,
        g::MAX_ITERATIONS,
        g::MAX_IMAGE_SIDE,
        g::MAX_FRAMES,
        g::MAX_REPEAT,
        cobot_track::sweep::MAX_SAMPLES_PER_RUN as u64,
        cobot_track::scenario::MAX_CONTROL_STEPS,
        cobot_track::scenario::MAX_PHYSICS_STEPS,
    ] {
        stated.push(grouped(n));
    }
    stated.push(g::MANIFEST_NAME.to_string());
    for s in &stated {
        assert!(
            doc.contains(s.as_str()),
            "docs/safety.md does not state {s}"
        );
    }
}
