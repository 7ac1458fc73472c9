//! A look at an animation without a 3D tool: a contact sheet (the body at each stroke's middle,
//! front and side, over a wrist-speed timeline with the Schedule's phases and labels) and the
//! motion statistics issue 14 measures (hands above the head or a shoulder, wrist speed, the
//! strokes' hands, pace, variety, overlaps and how far the matches sit from the predictions).
//!
//! Data flow: BVH + (optionally) its Schedule JSON → [`Animation`] (every node in the body frame
//! of `docs/architecture.md` §1, per frame) + [`Strokes`] → [`sheet::draw_png`] and
//! [`stats::MotionStats`]. Without a Schedule the strokes are the ones `segment` finds
//! ([`crate::segment::auto_strokes`]). Nothing but the command line depends on this module.
//!
//! The Schedule is read leniently: only the fields drawn or counted are read, unknown fields are
//! ignored, and `match.label` is used when present (else the match's hand and gesture id), so
//! Schedules from older and newer builds both load.

pub mod sheet;
pub mod stats;

use std::collections::BTreeMap;

use glam::DVec3;
use serde::Deserialize;

use crate::motion::fk::ForwardKinematics;
use crate::motion::{self, BodySpace, Hand, JointMap, JointRoles, Motion};
use crate::segment::{self, AutoStrokeSettings};

pub use sheet::{SheetSize, draw_png};
pub use stats::MotionStats;

/// Why a preview cannot be made from the given files.
#[derive(Debug, thiserror::Error)]
pub enum PreviewError {
    /// The animation is not a readable BVH.
    #[error(transparent)]
    Bvh(#[from] motion::bvh::BvhError),
    /// The BVH's layout cannot be converted to the output layout.
    #[error(transparent)]
    Layout(#[from] motion::layout::LayoutError),
    /// The skeleton lacks the joints a body frame needs.
    #[error(transparent)]
    Roles(#[from] motion::RoleError),
    /// The skeleton's unit cannot be detected.
    #[error(transparent)]
    Unit(#[from] motion::UnitError),
    /// The animation has no frames.
    #[error("the animation has no frames; expected at least one")]
    NoFrames,
    /// The Schedule is not the JSON `generate --schedule` writes.
    #[error(
        "the schedule is not a Schedule JSON (schema expressgesture.schedule/N, as `generate \
         --schedule` writes): {0}"
    )]
    Schedule(String),
    /// The Schedule was made for another animation.
    #[error("the schedule does not fit the animation ({0}); was it written with this BVH?")]
    DoesNotFit(String),
    /// The sheet's size is out of range.
    #[error("sheet size {width}×{height}: expected each side from {min} to {max} pixels")]
    Size {
        /// Asked width.
        width: u32,
        /// Asked height.
        height: u32,
        /// Smallest side.
        min: u32,
        /// Largest side.
        max: u32,
    },
    /// Drawing or encoding failed (a bug, not the input's fault).
    #[error("drawing the sheet failed: {0}")]
    Draw(String),
}

/// A phase span, seconds.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
pub struct Span {
    /// Start, s.
    pub start_s: f64,
    /// End, s.
    pub end_s: f64,
}

/// The part of a Schedule JSON (`docs/architecture.md` §5) the preview reads.
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct ScheduleView {
    /// `expressgesture.schedule/N`.
    pub schema: String,
    /// The audio's duration.
    pub audio: Option<AudioView>,
    /// The animation's frame rate.
    pub fps: f64,
    /// The parameters the database knows.
    pub database: Option<DatabaseView>,
    /// The gestures in time order.
    pub gestures: Vec<GestureView>,
}

/// `audio` of a Schedule.
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct AudioView {
    /// Duration of the audio, s.
    pub duration_s: f64,
}

/// `database` of a Schedule.
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct DatabaseView {
    /// The parameters the database knows (the real fields of `predicted` and `match.normalized`).
    #[serde(default)]
    pub parameters: Vec<String>,
}

/// One gesture of a Schedule.
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct GestureView {
    /// The movement into the stroke.
    pub preparation: Option<Span>,
    /// The stroke.
    pub stroke: Span,
    /// The movement back to rest.
    pub retraction: Option<Span>,
    /// The normalised values searched for.
    #[serde(default)]
    pub predicted: BTreeMap<String, f64>,
    /// The stroke chosen.
    #[serde(rename = "match")]
    pub matched: MatchView,
}

/// `match` of a scheduled gesture.
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct MatchView {
    /// Row of the stroke in the database.
    pub gesture_id: u32,
    /// The active hand.
    pub hand: Hand,
    /// The stroke's label, when the database has labels.
    pub label: Option<String>,
    /// The stroke's normalised parameters.
    #[serde(default)]
    pub normalized: BTreeMap<String, f64>,
}

impl ScheduleView {
    /// Reads a Schedule JSON.
    ///
    /// # Errors
    /// [`PreviewError::Schedule`] naming what is missing or malformed (serde's line and column).
    pub fn from_json(bytes: &[u8]) -> Result<Self, PreviewError> {
        let view: ScheduleView =
            serde_json::from_slice(bytes).map_err(|e| PreviewError::Schedule(e.to_string()))?;
        if !view.schema.starts_with("expressgesture.schedule/") {
            return Err(PreviewError::Schedule(format!(
                "schema is {:?}",
                view.schema
            )));
        }
        Ok(view)
    }
}

/// One stroke to draw and count: its phases and the words written beside it.
#[derive(Debug, Clone, PartialEq)]
pub struct StrokeMark {
    /// The preparation, when there is one.
    pub preparation: Option<Span>,
    /// The stroke.
    pub stroke: Span,
    /// The retraction, when there is one.
    pub retraction: Option<Span>,
    /// The active hand.
    pub hand: Hand,
    /// What the sheet writes: the match's label, else its hand and gesture id.
    pub label: String,
}

impl StrokeMark {
    /// The middle of the stroke, s.
    pub fn middle_s(&self) -> f64 {
        0.5 * (self.stroke.start_s + self.stroke.end_s)
    }
}

/// The strokes of an animation: from its Schedule, or found by the segmenter.
#[derive(Debug, Clone, PartialEq)]
pub struct Strokes {
    /// In time order.
    pub marks: Vec<StrokeMark>,
    /// The Schedule they came from (`None`: found by `segment`).
    pub schedule: Option<ScheduleView>,
}

impl Strokes {
    /// The Schedule's gestures, checked against the animation: same frame rate, every phase
    /// inside the animation's frames (k / fps to (k + 1) / fps for frame k), one frame of slack.
    ///
    /// # Errors
    /// [`PreviewError::DoesNotFit`] naming the first mismatch.
    pub fn from_schedule(view: ScheduleView, animation: &Animation) -> Result<Self, PreviewError> {
        let fps = animation.fps();
        if !(view.fps.is_finite() && (view.fps - fps).abs() <= 1e-6 * fps) {
            return Err(PreviewError::DoesNotFit(format!(
                "the schedule's fps is {}, the BVH's {fps}",
                view.fps
            )));
        }
        // The BVH covers its frames' intervals, [0, frames / fps); phases may end at the audio's
        // end inside the last one, and one frame more is allowed for rounding.
        let covered_s = animation.frames() as f64 / fps;
        let end_s = covered_s + 1.0 / fps;
        let mut marks = Vec::with_capacity(view.gestures.len());
        for (i, g) in view.gestures.iter().enumerate() {
            let phases = [
                ("preparation", g.preparation),
                ("stroke", Some(g.stroke)),
                ("retraction", g.retraction),
            ];
            for (name, span) in phases {
                let Some(span) = span else { continue };
                if !(span.start_s >= 0.0 && span.start_s <= span.end_s && span.end_s <= end_s) {
                    return Err(PreviewError::DoesNotFit(format!(
                        "gesture {i}'s {name} spans {:.3}–{:.3} s, the BVH {:.3} s ({} frames at \
                         {fps} fps)",
                        span.start_s,
                        span.end_s,
                        covered_s,
                        animation.frames()
                    )));
                }
            }
            let label = match &g.matched.label {
                Some(label) => label.clone(),
                None => format!("{} #{}", g.matched.hand.as_str(), g.matched.gesture_id),
            };
            marks.push(StrokeMark {
                preparation: g.preparation,
                stroke: g.stroke,
                retraction: g.retraction,
                hand: g.matched.hand,
                label,
            });
        }
        Ok(Self {
            marks,
            schedule: Some(view),
        })
    }

    /// The strokes `segment` finds in the animation's wrists (no phases around them).
    pub fn detected(animation: &Animation) -> Self {
        let track = animation.wrist_track();
        let marks = segment::auto_strokes(&track, &AutoStrokeSettings::default())
            .into_iter()
            .map(|s| StrokeMark {
                preparation: None,
                stroke: Span {
                    start_s: s.start_s,
                    end_s: s.end_s,
                },
                retraction: None,
                hand: s.hand,
                label: s.hand.as_str().to_owned(),
            })
            .collect();
        Self {
            marks,
            schedule: None,
        }
    }
}

/// An animation posed at every frame: each node's position in the body frame (metres, Y up,
/// relative to the hips), with the joints the statistics and the drawing need.
#[derive(Debug, Clone)]
pub struct Animation {
    motion: Motion,
    roles: JointRoles,
    /// Nodes per frame.
    nodes: usize,
    /// `frames × nodes` positions, row-major.
    positions: Vec<DVec3>,
    /// The node whose height is the top of the head.
    head_top: usize,
}

impl Animation {
    /// Parses a BVH, converts it to the output layout (as `segment` and `db build` read it) and
    /// poses every frame once.
    ///
    /// # Errors
    /// A [`PreviewError`] for a malformed BVH, a skeleton without arm or hips roles, an
    /// undetectable unit, or no frames.
    pub fn from_bvh(bytes: &[u8]) -> Result<Self, PreviewError> {
        let motion = motion::layout::to_output_layout(&motion::bvh::parse(bytes)?)?;
        Self::new(motion)
    }

    /// Poses every frame of `motion`.
    ///
    /// # Errors
    /// As [`from_bvh`](Self::from_bvh), without the parsing.
    pub fn new(motion: Motion) -> Result<Self, PreviewError> {
        if motion.frames() == 0 {
            return Err(PreviewError::NoFrames);
        }
        let skeleton = motion.skeleton();
        let roles = JointMap::default().resolve(skeleton)?;
        let space = BodySpace::resolve(&motion, None, None)?;
        let nodes = skeleton.len();
        let mut fk = ForwardKinematics::new(skeleton);
        let mut positions = Vec::with_capacity(motion.frames() * nodes);
        for f in 0..motion.frames() {
            let pose = fk.pose(skeleton, motion.frame(f));
            let hips = pose[roles.hips];
            positions.extend(pose.iter().map(|&p| space.to_body(p, hips)));
        }
        let head_top = head_top(skeleton, &roles, &positions[..nodes]);
        Ok(Self {
            motion,
            roles,
            nodes,
            positions,
            head_top,
        })
    }

    /// Frames per second.
    pub fn fps(&self) -> f64 {
        self.motion.fps()
    }

    /// Number of frames.
    pub fn frames(&self) -> usize {
        self.motion.frames()
    }

    /// Time of the last frame, s (frame k is at k / fps).
    pub fn duration_s(&self) -> f64 {
        (self.frames() - 1) as f64 * self.motion.frame_time_s()
    }

    /// The skeleton.
    pub fn skeleton(&self) -> &motion::Skeleton {
        self.motion.skeleton()
    }

    /// The joint roles found.
    pub fn roles(&self) -> &JointRoles {
        &self.roles
    }

    /// Every node's body-frame position at frame `f`.
    pub fn pose(&self, f: usize) -> &[DVec3] {
        &self.positions[f * self.nodes..(f + 1) * self.nodes]
    }

    /// The frame nearest to time `t_s`, clamped to the animation.
    pub fn frame_at(&self, t_s: f64) -> usize {
        let f = (t_s * self.fps()).round();
        (f.max(0.0) as usize).min(self.frames() - 1)
    }

    /// Speed of node `wrist` (any node) from frame `f − 1` to `f` (f ≥ 1), m/s: the speed
    /// sample at time (f − ½) / fps, no smoothing (`docs/architecture.md` §1).
    pub fn wrist_speed_m_s(&self, wrist: usize, f: usize) -> f64 {
        (self.pose(f)[wrist] - self.pose(f - 1)[wrist]).length() * self.fps()
    }

    /// The node whose height counts as the top of the head.
    pub fn head_top(&self) -> usize {
        self.head_top
    }

    /// The wrists over every frame, as the segmenter reads them.
    pub fn wrist_track(&self) -> motion::WristTrack {
        let wrist = |node: usize| {
            (0..self.frames())
                .map(|f| self.pose(f)[node].to_array())
                .collect()
        };
        motion::WristTrack {
            fps: self.fps(),
            left: wrist(self.roles.left.wrist),
            right: wrist(self.roles.right.wrist),
        }
    }
}

/// The top of the head: the end site below a joint named `head` (any case, after a namespace
/// prefix, as Mixamo's `mixamorig:Head` and its `HeadTop_End`), else that joint; without one, the
/// highest node in the first frame outside both arms — what "a hand above the head" is measured
/// against.
fn head_top(skeleton: &motion::Skeleton, roles: &JointRoles, first: &[DVec3]) -> usize {
    let joints = skeleton.joints();
    let named_head = joints.iter().position(|j| {
        !j.end_site
            && j.name
                .rsplit(':')
                .next()
                .unwrap_or(&j.name)
                .eq_ignore_ascii_case("head")
    });
    if let Some(head) = named_head {
        return skeleton
            .children(head)
            .find(|&c| joints[c].end_site)
            .unwrap_or(head);
    }
    let in_arm = |node: usize| {
        [&roles.left, &roles.right].iter().any(|arm| {
            let top = arm.clavicle.unwrap_or(arm.shoulder);
            node == top || skeleton.is_descendant(node, top)
        })
    };
    (0..joints.len())
        .filter(|&n| !in_arm(n))
        .max_by(|&a, &b| first[a].y.total_cmp(&first[b].y))
        .unwrap_or(roles.hips)
}
