//! Data safety: a URDF is refused as xacro only when it uses xacro, not for declaring its
//! namespace.

use super::harness::*;

/// models/two_link.urdf with the xacro namespace declared on `<robot>` (as Drake's URDFs
/// do), then `extra` put at the start of link1.
fn xacro_urdf(extra: &str) -> String {
    let t = rep(
        &repo_text("models/two_link.urdf"),
        "<robot name=\"two_link\">",
        "<robot name=\"two_link\" xmlns:xacro=\"http://www.ros.org/wiki/xacro\">",
    );
    rep(
        &t,
        "<link name=\"link1\">",
        &format!("<link name=\"link1\">{extra}"),
    )
}

/// The line of `needle` in `text`, from 1.
fn line_of(text: &str, needle: &str) -> usize {
    1 + text[..text.find(needle).expect("present")]
        .matches('\n')
        .count()
}

fn xacro_cases() -> Vec<Case> {
    let model = |nominal: &str, plant: &str| {
        strings(&[
            "model",
            "--nominal",
            nominal,
            "--q",
            "0.3,0.5",
            "--qd",
            "0,0",
            "--plant",
            plant,
        ])
    };
    let ns_only = xacro_urdf("<!-- ${not a substitution: a comment} -->");
    let element = xacro_urdf("\n<xacro:property name=\"m\" value=\"1\"/>");
    let sub = rep(
        &xacro_urdf(""),
        "<mass value=\"",
        "<mass value=\"${m}\" other=\"",
    );
    let element_line = line_of(&element, "<xacro:property");
    let sub_line = line_of(&sub, "${m}");
    let scenario_ns = base().replace("two_link.urdf", "ns.urdf");
    vec![
        Case::new(
            "namespace only, as the plant and the nominal of `model`",
            &[],
        )
        .file("ns.urdf", ns_only.clone())
        .file("two_link.urdf", repo_text("models/two_link.urdf"))
        .args_from(move |_| model("ns.urdf", "ns.urdf"))
        .succeeds(),
        Case::new(
            "namespace only, as a scenario's nominal",
            &["run", "ns.toml", "--out", "out"],
        )
        .in_project()
        .file("ns.urdf", ns_only)
        .file("ns.toml", scenario_ns)
        .outputs(&["out"])
        .limit(120)
        .succeeds(),
        Case::new("an <xacro:property> element, as the plant", &[])
            .file("x.urdf", element.clone())
            .file("two_link.urdf", repo_text("models/two_link.urdf"))
            .args_from(move |_| model("two_link.urdf", "x.urdf"))
            .fails_with(vec![
                strings(&["x.urdf"]),
                strings(&["<xacro:property>"]),
                vec![format!("line {element_line}")],
                strings(&["expand it"]),
            ]),
        Case::new("an <xacro:property> element, as the nominal", &[])
            .file("x.urdf", element)
            .file("two_link.xml", repo_text("models/two_link.xml"))
            .args_from(move |_| model("x.urdf", "two_link.xml"))
            .fails_with(vec![
                strings(&["x.urdf"]),
                strings(&["<xacro:property>"]),
                vec![format!("line {element_line}")],
            ]),
        Case::new("a ${m} substitution in an attribute, as the plant", &[])
            .file("x.urdf", sub)
            .file("two_link.urdf", repo_text("models/two_link.urdf"))
            .args_from(move |_| model("two_link.urdf", "x.urdf"))
            .fails_with(vec![
                strings(&["x.urdf"]),
                strings(&["${m}"]),
                vec![format!("line {sub_line}")],
            ]),
    ]
}

#[test]
fn a_urdf_is_xacro_only_when_it_uses_xacro() {
    run_class(18, "xacro namespace alone is accepted", xacro_cases());
}
