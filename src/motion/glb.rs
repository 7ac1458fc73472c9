//! [`Motion`] → glTF 2.0 binary (`.glb`): the skeleton as nodes, a skin, a mannequin mesh
//! generated from the skeleton, and one animation with a key per frame.
//!
//! Written for any skeleton. Lengths become metres and the up axis +Y (the [`BodySpace`] says
//! what the file uses), which are glTF's conventions. Node i is skeleton node i: every joint a
//! node named as in the skeleton, its translation the joint's offset and its rest rotation the
//! identity — the bind pose is the skeleton's zero pose, so on the standard rig (T-pose bind) a
//! viewer shows a T-pose before playing; every end site a leaf node ([`super::rig::end_site_name`]
//! names it). The skin lists the joints, end sites excluded; its inverse bind matrices are those
//! of that pose.
//!
//! The mannequin is one tapered capsule per bone (joint → child joint or end site), weighted
//! wholly to the bone's joint; capsules overlap at the joints, so bending opens no gaps. It
//! exists so that any viewer shows a body: made here, so licence-free; one grey material,
//! normals, no texture.
//!
//! The animation holds, for every joint with rotation channels, a rotation channel (unit
//! quaternions, sign-continuous so that interpolation takes the short way), and for every joint
//! with position channels (the root) a translation channel. Key k is at time k / fps, as BVH
//! frame k. `extras` (the Schedule, in the pipeline) is stored as `asset.extras`.
//!
//! The output is deterministic: the same motion and extras give the same bytes.

use std::borrow::Cow;

use glam::{DMat3, DQuat, DVec3, Mat4};
use gltf::json;
use json::validation::{Checked::Valid, USize64};

use super::fk::local_transform;
use super::{BodySpace, Motion};

/// The GLB container's lengths are 32-bit.
const MAX_GLB_BYTES: u64 = u32::MAX as u64;

/// Sides of every capsule's cross-section.
const CAPSULE_SIDES: usize = 10;
/// Rings of each hemispherical end cap, its equator included.
const CAP_RINGS: usize = 3;
/// Bones shorter than this (m) get no capsule: a joint placed on its parent has no bone to show.
const MIN_BONE_M: f64 = 0.001;

/// Why a motion could not be written as GLB.
#[derive(Debug, thiserror::Error)]
pub enum GlbError {
    /// The binary chunk would exceed the 4 GiB the container can address.
    #[error(
        "the animation needs {bytes} bytes of binary data, more than a GLB file can hold \
         (4 GiB); ask for fewer frames per second or shorter audio"
    )]
    TooLarge {
        /// Bytes needed.
        bytes: u64,
    },
    /// The extras could not be serialised.
    #[error("the asset extras cannot be serialised: {0}")]
    Extras(#[from] serde_json::Error),
    /// The container could not be assembled.
    #[error("the GLB container cannot be written: {0}")]
    Container(String),
}

/// Writes `motion` (in the unit and axes of `space`) as a GLB file, with `extras` serialised into
/// `asset.extras`.
///
/// # Errors
/// [`GlbError`] when the result would not fit the container or `extras` fails to serialise.
pub fn write(
    motion: &Motion,
    space: &BodySpace,
    extras: &impl serde::Serialize,
) -> Result<Vec<u8>, GlbError> {
    let axes = Axes::new(space);
    let skeleton = motion.skeleton();
    // Node i of the document is node i of the skeleton; the skin lists the joints (end sites are
    // leaf nodes without a place in the skin), and a vertex's JOINTS_0 index into that list.
    let joints: Vec<usize> = (0..skeleton.len())
        .filter(|&i| !skeleton.joints()[i].end_site)
        .collect();
    let mut skin_index = vec![u16::MAX; skeleton.len()];
    for (k, &j) in joints.iter().enumerate() {
        skin_index[j] = k as u16;
    }
    let bytes = animation_bytes(motion);
    if bytes > MAX_GLB_BYTES {
        return Err(GlbError::TooLarge { bytes });
    }

    // Bind pose: offsets only, identity rotations, so world positions are sums of offsets.
    let mut bind_m = vec![DVec3::ZERO; skeleton.len()];
    for (i, joint) in skeleton.joints().iter().enumerate() {
        let offset = axes.position(DVec3::from_array(joint.offset));
        bind_m[i] = joint.parent.map_or(offset, |p| bind_m[p] + offset);
    }

    let mut doc = Document::default();
    let mesh = mannequin(motion, &bind_m, &skin_index);
    let skin_joints: Vec<json::Index<json::Node>> =
        joints.iter().map(|&j| json::Index::new(j as u32)).collect();

    for (i, joint) in skeleton.joints().iter().enumerate() {
        let children: Vec<json::Index<json::Node>> = skeleton
            .children(i)
            .map(|c| json::Index::new(c as u32))
            .collect();
        let translation = axes
            .position(DVec3::from_array(joint.offset))
            .as_vec3()
            .to_array();
        let name = match (&joint.parent, joint.name.is_empty()) {
            (Some(p), true) => super::rig::end_site_name(&skeleton.joints()[*p].name),
            _ => joint.name.clone(),
        };
        doc.root.nodes.push(json::Node {
            name: Some(name),
            translation: (translation != [0.0; 3]).then_some(translation),
            children: (!children.is_empty()).then_some(children),
            ..Default::default()
        });
    }

    // The mesh node sits beside the skeleton, untransformed, as glTF wants of skinned meshes.
    let inverse_bind: Vec<f32> = joints
        .iter()
        .flat_map(|&j| Mat4::from_translation(-bind_m[j].as_vec3()).to_cols_array())
        .collect();
    let inverse_bind = doc.accessor(
        View::Plain,
        bytemuck::cast_slice(&inverse_bind),
        joints.len(),
        json::accessor::Type::Mat4,
        json::accessor::ComponentType::F32,
        None,
    );
    let skin = doc.root.push(json::Skin {
        extensions: None,
        extras: None,
        inverse_bind_matrices: Some(inverse_bind),
        joints: skin_joints,
        name: Some("skeleton".into()),
        skeleton: Some(json::Index::new(0)),
    });
    let primitive = doc.primitive(&mesh);
    let mesh_index = doc.root.push(json::Mesh {
        extensions: None,
        extras: None,
        name: Some("mannequin".into()),
        primitives: vec![primitive],
        weights: None,
    });
    let mesh_node = doc.root.push(json::Node {
        name: Some("mannequin".into()),
        mesh: Some(mesh_index),
        skin: Some(skin),
        ..Default::default()
    });

    if motion.frames() > 0 {
        let animation = doc.animation(motion, &axes, &joints);
        doc.root.push(animation);
    }

    let scene = doc.root.push(json::Scene {
        extensions: None,
        extras: None,
        name: Some("expressgesture".into()),
        nodes: vec![json::Index::new(0), mesh_node],
    });
    doc.root.scene = Some(scene);
    doc.root.asset.generator = Some(concat!("ExpressGesture ", env!("CARGO_PKG_VERSION")).into());
    doc.root.asset.extras = Some(json::extras::RawValue::from_string(serde_json::to_string(
        extras,
    )?)?);
    doc.finish()
}

/// Bytes of animation keys `motion` needs (times, quaternions, translations), known before any
/// is made so that an impossible request fails before it allocates.
fn animation_bytes(motion: &Motion) -> u64 {
    let per_frame: u64 = motion
        .skeleton()
        .joints()
        .iter()
        .map(|j| {
            let rotates = j.channels.iter().any(|c| c.is_rotation());
            let moves = j.channels.iter().any(|c| !c.is_rotation());
            16 * u64::from(rotates) + 12 * u64::from(moves)
        })
        .sum();
    (per_frame + 4) * motion.frames() as u64
}

/// Lengths to metres, the file's up axis to +Y.
struct Axes {
    metres: f64,
    /// The proper rotation taking the file's axes to glTF's.
    to_gltf: DMat3,
}

impl Axes {
    fn new(space: &BodySpace) -> Self {
        let up = space.up;
        Self {
            metres: space.unit.metres(),
            to_gltf: DMat3::from_cols(
                up.to_y_up(DVec3::X),
                up.to_y_up(DVec3::Y),
                up.to_y_up(DVec3::Z),
            ),
        }
    }

    fn position(&self, p: DVec3) -> DVec3 {
        self.to_gltf * p * self.metres
    }

    /// A rotation of the file's space expressed in glTF's: C R Cᵀ.
    fn rotation(&self, r: &DMat3) -> DQuat {
        DQuat::from_mat3(&(self.to_gltf * *r * self.to_gltf.transpose())).normalize()
    }
}

/// The mannequin's vertices and triangles.
#[derive(Debug, Default)]
struct MeshData {
    positions: Vec<[f32; 3]>,
    normals: Vec<[f32; 3]>,
    joints: Vec<[u16; 4]>,
    indices: Vec<u32>,
}

/// One capsule per bone, sized from the body's size H so that any skeleton looks like a body:
/// the torso (bones of joints with at least half the skeleton below them, pelvis included) is
/// 0.055 H thick, a limb bone 0.16 of its length (at most 0.035 H), and a long last bone (the
/// head, to its end site) 0.4 of its length.
fn mannequin(motion: &Motion, bind_m: &[DVec3], skin_index: &[u16]) -> MeshData {
    let skeleton = motion.skeleton();
    let mut below = vec![0usize; skeleton.len()];
    for (i, joint) in skeleton.joints().iter().enumerate().rev() {
        if let Some(p) = joint.parent
            && !joint.end_site
        {
            below[p] += below[i] + 1;
        }
    }
    let joint_count = skeleton.joint_count();
    // The body's size: the largest extent of the bind pose (its height on a standing rig; a
    // skeleton whose bind pose lies folded, or a tiny one, gets an adult's).
    let (lo, hi) = bind_m.iter().fold(
        (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY)),
        |(lo, hi), p| (lo.min(*p), hi.max(*p)),
    );
    let extent_m = (hi - lo).max_element();
    let height_m = if extent_m > 0.5 { extent_m } else { 1.75 };
    let mut mesh = MeshData::default();
    for (c, child) in skeleton.joints().iter().enumerate() {
        let Some(p) = child.parent else { continue };
        let (start, end) = (bind_m[p], bind_m[c]);
        let length = start.distance(end);
        if length < MIN_BONE_M {
            continue;
        }
        let radius = if 2 * (below[p] + 1) >= joint_count {
            0.055 * height_m
        } else if child.end_site && length > 0.1 * height_m {
            0.4 * length
        } else {
            (0.16 * length).min(0.035 * height_m).max(0.006)
        };
        capsule(&mut mesh, start, end, radius, 0.8 * radius, skin_index[p]);
    }
    mesh
}

/// Appends a capsule from `start` (radius `r0`) to `end` (radius `r1`), weighted to `joint`.
fn capsule(mesh: &mut MeshData, start: DVec3, end: DVec3, r0: f64, r1: f64, joint: u16) {
    let axis = (end - start).normalize();
    let (u, v) = axis.any_orthonormal_pair();
    let first = mesh.positions.len() as u32;
    let mut push = |p: DVec3, n: DVec3| {
        mesh.positions.push(p.as_vec3().to_array());
        mesh.normals.push(n.normalize().as_vec3().to_array());
        mesh.joints.push([joint, 0, 0, 0]);
    };
    // Rings from the start pole to the end pole: (centre, radius, axial part of the normal).
    let quarter = std::f64::consts::FRAC_PI_2;
    let mut rings = Vec::with_capacity(2 * CAP_RINGS);
    for k in 1..=CAP_RINGS {
        let phi = quarter * (1.0 - k as f64 / CAP_RINGS as f64);
        rings.push((start - axis * r0 * phi.sin(), r0 * phi.cos(), -phi.sin()));
    }
    for k in 0..CAP_RINGS {
        let phi = quarter * k as f64 / CAP_RINGS as f64;
        rings.push((end + axis * r1 * phi.sin(), r1 * phi.cos(), phi.sin()));
    }
    push(start - axis * r0, -axis);
    for &(centre, radius, axial) in &rings {
        let radial_part = (1.0 - axial * axial).max(0.0).sqrt();
        for s in 0..CAPSULE_SIDES {
            let angle = std::f64::consts::TAU * s as f64 / CAPSULE_SIDES as f64;
            let radial = u * angle.cos() + v * angle.sin();
            push(
                centre + radial * radius,
                radial * radial_part + axis * axial,
            );
        }
    }
    push(end + axis * r1, axis);

    // Counter-clockwise seen from outside (u × v = axis, angles grow from u towards v).
    let sides = CAPSULE_SIDES as u32;
    let ring = |r: usize, s: u32| first + 1 + r as u32 * sides + s % sides;
    let last_pole = first + 1 + rings.len() as u32 * sides;
    for s in 0..sides {
        mesh.indices
            .extend_from_slice(&[first, ring(0, s + 1), ring(0, s)]);
    }
    for r in 0..rings.len() - 1 {
        for s in 0..sides {
            let (a, b, c, d) = (
                ring(r, s),
                ring(r, s + 1),
                ring(r + 1, s + 1),
                ring(r + 1, s),
            );
            mesh.indices.extend_from_slice(&[a, b, c, a, c, d]);
        }
    }
    let top = rings.len() - 1;
    for s in 0..sides {
        mesh.indices
            .extend_from_slice(&[last_pole, ring(top, s), ring(top, s + 1)]);
    }
}

/// Which kind of buffer view an accessor's bytes go to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum View {
    /// Vertex attributes.
    Vertex,
    /// Triangle indices.
    Index,
    /// Everything else (inverse bind matrices, animation keys).
    Plain,
}

/// The document under construction and its binary chunk.
#[derive(Default)]
struct Document {
    root: json::Root,
    bin: Vec<u8>,
}

impl Document {
    /// Appends `bytes` as one buffer view (4-byte aligned) and an accessor over it.
    fn accessor(
        &mut self,
        view: View,
        bytes: &[u8],
        count: usize,
        type_: json::accessor::Type,
        component: json::accessor::ComponentType,
        bounds: Option<(Vec<f32>, Vec<f32>)>,
    ) -> json::Index<json::Accessor> {
        let offset = self.bin.len();
        self.bin.extend_from_slice(bytes);
        self.bin.resize(self.bin.len().next_multiple_of(4), 0);
        let target = match view {
            View::Vertex => Some(Valid(json::buffer::Target::ArrayBuffer)),
            View::Index => Some(Valid(json::buffer::Target::ElementArrayBuffer)),
            View::Plain => None,
        };
        let buffer_view = self.root.push(json::buffer::View {
            buffer: json::Index::new(0),
            byte_length: USize64(bytes.len() as u64),
            byte_offset: Some(USize64(offset as u64)),
            byte_stride: None,
            name: None,
            target,
            extensions: None,
            extras: None,
        });
        let (min, max) = match bounds {
            Some((lo, hi)) => (Some(json::Value::from(lo)), Some(json::Value::from(hi))),
            None => (None, None),
        };
        self.root.push(json::Accessor {
            buffer_view: Some(buffer_view),
            byte_offset: None,
            count: USize64(count as u64),
            component_type: Valid(json::accessor::GenericComponentType(component)),
            extensions: None,
            extras: None,
            type_: Valid(type_),
            min,
            max,
            name: None,
            normalized: false,
            sparse: None,
        })
    }

    fn primitive(&mut self, mesh: &MeshData) -> json::mesh::Primitive {
        use json::accessor::{ComponentType, Type};
        use json::mesh::Semantic;
        let count = mesh.positions.len();
        let (mut lo, mut hi) = ([f32::INFINITY; 3], [f32::NEG_INFINITY; 3]);
        for p in &mesh.positions {
            for k in 0..3 {
                lo[k] = lo[k].min(p[k]);
                hi[k] = hi[k].max(p[k]);
            }
        }
        let positions = self.accessor(
            View::Vertex,
            bytemuck::cast_slice(&mesh.positions),
            count,
            Type::Vec3,
            ComponentType::F32,
            Some((lo.to_vec(), hi.to_vec())),
        );
        let normals = self.accessor(
            View::Vertex,
            bytemuck::cast_slice(&mesh.normals),
            count,
            Type::Vec3,
            ComponentType::F32,
            None,
        );
        let joints = self.accessor(
            View::Vertex,
            bytemuck::cast_slice(&mesh.joints),
            count,
            Type::Vec4,
            ComponentType::U16,
            None,
        );
        let weights: Vec<[f32; 4]> = vec![[1.0, 0.0, 0.0, 0.0]; count];
        let weights = self.accessor(
            View::Vertex,
            bytemuck::cast_slice(&weights),
            count,
            Type::Vec4,
            ComponentType::F32,
            None,
        );
        // 16-bit indices whenever the vertices allow (what every engine takes fastest).
        let indices = if count <= usize::from(u16::MAX) {
            let short: Vec<u16> = mesh.indices.iter().map(|&i| i as u16).collect();
            self.accessor(
                View::Index,
                bytemuck::cast_slice(&short),
                short.len(),
                Type::Scalar,
                ComponentType::U16,
                None,
            )
        } else {
            self.accessor(
                View::Index,
                bytemuck::cast_slice(&mesh.indices),
                mesh.indices.len(),
                Type::Scalar,
                ComponentType::U32,
                None,
            )
        };
        let material = self.root.push(json::Material {
            name: Some("mannequin".into()),
            pbr_metallic_roughness: json::material::PbrMetallicRoughness {
                base_color_factor: json::material::PbrBaseColorFactor([0.62, 0.64, 0.68, 1.0]),
                metallic_factor: json::material::StrengthFactor(0.0),
                roughness_factor: json::material::StrengthFactor(0.7),
                ..Default::default()
            },
            ..Default::default()
        });
        json::mesh::Primitive {
            attributes: [
                (Valid(Semantic::Positions), positions),
                (Valid(Semantic::Normals), normals),
                (Valid(Semantic::Joints(0)), joints),
                (Valid(Semantic::Weights(0)), weights),
            ]
            .into_iter()
            .collect(),
            extensions: None,
            extras: None,
            indices: Some(indices),
            material: Some(material),
            mode: Valid(json::mesh::Mode::Triangles),
            targets: None,
        }
    }

    /// One key per frame: a rotation channel per joint with rotation channels, a translation
    /// channel per joint with position channels.
    fn animation(&mut self, motion: &Motion, axes: &Axes, joints: &[usize]) -> json::Animation {
        use json::accessor::{ComponentType, Type};
        use json::animation::{Channel, Interpolation, Property, Sampler, Target};
        let skeleton = motion.skeleton();
        let frames = motion.frames();
        let fps = motion.fps();
        let times: Vec<f32> = (0..frames).map(|k| (k as f64 / fps) as f32).collect();
        let last = times[frames - 1];
        let input = self.accessor(
            View::Plain,
            bytemuck::cast_slice(&times),
            frames,
            Type::Scalar,
            ComponentType::F32,
            Some((vec![0.0], vec![last])),
        );
        let mut samplers = Vec::new();
        let mut channels = Vec::new();
        let mut rotations: Vec<[f32; 4]> = Vec::with_capacity(frames);
        let mut translations: Vec<[f32; 3]> = Vec::with_capacity(frames);
        for &node in joints {
            let joint = &skeleton.joints()[node];
            let first = skeleton.first_channel(node);
            let rotates = joint.channels.iter().any(|c| c.is_rotation());
            let moves = joint.channels.iter().any(|c| !c.is_rotation());
            rotations.clear();
            translations.clear();
            let mut previous = DQuat::IDENTITY;
            for f in 0..frames {
                let values = &motion.frame(f)[first..first + joint.channels.len()];
                let (r, t) = local_transform(joint, values);
                if rotates {
                    let mut q = axes.rotation(&r);
                    // q and −q are the same rotation; keep neighbours on one side.
                    if q.dot(previous) < 0.0 {
                        q = -q;
                    }
                    previous = q;
                    rotations.push(q.as_quat().normalize().to_array());
                }
                if moves {
                    translations.push(axes.position(t).as_vec3().to_array());
                }
            }
            let mut channel = |doc: &mut Document, bytes: &[u8], type_, path| {
                let output =
                    doc.accessor(View::Plain, bytes, frames, type_, ComponentType::F32, None);
                channels.push(Channel {
                    sampler: json::Index::new(samplers.len() as u32),
                    target: Target {
                        extensions: None,
                        extras: None,
                        node: json::Index::new(node as u32),
                        path: Valid(path),
                    },
                    extensions: None,
                    extras: None,
                });
                samplers.push(Sampler {
                    extensions: None,
                    extras: None,
                    input,
                    interpolation: Valid(Interpolation::Linear),
                    output,
                });
            };
            if rotates {
                channel(
                    self,
                    bytemuck::cast_slice(&rotations),
                    Type::Vec4,
                    Property::Rotation,
                );
            }
            if moves {
                channel(
                    self,
                    bytemuck::cast_slice(&translations),
                    Type::Vec3,
                    Property::Translation,
                );
            }
        }
        json::Animation {
            extensions: None,
            extras: None,
            channels,
            name: Some("gestures".into()),
            samplers,
        }
    }

    /// The buffer, then the container.
    fn finish(mut self) -> Result<Vec<u8>, GlbError> {
        let bytes = self.bin.len() as u64;
        self.root.push(json::Buffer {
            byte_length: USize64(bytes),
            name: None,
            uri: None,
            extensions: None,
            extras: None,
        });
        let json = self
            .root
            .to_vec()
            .map_err(|e| GlbError::Container(e.to_string()))?;
        // Header and two chunk headers, each chunk padded to 4 bytes.
        let total = 12 + 8 + (json.len() as u64).next_multiple_of(4) + 8 + bytes;
        if total > MAX_GLB_BYTES {
            return Err(GlbError::TooLarge { bytes: total });
        }
        let glb = gltf::binary::Glb {
            header: gltf::binary::Header {
                magic: *b"glTF",
                version: 2,
                // `to_vec` computes the length itself.
                length: 0,
            },
            json: Cow::Owned(json),
            bin: Some(Cow::Owned(self.bin)),
        };
        glb.to_vec().map_err(|e| GlbError::Container(e.to_string()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::motion::{Unit, UpAxis, bvh};

    /// Hips (root, 6 channels) with a spine and one arm of two bones, in centimetres.
    const ARM: &str = "HIERARCHY\nROOT Hips\n{\nOFFSET 0 0 0\nCHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\nJOINT Spine\n{\nOFFSET 0 20 0\nCHANNELS 3 Zrotation Xrotation Yrotation\nJOINT LeftArm\n{\nOFFSET 15 30 0\nCHANNELS 3 Zrotation Xrotation Yrotation\nJOINT LeftForeArm\n{\nOFFSET 28 0 0\nCHANNELS 3 Zrotation Xrotation Yrotation\nEnd Site\n{\nOFFSET 25 0 0\n}\n}\n}\n}\n}\nMOTION\nFrames: 3\nFrame Time: 0.04\n0 95 0 0 0 0 0 0 0 0 0 0 0 0 0\n1 95 2 10 0 0 5 0 0 -40 0 0 0 30 0\n2 96 4 20 0 0 10 0 0 -80 0 0 0 60 0\n";

    fn centimetres() -> BodySpace {
        BodySpace {
            unit: Unit::Cm,
            unit_detected: false,
            up: UpAxis::Y,
        }
    }

    fn arm() -> Motion {
        bvh::parse(ARM.as_bytes()).unwrap()
    }

    fn written(m: &Motion, space: &BodySpace) -> (gltf::Gltf, Vec<u8>) {
        let bytes = write(m, space, &serde_json::json!({"schema": "test"})).unwrap();
        (gltf::Gltf::from_slice(&bytes).unwrap(), bytes)
    }

    /// Global transforms of the document's nodes at animation time `k / fps`, from the
    /// animation's keys (which is what a viewer plays).
    fn posed(doc: &gltf::Gltf, bin: &[u8], key: usize) -> Vec<Mat4> {
        let nodes: Vec<gltf::Node> = doc.nodes().collect();
        let mut local: Vec<(glam::Vec3, glam::Quat)> = nodes
            .iter()
            .map(|n| {
                let (t, r, _) = n.transform().decomposed();
                (glam::Vec3::from(t), glam::Quat::from_array(r))
            })
            .collect();
        let animation = doc.animations().next().unwrap();
        for channel in animation.channels() {
            let reader = channel.reader(|_| Some(bin));
            let node = channel.target().node().index();
            match reader.read_outputs().unwrap() {
                gltf::animation::util::ReadOutputs::Rotations(r) => {
                    local[node].1 = glam::Quat::from_array(r.into_f32().nth(key).unwrap());
                }
                gltf::animation::util::ReadOutputs::Translations(t) => {
                    local[node].0 = glam::Vec3::from(t.into_iter().nth(key).unwrap());
                }
                _ => panic!("unexpected channel"),
            }
        }
        let mut global = vec![Mat4::IDENTITY; nodes.len()];
        let mut parent = vec![None; nodes.len()];
        for n in &nodes {
            for c in n.children() {
                parent[c.index()] = Some(n.index());
            }
        }
        // Parents precede children in the writer's node order.
        for i in 0..nodes.len() {
            let m = Mat4::from_rotation_translation(local[i].1, local[i].0);
            global[i] = parent[i].map_or(m, |p| global[p] * m);
        }
        global
    }

    #[test]
    fn every_joint_is_a_named_node_and_in_the_skin_end_sites_are_leaves() {
        let m = arm();
        let (doc, _) = written(&m, &centimetres());
        let names: Vec<&str> = doc.nodes().filter_map(|n| n.name()).collect();
        assert_eq!(
            names,
            [
                "Hips",
                "Spine",
                "LeftArm",
                "LeftForeArm",
                "LeftForeArm_End",
                "mannequin"
            ]
        );
        let skin = doc.skins().next().unwrap();
        assert_eq!(skin.joints().count(), 4);
        assert_eq!(skin.skeleton().unwrap().index(), 0);
        let spine = doc.nodes().nth(1).unwrap();
        let (t, r, _) = spine.transform().decomposed();
        assert_eq!(t, [0.0, 0.2, 0.0], "centimetres become metres");
        assert_eq!(r, [0.0, 0.0, 0.0, 1.0], "the rest rotation is the identity");
    }

    #[test]
    fn the_animation_has_one_key_per_frame_at_k_over_fps_and_the_same_pose_as_the_bvh() {
        let m = arm();
        let (doc, bytes) = written(&m, &centimetres());
        let glb = gltf::binary::Glb::from_slice(&bytes).unwrap();
        let bin = glb.bin.unwrap();
        let animation = doc.animations().next().unwrap();
        let channel = animation.channels().next().unwrap();
        let times: Vec<f32> = channel
            .reader(|_| Some(&bin))
            .read_inputs()
            .unwrap()
            .collect();
        assert_eq!(times, [0.0, 0.04, 0.08]);
        // 4 rotating joints + the root's translation.
        assert_eq!(animation.channels().count(), 5);
        let mut fk = crate::motion::fk::ForwardKinematics::new(m.skeleton());
        for key in 0..3 {
            let global = posed(&doc, &bin, key);
            let expected = fk.pose(m.skeleton(), m.frame(key)).to_vec();
            for (node, joint) in [0usize, 1, 2, 3].into_iter().zip([0usize, 1, 2, 3]) {
                let got = global[node].w_axis.truncate();
                let want = (expected[joint] * 0.01).as_vec3();
                assert!(
                    got.distance(want) < 1e-5,
                    "frame {key} joint {joint}: {got} vs {want}"
                );
            }
        }
    }

    #[test]
    fn the_inverse_bind_matrices_undo_the_bind_pose_and_the_mesh_is_skinned() {
        let m = arm();
        let (doc, bytes) = written(&m, &centimetres());
        let bin = gltf::binary::Glb::from_slice(&bytes).unwrap().bin.unwrap();
        let skin = doc.skins().next().unwrap();
        let ibm: Vec<Mat4> = skin
            .reader(|_| Some(&bin))
            .read_inverse_bind_matrices()
            .unwrap()
            .map(|c| Mat4::from_cols_array_2d(&c))
            .collect();
        let bind = posed(&doc, &bin, 0);
        // Frame 0 keeps every rotation at zero; only the root is lifted by its position channels.
        let lift = Mat4::from_translation(glam::Vec3::new(0.0, 0.95, 0.0));
        for (j, inverse) in ibm.iter().enumerate() {
            let product = lift.inverse() * bind[j] * *inverse;
            assert!(
                product.abs_diff_eq(Mat4::IDENTITY, 1e-5),
                "joint {j}: {product}"
            );
        }
        let mesh_node = doc.nodes().find(|n| n.mesh().is_some()).unwrap();
        assert!(mesh_node.skin().is_some());
        let primitive = mesh_node.mesh().unwrap().primitives().next().unwrap();
        let reader = primitive.reader(|_| Some(&bin));
        let joints: Vec<[u16; 4]> = reader.read_joints(0).unwrap().into_u16().collect();
        let positions: Vec<[f32; 3]> = reader.read_positions().unwrap().collect();
        assert_eq!(joints.len(), positions.len());
        assert!(joints.iter().all(|j| usize::from(j[0]) < 4));
        // One capsule per bone: hips→spine, spine→arm, arm→forearm, forearm→end site.
        let per_capsule = 2 + 2 * CAP_RINGS * CAPSULE_SIDES;
        assert_eq!(positions.len(), 4 * per_capsule);
        assert!(reader.read_normals().is_some());
    }

    #[test]
    fn the_standard_rig_keeps_its_52_joints_and_mixamo_end_site_names() {
        let m = crate::motion::rig::t_pose(1.0 / 30.0);
        let (doc, _) = written(&m, &centimetres());
        let skin = doc.skins().next().unwrap();
        assert_eq!(skin.joints().count(), crate::motion::rig::JOINT_COUNT);
        let names: Vec<&str> = doc.nodes().filter_map(|n| n.name()).collect();
        for leaf in ["HeadTop_End", "LeftHandIndex4", "RightToe_End"] {
            assert!(names.contains(&leaf), "{leaf} in {names:?}");
        }
        assert_eq!(
            doc.nodes().count(),
            crate::motion::rig::JOINT_COUNT + crate::motion::rig::END_SITE_COUNT + 1
        );
    }

    #[test]
    fn a_tiny_or_folded_skeleton_still_gets_a_mannequin() {
        // In millimetres the arm is 7 cm across: sized as an adult's body, not refused.
        let space = BodySpace {
            unit: Unit::Mm,
            ..centimetres()
        };
        let (doc, _) = written(&arm(), &space);
        assert_eq!(doc.meshes().count(), 1);
    }

    #[test]
    fn z_up_files_become_y_up() {
        let z_up = ARM
            .replace("OFFSET 0 20 0", "OFFSET 0 0 20")
            .replace("OFFSET 15 30 0", "OFFSET 15 0 30");
        let m = bvh::parse(z_up.as_bytes()).unwrap();
        let space = BodySpace {
            up: UpAxis::Z,
            ..centimetres()
        };
        let (doc, _) = written(&m, &space);
        let (t, _, _) = doc.nodes().nth(2).unwrap().transform().decomposed();
        assert!((t[1] - 0.3).abs() < 1e-6 && t[2].abs() < 1e-6, "{t:?}");
    }

    #[test]
    fn the_extras_are_the_assets_and_the_bytes_are_deterministic() {
        let m = arm();
        let (doc, a) = written(&m, &centimetres());
        let extras = doc.document.as_json().asset.extras.as_ref().unwrap();
        assert_eq!(extras.get(), r#"{"schema":"test"}"#);
        let (_, b) = written(&m, &centimetres());
        assert_eq!(a, b);
    }
}
