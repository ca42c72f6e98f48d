//! Data safety, class 10: NaN is never agreement.

use super::harness::*;

pub fn cases() -> Vec<Case> {
    let model = |q: &str, qd: &str, mujoco: bool| {
        let mut a = vec!["model", "--urdf", "two_link.urdf", "--q", q, "--qd", qd];
        if mujoco {
            a.push("--mujoco");
        }
        Case::new(
            &format!(
                "model --q {q} --qd {qd}{}",
                if mujoco { " --mujoco" } else { "" }
            ),
            &a,
        )
        .in_project()
        .fails(&[&["finite", "NaN"]])
    };
    // (q = 1e308 rad alone is an angle the tree model evaluates finitely, and MuJoCo agrees;
    // velocities of 1e200 overflow the bias on both sides.)
    vec![
        model("1e308,1e308", "1e200,1e200", true),
        model("1e308,1e308", "1e308,1e308", false),
        model("0,0", "1e300,1e300", true),
    ]
}

#[test]
fn class10_nan_is_never_agreement() {
    super::class(10);
}
