//! Reports: `report.md` and a self-contained `report.html` (figures embedded), built from the
//! same blocks so both say the same thing.

use base64::Engine;

use crate::scenario::{ControllerRun, Scenario};
use crate::sim::inventory::Inventory;
use crate::study::claims::Claim;

/// A piece of a report.
#[derive(Debug, Clone)]
pub(crate) enum Block {
    Heading(u8, String),
    Para(String),
    Table {
        header: Vec<String>,
        rows: Vec<Vec<String>>,
    },
    /// A figure: caption, path relative to the report (for the Markdown), PNG bytes (for the HTML).
    Image {
        caption: String,
        path: String,
        png: Vec<u8>,
    },
}

/// A report.
#[derive(Debug, Clone, Default)]
pub(crate) struct Report {
    pub title: String,
    pub blocks: Vec<Block>,
}

fn md_cell(s: &str) -> String {
    s.replace('|', "\\|").replace('\n', " ")
}

fn html_escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}

impl Report {
    pub fn new(title: impl Into<String>) -> Self {
        Report {
            title: title.into(),
            blocks: Vec::new(),
        }
    }

    pub fn push(&mut self, b: Block) {
        self.blocks.push(b);
    }

    pub fn extend(&mut self, b: impl IntoIterator<Item = Block>) {
        self.blocks.extend(b);
    }

    pub(crate) fn to_markdown(&self) -> String {
        let mut s = format!("# {}\n\n", self.title);
        for b in &self.blocks {
            match b {
                Block::Heading(level, t) => {
                    s.push_str(&format!("{} {t}\n\n", "#".repeat(*level as usize + 1)))
                }
                Block::Para(t) => s.push_str(&format!("{t}\n\n")),
                Block::Table { header, rows } => {
                    let h: Vec<String> = header.iter().map(|c| md_cell(c)).collect();
                    s.push_str(&format!(
                        "| {} |\n|{}\n",
                        h.join(" | "),
                        "---|".repeat(h.len())
                    ));
                    for r in rows {
                        let r: Vec<String> = r.iter().map(|c| md_cell(c)).collect();
                        s.push_str(&format!("| {} |\n", r.join(" | ")));
                    }
                    s.push('\n');
                }
                Block::Image { caption, path, .. } => {
                    s.push_str(&format!("![{caption}]({path})\n\n*{caption}*\n\n"))
                }
            }
        }
        s
    }

    pub(crate) fn to_html(&self) -> String {
        let mut s = format!(
            "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>{t}</title>\n<style>\
             body{{font-family:sans-serif;max-width:1100px;margin:2em auto;padding:0 1em;color:#222}}\
             table{{border-collapse:collapse;margin:1em 0;font-size:90%;max-width:100%}}td,th{{border:1px solid #bbb;padding:3px 8px;text-align:left;vertical-align:top;overflow-wrap:anywhere}}\
             th{{background:#eee}}img{{max-width:100%;height:auto;border:1px solid #ddd}}figure{{margin:1.5em 0}}figcaption{{font-size:90%;color:#444}}\
             </style></head><body>\n<h1>{t}</h1>\n",
            t = html_escape(&self.title)
        );
        let b64 = base64::engine::general_purpose::STANDARD;
        for b in &self.blocks {
            match b {
                Block::Heading(level, t) => {
                    let l = (*level as usize + 1).min(6);
                    s.push_str(&format!("<h{l}>{}</h{l}>\n", html_escape(t)));
                }
                Block::Para(t) => s.push_str(&format!("<p>{}</p>\n", html_escape(t))),
                Block::Table { header, rows } => {
                    s.push_str("<table><tr>");
                    for h in header {
                        s.push_str(&format!("<th>{}</th>", html_escape(h)));
                    }
                    s.push_str("</tr>\n");
                    for r in rows {
                        s.push_str("<tr>");
                        for c in r {
                            s.push_str(&format!("<td>{}</td>", html_escape(c)));
                        }
                        s.push_str("</tr>\n");
                    }
                    s.push_str("</table>\n");
                }
                Block::Image { caption, png, .. } => s.push_str(&format!(
                    "<figure><img alt=\"{c}\" src=\"data:image/png;base64,{}\"><figcaption>{c}</figcaption></figure>\n",
                    b64.encode(png),
                    c = html_escape(caption)
                )),
            }
        }
        s.push_str("</body></html>\n");
        s
    }
}

/// The scenario summary: what ran, on what plant, with which controllers.
/// A declaration on one line, as TOML would write it inline (`type = "pdr", kp = [10, 10],
/// bound = { d0 = 1, d1 = 0.5 }`), numbers beyond 1e6 in exponent form.
fn declaration<T: serde::Serialize>(v: &T) -> String {
    match toml::Value::try_from(v) {
        Ok(toml::Value::Table(t)) => t
            .iter()
            .map(|(k, v)| format!("{k} = {}", inline(v)))
            .collect::<Vec<_>>()
            .join(", "),
        Ok(other) => inline(&other),
        Err(e) => format!("({e})"),
    }
}

/// One TOML value inline.
fn inline(v: &toml::Value) -> String {
    match v {
        toml::Value::Float(x) => crate::util::validate::show(*x),
        toml::Value::Array(a) => {
            format!("[{}]", a.iter().map(inline).collect::<Vec<_>>().join(", "))
        }
        toml::Value::Table(t) => format!(
            "{{ {} }}",
            t.iter()
                .map(|(k, v)| format!("{k} = {}", inline(v)))
                .collect::<Vec<_>>()
                .join(", ")
        ),
        other => other.to_string(),
    }
}

pub(crate) fn scenario_blocks(sc: &Scenario) -> Vec<Block> {
    use crate::sim::Plant;
    let c = &sc.config;
    let mut rows = vec![
        vec!["scenario".to_string(), c.name.clone()],
        vec!["duration".into(), format!("{} s", c.duration)],
        vec![
            "nominal model (controllers)".into(),
            sc.config.nominal.model.display().to_string(),
        ],
        vec![
            "plant model (MuJoCo)".into(),
            sc.plant.path().display().to_string(),
        ],
        vec![
            "physics".into(),
            format!(
                "timestep {} s, {}, control period {} s",
                sc.plant.timestep(),
                c.plant.integrator.map_or("?", |i| i.name()),
                sc.plant.control_period()
            ),
        ],
        vec!["seed".into(), c.plant.seed.to_string()],
        vec!["reference".into(), declaration(&c.reference)],
        vec![
            "steady-state window".into(),
            format!("last {} s", sc.ss_window),
        ],
    ];
    if !c.description.is_empty() {
        rows.insert(1, vec!["description".into(), c.description.clone()]);
    }
    let ctrl: Vec<Vec<String>> = c
        .controllers
        .iter()
        .map(|k| vec![k.name().to_string(), declaration(k)])
        .collect();
    vec![
        Block::Heading(1, format!("Scenario {}", c.name)),
        Block::Table {
            header: vec!["item".into(), "value".into()],
            rows,
        },
        Block::Table {
            header: vec!["controller".into(), "declaration".into()],
            rows: ctrl,
        },
    ]
}

/// The nominal-vs-plant inventory.
pub(crate) fn inventory_blocks(inv: &Inventory) -> Vec<Block> {
    let mut out = vec![Block::Heading(2, "Nominal model vs plant".into())];
    for n in &inv.notices {
        out.push(Block::Para(format!("note: {n}")));
    }
    if inv.differences.is_empty() {
        out.push(Block::Para(
            "No differences: the plant is the nominal model.".into(),
        ));
    } else {
        out.push(Block::Table {
            header: vec![
                "item".into(),
                "nominal".into(),
                "plant".into(),
                "source".into(),
            ],
            rows: inv
                .differences
                .iter()
                .map(|e| {
                    vec![
                        e.item.clone(),
                        e.nominal.clone(),
                        e.plant.clone(),
                        e.source.clone(),
                    ]
                })
                .collect(),
        });
    }
    out
}

/// Metrics tables, one row per controller and joint.
pub(crate) fn metrics_blocks(runs: &[ControllerRun]) -> Vec<Block> {
    let opt = |v: Option<f64>| v.map(|x| format!("{x:.3}")).unwrap_or_else(|| "-".into());
    let mut rows = Vec::new();
    for r in runs {
        for (j, m) in r.metrics.iter().enumerate() {
            rows.push(vec![
                r.name.clone(),
                (j + 1).to_string(),
                format!("{:.4}", m.rmse_deg),
                format!("{:.4}", m.max_abs_deg),
                format!("{:.5}", m.ss_mean_abs_deg),
                format!("{:.5}", m.ss_max_abs_deg),
                opt(m.settling_time_s),
                opt(m.overshoot_pct),
                format!("{:.2}", m.effort),
                format!("{:.2}", m.peak_torque),
            ]);
        }
    }
    let mut out = vec![
        Block::Heading(2, "Metrics".into()),
        Block::Table {
            header: [
                "controller",
                "joint",
                "RMSE [deg]",
                "max |e| [deg]",
                "ss mean |e| [deg]",
                "ss max |e| [deg]",
                "settling [s]",
                "overshoot [%]",
                "effort [N^2 m^2 s]",
                "peak |tau| [N m]",
            ]
            .map(String::from)
            .to_vec(),
            rows,
        },
    ];
    for r in runs {
        if let Some(d) = &r.diverged {
            out.push(Block::Para(format!(
                "{} diverged at t = {:.4} s: {}",
                r.name, d.time, d.reason
            )));
        }
    }
    out
}

/// The claims table, the sensitivity table (when the study ran) and how to read them.
pub(crate) fn claims_blocks(claims: &[Claim]) -> Vec<Block> {
    let (header, rows) = crate::present::tables::claims_table(claims);
    let mut out = vec![
        Block::Heading(1, "The paper's claims on the MuJoCo plant".into()),
        Block::Table { header, rows },
        Block::Para(crate::present::tables::held_out_explained(claims).into()),
    ];
    let (header, rows) = crate::present::tables::readings_table(claims);
    out.push(Block::Heading(2, "Every reading side by side".into()));
    out.push(Block::Table { header, rows });
    if let Some((header, rows)) = crate::present::tables::sensitivity_table(claims) {
        out.push(Block::Heading(
            2,
            "Sensitivity: the verdicts under the choices the paper leaves open".into(),
        ));
        out.push(Block::Para(
            "Each variant re-learns PDRF's gains with one choice changed and re-judges the \
             claims on the nominal plant."
                .into(),
        ));
        out.push(Block::Table { header, rows });
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn markdown_and_html_carry_the_same_content() {
        let mut r = Report::new("R <1>");
        r.push(Block::Heading(1, "Section".into()));
        r.push(Block::Table {
            header: vec!["a".into(), "b|c".into()],
            rows: vec![vec!["1".into(), "x < y".into()]],
        });
        r.push(Block::Image {
            caption: "fig".into(),
            path: "figures/f.png".into(),
            png: vec![1, 2, 3],
        });
        let md = r.to_markdown();
        assert!(
            md.contains("## Section")
                && md.contains("b\\|c")
                && md.contains("![fig](figures/f.png)")
        );
        let html = r.to_html();
        assert!(
            html.contains("<h2>Section</h2>")
                && html.contains("x &lt; y")
                && html.contains("base64,AQID")
        );
        assert!(html.contains("<title>R &lt;1&gt;</title>"));
    }
}
