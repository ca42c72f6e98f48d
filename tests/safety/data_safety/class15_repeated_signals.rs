//! Data safety, class 15: repeated signals never lose the checkpoint (issue 20).

use std::path::Path;

use super::harness::*;

/// Exit 130, a checkpoint `res.checkpoint.json` that parses, and the tool saying so.
fn checkpointed(_: &Path, o: &Outcome) -> Result<(), String> {
    if o.code != Some(130) || !o.stderr.contains("checkpoint written") {
        return Err(format!("exit {:?}: {}", o.code, clip(&o.stderr)));
    }
    Ok(())
}

fn checkpoint_parses(d: &Path) -> Result<(), String> {
    serde_json::from_str::<serde_json::Value>(&read(d, "res.checkpoint.json")?)
        .map(|_| ())
        .map_err(|e| format!("the checkpoint does not parse: {e}"))
}

pub fn cases() -> Vec<Case> {
    let sweep = [
        "sweep",
        "w.toml",
        "--samples",
        "160",
        "--threads",
        "1",
        "--out",
        "res",
    ];
    let only_on_stop = rep(
        &learn_text(),
        "checkpoint_every = 2",
        "checkpoint_every = 0",
    );
    let only_on_stop2 = only_on_stop.clone();
    let learn = ["learn", "l.toml", "--out", "res", "--iterations", "20000"];
    let both = |d: &Path, o: &Outcome| {
        checkpointed(d, o)?;
        checkpoint_parses(d)
    };
    vec![
        Case::new("sweep: two SIGTERMs 5 ms apart keep the checkpoint", &sweep)
            .in_project()
            .interrupt("TERM", staging_exists, 700)
            .then_signal("TERM", 5)
            .check(both)
            .outputs(&["res.checkpoint.json"]),
        Case::new(
            "sweep: SIGTERM, SIGINT and SIGTERM keep the checkpoint",
            &sweep,
        )
        .in_project()
        .interrupt("TERM", staging_exists, 700)
        .then_signal("INT", 1)
        .then_signal("TERM", 30)
        .check(both)
        .outputs(&["res.checkpoint.json"]),
        Case::new("learn: two SIGINTs keep the only checkpoint", &learn)
            .in_project()
            .prep(move |d| put(d, "l.toml", only_on_stop.as_bytes()))
            .interrupt("INT", staging_exists, 300)
            .then_signal("INT", 2)
            .check(both)
            .outputs(&["res.checkpoint.json"]),
        Case::new(
            "learn: a burst of five SIGTERMs keeps the checkpoint",
            &learn,
        )
        .in_project()
        .prep(move |d| put(d, "l.toml", only_on_stop2.as_bytes()))
        .interrupt("TERM", staging_exists, 300)
        .then_signal("TERM", 0)
        .then_signal("TERM", 0)
        .then_signal("INT", 10)
        .then_signal("TERM", 50)
        .check(both)
        .outputs(&["res.checkpoint.json"]),
    ]
}

#[test]
fn class15_repeated_signals() {
    super::class(15);
}
