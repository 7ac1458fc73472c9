//! 3×3 rotation matrices and Euler angles in any of the six Tait–Bryan orders BVH uses.
//!
//! Matrices act on column vectors; `R = R_a(α) · R_b(β) · R_c(γ)` for channels listed `a b c`
//! (intrinsic rotations, the BVH convention).

/// A 3-vector.
pub type Vec3 = [f64; 3];
/// A row-major 3×3 matrix.
pub type Mat3 = [[f64; 3]; 3];

/// The identity matrix.
pub const IDENTITY: Mat3 = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];

/// Rotation by `deg` degrees about axis 0 (X), 1 (Y) or 2 (Z).
pub fn axis_rotation(axis: usize, deg: f64) -> Mat3 {
    let (s, c) = deg.to_radians().sin_cos();
    match axis {
        0 => [[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]],
        1 => [[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]],
        _ => [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]],
    }
}

/// Matrix product `a · b`.
pub fn mul(a: &Mat3, b: &Mat3) -> Mat3 {
    let mut m = [[0.0; 3]; 3];
    for (i, row) in m.iter_mut().enumerate() {
        for (j, v) in row.iter_mut().enumerate() {
            *v = a[i][0] * b[0][j] + a[i][1] * b[1][j] + a[i][2] * b[2][j];
        }
    }
    m
}

/// Matrix–vector product `m · v`.
pub fn apply(m: &Mat3, v: &Vec3) -> Vec3 {
    [
        m[0][0] * v[0] + m[0][1] * v[1] + m[0][2] * v[2],
        m[1][0] * v[0] + m[1][1] * v[1] + m[1][2] * v[2],
        m[2][0] * v[0] + m[2][1] * v[1] + m[2][2] * v[2],
    ]
}

/// The rotation of Euler angles `deg` (degrees) about `axes` in that order.
pub fn from_euler(axes: [usize; 3], deg: [f64; 3]) -> Mat3 {
    mul(
        &mul(
            &axis_rotation(axes[0], deg[0]),
            &axis_rotation(axes[1], deg[1]),
        ),
        &axis_rotation(axes[2], deg[2]),
    )
}

/// Euler angles (degrees) about `axes` (three distinct axes) that reproduce `m`.
///
/// With `R = R_i(α) R_j(β) R_k(γ)` and s = +1 for a cyclic order (XYZ, YZX, ZXY), −1 otherwise:
/// `R[i][k] = s·sin β`, and α, γ follow from the entries beside it. At gimbal lock (cos β ≈ 0)
/// γ is set to 0 and α takes the whole remaining rotation.
pub fn to_euler(axes: [usize; 3], m: &Mat3) -> [f64; 3] {
    let [i, j, k] = axes;
    let s = if (j + 3 - i) % 3 == 1 { 1.0 } else { -1.0 };
    let sb = (s * m[i][k]).clamp(-1.0, 1.0);
    let beta = sb.asin();
    let cb = (m[i][i] * m[i][i] + m[i][j] * m[i][j]).sqrt();
    let (alpha, gamma) = if cb > 1e-9 {
        ((-s * m[j][k]).atan2(m[k][k]), (-s * m[i][j]).atan2(m[i][i]))
    } else {
        ((s * m[k][j]).atan2(m[j][j]), 0.0)
    };
    [alpha.to_degrees(), beta.to_degrees(), gamma.to_degrees()]
}

/// `a − b`.
pub fn sub(a: &Vec3, b: &Vec3) -> Vec3 {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

/// Dot product.
pub fn dot(a: &Vec3, b: &Vec3) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// Cross product.
pub fn cross(a: &Vec3, b: &Vec3) -> Vec3 {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

/// Euclidean length.
pub fn norm(a: &Vec3) -> f64 {
    dot(a, a).sqrt()
}

/// The transpose of `m` (the inverse of a rotation).
pub fn transpose(m: &Mat3) -> Mat3 {
    std::array::from_fn(|i| std::array::from_fn(|j| m[j][i]))
}

/// `a` scaled to unit length (`a` itself when it is zero).
pub fn unit(a: &Vec3) -> Vec3 {
    let n = norm(a);
    if n > 0.0 { scale(a, 1.0 / n) } else { *a }
}

/// `a · k`.
pub fn scale(a: &Vec3, k: f64) -> Vec3 {
    [a[0] * k, a[1] * k, a[2] * k]
}

/// `a + b`.
pub fn add(a: &Vec3, b: &Vec3) -> Vec3 {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}

/// Rotation by `rad` radians about the unit vector `axis` (Rodrigues' formula).
pub fn rotation_about(axis: &Vec3, rad: f64) -> Mat3 {
    let (s, c) = rad.sin_cos();
    let [x, y, z] = *axis;
    let t = 1.0 - c;
    [
        [t * x * x + c, t * x * y - s * z, t * x * z + s * y],
        [t * x * y + s * z, t * y * y + c, t * y * z - s * x],
        [t * x * z - s * y, t * y * z + s * x, t * z * z + c],
    ]
}

/// The smallest rotation taking the direction `from` to the direction `to` (neither zero);
/// for opposite directions, a half turn about an axis perpendicular to both.
pub fn rotation_between(from: &Vec3, to: &Vec3) -> Mat3 {
    let (a, b) = (unit(from), unit(to));
    let axis = cross(&a, &b);
    let sin = norm(&axis);
    let cos = dot(&a, &b);
    if sin > 1e-12 {
        return rotation_about(&scale(&axis, 1.0 / sin), sin.atan2(cos));
    }
    if cos > 0.0 {
        return IDENTITY;
    }
    // Opposite: any perpendicular axis; the one from the smallest component of `a` is stable.
    let k = (0..3)
        .min_by(|&i, &j| a[i].abs().total_cmp(&a[j].abs()))
        .expect("three components");
    let mut e = [0.0; 3];
    e[k] = 1.0;
    rotation_about(&unit(&cross(&a, &e)), std::f64::consts::PI)
}

#[cfg(test)]
mod tests {
    use super::*;

    const ORDERS: [[usize; 3]; 6] = [
        [0, 1, 2],
        [0, 2, 1],
        [1, 0, 2],
        [1, 2, 0],
        [2, 0, 1],
        [2, 1, 0],
    ];

    fn close(a: &Mat3, b: &Mat3) -> bool {
        (0..3).all(|i| (0..3).all(|j| (a[i][j] - b[i][j]).abs() < 1e-9))
    }

    #[test]
    fn euler_angles_round_trip_through_a_matrix_in_every_order() {
        let angles = [
            [10.0, 20.0, 30.0],
            [-170.0, 80.0, 45.0],
            [95.0, -60.0, -120.0],
            [0.0, 89.9, 0.0],
            [33.0, -89.99, 12.0],
        ];
        for axes in ORDERS {
            for a in angles {
                let m = from_euler(axes, a);
                let back = to_euler(axes, &m);
                assert!(
                    close(&m, &from_euler(axes, back)),
                    "{axes:?} {a:?} -> {back:?}"
                );
            }
        }
    }

    #[test]
    fn the_rotation_between_two_directions_takes_one_to_the_other() {
        for (a, b) in [
            ([1.0, 0.0, 0.0], [0.0, 1.0, 0.0]),
            ([0.3, -0.2, 0.9], [-0.5, 0.1, 0.2]),
            ([0.0, 0.0, 2.0], [0.0, 0.0, -1.0]),
            ([1.0, 1.0, 0.0], [1.0, 1.0, 0.0]),
        ] {
            let r = rotation_between(&a, &b);
            let got = apply(&r, &unit(&a));
            assert!((0..3).all(|k| (got[k] - unit(&b)[k]).abs() < 1e-12), "{a:?} {b:?}");
            assert!(close(&mul(&r, &transpose(&r)), &IDENTITY));
        }
    }

    #[test]
    fn gimbal_lock_still_reproduces_the_rotation() {
        for axes in ORDERS {
            for a in [[30.0, 90.0, 20.0], [-40.0, -90.0, 70.0]] {
                let m = from_euler(axes, a);
                assert!(close(&m, &from_euler(axes, to_euler(axes, &m))), "{axes:?}");
            }
        }
    }

    #[test]
    fn a_quarter_turn_about_z_maps_x_to_y() {
        let v = apply(&axis_rotation(2, 90.0), &[1.0, 0.0, 0.0]);
        assert!((v[0]).abs() < 1e-12 && (v[1] - 1.0).abs() < 1e-12);
    }
}
