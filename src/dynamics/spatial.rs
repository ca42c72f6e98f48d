//! Spatial (6-D) vector algebra in Plücker coordinates, all expressed in the world frame at
//! the world origin: a motion vector is `(omega, v_O)` (angular velocity, velocity of the body
//! point that is momentarily at the origin), a force vector is `(n_O, f)`.

use nalgebra::{Matrix3, Matrix6, Vector3, Vector6};

/// Skew-symmetric matrix of `a`: `skew(a) * b = a x b`.
pub fn skew(a: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -a.z, a.y, a.z, 0.0, -a.x, -a.y, a.x, 0.0)
}

fn blocks(a: Matrix3<f64>, b: Matrix3<f64>, c: Matrix3<f64>, d: Matrix3<f64>) -> Matrix6<f64> {
    let mut m = Matrix6::zeros();
    m.fixed_view_mut::<3, 3>(0, 0).copy_from(&a);
    m.fixed_view_mut::<3, 3>(0, 3).copy_from(&b);
    m.fixed_view_mut::<3, 3>(3, 0).copy_from(&c);
    m.fixed_view_mut::<3, 3>(3, 3).copy_from(&d);
    m
}

fn split(v: &Vector6<f64>) -> (Vector3<f64>, Vector3<f64>) {
    (
        v.fixed_rows::<3>(0).into_owned(),
        v.fixed_rows::<3>(3).into_owned(),
    )
}

/// Motion cross-product matrix `v x` (acts on motion vectors).
pub(crate) fn cross_motion(v: &Vector6<f64>) -> Matrix6<f64> {
    let (w, u) = split(v);
    blocks(skew(&w), Matrix3::zeros(), skew(&u), skew(&w))
}

/// Force cross-product matrix `v x*` (acts on force vectors); equals `-(v x)^T`.
pub(crate) fn cross_force(v: &Vector6<f64>) -> Matrix6<f64> {
    let (w, u) = split(v);
    blocks(skew(&w), skew(&u), Matrix3::zeros(), skew(&w))
}

/// The matrix `f xbar` with `(f xbar) v = v x* f`; it is skew-symmetric.
pub(crate) fn cross_force_bar(f: &Vector6<f64>) -> Matrix6<f64> {
    let (n, fl) = split(f);
    blocks(-skew(&n), -skew(&fl), -skew(&fl), Matrix3::zeros())
}

/// Spatial inertia, about the world origin, of a body with mass `m`, centre of mass `c` and
/// rotational inertia `ic` about its centre of mass (all in world coordinates).
pub fn inertia(m: f64, c: &Vector3<f64>, ic: &Matrix3<f64>) -> Matrix6<f64> {
    let cx = skew(c);
    blocks(
        ic + m * cx * cx.transpose(),
        m * cx,
        m * cx.transpose(),
        Matrix3::identity() * m,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn force_cross_is_minus_transpose_of_motion_cross() {
        let v = Vector6::new(0.3, -1.2, 0.7, 2.0, 0.1, -0.4);
        let d = cross_force(&v) + cross_motion(&v).transpose();
        assert!(d.abs().max() < 1e-15);
    }

    #[test]
    fn bar_matrix_is_skew_and_matches_definition() {
        let v = Vector6::new(0.3, -1.2, 0.7, 2.0, 0.1, -0.4);
        let f = Vector6::new(-0.5, 0.8, 1.1, 0.2, -2.2, 0.9);
        let fb = cross_force_bar(&f);
        assert!((fb + fb.transpose()).abs().max() < 1e-15);
        assert!((fb * v - cross_force(&v) * f).abs().max() < 1e-14);
    }

    #[test]
    fn point_mass_momentum() {
        // A point mass at c moving with a pure angular velocity about the origin has linear
        // momentum m (w x c).
        let m = 2.0;
        let c = Vector3::new(1.0, 0.0, 0.0);
        let i = inertia(m, &c, &Matrix3::zeros());
        let v = Vector6::new(0.0, 0.0, 3.0, 0.0, 0.0, 0.0);
        let h = i * v;
        let lin = Vector3::new(h[3], h[4], h[5]);
        assert!((lin - m * Vector3::new(0.0, 0.0, 3.0).cross(&c)).norm() < 1e-14);
    }
}
