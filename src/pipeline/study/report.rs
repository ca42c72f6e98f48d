//! The results written and read back: `tuners.json`, the table and the figure.

use std::path::{Path, PathBuf};

use super::{refs, write_figures, Outcome};
use crate::bail;
use crate::present::figures::{colour, Figure, Panel, Series};
use crate::util::error::{Error, Result};
use crate::util::output::Staging;
use plotters::style::RGBColor;

use super::Row;
use crate::util::opt::Opt;

pub(super) fn write_results(staging: &Staging, rows: &[Row]) -> Result<()> {
    staging.write("tuners.json", serde_json::to_string_pretty(rows)? + "\n")?;
    staging.write("tuners.md", table(rows))?;
    write_figures(staging, "", vec![("tuners".to_string(), figure(rows))])?;
    Ok(())
}

/// Reads a `tuners.json` (a list of rows).
pub fn read_rows(path: &Path) -> Result<Vec<Row>> {
    let text = crate::util::fsguard::read_input_text(
        path,
        "tuners.json",
        crate::util::fsguard::MAX_STATE_BYTES,
    )?;
    let rows: Vec<Row> = serde_json::from_str(&text).map_err(|e| {
        Error::Config(format!(
            "{}: not a list of tuner rows: {}",
            path.display(),
            crate::util::fsguard::clip(&e.to_string(), 200)
        ))
    })?;
    for (i, r) in rows.iter().enumerate() {
        r.check().map_err(|e| {
            Error::Config(format!(
                "{}: row {} ({} {}): {e}",
                path.display(),
                i + 1,
                crate::util::fsguard::clip(&r.arm, 64),
                crate::util::fsguard::clip(&r.scheme, 64)
            ))
        })?;
    }
    Ok(rows)
}

/// `study tuners --from FILE...`: merges the rows (a later file's row replaces an earlier
/// one of the same arm and scheme) and writes tuners.json, tuners.md and the figure.
pub fn render_from(files: &[PathBuf], out: &Path, force: bool) -> Result<Outcome> {
    let mut rows: Vec<Row> = Vec::new();
    for f in files {
        for r in read_rows(f)? {
            match rows
                .iter_mut()
                .find(|o| o.arm == r.arm && o.scheme == r.scheme)
            {
                Some(o) => *o = r,
                None => rows.push(r),
            }
        }
    }
    if rows.is_empty() {
        bail!("{opt_from}: the files hold no rows", opt_from = Opt::From);
    }
    let staging = Staging::create(out, force, "study tuners", &refs(files))?;
    write_results(&staging, &rows)?;
    let dir = staging.commit()?;
    out!("{}", table(&rows));
    outln!("wrote {}", dir.display());
    Ok(Outcome::Done)
}

/// Episodes: whole, or with the half of a median between two seeds.
fn cell(v: Option<f64>) -> String {
    match v {
        None => "never".to_string(),
        Some(x) if x.fract() == 0.0 => format!("{x:.0}"),
        Some(x) => format!("{x:.1}"),
    }
}

/// The schemes of an arm ranked by median episodes to 5 % (then to 20 %, then the final
/// cost).
fn ranked<'a>(rows: &'a [Row], arm: &str) -> Vec<&'a Row> {
    let mut v: Vec<&Row> = rows.iter().filter(|r| r.arm == arm).collect();
    let key = |r: &Row| {
        (
            r.episodes_to_5pct.unwrap_or(f64::INFINITY),
            r.episodes_to_20pct.unwrap_or(f64::INFINITY),
            r.final_cost_rel.unwrap_or(f64::INFINITY),
        )
    };
    v.sort_by(|a, b| {
        let (x, y) = (key(a), key(b));
        x.0.total_cmp(&y.0)
            .then(x.1.total_cmp(&y.1))
            .then(x.2.total_cmp(&y.2))
    });
    v
}

/// The markdown table, one block per arm, and the best scheme of each.
pub fn table(rows: &[Row]) -> String {
    let mut arms: Vec<&str> = Vec::new();
    for r in rows {
        if !arms.contains(&r.arm.as_str()) {
            arms.push(&r.arm);
        }
    }
    let mut s = String::from(
        "| arm | gains | scheme | seeds x budget | episodes to 20 % | episodes to 5 % | final cost (of start) | ms / episode | held-out cost (start gains) |\n|---|---|---|---|---|---|---|---|---|\n",
    );
    let opt = |v: Option<f64>, f: &dyn Fn(f64) -> String| v.map_or("-".to_string(), f);
    for a in &arms {
        for r in ranked(rows, a) {
            s.push_str(&format!(
                "| {} | {} | {} | {} | {} | {} | {} | {} | {} |\n",
                r.arm,
                opt(r.gains.map(|g| g as f64), &|g| format!("{g:.0}")),
                r.scheme,
                // The budget beside the seeds: rows merged from other runs (a slow peer with
                // a smaller budget) are read with it.
                r.budget
                    .map_or(r.seeds.to_string(), |b| format!("{} x {b}", r.seeds)),
                cell(r.episodes_to_20pct),
                cell(r.episodes_to_5pct),
                opt(r.final_cost_rel, &|x| format!("{:.2} %", 100.0 * x)),
                opt(r.ms_per_episode, &|x| format!("{x:.1}")),
                match (r.held_out_cost, r.held_out_start_cost) {
                    (Some(h), Some(s0)) => format!("{h:.4} ({s0:.4})"),
                    (Some(h), None) => format!("{h:.4}"),
                    _ => "-".into(),
                }
            ));
        }
    }
    s.push('\n');
    for a in &arms {
        match ranked(rows, a).first() {
            Some(best) if best.episodes_to_5pct.is_some() => s.push_str(&format!(
                "- {a}: fastest to 5 % of the start cost: {} ({} episodes, median)\n",
                best.scheme,
                cell(best.episodes_to_5pct)
            )),
            Some(best) => s.push_str(&format!(
                "- {a}: no scheme reaches 5 % of the start cost within the budget (median); the lowest final cost: {}\n",
                rows.iter()
                    .filter(|r| r.arm == *a)
                    .min_by(|x, y| {
                        x.final_cost_rel
                            .unwrap_or(f64::INFINITY)
                            .total_cmp(&y.final_cost_rel.unwrap_or(f64::INFINITY))
                    })
                    .map_or(best.scheme.as_str(), |r| r.scheme.as_str())
            )),
            None => {}
        }
    }
    s
}

/// A fixed colour per scheme: the tool's in strong colours, each PyPI peer in a lighter
/// shade of its family's.
fn scheme_colour(name: &str) -> RGBColor {
    match name {
        "es" => RGBColor(44, 160, 44),
        "spsa" => RGBColor(31, 119, 180),
        "cmaes" => RGBColor(214, 39, 40),
        "bo" => RGBColor(148, 103, 189),
        "py-cmaes" => RGBColor(255, 152, 150),
        "py-optuna-cmaes" => RGBColor(255, 127, 14),
        "py-optuna-tpe" => RGBColor(127, 127, 127),
        "py-skopt-gp" => RGBColor(197, 176, 213),
        other => colour(other),
    }
}

/// The best cost so far over the start cost against episodes: one panel per arm, each scheme's
/// median (solid) and quartiles (dashed).
pub fn figure(rows: &[Row]) -> Figure {
    let mut arms: Vec<&str> = Vec::new();
    for r in rows {
        if !arms.contains(&r.arm.as_str()) {
            arms.push(&r.arm);
        }
    }
    let pts = |v: &[f64]| -> Vec<(f64, f64)> {
        v.iter()
            .enumerate()
            .filter(|(_, y)| y.is_finite() && **y > 0.0)
            .map(|(i, y)| ((i + 1) as f64, *y))
            .collect()
    };
    let panels = arms
        .iter()
        .map(|a| {
            let mut series = Vec::new();
            for r in rows.iter().filter(|r| r.arm == *a) {
                let Some(c) = &r.curve else { continue };
                let col = scheme_colour(&r.scheme);
                series.push(Series {
                    label: r.scheme.clone(),
                    colour: col,
                    dashed: false,
                    points: pts(&c.median),
                });
                for q in [&c.q1, &c.q3] {
                    series.push(Series {
                        label: String::new(),
                        colour: col,
                        dashed: true,
                        points: pts(q),
                    });
                }
            }
            Panel {
                title: format!("{a}: best cost so far / start cost (median, quartiles dashed)"),
                x_label: "episode".into(),
                y_label: "cost / start cost".into(),
                log_y: true,
                x_range: None,
                series,
            }
        })
        .collect();
    Figure {
        title: "Which tuner".into(),
        panels,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_table_shows_each_rows_budget_beside_its_seeds() {
        let row = |scheme: &str, seeds, budget, to5: Option<f64>| Row {
            arm: "a".into(),
            scheme: scheme.into(),
            seeds,
            episodes_to_20pct: Some(2.0),
            episodes_to_5pct: to5,
            final_cost: 1.0,
            final_cost_rel: Some(0.01),
            start_cost: Some(100.0),
            gains: Some(4),
            budget,
            ms_per_episode: None,
            held_out_plants: None,
            held_out_cost: None,
            held_out_start_cost: None,
            held_out_diverged: None,
            curve: None,
        };
        let t = table(&[
            row("bo", 10, Some(300), Some(5.0)),
            row("py-skopt-gp", 3, Some(40), None),
            row("old", 2, None, Some(9.0)),
        ]);
        assert!(t.contains("| a | 4 | bo | 10 x 300 | 2 | 5 |"), "{t}");
        assert!(
            t.contains("| a | 4 | py-skopt-gp | 3 x 40 | 2 | never |"),
            "{t}"
        );
        assert!(t.contains("| a | 4 | old | 2 | 2 | 9 |"), "{t}");
        assert!(t.contains("- a: fastest to 5 % of the start cost: bo (5 episodes, median)"));
    }
}
