//! The body-local spatial algebra of [`super::local`] in a SIMD-friendly layout, for the
//! recursions that run every control step (the passivity-based model torque, the kinetic
//! form, the RNEA): each 3-vector is four `f64` lanes with a zero fourth lane, held in memory
//! as `[f64; 4]` and in registers as a [`Lanes`] (one 256-bit register in the AVX2 copy, see
//! [`crate::dynamics::wide`]), and each matrix is held by its columns (and rows, for the
//! transpose products). The formulas are those of `local`, term for term; sums of three
//! products are formed left to right, `x0 + x1 + x2`.

use nalgebra::{Matrix3, Vector3};

use super::local::{BodyInertia, Xform};
use crate::dynamics::wide::Lanes;

/// A 3-vector in four lanes; the fourth is zero.
pub(crate) type V4 = [f64; 4];

/// A spatial vector in memory: (angular, linear) for motion, (moment, force) for force.
pub(crate) type S6 = (V4, V4);

/// A spatial vector in registers.
pub(crate) type R6<L> = (L, L);

pub(crate) const ZERO: V4 = [0.0; 4];

#[inline(always)]
pub(crate) fn v4(v: &Vector3<f64>) -> V4 {
    [v.x, v.y, v.z, 0.0]
}

#[inline(always)]
pub(crate) fn columns(m: &Matrix3<f64>) -> [V4; 3] {
    let c = |j: usize| [m[(0, j)], m[(1, j)], m[(2, j)], 0.0];
    [c(0), c(1), c(2)]
}

#[inline(always)]
pub(crate) fn ld3<L: Lanes>(m: &[V4; 3]) -> [L; 3] {
    [L::ld(&m[0]), L::ld(&m[1]), L::ld(&m[2])]
}

#[inline(always)]
pub(crate) fn ld6<L: Lanes>(s: &S6) -> R6<L> {
    (L::ld(&s.0), L::ld(&s.1))
}

#[inline(always)]
pub(crate) fn st6<L: Lanes>(m: R6<L>) -> S6 {
    (m.0.st(), m.1.st())
}

/// `a x b`, formed as `(a b.yzx - a.yzx b).yzx`: lane `j` is `a_{j+1} b_{j+2} - a_{j+2}
/// b_{j+1}` (indices mod 3), the products and the difference of `a.yzx b.zxy - a.zxy b.yzx`
/// (the fourth lane `0 0 - 0 0 = 0`).
#[inline(always)]
pub(crate) fn cross<L: Lanes>(a: L, b: L) -> L {
    a.mul(b.yzx()).sub(a.yzx().mul(b)).yzx()
}

/// `M x` for the matrix with columns `c`: `c0 x0 + c1 x1 + c2 x2`.
#[inline(always)]
fn mat_vec<L: Lanes>(c: &[L; 3], x: L) -> L {
    c[0].mul(x.lane0())
        .add(c[1].mul(x.lane1()))
        .add(c[2].mul(x.lane2()))
}

/// [`mat_vec`] of a vector in memory (its entries broadcast from there).
#[inline(always)]
fn mat_vec_mem<L: Lanes>(c: &[L; 3], x: &V4) -> L {
    c[0].mul(L::bmem(x, 0))
        .add(c[1].mul(L::bmem(x, 1)))
        .add(c[2].mul(L::bmem(x, 2)))
}

#[inline(always)]
pub(crate) fn add6<L: Lanes>(a: R6<L>, b: R6<L>) -> R6<L> {
    (a.0.add(b.0), a.1.add(b.1))
}

#[inline(always)]
pub(crate) fn sub6<L: Lanes>(a: R6<L>, b: R6<L>) -> R6<L> {
    (a.0.sub(b.0), a.1.sub(b.1))
}

#[inline(always)]
pub(crate) fn scale6<L: Lanes>(a: R6<L>, s: L) -> R6<L> {
    (a.0.mul(s), a.1.mul(s))
}

/// `m x n` of two motion vectors.
#[inline(always)]
pub(crate) fn cross_mm<L: Lanes>(m: R6<L>, n: R6<L>) -> R6<L> {
    (cross(m.0, n.0), cross(m.0, n.1).add(cross(m.1, n.0)))
}

/// `m x* f` of a motion and a force vector.
#[inline(always)]
pub(crate) fn cross_mf<L: Lanes>(m: R6<L>, f: R6<L>) -> R6<L> {
    (cross(m.0, f.0).add(cross(m.1, f.1)), cross(m.0, f.1))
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
    pub(crate) const IDENTITY: PXform = PXform {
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
        use crate::dynamics::wide::Scalar;
        let c = columns(&x.e);
        Self::from_columns::<Scalar>(ld3(&c), Scalar::ld(&v4(&x.r)))
    }

    /// From the columns of `E` and `r`.
    #[inline(always)]
    pub(crate) fn from_columns<L: Lanes>(c: [L; 3], r: L) -> Self {
        let rows = L::transpose(c);
        PXform {
            cols: [c[0].st(), c[1].st(), c[2].st()],
            rows: [rows[0].st(), rows[1].st(), rows[2].st()],
            r: r.st(),
        }
    }

    /// The same transform as an [`Xform`].
    #[inline(always)]
    pub(crate) fn unpacked(self) -> Xform {
        let c = &self.cols;
        Xform {
            e: Matrix3::new(
                c[0][0], c[1][0], c[2][0], c[0][1], c[1][1], c[2][1], c[0][2], c[1][2], c[2][2],
            ),
            r: Vector3::new(self.r[0], self.r[1], self.r[2]),
        }
    }

    /// `(E w, E (v - r x w))` of the motion vector `m` in memory.
    #[inline(always)]
    pub fn motion<L: Lanes>(&self, m: &S6) -> R6<L> {
        let cols = ld3::<L>(&self.cols);
        let v = L::ld(&m.1).sub(cross(L::ld(&self.r), L::ld(&m.0)));
        (mat_vec_mem(&cols, &m.0), mat_vec(&cols, v))
    }

    /// `(E^T n + r x E^T f, E^T f)` of the force vector `f` in memory.
    #[inline(always)]
    pub(crate) fn force_in_parent<L: Lanes>(&self, f: &S6) -> R6<L> {
        let rows = ld3::<L>(&self.rows);
        let fp = mat_vec_mem(&rows, &f.1);
        (mat_vec_mem(&rows, &f.0).add(cross(L::ld(&self.r), fp)), fp)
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
    pub fn apply<L: Lanes>(&self, mv: R6<L>) -> R6<L> {
        let h = L::ld(&self.h);
        (
            mat_vec(&ld3(&self.ibar), mv.0).add(cross(h, mv.1)),
            mv.1.mul(L::splat(self.m)).sub(cross(h, mv.0)),
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dynamics::tree::local;
    use crate::dynamics::wide::Scalar;
    use nalgebra::{Rotation3, Vector6};

    fn s6(v: &Vector6<f64>) -> S6 {
        ([v[0], v[1], v[2], 0.0], [v[3], v[4], v[5], 0.0])
    }

    fn r6(v: &Vector6<f64>) -> R6<Scalar> {
        ld6(&s6(v))
    }

    fn close(a: R6<Scalar>, b: &Vector6<f64>) -> bool {
        let (a, b) = (st6(a), s6(b));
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
        assert!(close(px.motion(&s6(&m)), &x.motion(&m)));
        assert!(close(px.force_in_parent(&s6(&f)), &x.force_in_parent(&f)));
        assert!(close(pi.apply(r6(&m)), &bi.apply(&m)));
        assert!(close(cross_mm(r6(&m), r6(&f)), &local::cross_mm(&m, &f)));
        assert!(close(cross_mf(r6(&m), r6(&f)), &local::cross_mf(&m, &f)));
        let id = PXform::IDENTITY.motion::<Scalar>(&s6(&m));
        assert!(close(id, &m));
        // The fourth lane stays zero through every operation.
        let moved = st6(px.motion::<Scalar>(&st6(cross_mf(r6(&m), r6(&f)))));
        let out = st6(pi.apply(ld6::<Scalar>(&moved)));
        assert_eq!((out.0[3], out.1[3]), (0.0, 0.0));
    }
}
