//! [`TreeModel`] as the controllers' nominal model: the [`Dynamics`] trait on the O(n) tree
//! algorithms. The matrix methods (`mass_matrix`, `coriolis_matrix`) build H with CRBA and C
//! from the same recursion, for the few places that need a matrix (the `model` command,
//! tests); the control laws go through the `*_into` methods with a [`Workspace`], which
//! evaluate the model torque in one passivity-based recursive pass and allocate nothing.

use nalgebra::{DMatrix, DVector};

use super::tree::{self, TreeData, TreeModel};
use super::{Dynamics, ModelTorqueArgs, Workspace};

impl TreeModel {
    fn data_of<'a>(&self, ws: &'a mut Workspace) -> &'a mut TreeData {
        ws.tree.get_or_insert_with(|| self.make_data())
    }
}

impl Dynamics for TreeModel {
    fn dof(&self) -> usize {
        TreeModel::dof(self)
    }

    fn joint_names(&self) -> Vec<String> {
        TreeModel::joint_names(self).to_vec()
    }

    fn mass_matrix(&self, q: &DVector<f64>) -> DMatrix<f64> {
        let n = TreeModel::dof(self);
        let mut h = DMatrix::zeros(n, n);
        tree::crba(self, &mut self.make_data(), q.as_slice(), &mut h);
        h
    }

    fn coriolis_matrix(&self, q: &DVector<f64>, qd: &DVector<f64>) -> DMatrix<f64> {
        let n = TreeModel::dof(self);
        let mut c = DMatrix::zeros(n, n);
        tree::coriolis_matrix(
            self,
            &mut self.make_data(),
            q.as_slice(),
            qd.as_slice(),
            &mut c,
        );
        c
    }

    fn gravity(&self, q: &DVector<f64>) -> DVector<f64> {
        let mut g = DVector::zeros(TreeModel::dof(self));
        tree::gravity(self, &mut self.make_data(), q.as_slice(), g.as_mut_slice());
        g
    }

    fn damping(&self) -> DMatrix<f64> {
        DMatrix::from_diagonal(&DVector::from_column_slice(TreeModel::damping(self)))
    }

    fn bias(&self, q: &DVector<f64>, qd: &DVector<f64>) -> DVector<f64> {
        let mut b = DVector::zeros(TreeModel::dof(self));
        tree::bias(
            self,
            &mut self.make_data(),
            q.as_slice(),
            qd.as_slice(),
            b.as_mut_slice(),
        );
        b
    }

    fn inertia_form(&self, q: &DVector<f64>, s: &DVector<f64>) -> f64 {
        tree::kinetic_form(self, &mut self.make_data(), q.as_slice(), s.as_slice())
    }

    fn model_torque(
        &self,
        q: &DVector<f64>,
        qd: &DVector<f64>,
        v: &DVector<f64>,
        a: &DVector<f64>,
    ) -> DVector<f64> {
        let mut ws = Dynamics::workspace(self);
        let mut out = DVector::zeros(TreeModel::dof(self));
        let x = ModelTorqueArgs {
            q: q.as_slice(),
            qd: qd.as_slice(),
            v: v.as_slice(),
            a: a.as_slice(),
        };
        self.model_torque_into(&mut ws, x, out.as_mut_slice());
        out
    }

    fn workspace(&self) -> Workspace {
        Workspace::new(TreeModel::dof(self), Some(self.make_data()))
    }

    fn model_torque_into(&self, ws: &mut Workspace, x: ModelTorqueArgs, out: &mut [f64]) {
        let d = self.data_of(ws);
        tree::model_torque(self, d, x.q, x.qd, x.v, x.a, out);
    }

    fn gravity_into(&self, ws: &mut Workspace, q: &[f64], out: &mut [f64]) {
        let d = self.data_of(ws);
        tree::gravity(self, d, q, out);
    }

    fn inertia_form_into(&self, ws: &mut Workspace, q: &[f64], s: &[f64]) -> f64 {
        let d = self.data_of(ws);
        tree::kinetic_form(self, d, q, s)
    }
}
