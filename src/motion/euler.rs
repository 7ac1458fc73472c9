//! Joint rotations on glam: BVH rotation channels → a rotation, and a rotation → Euler angles in
//! any of the six Tait–Bryan orders BVH uses.
//!
//! Channels listed `a b c` compose as `R = R_a(α) · R_b(β) · R_c(γ)` (intrinsic, degrees, column
//! vectors), folded from the identity in listed order. [`joint_matrix`] (forward kinematics) and
//! [`joint_quat`] (synthesis) are the same walk over the channels with two compositions: each keeps
//! the exact bits the gesture database and the outputs were made with.
//!
//! [`to_euler`] is not glam's `DMat3::to_euler`: glam takes β from `atan2` and resolves gimbal
//! lock by its own rule, which moves the last bits of every angle and so every byte of a BVH.

use glam::{DMat3, DQuat};

use super::Channel;

/// The rotation channels of a joint with their values, `(axis, degrees)` in listed order.
/// `values` holds one value per channel, position channels included.
pub fn rotation_channels(
    channels: &[Channel],
    values: impl IntoIterator<Item = f64>,
) -> impl Iterator<Item = (usize, f64)> {
    channels
        .iter()
        .zip(values)
        .filter(|(c, _)| c.is_rotation())
        .map(|(c, v)| (c.axis(), v))
}

/// The axes of a joint's rotation channels in listed order, when it has exactly three (an Euler
/// order); `None` for end sites and joints with fewer.
pub fn euler_order(channels: &[Channel]) -> Option<[usize; 3]> {
    let mut axes = channels
        .iter()
        .filter(|c| c.is_rotation())
        .map(|c| c.axis());
    let order = [axes.next()?, axes.next()?, axes.next()?];
    axes.next().is_none().then_some(order)
}

/// Rotation by `deg` degrees about axis 0 (X), 1 (Y) or 2 (Z).
pub fn axis_matrix(axis: usize, deg: f64) -> DMat3 {
    let angle = deg.to_radians();
    match axis {
        0 => DMat3::from_rotation_x(angle),
        1 => DMat3::from_rotation_y(angle),
        _ => DMat3::from_rotation_z(angle),
    }
}

/// Rotation by `deg` degrees about axis 0 (X), 1 (Y) or 2 (Z), as a quaternion.
pub fn axis_quat(axis: usize, deg: f64) -> DQuat {
    let angle = deg.to_radians();
    match axis {
        0 => DQuat::from_rotation_x(angle),
        1 => DQuat::from_rotation_y(angle),
        _ => DQuat::from_rotation_z(angle),
    }
}

/// A joint's local rotation from its channel values, as a matrix.
pub fn joint_matrix(channels: &[Channel], values: impl IntoIterator<Item = f64>) -> DMat3 {
    rotation_channels(channels, values)
        .fold(DMat3::IDENTITY, |r, (axis, deg)| r * axis_matrix(axis, deg))
}

/// A joint's local rotation from its channel values, as a quaternion.
pub fn joint_quat(channels: &[Channel], values: impl IntoIterator<Item = f64>) -> DQuat {
    rotation_channels(channels, values)
        .fold(DQuat::IDENTITY, |q, (axis, deg)| q * axis_quat(axis, deg))
}

/// The rotation of Euler angles `deg` (degrees) about `axes` in that order.
pub fn from_euler(axes: [usize; 3], deg: [f64; 3]) -> DMat3 {
    axis_matrix(axes[0], deg[0]) * axis_matrix(axes[1], deg[1]) * axis_matrix(axes[2], deg[2])
}

/// Euler angles (degrees) about `axes` (three distinct axes) that reproduce `m`.
///
/// With `R = R_i(α) R_j(β) R_k(γ)` and s = +1 for a cyclic order (XYZ, YZX, ZXY), −1 otherwise:
/// `R[i][k] = s·sin β`, and α, γ follow from the entries beside it. At gimbal lock (cos β ≈ 0)
/// γ is set to 0 and α takes the whole remaining rotation.
pub fn to_euler(axes: [usize; 3], m: &DMat3) -> [f64; 3] {
    let [i, j, k] = axes;
    // Row r, column c.
    let at = |r: usize, c: usize| m.col(c)[r];
    let s = if (j + 3 - i) % 3 == 1 { 1.0 } else { -1.0 };
    let sb = (s * at(i, k)).clamp(-1.0, 1.0);
    let beta = sb.asin();
    let cb = (at(i, i) * at(i, i) + at(i, j) * at(i, j)).sqrt();
    let (alpha, gamma) = if cb > 1e-9 {
        (
            (-s * at(j, k)).atan2(at(k, k)),
            (-s * at(i, j)).atan2(at(i, i)),
        )
    } else {
        ((s * at(k, j)).atan2(at(j, j)), 0.0)
    };
    [alpha.to_degrees(), beta.to_degrees(), gamma.to_degrees()]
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

    /// (order, angles, round trip in that order, round trip from the next order), as below.
    type OldResult = ([usize; 3], [f64; 3], [u64; 3], [u64; 3]);

    /// Written down from the hand-written `Mat3` module this one replaced (commit b45cd56):
    /// (order, angles, to_euler(order, from_euler(order, angles)) as bits,
    /// to_euler(order, from_euler(order rotated by one, angles)) as bits). Poses 4–7 are at or
    /// within 1e-7° of gimbal lock.
    #[rustfmt::skip]
    const OLD_RESULTS: [OldResult; 48] = [
        ([0, 1, 2], [10.0, 20.0, 30.0], [0x4024000000000000, 0x4034000000000000, 0x403dffffffffffff], [0x402c42df7be60753, 0x404078ffa875052a, 0x40266caf5175a7e2]),
        ([0, 1, 2], [-170.0, 80.0, 45.0], [0xc065400000000000, 0x4053ffffffffffff, 0x4046800000000000], [0xc0536c95c054dee3, 0xc04b683414872844, 0xc06620033486c658]),
        ([0, 1, 2], [95.0, -60.0, -120.0], [0x4057c00000000000, 0xc04dffffffffffff, 0xc05dffffffffffff], [0x405ab6f30bc81f6e, 0x403e742eea62b620, 0x4062167f953d43e0]),
        ([0, 1, 2], [33.0, -89.99, 12.0], [0x4040800000000000, 0xc0567f5c28f5c754, 0x4028000000000001], [0xc0567f5456afef1b, 0xc034fffff7a53520, 0x3f77e5428d3dec43]),
        ([0, 1, 2], [30.0, 90.0, 20.0], [0x4048ffffffffffff, 0x4056800000000000, 0x0000000000000000], [0x4056800000000000, 0x4049000000000000, 0x3ce894ae64894e53]),
        ([0, 1, 2], [-40.0, -90.0, 70.0], [0xc05b800000000000, 0xc056800000000000, 0x0000000000000000], [0x4056800000000000, 0x4051800000000000, 0xc066800000000000]),
        ([0, 1, 2], [0.0, 90.0, 0.0], [0x0000000000000000, 0x4056800000000000, 0x0000000000000000], [0x4056800000000000, 0x0000000000000000, 0x8000000000000000]),
        ([0, 1, 2], [123.4, 89.9999999, -56.7], [0x405ed9999999999a, 0x4056800000000000, 0xc04c59999999999a], [0x40567fffff6af68e, 0x4050acccccccccce, 0x3e8c540c99efc636]),
        ([0, 2, 1], [10.0, 20.0, 30.0], [0x4024000000000000, 0x4034000000000000, 0x403dffffffffffff], [0x4038f1d05fcea7d8, 0x403a2a6f68e291be, 0x4024f33832885fe4]),
        ([0, 2, 1], [-170.0, 80.0, 45.0], [0xc065400000000000, 0x4053ffffffffffff, 0x4046800000000000], [0xc054575f1a791f4a, 0xc04190b6e6e78808, 0xc0663c629cc41887]),
        ([0, 2, 1], [95.0, -60.0, -120.0], [0x4057c00000000000, 0xc04dffffffffffff, 0xc05dffffffffffff], [0xc05a610cd2441786, 0xc034d905f4424691, 0x40401a9be4bbceb0]),
        ([0, 2, 1], [33.0, -89.99, 12.0], [0x4040800000000000, 0xc0567f5c28f5c754, 0x4028000000000001], [0xc0567f1d5bca56d3, 0x40467ffffa7c1865, 0x3f7f8c823fc2af0a]),
        ([0, 2, 1], [30.0, 90.0, 20.0], [0x4023fffffffffffe, 0x4056800000000000, 0x0000000000000000], [0x4056800000000000, 0xc023ffffffffffff, 0x3ce00b41871f08dc]),
        ([0, 2, 1], [-40.0, -90.0, 70.0], [0x403dffffffffffff, 0xc056800000000000, 0x0000000000000000], [0xc056800000000000, 0x403dfffffffffffe, 0xbce7746812bdc95d]),
        ([0, 2, 1], [0.0, 90.0, 0.0], [0x8000000000000000, 0x4056800000000000, 0x0000000000000000], [0x4056800000000000, 0x8000000000000000, 0x0000000000000000]),
        ([0, 2, 1], [123.4, 89.9999999, -56.7], [0x405ed9999999999a, 0x4056800000000000, 0xc04c59999999999a], [0xc0567fffffc50c8d, 0x3fb9999999999b49, 0x40667fffffd32dec]),
        ([1, 0, 2], [10.0, 20.0, 30.0], [0x4024000000000000, 0x4034000000000000, 0x403dffffffffffff], [0x4038f1d05fcea7d8, 0x403a2a6f68e291be, 0x4024f33832885fe4]),
        ([1, 0, 2], [-170.0, 80.0, 45.0], [0xc065400000000000, 0x4053ffffffffffff, 0x4046800000000000], [0xc054575f1a791f4a, 0xc04190b6e6e78808, 0xc0663c629cc41887]),
        ([1, 0, 2], [95.0, -60.0, -120.0], [0x4057c00000000000, 0xc04dffffffffffff, 0xc05dffffffffffff], [0xc05a610cd2441786, 0xc034d905f4424691, 0x40401a9be4bbceb0]),
        ([1, 0, 2], [33.0, -89.99, 12.0], [0x4040800000000000, 0xc0567f5c28f5c754, 0x4028000000000001], [0xc0567f1d5bca56d3, 0x40467ffffa7c1865, 0x3f7f8c823fc2af0a]),
        ([1, 0, 2], [30.0, 90.0, 20.0], [0x4023fffffffffffe, 0x4056800000000000, 0x0000000000000000], [0x4056800000000000, 0xc023ffffffffffff, 0x3ce00b41871f08dc]),
        ([1, 0, 2], [-40.0, -90.0, 70.0], [0x403dffffffffffff, 0xc056800000000000, 0x0000000000000000], [0xc056800000000000, 0x403dfffffffffffe, 0xbce7746812bdc95d]),
        ([1, 0, 2], [0.0, 90.0, 0.0], [0x8000000000000000, 0x4056800000000000, 0x0000000000000000], [0x4056800000000000, 0x8000000000000000, 0x0000000000000000]),
        ([1, 0, 2], [123.4, 89.9999999, -56.7], [0x405ed9999999999a, 0x4056800000000000, 0xc04c59999999999a], [0xc0567fffffc50c8d, 0x3fb9999999999b49, 0x40667fffffd32dec]),
        ([1, 2, 0], [10.0, 20.0, 30.0], [0x4024000000000000, 0x4034000000000000, 0x403dffffffffffff], [0x402c42df7be60753, 0x404078ffa875052a, 0x40266caf5175a7e2]),
        ([1, 2, 0], [-170.0, 80.0, 45.0], [0xc065400000000000, 0x4053ffffffffffff, 0x4046800000000000], [0xc0536c95c054dee3, 0xc04b683414872844, 0xc06620033486c658]),
        ([1, 2, 0], [95.0, -60.0, -120.0], [0x4057c00000000000, 0xc04dffffffffffff, 0xc05dffffffffffff], [0x405ab6f30bc81f6e, 0x403e742eea62b620, 0x4062167f953d43e0]),
        ([1, 2, 0], [33.0, -89.99, 12.0], [0x4040800000000000, 0xc0567f5c28f5c754, 0x4028000000000001], [0xc0567f5456afef1b, 0xc034fffff7a53520, 0x3f77e5428d3dec43]),
        ([1, 2, 0], [30.0, 90.0, 20.0], [0x4048ffffffffffff, 0x4056800000000000, 0x0000000000000000], [0x4056800000000000, 0x4049000000000000, 0x3ce894ae64894e53]),
        ([1, 2, 0], [-40.0, -90.0, 70.0], [0xc05b800000000000, 0xc056800000000000, 0x0000000000000000], [0x4056800000000000, 0x4051800000000000, 0xc066800000000000]),
        ([1, 2, 0], [0.0, 90.0, 0.0], [0x0000000000000000, 0x4056800000000000, 0x0000000000000000], [0x4056800000000000, 0x0000000000000000, 0x8000000000000000]),
        ([1, 2, 0], [123.4, 89.9999999, -56.7], [0x405ed9999999999a, 0x4056800000000000, 0xc04c59999999999a], [0x40567fffff6af68e, 0x4050acccccccccce, 0x3e8c540c99efc636]),
        ([2, 0, 1], [10.0, 20.0, 30.0], [0x4024000000000000, 0x4034000000000000, 0x403dffffffffffff], [0x402c42df7be60753, 0x404078ffa875052a, 0x40266caf5175a7e2]),
        ([2, 0, 1], [-170.0, 80.0, 45.0], [0xc065400000000000, 0x4053ffffffffffff, 0x4046800000000000], [0xc0536c95c054dee3, 0xc04b683414872844, 0xc06620033486c658]),
        ([2, 0, 1], [95.0, -60.0, -120.0], [0x4057c00000000000, 0xc04dffffffffffff, 0xc05dffffffffffff], [0x405ab6f30bc81f6e, 0x403e742eea62b620, 0x4062167f953d43e0]),
        ([2, 0, 1], [33.0, -89.99, 12.0], [0x4040800000000000, 0xc0567f5c28f5c754, 0x4028000000000001], [0xc0567f5456afef1b, 0xc034fffff7a53520, 0x3f77e5428d3dec43]),
        ([2, 0, 1], [30.0, 90.0, 20.0], [0x4048ffffffffffff, 0x4056800000000000, 0x0000000000000000], [0x4056800000000000, 0x4049000000000000, 0x3ce894ae64894e53]),
        ([2, 0, 1], [-40.0, -90.0, 70.0], [0xc05b800000000000, 0xc056800000000000, 0x0000000000000000], [0x4056800000000000, 0x4051800000000000, 0xc066800000000000]),
        ([2, 0, 1], [0.0, 90.0, 0.0], [0x0000000000000000, 0x4056800000000000, 0x0000000000000000], [0x4056800000000000, 0x0000000000000000, 0x8000000000000000]),
        ([2, 0, 1], [123.4, 89.9999999, -56.7], [0x405ed9999999999a, 0x4056800000000000, 0xc04c59999999999a], [0x40567fffff6af68e, 0x4050acccccccccce, 0x3e8c540c99efc636]),
        ([2, 1, 0], [10.0, 20.0, 30.0], [0x4024000000000000, 0x4034000000000000, 0x403dffffffffffff], [0x4038f1d05fcea7d8, 0x403a2a6f68e291be, 0x4024f33832885fe4]),
        ([2, 1, 0], [-170.0, 80.0, 45.0], [0xc065400000000000, 0x4053ffffffffffff, 0x4046800000000000], [0xc054575f1a791f4a, 0xc04190b6e6e78808, 0xc0663c629cc41887]),
        ([2, 1, 0], [95.0, -60.0, -120.0], [0x4057c00000000000, 0xc04dffffffffffff, 0xc05dffffffffffff], [0xc05a610cd2441786, 0xc034d905f4424691, 0x40401a9be4bbceb0]),
        ([2, 1, 0], [33.0, -89.99, 12.0], [0x4040800000000000, 0xc0567f5c28f5c754, 0x4028000000000001], [0xc0567f1d5bca56d3, 0x40467ffffa7c1865, 0x3f7f8c823fc2af0a]),
        ([2, 1, 0], [30.0, 90.0, 20.0], [0x4023fffffffffffe, 0x4056800000000000, 0x0000000000000000], [0x4056800000000000, 0xc023ffffffffffff, 0x3ce00b41871f08dc]),
        ([2, 1, 0], [-40.0, -90.0, 70.0], [0x403dffffffffffff, 0xc056800000000000, 0x0000000000000000], [0xc056800000000000, 0x403dfffffffffffe, 0xbce7746812bdc95d]),
        ([2, 1, 0], [0.0, 90.0, 0.0], [0x8000000000000000, 0x4056800000000000, 0x0000000000000000], [0x4056800000000000, 0x8000000000000000, 0x0000000000000000]),
        ([2, 1, 0], [123.4, 89.9999999, -56.7], [0x405ed9999999999a, 0x4056800000000000, 0xc04c59999999999a], [0xc0567fffffc50c8d, 0x3fb9999999999b49, 0x40667fffffd32dec]),
    ];

    #[test]
    fn euler_angles_match_the_replaced_module_bit_for_bit_in_every_order() {
        for (axes, deg, same_order, other_order) in OLD_RESULTS {
            let back = to_euler(axes, &from_euler(axes, deg)).map(f64::to_bits);
            assert_eq!(back, same_order, "{axes:?} {deg:?}");
            let made = from_euler([axes[2], axes[0], axes[1]], deg);
            assert_eq!(
                to_euler(axes, &made).map(f64::to_bits),
                other_order,
                "{axes:?} {deg:?} from another order"
            );
        }
    }

    fn close(a: &DMat3, b: &DMat3) -> bool {
        a.abs_diff_eq(*b, 1e-9)
    }

    #[test]
    fn euler_angles_round_trip_through_a_matrix_in_every_order() {
        // Near (not at) gimbal lock β loses precision to `asin`, so these stay 0.01° away.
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
    fn gimbal_lock_puts_the_whole_remaining_rotation_in_alpha() {
        for axes in ORDERS {
            for a in [[30.0, 90.0, 20.0], [-40.0, -90.0, 70.0]] {
                let m = from_euler(axes, a);
                let back = to_euler(axes, &m);
                assert_eq!(back[2], 0.0, "{axes:?}");
                assert!(close(&m, &from_euler(axes, back)), "{axes:?}");
            }
        }
    }

    #[test]
    fn a_quarter_turn_about_z_maps_x_to_y() {
        let v = axis_matrix(2, 90.0) * glam::DVec3::X;
        assert!(v.abs_diff_eq(glam::DVec3::Y, 1e-12));
    }

    #[test]
    fn matrix_and_quaternion_compose_the_same_channels_alike() {
        let channels = [
            Channel::Zrotation,
            Channel::Xposition,
            Channel::Xrotation,
            Channel::Yrotation,
        ];
        let values = [30.0, 5.0, -45.0, 120.0];
        let m = joint_matrix(&channels, values);
        let q = joint_quat(&channels, values);
        assert!(close(&m, &DMat3::from_quat(q)));
        assert!(close(&m, &from_euler([2, 0, 1], [30.0, -45.0, 120.0])));
    }
}
