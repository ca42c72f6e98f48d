//! [`Nominal`], the one type of the controllers' nominal model: the closed-form 2-link arm or
//! the body tree, each call one enum match away from the model's own code (no dynamic
//! dispatch), and [`NominalData`], its scratch space.

use nalgebra::DMatrix;

use super::tree::{TreeData, TreeModel};
use super::{Dynamics, ModelTorqueArgs, TwoLink};

/// The nominal kinds a scenario, a controller or the Python front holds.
#[derive(Debug, Clone)]
pub enum Nominal {
    /// The closed form of the paper's planar 2-link arm.
    TwoLink(TwoLink),
    /// Any kinematic tree, in O(n) recursions.
    Tree(TreeModel),
}

/// Scratch space of a [`Nominal`] (its kind's [`Dynamics::Data`]). Made once per user and
/// kept inline (boxing the tree's data would add an indirection to every call).
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone)]
pub enum NominalData {
    /// The closed form needs none.
    TwoLink,
    Tree(TreeData),
}

impl From<TwoLink> for Nominal {
    fn from(m: TwoLink) -> Self {
        Nominal::TwoLink(m)
    }
}

impl From<TreeModel> for Nominal {
    fn from(m: TreeModel) -> Self {
        Nominal::Tree(m)
    }
}

/// The tree's data in `data`, made afresh if `data` was made for the other kind.
#[inline(always)]
fn tree_data<'a>(m: &TreeModel, data: &'a mut NominalData) -> &'a mut TreeData {
    if !matches!(data, NominalData::Tree(_)) {
        *data = NominalData::Tree(m.make_data());
    }
    match data {
        NominalData::Tree(d) => d,
        NominalData::TwoLink => unreachable!("tree data was just made"),
    }
}

/// `$body` with `$m` the model and `$d` its data, for either kind.
macro_rules! on_kind {
    ($self:expr, $data:expr, |$m:ident, $d:ident| $body:expr) => {
        match $self {
            Nominal::TwoLink($m) => {
                let $d = &mut ();
                $body
            }
            Nominal::Tree($m) => {
                let $d = tree_data($m, $data);
                $body
            }
        }
    };
}

impl Dynamics for Nominal {
    type Data = NominalData;

    fn make_data(&self) -> NominalData {
        match self {
            Nominal::TwoLink(_) => NominalData::TwoLink,
            Nominal::Tree(m) => NominalData::Tree(m.make_data()),
        }
    }

    fn dof(&self) -> usize {
        match self {
            Nominal::TwoLink(m) => Dynamics::dof(m),
            Nominal::Tree(m) => m.dof(),
        }
    }

    fn joint_names(&self) -> Vec<String> {
        match self {
            Nominal::TwoLink(m) => Dynamics::joint_names(m),
            Nominal::Tree(m) => Dynamics::joint_names(m),
        }
    }

    fn damping_into(&self, out: &mut [f64]) {
        match self {
            Nominal::TwoLink(m) => m.damping_into(out),
            Nominal::Tree(m) => m.damping_into(out),
        }
    }

    fn mass_matrix_into(&self, data: &mut NominalData, q: &[f64], h: &mut DMatrix<f64>) {
        on_kind!(self, data, |m, d| m.mass_matrix_into(d, q, h))
    }

    fn coriolis_matrix_into(
        &self,
        data: &mut NominalData,
        q: &[f64],
        qd: &[f64],
        c: &mut DMatrix<f64>,
    ) {
        on_kind!(self, data, |m, d| m.coriolis_matrix_into(d, q, qd, c))
    }

    fn gravity_into(&self, data: &mut NominalData, q: &[f64], out: &mut [f64]) {
        on_kind!(self, data, |m, d| m.gravity_into(d, q, out))
    }

    fn bias_into(&self, data: &mut NominalData, q: &[f64], qd: &[f64], out: &mut [f64]) {
        on_kind!(self, data, |m, d| m.bias_into(d, q, qd, out))
    }

    fn inertia_form_into(&self, data: &mut NominalData, q: &[f64], s: &[f64]) -> f64 {
        on_kind!(self, data, |m, d| m.inertia_form_into(d, q, s))
    }

    fn model_torque_into(&self, data: &mut NominalData, x: ModelTorqueArgs, out: &mut [f64]) {
        on_kind!(self, data, |m, d| m.model_torque_into(d, x, out))
    }
}
