//! The body-local spatial algebra of [`super::local`] in a SIMD-friendly layout, for the
//! recursions that run every control step (the passivity-based model torque and the kinetic
//! form): each 3-vector is four `f64` lanes with a zero fourth lane, so that a 3-vector
//! operation is one 256-bit instruction where the CPU has AVX2 (see
//! [`crate::dynamics::wide`]), and each matrix is held by its columns (and rows, for the
//! transpose products). The formulas are those of `local`, term for term; sums of three
//! products are formed left to right, `x0 + x1 + x2`.

use nalgebra::{Matrix3, Vector3};

use super::local::{BodyInertia, Xform};

/// A 3-vector in four lanes; the fourth is zero.
pub(crate) type V4 = [f64; 4];

/// A spatial vector: (angular, linear) for motion, (moment, force) for force.
pub(crate) type S6 = (V4, V4);

pub(crate) const ZERO: V4 = [0.0; 4];

#[inline(always)]
pub(crate) fn v4(v: &Vector3<f64>) -> V4 {
    [v.x, v.y, v.z, 0.0]
}

#[inline(always)]
pub(crate) fn add(a: V4, b: V4) -> V4 {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2], a[3] + b[3]]
}

#[inline(always)]
pub(crate) fn sub(a: V4, b: V4) -> V4 {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2], a[3] - b[3]]
}

#[inline(always)]
pub(crate) fn scale(a: V4, s: f64) -> V4 {
    [a[0] * s, a[1] * s, a[2] * s, a[3] * s]
}

#[inline(always)]
fn mul(a: V4, b: V4) -> V4 {
    [a[0] * b[0], a[1] * b[1], a[2] * b[2], a[3] * b[3]]
}

/// `(y, z, x)` and `(z, x, y)` of a 3-vector, the fourth lane kept.
#[inline(always)]
fn yzx(a: V4) -> V4 {
    [a[1], a[2], a[0], a[3]]
}

#[inline(always)]
fn zxy(a: V4) -> V4 {
    [a[2], a[0], a[1], a[3]]
}

/// `a x b`, lane-wise as `a.yzx b.zxy - a.zxy b.yzx` (the fourth lane `0 0 - 0 0 = 0`).
#[inline(always)]
pub(crate) fn cross(a: V4, b: V4) -> V4 {
    sub(mul(yzx(a), zxy(b)), mul(zxy(a), yzx(b)))
}

#[inline(always)]
pub(crate) fn dot(a: V4, b: V4) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// `M x` for the matrix with columns `cols`: `c0 x0 + c1 x1 + c2 x2`.
#[inline(always)]
fn mat_vec(cols: &[V4; 3], x: V4) -> V4 {
    add(
        add(scale(cols[0], x[0]), scale(cols[1], x[1])),
        scale(cols[2], x[2]),
    )
}

#[inline(always)]
pub(crate) fn columns(m: &Matrix3<f64>) -> [V4; 3] {
    let c = |j: usize| [m[(0, j)], m[(1, j)], m[(2, j)], 0.0];
    [c(0), c(1), c(2)]
}

#[inline(always)]
pub(crate) fn add6(a: S6, b: S6) -> S6 {
    (add(a.0, b.0), add(a.1, b.1))
}

#[inline(always)]
pub(crate) fn scale6(a: S6, s: f64) -> S6 {
    (scale(a.0, s), scale(a.1, s))
}

/// `m x n` of two motion vectors.
#[inline(always)]
pub(crate) fn cross_mm(m: S6, n: S6) -> S6 {
    (cross(m.0, n.0), add(cross(m.0, n.1), cross(m.1, n.0)))
}

/// `m x* f` of a motion and a force vector.
#[inline(always)]
pub(crate) fn cross_mf(m: S6, f: S6) -> S6 {
    (add(cross(m.0, f.0), cross(m.1, f.1)), cross(m.0, f.1))
}

/// A parent-to-child transform ([`Xform`]): `E` by columns (motion) and by rows (the
/// transpose, for forces), and `r`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct PXform {
    cols: [V4; 3],
    rows: [V4; 3],
    r: V4,
}

impl PXform {
    pub const IDENTITY: PXform = PXform {
        cols: [
            [1.0, 0.0, 0.0, 0.0],
            [0.0, 1.0, 0.0, 0.0],
            [0.0, 0.0, 1.0, 0.0],
        ],
        rows: [
            [1.0, 0.0, 0.0, 0.0],
            [0.0, 1.0, 0.0, 0.0],
            [0.0, 0.0, 1.0, 0.0],
        ],
        r: ZERO,
    };

    #[inline(always)]
    #[cfg(test)]
    pub fn new(x: &Xform) -> Self {
        Self::from_columns(columns(&x.e), v4(&x.r))
    }

    /// From the columns of `E` and `r`.
    #[inline(always)]
    pub fn from_columns(c: [V4; 3], r: V4) -> Self {
        let row = |i: usize| [c[0][i], c[1][i], c[2][i], 0.0];
        PXform {
            cols: c,
            rows: [row(0), row(1), row(2)],
            r,
        }
    }

    /// The same transform as an [`Xform`].
    #[inline(always)]
    pub fn unpacked(self) -> Xform {
        let c = &self.cols;
        Xform {
            e: Matrix3::new(
                c[0][0], c[1][0], c[2][0], c[0][1], c[1][1], c[2][1], c[0][2], c[1][2], c[2][2],
            ),
            r: Vector3::new(self.r[0], self.r[1], self.r[2]),
        }
    }

    /// `(E w, E (v - r x w))`.
    #[inline(always)]
    pub fn motion(&self, m: S6) -> S6 {
        let v = sub(m.1, cross(self.r, m.0));
        (mat_vec(&self.cols, m.0), mat_vec(&self.cols, v))
    }

    /// `(E^T n + r x E^T f, E^T f)`.
    #[inline(always)]
    pub fn force_in_parent(&self, f: S6) -> S6 {
        let fp = mat_vec(&self.rows, f.1);
        (add(mat_vec(&self.rows, f.0), cross(self.r, fp)), fp)
    }
}

/// A [`BodyInertia`]: mass, first moment, rotational inertia about the origin by columns.
#[derive(Debug, Clone, Copy)]
pub(crate) struct PInertia {
    m: f64,
    h: V4,
    ibar: [V4; 3],
}

impl PInertia {
    pub fn new(b: &BodyInertia) -> Self {
        PInertia {
            m: b.m,
            h: v4(&b.h),
            ibar: columns(&b.ibar),
        }
    }

    /// `I m = (ibar w + h x v, m v - h x w)`.
    #[inline(always)]
    pub fn apply(&self, mv: S6) -> S6 {
        (
            add(mat_vec(&self.ibar, mv.0), cross(self.h, mv.1)),
            sub(scale(mv.1, self.m), cross(self.h, mv.0)),
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dynamics::tree::local;
    use nalgebra::{Rotation3, Vector6};

    fn s6(v: &Vector6<f64>) -> S6 {
        ([v[0], v[1], v[2], 0.0], [v[3], v[4], v[5], 0.0])
    }

    fn close(a: S6, b: &Vector6<f64>) -> bool {
        let b = s6(b);
        (0..4).all(|k| (a.0[k] - b.0[k]).abs() < 1e-14 && (a.1[k] - b.1[k]).abs() < 1e-14)
    }

    #[test]
    fn the_packed_algebra_equals_the_local_one() {
        let x = Xform {
            e: Rotation3::from_euler_angles(0.3, -0.7, 1.1)
                .matrix()
                .transpose(),
            r: Vector3::new(0.2, -0.4, 0.9),
        };
        let ic = Matrix3::new(
            0.03, 0.002, -0.001, 0.002, 0.025, 0.003, -0.001, 0.003, 0.012,
        );
        let bi = BodyInertia::from_com(2.5, &Vector3::new(0.1, -0.05, 0.2), &ic);
        let m = Vector6::new(0.3, -1.2, 0.7, 2.0, 0.1, -0.4);
        let f = Vector6::new(-0.5, 0.8, 1.1, 0.2, -2.2, 0.9);
        let (px, pi) = (PXform::new(&x), PInertia::new(&bi));
        assert!(close(px.motion(s6(&m)), &x.motion(&m)));
        assert!(close(px.force_in_parent(s6(&f)), &x.force_in_parent(&f)));
        assert!(close(pi.apply(s6(&m)), &bi.apply(&m)));
        assert!(close(cross_mm(s6(&m), s6(&f)), &local::cross_mm(&m, &f)));
        assert!(close(cross_mf(s6(&m), s6(&f)), &local::cross_mf(&m, &f)));
        let id = PXform::IDENTITY.motion(s6(&m));
        assert!(close(id, &m));
        // The fourth lane stays zero through every operation.
        let out = pi.apply(px.motion(cross_mf(s6(&m), s6(&f))));
        assert_eq!((out.0[3], out.1[3]), (0.0, 0.0));
    }
}
