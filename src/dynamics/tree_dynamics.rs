//! [`TreeModel`] as a [`Dynamics`]: the trait on the O(n) tree algorithms, with
//! [`TreeData`] as the data. H comes from CRBA and C from the same recursion, for the few
//! places that need a matrix (the `model` command, tests); the control laws' model torque is
//! one passivity-based recursive pass that allocates nothing.

use nalgebra::DMatrix;

use super::tree::{self, TreeData, TreeModel};
use super::{Dynamics, ModelTorqueArgs};

impl Dynamics for TreeModel {
    type Data = TreeData;

    fn make_data(&self) -> TreeData {
        TreeModel::make_data(self)
    }

    fn dof(&self) -> usize {
        TreeModel::dof(self)
    }

    fn joint_names(&self) -> Vec<String> {
        TreeModel::joint_names(self).to_vec()
    }

    fn damping_into(&self, out: &mut [f64]) {
        out.copy_from_slice(TreeModel::damping(self));
    }

    fn mass_matrix_into(&self, d: &mut TreeData, q: &[f64], h: &mut DMatrix<f64>) {
        tree::crba(self, d, q, h);
    }

    fn coriolis_matrix_into(&self, d: &mut TreeData, q: &[f64], qd: &[f64], c: &mut DMatrix<f64>) {
        tree::coriolis_matrix(self, d, q, qd, c);
    }

    fn gravity_into(&self, d: &mut TreeData, q: &[f64], out: &mut [f64]) {
        tree::gravity(self, d, q, out);
    }

    fn bias_into(&self, d: &mut TreeData, q: &[f64], qd: &[f64], out: &mut [f64]) {
        tree::bias(self, d, q, qd, out);
    }

    fn inertia_form_into(&self, d: &mut TreeData, q: &[f64], s: &[f64]) -> f64 {
        tree::kinetic_form(self, d, q, s)
    }

    fn model_torque_into(&self, d: &mut TreeData, x: ModelTorqueArgs, out: &mut [f64]) {
        tree::model_torque(self, d, x.q, x.qd, x.v, x.a, out);
    }
}
