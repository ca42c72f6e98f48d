//! Body-local spatial algebra for the tree algorithms: Plücker transforms between a parent and
//! a child body frame, and spatial inertias stored compactly (mass, first moment, rotational
//! inertia about the frame origin).
//!
//! Motion vectors are `(omega, v)` and force vectors `(n, f)`, angular part first, both taken
//! at the origin of the frame they are expressed in (the layout of [`crate::dynamics::spatial`],
//! whose cross-product matrices hold in any such frame).

use nalgebra::{Matrix3, Matrix6, Vector3, Vector6};

use crate::dynamics::spatial::skew;

/// Angular part of a spatial vector.
#[inline(always)]
pub(crate) fn ang(x: &Vector6<f64>) -> Vector3<f64> {
    Vector3::new(x[0], x[1], x[2])
}

/// Linear part of a spatial vector.
#[inline(always)]
pub(crate) fn lin(x: &Vector6<f64>) -> Vector3<f64> {
    Vector3::new(x[3], x[4], x[5])
}

/// The spatial vector `(a, b)`.
#[inline(always)]
pub(crate) fn join(a: &Vector3<f64>, b: &Vector3<f64>) -> Vector6<f64> {
    Vector6::new(a.x, a.y, a.z, b.x, b.y, b.z)
}

/// `m x n`: cross product of two motion vectors.
#[inline(always)]
pub(crate) fn cross_mm(m: &Vector6<f64>, n: &Vector6<f64>) -> Vector6<f64> {
    let (w, v) = (ang(m), lin(m));
    let (nw, nv) = (ang(n), lin(n));
    join(&w.cross(&nw), &(w.cross(&nv) + v.cross(&nw)))
}

/// `m x* f`: cross product of a motion vector with a force vector (the reference of the
/// packed form's).
#[cfg(test)]
pub(crate) fn cross_mf(m: &Vector6<f64>, f: &Vector6<f64>) -> Vector6<f64> {
    let (w, v) = (ang(m), lin(m));
    let (n, fl) = (ang(f), lin(f));
    join(&(w.cross(&n) + v.cross(&fl)), &w.cross(&fl))
}

/// Plücker transform from a parent frame P to a child frame C, stored as the rotation `e`
/// taking P coordinates to C coordinates (`e = R^T` with `R` the orientation of C in P) and
/// the position `r` of C's origin in P coordinates.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Xform {
    pub e: Matrix3<f64>,
    pub r: Vector3<f64>,
}

impl Xform {
    pub(crate) fn identity() -> Self {
        Xform {
            e: Matrix3::identity(),
            r: Vector3::zeros(),
        }
    }

    /// A motion vector given in P, expressed in C: `(E w, E (v - r x w))`.
    #[inline(always)]
    pub fn motion(&self, m: &Vector6<f64>) -> Vector6<f64> {
        let w = ang(m);
        let v = lin(m) - self.r.cross(&w);
        join(&(self.e * w), &(self.e * v))
    }

    /// A force vector given in C, expressed in P (the transpose of the motion transform):
    /// `(E^T n + r x E^T f, E^T f)`.
    #[inline(always)]
    pub(crate) fn force_in_parent(&self, f: &Vector6<f64>) -> Vector6<f64> {
        let fp = self.e.tr_mul(&lin(f));
        let np = self.e.tr_mul(&ang(f)) + self.r.cross(&fp);
        join(&np, &fp)
    }

    /// The 6 x 6 motion transform `[E 0; -E r x, E]`.
    pub fn matrix(&self) -> Matrix6<f64> {
        let mut x = Matrix6::zeros();
        x.fixed_view_mut::<3, 3>(0, 0).copy_from(&self.e);
        x.fixed_view_mut::<3, 3>(3, 3).copy_from(&self.e);
        x.fixed_view_mut::<3, 3>(3, 0)
            .copy_from(&(-self.e * skew(&self.r)));
        x
    }
}

/// Spatial inertia of a rigid body about a frame's origin, in that frame's axes: mass `m`,
/// first moment `h = m c` (`c` the centre of mass) and rotational inertia `ibar` about the
/// origin. As a 6 x 6 matrix it is `[ibar, h x; (h x)^T, m 1]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct BodyInertia {
    pub m: f64,
    pub h: Vector3<f64>,
    pub ibar: Matrix3<f64>,
}

/// `|x|^2 1 - x x^T`, the rotational inertia of a unit point mass at `x` about the origin.
fn point_inertia(x: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::identity() * x.dot(x) - x * x.transpose()
}

impl BodyInertia {
    pub fn zero() -> Self {
        BodyInertia {
            m: 0.0,
            h: Vector3::zeros(),
            ibar: Matrix3::zeros(),
        }
    }

    /// From mass, centre of mass and rotational inertia about the centre of mass.
    pub(crate) fn from_com(m: f64, c: &Vector3<f64>, ic: &Matrix3<f64>) -> Self {
        BodyInertia {
            m,
            h: c * m,
            ibar: ic + point_inertia(c) * m,
        }
    }

    /// `I m`: the momentum of motion `m`.
    #[inline(always)]
    pub fn apply(&self, mv: &Vector6<f64>) -> Vector6<f64> {
        let (w, v) = (ang(mv), lin(mv));
        join(
            &(self.ibar * w + self.h.cross(&v)),
            &(v * self.m - self.h.cross(&w)),
        )
    }

    #[inline(always)]
    pub fn add(&mut self, o: &BodyInertia) {
        self.m += o.m;
        self.h += o.h;
        self.ibar += o.ibar;
    }

    /// The inertia expressed in the parent frame of `x` (`X^T I X`).
    #[inline(always)]
    pub(crate) fn in_parent(&self, x: &Xform) -> BodyInertia {
        let r = &x.r;
        // Rotate into the parent's axes (still about the child origin), then move the
        // reference point from the child origin (at r) to the parent origin.
        let hr = x.e.tr_mul(&self.h);
        let rot = x.e.tr_mul(&self.ibar) * x.e;
        let shift = Matrix3::identity() * (2.0 * hr.dot(r) + self.m * r.dot(r))
            - (hr * r.transpose() + r * hr.transpose() + r * r.transpose() * self.m);
        BodyInertia {
            m: self.m,
            h: hr + r * self.m,
            ibar: rot + shift,
        }
    }

    /// The 6 x 6 matrix.
    pub fn matrix(&self) -> Matrix6<f64> {
        let hx = skew(&self.h);
        let mut i = Matrix6::zeros();
        i.fixed_view_mut::<3, 3>(0, 0).copy_from(&self.ibar);
        i.fixed_view_mut::<3, 3>(0, 3).copy_from(&hx);
        i.fixed_view_mut::<3, 3>(3, 0).copy_from(&hx.transpose());
        i.fixed_view_mut::<3, 3>(3, 3)
            .copy_from(&(Matrix3::identity() * self.m));
        i
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dynamics::spatial::{cross_force, cross_motion, inertia};
    use nalgebra::{Rotation3, Vector3};

    fn sample_xform() -> Xform {
        let rot = Rotation3::from_euler_angles(0.3, -0.7, 1.1);
        Xform {
            e: rot.matrix().transpose(),
            r: Vector3::new(0.2, -0.4, 0.9),
        }
    }

    fn sample_inertia() -> BodyInertia {
        let ic = Matrix3::new(
            0.03, 0.002, -0.001, 0.002, 0.025, 0.003, -0.001, 0.003, 0.012,
        );
        BodyInertia::from_com(2.5, &Vector3::new(0.1, -0.05, 0.2), &ic)
    }

    fn m6() -> Vector6<f64> {
        Vector6::new(0.3, -1.2, 0.7, 2.0, 0.1, -0.4)
    }

    fn f6() -> Vector6<f64> {
        Vector6::new(-0.5, 0.8, 1.1, 0.2, -2.2, 0.9)
    }

    #[test]
    fn compact_inertia_equals_the_world_formula() {
        let ic = Matrix3::new(
            0.03, 0.002, -0.001, 0.002, 0.025, 0.003, -0.001, 0.003, 0.012,
        );
        let c = Vector3::new(0.1, -0.05, 0.2);
        let full = inertia(2.5, &c, &ic);
        let bi = sample_inertia();
        assert!((bi.matrix() - full).amax() < 1e-15);
        assert!((bi.apply(&m6()) - full * m6()).amax() < 1e-15);
    }

    #[test]
    fn transforms_match_their_matrices() {
        let x = sample_xform();
        let xm = x.matrix();
        assert!((x.motion(&m6()) - xm * m6()).amax() < 1e-14);
        assert!((x.force_in_parent(&f6()) - xm.transpose() * f6()).amax() < 1e-14);
        // Power is frame-invariant: (X m) . f_child = m . (X^T f_child).
        let p1 = x.motion(&m6()).dot(&f6());
        let p2 = m6().dot(&x.force_in_parent(&f6()));
        assert!((p1 - p2).abs() < 1e-14);
    }

    #[test]
    fn inertia_in_parent_is_x_transpose_i_x() {
        let x = sample_xform();
        let bi = sample_inertia();
        let xm = x.matrix();
        let want = xm.transpose() * bi.matrix() * xm;
        assert!((bi.in_parent(&x).matrix() - want).amax() < 1e-14);
    }

    #[test]
    fn cross_products_match_the_matrices() {
        assert!((cross_mm(&m6(), &f6()) - cross_motion(&m6()) * f6()).amax() < 1e-15);
        assert!((cross_mf(&m6(), &f6()) - cross_force(&m6()) * f6()).amax() < 1e-15);
    }
}
