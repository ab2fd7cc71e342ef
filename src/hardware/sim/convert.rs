//! The one place where nalgebra (the brain's f64 math) meets glam (rapier 0.36's f32 math).

use nalgebra::{Isometry3, Matrix3, Quaternion, Translation3, UnitQuaternion, Vector3};
use rapier3d::glamx::Quat;
use rapier3d::math::{Pose, Vector};

/// nalgebra isometry to rapier pose.
pub fn to_pose(iso: &Isometry3<f64>) -> Pose {
    let t = iso.translation.vector;
    let q = iso.rotation.quaternion();
    Pose::from_parts(
        Vector::new(t.x as f32, t.y as f32, t.z as f32),
        Quat::from_xyzw(q.i as f32, q.j as f32, q.k as f32, q.w as f32).normalize(),
    )
}

/// rapier pose to nalgebra isometry.
pub fn from_pose(p: &Pose) -> Isometry3<f64> {
    let t = p.translation;
    let r = p.rotation;
    Isometry3::from_parts(
        Translation3::new(f64::from(t.x), f64::from(t.y), f64::from(t.z)),
        UnitQuaternion::from_quaternion(Quaternion::new(
            f64::from(r.w),
            f64::from(r.x),
            f64::from(r.y),
            f64::from(r.z),
        )),
    )
}

/// nalgebra vector to rapier vector.
pub fn to_vector(v: &Vector3<f64>) -> Vector {
    Vector::new(v.x as f32, v.y as f32, v.z as f32)
}

/// nalgebra matrix to glam matrix.
pub fn to_mat3(m: &Matrix3<f64>) -> rapier3d::glamx::Mat3 {
    // glam is column-major; nalgebra's as_slice is column-major too.
    let s = m.as_slice();
    let mut a = [0f32; 9];
    for (o, v) in a.iter_mut().zip(s) {
        *o = *v as f32;
    }
    rapier3d::glamx::Mat3::from_cols_array(&a)
}
