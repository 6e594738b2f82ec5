//! Small rotation helpers shared by the core: unit quaternions stored as `[w, x, y, z]`
//! (scalar first, body → inertial), elementary rotations, 3-2-1 Euler angles.

use nalgebra::{Matrix3, Vector3};

/// Skew-symmetric cross-product matrix `[v]×`, so that `[v]× w = v × w`.
#[inline]
pub fn skew(v: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -v.z, v.y, v.z, 0.0, -v.x, -v.y, v.x, 0.0)
}

/// Rotation matrix (body → inertial) of the quaternion `q = [w, x, y, z]`.
///
/// The quadratic form is divided by |q|², so a quaternion that has drifted slightly off
/// unit length (inside an integrator stage) still gives an orthonormal matrix to first
/// order and the extended ODE stays smooth.
#[inline]
pub fn quat_to_matrix(q: &[f64; 4]) -> Matrix3<f64> {
    let [w, x, y, z] = *q;
    let s = 2.0 / (w * w + x * x + y * y + z * z);
    let (xx, yy, zz) = (x * x * s, y * y * s, z * z * s);
    let (xy, xz, yz) = (x * y * s, x * z * s, y * z * s);
    let (wx, wy, wz) = (w * x * s, w * y * s, w * z * s);
    Matrix3::new(
        1.0 - yy - zz,
        xy - wz,
        xz + wy,
        xy + wz,
        1.0 - xx - zz,
        yz - wx,
        xz - wy,
        yz + wx,
        1.0 - xx - yy,
    )
}

/// Time derivative of the attitude quaternion for body angular velocity `omega`
/// (body axes, rad/s): `q̇ = ½ q ⊗ (0, ω)`.
#[inline]
pub fn quat_derivative(q: &[f64; 4], omega: &Vector3<f64>) -> [f64; 4] {
    let [w, x, y, z] = *q;
    let (p, qq, r) = (omega.x, omega.y, omega.z);
    [
        0.5 * (-x * p - y * qq - z * r),
        0.5 * (w * p + y * r - z * qq),
        0.5 * (w * qq + z * p - x * r),
        0.5 * (w * r + x * qq - y * p),
    ]
}

/// Normalises a quaternion in place (no-op for the zero quaternion).
#[inline]
pub fn quat_normalize(q: &mut [f64; 4]) {
    let n = (q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]).sqrt();
    if n > 0.0 {
        for c in q.iter_mut() {
            *c /= n;
        }
    }
}

/// Quaternion of the 3-2-1 (yaw Ψ, pitch Θ, roll Φ) Euler angles, radians.
pub fn quat_from_euler_321(yaw: f64, pitch: f64, roll: f64) -> [f64; 4] {
    let (sy, cy) = (0.5 * yaw).sin_cos();
    let (sp, cp) = (0.5 * pitch).sin_cos();
    let (sr, cr) = (0.5 * roll).sin_cos();
    [
        cr * cp * cy + sr * sp * sy,
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
    ]
}

/// 3-2-1 Euler angles `(yaw Ψ, pitch Θ, roll Φ)` in radians of a body → inertial quaternion.
/// Pitch is clamped to ±90° at the singularity (reporting only; the state never uses them).
pub fn euler_321_from_quat(q: &[f64; 4]) -> (f64, f64, f64) {
    let m = quat_to_matrix(q);
    let pitch = (-m[(2, 0)]).clamp(-1.0, 1.0).asin();
    let roll = m[(2, 1)].atan2(m[(2, 2)]);
    let yaw = m[(1, 0)].atan2(m[(0, 0)]);
    (yaw, pitch, roll)
}

/// Elementary rotation about x by `a` (radians), given `(sin a, cos a)`.
#[inline]
pub fn rot_x(s: f64, c: f64) -> Matrix3<f64> {
    Matrix3::new(1.0, 0.0, 0.0, 0.0, c, -s, 0.0, s, c)
}

/// Elementary rotation about y by `a` (radians), given `(sin a, cos a)`.
#[inline]
pub fn rot_y(s: f64, c: f64) -> Matrix3<f64> {
    Matrix3::new(c, 0.0, s, 0.0, 1.0, 0.0, -s, 0.0, c)
}

/// Elementary rotation about z by `a` (radians), given `(sin a, cos a)`.
#[inline]
pub fn rot_z(s: f64, c: f64) -> Matrix3<f64> {
    Matrix3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0)
}

/// Solves the symmetric positive-definite 3×3 system `a x = b` by the adjugate.
#[inline]
pub fn solve_sym3(a: &Matrix3<f64>, b: &Vector3<f64>) -> Vector3<f64> {
    let (a00, a01, a02) = (a[(0, 0)], a[(0, 1)], a[(0, 2)]);
    let (a11, a12, a22) = (a[(1, 1)], a[(1, 2)], a[(2, 2)]);
    let c00 = a11 * a22 - a12 * a12;
    let c01 = a02 * a12 - a01 * a22;
    let c02 = a01 * a12 - a02 * a11;
    let c11 = a00 * a22 - a02 * a02;
    let c12 = a01 * a02 - a00 * a12;
    let c22 = a00 * a11 - a01 * a01;
    let inv_det = 1.0 / (a00 * c00 + a01 * c01 + a02 * c02);
    Vector3::new(
        (c00 * b.x + c01 * b.y + c02 * b.z) * inv_det,
        (c01 * b.x + c11 * b.y + c12 * b.z) * inv_det,
        (c02 * b.x + c12 * b.y + c22 * b.z) * inv_det,
    )
}

/// `a · b` of 3×3 matrices, written out (kept out of nalgebra's generic product on the hot
/// path: at opt-level 3 nalgebra products inside the time-point loop gave wrong sums here (found by
/// `invariants::hot_path_derivative_matches_term_by_term_form`, which guards it).
#[inline]
pub fn mat3_mul(a: &Matrix3<f64>, b: &Matrix3<f64>) -> Matrix3<f64> {
    Matrix3::from_fn(|i, j| a[(i, 0)] * b[(0, j)] + a[(i, 1)] * b[(1, j)] + a[(i, 2)] * b[(2, j)])
}

/// Outer product `a bᵀ`, written out.
#[inline]
pub fn outer(a: &Vector3<f64>, b: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(
        a.x * b.x,
        a.x * b.y,
        a.x * b.z,
        a.y * b.x,
        a.y * b.y,
        a.y * b.z,
        a.z * b.x,
        a.z * b.y,
        a.z * b.z,
    )
}

/// Inertia of a point mass `m` at `r` about the origin: `m (|r|² I − r rᵀ)`, written out.
#[inline]
pub fn point_inertia(r: &Vector3<f64>, m: f64) -> Matrix3<f64> {
    let (x, y, z) = (r.x, r.y, r.z);
    Matrix3::new(
        m * (y * y + z * z),
        -m * x * y,
        -m * x * z,
        -m * x * y,
        m * (x * x + z * z),
        -m * y * z,
        -m * x * z,
        -m * y * z,
        m * (x * x + y * y),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn euler_round_trip_and_orthonormal() {
        for &(y, p, r) in &[(0.3, -0.7, 1.1), (-2.0, 0.2, -0.4), (0.0, 0.0, 0.0)] {
            let q = quat_from_euler_321(y, p, r);
            let m = quat_to_matrix(&q);
            assert!((m.transpose() * m - Matrix3::identity()).norm() < 1e-14);
            assert!((m.determinant() - 1.0).abs() < 1e-14);
            let (y2, p2, r2) = euler_321_from_quat(&q);
            assert!((y - y2).abs() < 1e-12 && (p - p2).abs() < 1e-12 && (r - r2).abs() < 1e-12);
            // 3-2-1 means R = Rz(yaw) Ry(pitch) Rx(roll)
            let m2 = rot_z(y.sin(), y.cos()) * rot_y(p.sin(), p.cos()) * rot_x(r.sin(), r.cos());
            assert!((m - m2).norm() < 1e-14);
        }
    }

    #[test]
    fn quaternion_derivative_matches_matrix_kinematics() {
        // Ṙ = R [ω]×
        let q = quat_from_euler_321(0.4, 0.3, -0.2);
        let w = Vector3::new(0.7, -1.3, 2.1);
        let dq = quat_derivative(&q, &w);
        let h = 1e-6;
        let qp: Vec<f64> = q.iter().zip(dq.iter()).map(|(a, b)| a + h * b).collect();
        let qm: Vec<f64> = q.iter().zip(dq.iter()).map(|(a, b)| a - h * b).collect();
        let rp = quat_to_matrix(&[qp[0], qp[1], qp[2], qp[3]]);
        let rm = quat_to_matrix(&[qm[0], qm[1], qm[2], qm[3]]);
        let rdot = (rp - rm) / (2.0 * h);
        let expected = quat_to_matrix(&q) * skew(&w);
        assert!((rdot - expected).norm() < 1e-8);
    }

    #[test]
    fn sym3_solver() {
        let a = Matrix3::new(4.0, 1.0, 0.5, 1.0, 3.0, -0.2, 0.5, -0.2, 2.0);
        let b = Vector3::new(1.0, -2.0, 0.3);
        let x = solve_sym3(&a, &b);
        assert!((a * x - b).norm() < 1e-14);
    }
}
