//! Offline: a procedural talking-gesture generator (`expressgesture db procedural`). A lexicon
//! of the gesture kinds people make while they talk (`../shared/docs/talking-gestures.md`),
//! realised on any humanoid skeleton with arm roles, written as BVH takes plus an annotation
//! CSV that `db build` turns into a database — the same path as motion capture, so every
//! stroke's parameters are *measured* from its motion by `params`, never copied from here.
//!
//! Each gesture is one excursion from rest: rest → preparation → (hold) → stroke → (hold) →
//! retraction → rest (Kendon's phases). Wrist paths are minimum-jerk segments (Flash & Hogan
//! 1985) with a skew of the speed peak, a seeded bulge (path curvature) and, for cyclic
//! gestures, rolls; beats are a short biphasic flick. How large, fast, sharp, elbows-out and
//! open-handed a gesture is comes from its [`Emphasis`]: five uniform scales around one shared
//! emphasis, so that every measured parameter spreads evenly over its range. Targets lie in McNeill's gesture space:
//! centre and centre-centre (in front of the torso, waist to chest, within the shoulders'
//! width) for most, the periphery for large ones, never above the shoulders. Arms are posed by
//! [`kinematics::Poser`] (two-bone IK with an explicit swivel, palm direction, finger curls,
//! a small coupled lean, turn and nod). Everything is drawn from one seeded ChaCha stream, so
//! the same seed and skeleton give the same bytes.
//!
//! Nothing in the online path depends on this module.

pub mod kinematics;

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

type Vec3 = [f64; 3];

fn add(a: &Vec3, b: &Vec3) -> Vec3 {
    std::array::from_fn(|k| a[k] + b[k])
}
fn sub(a: &Vec3, b: &Vec3) -> Vec3 {
    std::array::from_fn(|k| a[k] - b[k])
}
fn scale(a: &Vec3, s: f64) -> Vec3 {
    a.map(|x| x * s)
}
fn norm(a: &Vec3) -> f64 {
    a.iter().map(|x| x * x).sum::<f64>().sqrt()
}
use crate::motion::{BodySpace, JointRoles, Motion, MotionError};
use crate::params;
use crate::segment::Hand;
use glam::DVec3;
use kinematics::{ArmPose, BodyPose, PoseError, Poser};

/// The gesture kinds of the lexicon, their labels in the database.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Kind {
    /// A small, quick biphasic flick (down-up), one or both hands.
    Beat,
    /// The palm-up open hand, presenting or offering (Müller 2004).
    PalmUp,
    /// Two hands moving apart or together, showing size or contrast.
    Shaping,
    /// A lateral sweep ("all of this").
    Sweep,
    /// Pointing toward the listener or to a side, index extended.
    Deictic,
    /// Small rolls of the hand while searching for words.
    Cyclic,
}

impl Kind {
    /// Every kind, in label order.
    pub const ALL: [Kind; 6] = [
        Kind::Beat,
        Kind::PalmUp,
        Kind::Shaping,
        Kind::Sweep,
        Kind::Deictic,
        Kind::Cyclic,
    ];

    /// The label stored with the stroke.
    pub fn label(self) -> &'static str {
        match self {
            Kind::Beat => "beat",
            Kind::PalmUp => "palm_up",
            Kind::Shaping => "shaping",
            Kind::Sweep => "sweep",
            Kind::Deictic => "deictic",
            Kind::Cyclic => "cyclic",
        }
    }

    /// The range of the stroke's path length, metres on the standard rig: where the gesture's
    /// share of the emphasis scale (see [`Emphasis`]) lands for this kind.
    fn size_range_m(self) -> (f64, f64) {
        match self {
            Kind::Beat => (0.05, 0.35),
            Kind::Cyclic => (0.15, 0.6),
            Kind::Sweep => (0.2, 0.6),
            _ => (0.07, 0.5),
        }
    }

    /// How often the kind is drawn (relative), and how often it is two-handed.
    fn frequency_and_both(self) -> (f64, f64) {
        match self {
            Kind::Beat => (0.28, 0.3),
            Kind::PalmUp => (0.2, 0.35),
            Kind::Shaping => (0.12, 1.0),
            Kind::Sweep => (0.12, 0.3),
            Kind::Deictic => (0.12, 0.0),
            Kind::Cyclic => (0.16, 0.3),
        }
    }
}

/// What to generate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Settings {
    /// Strokes in all.
    pub count: usize,
    /// Seed of the one random stream.
    pub seed: u64,
    /// Strokes per BVH take.
    pub strokes_per_take: usize,
}

/// Why nothing could be generated.
#[derive(Debug, thiserror::Error)]
pub enum ProceduralError {
    /// The settings are out of range.
    #[error("{0}")]
    Settings(String),
    /// The skeleton cannot be posed.
    #[error(transparent)]
    Pose(#[from] PoseError),
    /// The rig has no frame to take the bind pose from.
    #[error("the rig BVH has no frames: expected at least one (its bind pose)")]
    NoFrames,
    /// Posing produced an invalid motion (a bug).
    #[error(transparent)]
    Motion(#[from] MotionError),
}

/// One generated stroke, as the annotation CSV lists it.
#[derive(Debug, Clone, PartialEq)]
pub struct GeneratedStroke {
    /// The take's file name.
    pub file: String,
    /// Stroke start and end, seconds (on frame boundaries).
    pub start_s: f64,
    /// End of the stroke.
    pub end_s: f64,
    /// The hand(s) the lexicon chose.
    pub hand: Hand,
    /// The kind.
    pub kind: Kind,
}

/// The generator's output: takes (file name, motion) and their strokes in order.
#[derive(Debug, Clone)]
pub struct Generated {
    /// BVH takes.
    pub takes: Vec<(String, Motion)>,
    /// Strokes, take by take, in time order.
    pub strokes: Vec<GeneratedStroke>,
}

/// The speaker name the strokes carry.
pub const SPEAKER: &str = "procedural";

/// Highest wrist speed a stroke may plan, m/s (talking wrists stay mostly below 1.5 m/s;
/// emphatic peaks reach about twice that).
pub const MAX_STROKE_PEAK_M_S: f64 = 2.4;

/// Fastest turn of the palm a stroke may plan, degrees per second: a palm-up presentation
/// turning 110° in 0.2 s peaked at 1,800°/s, a flick, where people turn the hand over gently.
pub const MAX_STROKE_PALM_DEG_S: f64 = 720.0;

/// Fastest mean speed of a preparation or retraction, m/s.
const MAX_TRANSITION_MEAN_M_S: f64 = 0.8;

/// Highest a wrist may go: this far below the shoulders, metres (for a 175 cm adult).
const CEILING_BELOW_SHOULDER_M: f64 = 0.06;

/// The arm length the gesture-space numbers below are written for (standard rig, metres).
const REFERENCE_ARM_M: f64 = 0.581;

/// Generates `settings.count` strokes on the skeleton of `rig` (its frame 0 is the bind pose).
///
/// # Errors
/// [`ProceduralError`] for bad settings or a skeleton that cannot be posed.
pub fn generate(
    rig: &Motion,
    roles: &JointRoles,
    space: &BodySpace,
    settings: &Settings,
) -> Result<Generated, ProceduralError> {
    if settings.count == 0 || settings.count > 1_000_000 {
        return Err(ProceduralError::Settings(format!(
            "--count: expected 1 to 1000000 strokes, found {}",
            settings.count
        )));
    }
    if settings.strokes_per_take == 0 || settings.strokes_per_take > 1000 {
        return Err(ProceduralError::Settings(format!(
            "strokes per take: expected 1 to 1000, found {}",
            settings.strokes_per_take
        )));
    }
    if rig.frames() == 0 {
        return Err(ProceduralError::NoFrames);
    }
    let mut poser = Poser::new(rig.skeleton(), rig.frame(0), roles, space)?;
    let scale_m = poser.arm_length_m() / REFERENCE_ARM_M;
    let space_of = GestureSpace::new(poser.shoulders(), scale_m);
    let fps = rig.fps();
    let mut rng = ChaCha8Rng::seed_from_u64(settings.seed);
    let mut out = Generated {
        takes: Vec::new(),
        strokes: Vec::new(),
    };
    let takes = settings.count.div_ceil(settings.strokes_per_take);
    for t in 0..takes {
        let file = format!("take_{t:04}.bvh");
        let in_take = settings
            .strokes_per_take
            .min(settings.count - t * settings.strokes_per_take);
        let mut timeline = Timeline::new(space_of.rest(), space_of.ceiling_m());
        timeline.hold(rng.random_range(0.3..0.5));
        for _ in 0..in_take {
            let gesture = Gesture::draw(&mut rng, &space_of, fps);
            let (start, end) = timeline.perform(&gesture, &mut rng, fps);
            out.strokes.push(GeneratedStroke {
                file: file.clone(),
                start_s: start as f64 / fps,
                end_s: end as f64 / fps,
                hand: gesture.hand,
                kind: gesture.kind,
            });
            timeline.hold(rng.random_range(0.3..0.6));
        }
        let frames = timeline.frames(fps);
        let ch = poser.channels();
        let mut values = vec![0.0; frames * ch];
        for (f, frame) in values.chunks_exact_mut(ch).enumerate() {
            poser.pose(&timeline.at(f as f64 / fps), frame);
            // Four decimals (1e-4 degrees, 1e-4 file units) keep the text short; the database
            // reads and measures exactly what the file holds.
            for v in frame.iter_mut() {
                *v = (*v * 1e4).round() / 1e4 + 0.0;
            }
        }
        out.takes.push((
            file,
            Motion::new(rig.skeleton().clone(), rig.frame_time_s(), values)?,
        ));
    }
    Ok(out)
}

/// The annotation CSV of the strokes (`file,start_s,end_s,hand,speaker,label`), which
/// `db build --strokes` reads.
pub fn strokes_csv(strokes: &[GeneratedStroke]) -> String {
    let mut csv = String::from("file,start_s,end_s,hand,speaker,label\n");
    for s in strokes {
        csv.push_str(&format!(
            "{},{:.6},{:.6},{},{SPEAKER},{}\n",
            s.file,
            s.start_s,
            s.end_s,
            s.hand.as_str(),
            s.kind.label()
        ));
    }
    csv
}

/// Minimum-jerk position profile (Flash & Hogan 1985): 10τ³ − 15τ⁴ + 6τ⁵ for τ in [0, 1].
pub fn minimum_jerk(tau: f64) -> f64 {
    let t = tau.clamp(0.0, 1.0);
    t * t * t * (10.0 + t * (-15.0 + 6.0 * t))
}

/// Time warp moving the speed peak early (`skew` > 0) or late (< 0); monotone for |skew| < 1.
fn warp(tau: f64, skew: f64) -> f64 {
    tau + skew * tau * (1.0 - tau)
}

/// McNeill's gesture space for this body, in the poser's gesture coordinates (metres from the
/// shoulders' midpoint; x outward for the arm in question, y up, z forward).
#[derive(Debug, Clone, Copy)]
struct GestureSpace {
    /// The shoulder of each arm (left, right), outward x.
    shoulders: [Vec3; 2],
    /// Body size relative to the standard rig.
    k: f64,
}

impl GestureSpace {
    fn new(shoulders: [Vec3; 2], k: f64) -> Self {
        Self { shoulders, k }
    }

    /// A point scaled from the standard rig's numbers.
    fn at(&self, x: f64, y: f64, z: f64) -> Vec3 {
        [x * self.k, y * self.k, z * self.k]
    }

    /// Arms hanging, hands beside the thighs a little forward, relaxed fingers.
    fn rest(&self) -> [ArmPose; 2] {
        std::array::from_fn(|a| {
            let s = self.shoulders[a];
            ArmPose {
                wrist: add(&s, &self.at(0.03, -0.54, 0.07)),
                swivel_deg: 10.0,
                palm_deg: 90.0,
                opening: 0.65,
                point: 0.0,
            }
        })
    }

    /// The highest a wrist may be.
    fn ceiling_m(&self) -> f64 {
        -CEILING_BELOW_SHOULDER_M * self.k
    }

    /// Keeps a wrist target in gesture space: below the ceiling, in front of the body, not far
    /// across the midline.
    fn clamp(&self, p: Vec3) -> Vec3 {
        let k = self.k;
        [
            p[0].max(-0.08 * k),
            p[1].clamp(-0.55 * k, -CEILING_BELOW_SHOULDER_M * k),
            p[2].max(0.08 * k),
        ]
    }
}

/// One arm's part of a gesture: where the stroke starts and the moves it makes.
#[derive(Debug, Clone)]
struct ArmPlan {
    start: ArmPose,
    moves: Vec<Move>,
}

impl ArmPlan {
    /// The wrist at `progress` (0–1) of the stroke, each move taking its share of the time.
    fn at(&self, progress: f64) -> Vec3 {
        let mut from = self.start;
        let mut t0 = 0.0;
        for (i, m) in self.moves.iter().enumerate() {
            if progress <= t0 + m.share || i + 1 == self.moves.len() {
                return m.at(&from, (progress - t0) / m.share).wrist;
            }
            t0 += m.share;
            from = m.to;
        }
        from.wrist
    }
}

/// A move of one arm from the previous pose to `to`.
#[derive(Debug, Clone, Copy)]
struct Move {
    /// Share of the stroke's duration.
    share: f64,
    to: ArmPose,
    /// Offset at the middle of the path (curvature), metres.
    bulge: Vec3,
    /// Early (> 0) or late (< 0) speed peak.
    skew: f64,
    /// Rolls: radius (m), turns, and the plane's two directions.
    roll: Option<(f64, f64, Vec3, Vec3)>,
}

impl Move {
    fn straight(share: f64, to: ArmPose, skew: f64) -> Self {
        Self {
            share,
            to,
            bulge: [0.0; 3],
            skew,
            roll: None,
        }
    }

    /// The pose at progress `tau` (0–1 of this move's time) from `from`.
    fn at(&self, from: &ArmPose, tau: f64) -> ArmPose {
        let s = minimum_jerk(warp(tau, self.skew));
        let lerp = |a: f64, b: f64| a + (b - a) * s;
        let mut wrist = add(
            &add(&from.wrist, &scale(&sub(&self.to.wrist, &from.wrist), s)),
            &scale(&self.bulge, 4.0 * s * (1.0 - s)),
        );
        if let Some((r, turns, e1, e2)) = self.roll {
            let offset = |s: f64| {
                let phase = std::f64::consts::TAU * turns * s;
                add(
                    &scale(&e1, r * phase.sin()),
                    &scale(&e2, r * (1.0 - phase.cos())),
                )
            };
            // A roll of a half-integer number of turns ends 2r off the path; taking that off
            // progressively lands the move on `to`, where the next one starts. (Without this,
            // 1.5 and 2.5 turns left a 15 cm jump in one frame, 4.65 m/s at seed 7.)
            wrist = add(&wrist, &sub(&offset(s), &scale(&offset(1.0), s)));
        }
        ArmPose {
            wrist,
            swivel_deg: lerp(from.swivel_deg, self.to.swivel_deg),
            palm_deg: lerp(from.palm_deg, self.to.palm_deg),
            opening: lerp(from.opening, self.to.opening),
            point: lerp(from.point, self.to.point),
        }
    }
}

/// One gesture drawn from the lexicon.
#[derive(Debug, Clone)]
struct Gesture {
    kind: Kind,
    hand: Hand,
    /// Stroke duration, seconds.
    stroke_s: f64,
    /// The arms (left, right); `None` = that arm stays at rest.
    arms: [Option<ArmPlan>; 2],
    /// Peak trunk lean, turn toward the active side, and nod, degrees.
    lean_deg: f64,
    turn_deg: f64,
    nod_deg: f64,
}

/// Where a gesture sits on each expressive scale, 0–1 (uniform): one shared emphasis plus a
/// per-scale deviation, reflected back into [0, 1] so that every marginal stays uniform (a
/// reflected symmetric step keeps a uniform density uniform).
///
/// Why: the database's normalised parameters (1st–99th percentile → 0–1) must cover where a
/// model's predictions fall. Drawing amplitudes, durations and profiles independently per kind
/// gave long-tailed parameters (half the strokes in the bottom fifth of `size` and
/// `acceleration`), so predictions near the middle found few strokes. Uniform scales give flat
/// measured marginals; the shared emphasis makes big, fast, sharp, elbows-out, open-handed
/// gestures go together, as they do in emphatic speech and as predictions from prosody do (the
/// prior's five predictions correlate 0.5–0.8 on real speech).
#[derive(Debug, Clone, Copy)]
struct Emphasis {
    size: f64,
    speed: f64,
    acceleration: f64,
    swivel: f64,
    opening: f64,
}

impl Emphasis {
    /// How far each scale may stray from the shared emphasis (a triangular step of ± this).
    const SPREAD: f64 = 0.45;

    fn draw(rng: &mut ChaCha8Rng) -> Self {
        let shared = rng.random::<f64>();
        let mut deviate = || {
            let step = Self::SPREAD * (rng.random::<f64>() - rng.random::<f64>());
            let x = (shared + step).rem_euclid(2.0);
            if x > 1.0 { 2.0 - x } else { x }
        };
        Self {
            size: deviate(),
            speed: deviate(),
            acceleration: deviate(),
            swivel: deviate(),
            opening: deviate(),
        }
    }
}

/// Mean wrist speed over a stroke, m/s: the range of the speed scale.
const STROKE_MEAN_M_S: (f64, f64) = (0.35, 1.25);

/// Acceleration to the first speed peak, m/s²: the range the acceleration scale aims at (the
/// speed profile's skew reaches what it can of it).
const STROKE_ACCELERATION_M_S2: (f64, f64) = (1.5, 22.0);

/// Stroke durations, seconds (the database keeps strokes of at least 0.2 s).
const STROKE_S: (f64, f64) = (0.2, 1.1);

impl Gesture {
    fn draw(rng: &mut ChaCha8Rng, space: &GestureSpace, fps: f64) -> Self {
        let total: f64 = Kind::ALL.iter().map(|k| k.frequency_and_both().0).sum();
        let mut pick = rng.random::<f64>() * total;
        let mut kind = Kind::Cyclic;
        for k in Kind::ALL {
            pick -= k.frequency_and_both().0;
            if pick < 0.0 {
                kind = k;
                break;
            }
        }
        let both = rng.random::<f64>() < kind.frequency_and_both().1;
        // The right hand dominates: it leads most one-handed strokes and is a little larger in
        // two-handed ones.
        let dominant_right = rng.random::<f64>() < 0.62;
        let hand = if both {
            Hand::Both
        } else if dominant_right {
            Hand::Right
        } else {
            Hand::Left
        };
        let k = space.k;
        let emphasis = Emphasis::draw(rng);
        let lerp = |(lo, hi): (f64, f64), x: f64| lo + (hi - lo) * x;
        let size_m = lerp(kind.size_range_m(), emphasis.size);
        // A beat's flick down and back is sharper than one move at the same mean speed: slower
        // beats keep its acceleration within the other kinds' range.
        let speed_range = match kind {
            Kind::Beat => (STROKE_MEAN_M_S.0, 0.9),
            _ => STROKE_MEAN_M_S,
        };
        let mean_m_s = lerp(speed_range, emphasis.speed);
        let acceleration_m_s2 = lerp(STROKE_ACCELERATION_M_S2, emphasis.acceleration);
        // Rolls no faster than three turns a second.
        let min_s = if kind == Kind::Cyclic {
            0.45
        } else {
            STROKE_S.0
        };
        let stroke_s = (size_m / mean_m_s).clamp(min_s, STROKE_S.1);
        let mut u = |lo: f64, hi: f64| rng.random_range(lo..hi);
        // Where the stroke starts: centre-centre mostly, the wider centre sometimes; near
        // enough to rest and to each other that a stroke is reached unhurried in the time
        // between two pitch peaks.
        let start_wrist = [u(-0.03, 0.16), u(-0.4, -0.22), u(0.18, 0.3)];
        let swivel = lerp((5.0, 80.0), emphasis.swivel);
        // Fingertips barely move over the last fifth of the opening: stop short of it, so the
        // measured opening spreads evenly.
        let opening = lerp((0.1, 0.85), emphasis.opening);
        let base = |palm: f64, opening: f64| ArmPose {
            wrist: start_wrist,
            swivel_deg: swivel,
            palm_deg: palm,
            opening,
            point: 0.0,
        };
        // Each kind draws a shape; the size scale then sets how large it is performed, and the
        // acceleration scale the first move's skew (so the kinds' moves start unskewed).
        let (start, moves) = match kind {
            Kind::Beat => {
                let amp = u(0.03, 0.15);
                let start = base(u(30.0, 120.0), opening);
                let low = ArmPose {
                    wrist: add(&start.wrist, &[0.0, -amp, u(-0.3, 0.4) * amp]),
                    ..start
                };
                let back = ArmPose {
                    wrist: add(&start.wrist, &[0.0, -amp * u(0.0, 0.3), 0.0]),
                    swivel_deg: swivel + u(-5.0, 5.0),
                    ..start
                };
                let split = u(0.4, 0.6);
                (
                    start,
                    vec![
                        Move::straight(split, low, 0.0),
                        Move::straight(1.0 - split, back, u(-0.5, 0.0)),
                    ],
                )
            }
            Kind::PalmUp => {
                let len = u(0.06, 0.35);
                let dir = unit_of([u(0.2, 0.7), u(0.0, 0.3), u(0.5, 1.0)]);
                let start = base(u(70.0, 110.0), opening);
                let end = ArmPose {
                    wrist: add(&start.wrist, &scale(&dir, len)),
                    swivel_deg: swivel + u(-10.0, 10.0),
                    palm_deg: u(150.0, 180.0),
                    // The hand opens a little as it presents.
                    opening: (opening + 0.1).min(1.0),
                    point: 0.0,
                };
                (start, vec![Move::straight(1.0, end, 0.0)])
            }
            Kind::Shaping => {
                let len = u(0.06, 0.32);
                let apart = u(0.0, 1.0) < 0.5;
                let mut start = base(u(75.0, 105.0), opening);
                start.wrist[0] = if apart { u(-0.04, 0.08) } else { u(0.15, 0.3) };
                let dx = if apart {
                    len
                } else {
                    -len.min(start.wrist[0] + 0.04)
                };
                let end = ArmPose {
                    wrist: add(&start.wrist, &[dx, u(-0.05, 0.05), u(-0.03, 0.05)]),
                    swivel_deg: swivel + u(-10.0, 15.0),
                    ..start
                };
                let mut m = Move::straight(1.0, end, 0.0);
                m.bulge = [0.0, u(-0.03, 0.05), u(0.0, 0.05)];
                (start, vec![m])
            }
            Kind::Sweep => {
                let len = u(0.15, 0.45);
                let mut start = base(u(0.0, 60.0), opening);
                start.wrist[0] = u(-0.06, 0.05);
                let end = ArmPose {
                    wrist: add(&start.wrist, &[len, u(-0.08, 0.02), u(-0.05, 0.05)]),
                    swivel_deg: swivel + u(0.0, 15.0),
                    palm_deg: start.palm_deg + u(-15.0, 30.0),
                    ..start
                };
                let mut m = Move::straight(1.0, end, 0.0);
                m.bulge = [0.0, u(-0.02, 0.04), u(0.03, 0.12)];
                (start, vec![m])
            }
            Kind::Deictic => {
                let start = ArmPose {
                    point: 1.0,
                    ..base(u(40.0, 100.0), 0.4 * opening)
                };
                let toward_listener = u(0.0, 1.0) < 0.6;
                let reach = if toward_listener {
                    [u(-0.05, 0.05), u(0.0, 0.12), u(0.12, 0.3)]
                } else {
                    [u(0.15, 0.3), u(0.0, 0.1), u(0.0, 0.12)]
                };
                let end = ArmPose {
                    wrist: add(&start.wrist, &reach),
                    swivel_deg: swivel + u(-5.0, 10.0),
                    ..start
                };
                (start, vec![Move::straight(1.0, end, 0.0)])
            }
            Kind::Cyclic => {
                let r = u(0.025, 0.08);
                let start = base(u(90.0, 160.0), opening);
                let end = ArmPose {
                    wrist: add(&start.wrist, &[u(0.0, 0.1), u(-0.03, 0.03), u(0.0, 0.06)]),
                    ..start
                };
                // At most three turns a second.
                let options = (2.0 * (3.0 * stroke_s).clamp(1.0, 2.5)).floor() as usize - 1;
                let turns =
                    [1.0, 1.5, 2.0, 2.5][(u(0.0, options as f64) as usize).min(options - 1)];
                let mut m = Move::straight(1.0, end, 0.0);
                // Forward rolls: forward and up first, then over and down.
                m.roll = Some((r, turns, [0.0, 0.0, 1.0], [0.0, 1.0, 0.0]));
                (start, vec![m])
            }
        };
        // The kind drew the shape; the size scale sets how large it is performed.
        let drawn = plan_length(&ArmPlan {
            start,
            moves: moves.clone(),
        });
        let grow = size_m / drawn.max(1e-6);
        let mut moves: Vec<Move> = moves
            .into_iter()
            .map(|m| Move {
                to: ArmPose {
                    wrist: add(&start.wrist, &scale(&sub(&m.to.wrist, &start.wrist), grow)),
                    ..m.to
                },
                bulge: scale(&m.bulge, grow),
                roll: m.roll.map(|(r, t, e1, e2)| (r * grow, t, e1, e2)),
                ..m
            })
            .collect();
        let mut start = start;
        // Rolls rise 2r above the path: start low enough to stay under the ceiling.
        if let Some((r, ..)) = moves.first().and_then(|m| m.roll) {
            let drop = (start.wrist[1] - (-CEILING_BELOW_SHOULDER_M - 2.0 * r - 0.02)).max(0.0);
            start.wrist[1] -= drop;
            for m in &mut moves {
                m.to.wrist[1] -= drop;
            }
        }
        let plan = |mirror: f64, rng: &mut ChaCha8Rng| {
            // The non-dominant hand of a two-handed gesture: smaller, slightly different.
            let shrink = if mirror < 1.0 {
                rng.random_range(0.7..0.95)
            } else {
                1.0
            };
            let jitter = [
                rng.random_range(-0.02..0.02),
                rng.random_range(-0.02..0.02),
                rng.random_range(-0.02..0.02),
            ];
            let fit = |p: ArmPose| ArmPose {
                wrist: space.clamp(scale(&add(&p.wrist, &jitter), k)),
                ..p
            };
            let start_fit = fit(start);
            let moves: Vec<Move> = moves
                .iter()
                .map(|m| {
                    let mut to = m.to;
                    to.wrist = add(
                        &start.wrist,
                        &scale(&sub(&m.to.wrist, &start.wrist), shrink),
                    );
                    Move {
                        to: fit(to),
                        bulge: scale(&m.bulge, shrink * k),
                        roll: m.roll.map(|(r, t, e1, e2)| (r * shrink * k, t, e1, e2)),
                        ..*m
                    }
                })
                .collect();
            ArmPlan {
                start: start_fit,
                moves,
            }
        };
        let right_leads = match hand {
            Hand::Right => true,
            Hand::Left => false,
            Hand::Both => dominant_right,
        };
        let mut lead = plan(1.0, rng);
        let mut follow = (hand == Hand::Both).then(|| plan(0.85, rng));
        // The acceleration scale picks the onset of the first move, of both arms.
        let onset = aim_acceleration(&lead, stroke_s, fps, acceleration_m_s2);
        for arm in std::iter::once(&mut lead).chain(follow.as_mut()) {
            onset.apply(arm);
        }
        let arms = if right_leads {
            [follow, Some(lead)]
        } else {
            [Some(lead), follow]
        };
        let lean = rng.random::<f64>();
        let side = if right_leads { -1.0 } else { 1.0 };
        let mut gesture = Self {
            kind,
            hand,
            stroke_s,
            arms,
            lean_deg: 1.0 + 3.0 * lean,
            turn_deg: side * rng.random_range(0.0..3.0),
            nod_deg: if kind == Kind::Beat {
                rng.random_range(2.0..6.0)
            } else {
                rng.random_range(0.0..2.5)
            },
        };
        gesture.slow_to_peak_cap();
        gesture
    }

    /// Lengthens the stroke until its planned peak wrist speed is within
    /// [`MAX_STROKE_PEAK_M_S`] and its palm turns no faster than [`MAX_STROKE_PALM_DEG_S`].
    fn slow_to_peak_cap(&mut self) {
        let over = self
            .arms
            .iter()
            .flatten()
            .map(|plan| {
                let peak = peak_rates(plan, self.stroke_s);
                (peak.wrist_m_s / MAX_STROKE_PEAK_M_S).max(peak.palm_deg_s / MAX_STROKE_PALM_DEG_S)
            })
            .fold(0.0, f64::max);
        if over > 1.0 {
            self.stroke_s *= over;
        }
    }
}

/// How the first move of a stroke is timed: its speed profile's skew and its share of the
/// stroke's time.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Onset {
    skew: f64,
    share: f64,
}

impl Onset {
    /// Sets the first move of `plan` to this onset; a second move takes the rest of the time.
    fn apply(self, plan: &mut ArmPlan) {
        if let [first, rest @ ..] = plan.moves.as_mut_slice() {
            first.skew = self.skew;
            if let [second] = rest {
                first.share = self.share;
                second.share = 1.0 - self.share;
            }
        }
    }
}

/// The onset of the first move — skew from −0.6 to 0.8 in steps of 0.1 and, for a two-move
/// stroke (a beat's down and up), a share of 0.4–0.7 of the time — whose planned acceleration
/// to the first speed peak, measured as `params` measures strokes on the plan's wrist path
/// sampled at the take's frames, comes closest to `target_m_s2`, among the onsets that keep the
/// peak speed within [`MAX_STROKE_PEAK_M_S`] (so that the stroke keeps its duration and mean
/// speed). The plan's own onset when none does.
fn aim_acceleration(plan: &ArmPlan, stroke_s: f64, fps: f64, target_m_s2: f64) -> Onset {
    let frames = (stroke_s * fps).round().max(1.0) as usize;
    let mut path = Vec::with_capacity(frames + 1);
    let mut trial = plan.clone();
    let shares: &[f64] = if plan.moves.len() == 2 {
        &[0.4, 0.5, 0.6, 0.7]
    } else {
        &[1.0]
    };
    let own = plan.moves.first().map_or(0.0, |m| m.share);
    let mut best = (
        f64::INFINITY,
        Onset {
            skew: 0.0,
            share: own,
        },
    );
    for &share in shares {
        for step in -6..=8 {
            let onset = Onset {
                skew: f64::from(step) / 10.0,
                share,
            };
            onset.apply(&mut trial);
            if peak_rates(&trial, stroke_s).wrist_m_s > MAX_STROKE_PEAK_M_S {
                continue;
            }
            path.clear();
            path.extend(
                (0..=frames).map(|i| DVec3::from_array(trial.at(i as f64 / frames as f64))),
            );
            let miss = (params::acceleration(&path, 0, frames, 1.0 / fps) - target_m_s2).abs();
            if miss < best.0 {
                best = (miss, onset);
            }
        }
    }
    best.1
}

/// The fastest a plan performed in `stroke_s` seconds moves: wrist speed (m/s) and palm turn
/// (degrees per second), sampled finely.
struct PeakRates {
    wrist_m_s: f64,
    palm_deg_s: f64,
}

fn peak_rates(plan: &ArmPlan, stroke_s: f64) -> PeakRates {
    const STEPS: usize = 400;
    let mut prev = plan.start;
    let mut peak = PeakRates {
        wrist_m_s: 0.0,
        palm_deg_s: 0.0,
    };
    for m in &plan.moves {
        let dt = m.share * stroke_s / STEPS as f64;
        let mut last = m.at(&prev, 0.0);
        for i in 1..=STEPS {
            let pose = m.at(&prev, i as f64 / STEPS as f64);
            peak.wrist_m_s = peak
                .wrist_m_s
                .max(norm(&sub(&pose.wrist, &last.wrist)) / dt);
            peak.palm_deg_s = peak
                .palm_deg_s
                .max((pose.palm_deg - last.palm_deg).abs() / dt);
            last = pose;
        }
        prev = m.to;
    }
    peak
}

fn unit_of(v: Vec3) -> Vec3 {
    scale(&v, 1.0 / norm(&v))
}

/// A take being laid out: per arm a list of (start frame, frames, from, move), and the trunk's
/// bumps.
#[derive(Debug, Clone)]
struct Timeline {
    rest: [ArmPose; 2],
    /// No wrist goes above this (gesture space y, m): bulges and rolls are cut off there.
    ceiling_m: f64,
    /// Per arm: segments (start time, duration, from, move) in time order.
    arms: [Vec<(f64, f64, ArmPose, Move)>; 2],
    /// Trunk bumps: (start, duration, lean, turn, nod).
    bumps: Vec<(f64, f64, f64, f64, f64)>,
    /// Where each arm is at the end so far.
    current: [ArmPose; 2],
    end_s: f64,
}

impl Timeline {
    fn new(rest: [ArmPose; 2], ceiling_m: f64) -> Self {
        Self {
            rest,
            ceiling_m,
            arms: [Vec::new(), Vec::new()],
            bumps: Vec::new(),
            current: rest,
            end_s: 0.0,
        }
    }

    /// Both arms stay where they are for `seconds`.
    fn hold(&mut self, seconds: f64) {
        for a in 0..2 {
            let here = self.current[a];
            self.arms[a].push((self.end_s, seconds, here, Move::straight(1.0, here, 0.0)));
        }
        self.end_s += seconds;
    }

    /// Adds a move of every arm to `targets` (None = stay) over `seconds`.
    fn segment(&mut self, seconds: f64, targets: [Option<Move>; 2]) {
        for (a, target) in targets.into_iter().enumerate() {
            let here = self.current[a];
            let m = target.unwrap_or(Move::straight(1.0, here, 0.0));
            self.arms[a].push((self.end_s, seconds, here, m));
            self.current[a] = m.to;
        }
        self.end_s += seconds;
    }

    /// Lays out one gesture from rest to rest on whole frames; returns the stroke's first and
    /// last frame.
    fn perform(&mut self, g: &Gesture, rng: &mut ChaCha8Rng, fps: f64) -> (usize, usize) {
        let frames = |s: f64| (s * fps).round().max(1.0) / fps;
        let stroke_s = frames(g.stroke_s);
        // The stroke's mean speed bounds its preparation's and retraction's.
        let stroke_mean = g
            .arms
            .iter()
            .flatten()
            .map(|p| plan_length(p) / stroke_s)
            .fold(0.0, f64::max);
        let transition_mean = stroke_mean.clamp(0.15, MAX_TRANSITION_MEAN_M_S);
        let distance = |a: usize, to: &ArmPose| norm(&sub(&to.wrist, &self.current[a].wrist));
        let prep_m = (0..2)
            .filter_map(|a| g.arms[a].as_ref().map(|p| distance(a, &p.start)))
            .fold(0.0, f64::max);
        let prep_s =
            frames((prep_m / transition_mean * rng.random_range(1.0..1.3)).clamp(0.3, 1.5));
        let prep = std::array::from_fn(|a| {
            g.arms[a]
                .as_ref()
                .map(|p| Move::straight(1.0, p.start, rng.random_range(-0.2..0.2)))
        });
        self.segment(prep_s, prep);
        if rng.random::<f64>() < 0.4 {
            self.hold(frames(rng.random_range(0.03..0.12)));
        }
        let start = (self.end_s * fps).round() as usize;
        let stroke_t0 = self.end_s;
        let steps = g
            .arms
            .iter()
            .flatten()
            .map(|p| p.moves.len())
            .max()
            .unwrap_or(0);
        for k in 0..steps {
            let share = g
                .arms
                .iter()
                .flatten()
                .find_map(|p| p.moves.get(k).map(|m| m.share))
                .unwrap_or(1.0);
            let targets =
                std::array::from_fn(|a| g.arms[a].as_ref().and_then(|p| p.moves.get(k).copied()));
            // Only the stroke's ends sit on whole frames; the moves inside keep their planned
            // shares exactly.
            let seconds = if k + 1 == steps {
                stroke_t0 + stroke_s - self.end_s
            } else {
                share * stroke_s
            };
            self.segment(seconds, targets);
        }
        let end = (self.end_s * fps).round() as usize;
        self.bumps.push((
            stroke_t0 - 0.1,
            self.end_s - stroke_t0 + 0.35,
            g.lean_deg,
            g.turn_deg,
            g.nod_deg,
        ));
        if rng.random::<f64>() < 0.5 {
            self.hold(frames(rng.random_range(0.05..0.2)));
        }
        let back_m = (0..2)
            .map(|a| norm(&sub(&self.rest[a].wrist, &self.current[a].wrist)))
            .fold(0.0, f64::max);
        let retract_s =
            frames((back_m / transition_mean * rng.random_range(1.1..1.5)).clamp(0.35, 1.6));
        let rest = self.rest;
        self.segment(
            retract_s,
            std::array::from_fn(|a| {
                Some(Move::straight(1.0, rest[a], rng.random_range(-0.2..0.2)))
            }),
        );
        (start, end)
    }

    /// Frames in the take.
    fn frames(&self, fps: f64) -> usize {
        (self.end_s * fps).round() as usize + 1
    }

    /// The body pose at `t` seconds.
    fn at(&self, t: f64) -> BodyPose {
        let arms = std::array::from_fn(|a| {
            let segments = &self.arms[a];
            let i = segments.partition_point(|s| s.0 <= t).saturating_sub(1);
            let mut pose = match segments.get(i) {
                Some(&(t0, d, from, m)) => m.at(&from, ((t - t0) / d).clamp(0.0, 1.0)),
                None => self.rest[a],
            };
            pose.wrist[1] = pose.wrist[1].min(self.ceiling_m);
            pose
        });
        let (mut lean, mut turn, mut nod) = (0.0, 0.0, 0.0);
        for &(t0, d, l, tu, n) in &self.bumps {
            let u = (t - t0) / d;
            if (0.0..=1.0).contains(&u) {
                let bump = (std::f64::consts::PI * u).sin().powi(2);
                lean += l * bump;
                turn += tu * bump;
                nod += n * bump;
            }
        }
        BodyPose {
            arms,
            lean_deg: lean,
            turn_deg: turn,
            nod_deg: nod,
        }
    }
}

/// Path length of an arm's stroke moves (sampled).
fn plan_length(plan: &ArmPlan) -> f64 {
    const STEPS: usize = 100;
    let mut prev = plan.start;
    let mut len = 0.0;
    for m in &plan.moves {
        let mut last = m.at(&prev, 0.0).wrist;
        for i in 1..=STEPS {
            let p = m.at(&prev, i as f64 / STEPS as f64).wrist;
            len += norm(&sub(&p, &last));
            last = p;
        }
        prev = m.to;
    }
    len
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::motion::{BodyTrack, JointMap, Unit, rig};
    use crate::params;

    fn standard() -> (Motion, JointRoles, BodySpace) {
        let rig = rig::t_pose(1.0 / 30.0);
        let roles = JointMap::default().resolve(rig.skeleton()).unwrap();
        let space = BodySpace::resolve(&rig, Some(Unit::Cm), None).unwrap();
        (rig, roles, space)
    }

    fn small(count: usize, seed: u64) -> Generated {
        let (rig, roles, space) = standard();
        let settings = Settings {
            count,
            seed,
            strokes_per_take: 10,
        };
        generate(&rig, &roles, &space, &settings).unwrap()
    }

    #[test]
    fn the_minimum_jerk_profile_is_flash_and_hogans() {
        assert_eq!(minimum_jerk(0.0), 0.0);
        assert_eq!(minimum_jerk(1.0), 1.0);
        assert!((minimum_jerk(0.5) - 0.5).abs() < 1e-12);
        // Peak speed 1.875 × the mean, at the middle; zero speed at both ends.
        let h = 1e-6;
        let speed = |t: f64| (minimum_jerk(t + h) - minimum_jerk(t - h)) / (2.0 * h);
        assert!((speed(0.5) - 1.875).abs() < 1e-6);
        assert!(speed(h) < 1e-4 && speed(1.0 - h) < 1e-4);
        // The skewed profile stays monotone and moves the peak.
        assert!(warp(0.3, 0.6) > 0.3 && warp(0.3, -0.6) < 0.3);
    }

    #[test]
    fn the_ik_reaches_its_target_at_the_asked_swivel() {
        let (rig, roles, space) = standard();
        let mut poser = Poser::new(rig.skeleton(), rig.frame(0), &roles, &space).unwrap();
        let gesture_space = GestureSpace::new(poser.shoulders(), 1.0);
        let mut frame = vec![0.0; poser.channels()];
        for (wrist, swivel) in [([0.1, -0.3, 0.3], 20.0), ([0.25, -0.2, 0.35], 60.0)] {
            let arm = ArmPose {
                wrist,
                swivel_deg: swivel,
                palm_deg: 180.0,
                opening: 1.0,
                point: 0.0,
            };
            let pose = BodyPose {
                arms: [arm, gesture_space.rest()[1]],
                lean_deg: 0.0,
                turn_deg: 0.0,
                nod_deg: 0.0,
            };
            poser.pose(&pose, &mut frame);
            let m = Motion::new(rig.skeleton().clone(), 1.0 / 30.0, frame.clone()).unwrap();
            let track = BodyTrack::new(&m, &roles, &space);
            let left = &track.left;
            // The wrist in gesture space: relative to the shoulders' midpoint, x outward (left).
            let mid_y = (left.shoulder[0].y + track.right.shoulder[0].y) / 2.0;
            let got = [left.wrist[0].x, left.wrist[0].y - mid_y, left.wrist[0].z];
            for k in 0..3 {
                assert!((got[k] - wrist[k]).abs() < 1e-3, "{got:?} vs {wrist:?}");
            }
            let measured =
                params::swivel_angle(left.shoulder[0], left.elbow[0], left.wrist[0]).unwrap();
            assert!((measured - swivel).abs() < 0.1, "{measured} vs {swivel}");
        }
    }

    #[test]
    fn no_hand_rises_above_the_shoulders_and_speeds_stay_capped() {
        let (rig, roles, space) = standard();
        let g = small(60, 7);
        let fps = rig.fps();
        for (_, take) in &g.takes {
            let track = BodyTrack::new(take, &roles, &space);
            for arm in [&track.left, &track.right] {
                for f in 0..track.frames {
                    assert!(arm.wrist[f].y < arm.shoulder[f].y - 0.03, "frame {f}");
                }
                let peak = arm
                    .wrist
                    .windows(2)
                    .map(|w| (w[1] - w[0]).length() * fps)
                    .fold(0.0, f64::max);
                // The planned cap plus what sampling at 30 fps and the trunk add.
                assert!(peak < MAX_STROKE_PEAK_M_S * 1.15, "peak {peak} m/s");
            }
        }
    }

    #[test]
    fn hands_turn_at_the_pace_of_a_talking_hand() {
        // Before the palm's fallback toward the body, 4 % of gestures spun a hand half a turn
        // within two or three frames (3,000–5,400°/s) where the forearm passed along the asked
        // palm direction; after it the fastest of 2,100 gestures turns 1,420°/s.
        let (rig, roles, _) = standard();
        let g = small(300, 11);
        let skeleton = rig.skeleton();
        let mut fk = crate::motion::fk::ForwardKinematics::new(skeleton);
        let mut peak: f64 = 0.0;
        for (_, take) in &g.takes {
            let mut previous: Option<[glam::DQuat; 2]> = None;
            for f in 0..take.frames() {
                fk.pose(skeleton, take.frame(f));
                let hands = [roles.left.wrist, roles.right.wrist]
                    .map(|j| glam::DQuat::from_mat3(&fk.rotations()[j]));
                if let Some(before) = previous {
                    for (a, b) in before.iter().zip(&hands) {
                        peak = peak.max(a.angle_between(*b).to_degrees() * take.fps());
                    }
                }
                previous = Some(hands);
            }
        }
        assert!(peak < 1500.0, "a hand turned {peak:.0}°/s");
    }

    #[test]
    fn the_same_seed_gives_the_same_motion_and_another_seed_another() {
        let (a, b, c) = (small(12, 3), small(12, 3), small(12, 4));
        assert_eq!(a.strokes, b.strokes);
        assert_eq!(a.takes[0].1, b.takes[0].1);
        assert_ne!(a.takes[0].1, c.takes[0].1);
        // Every kind is drawn in a modest database, and no two strokes are the same.
        let many = small(200, 1);
        for kind in Kind::ALL {
            assert!(many.strokes.iter().any(|s| s.kind == kind), "{kind:?}");
        }
        let csv = strokes_csv(&many.strokes);
        assert!(csv.starts_with("file,start_s,end_s,hand,speaker,label\n"));
        assert_eq!(csv.lines().count(), 201);
    }

    #[test]
    fn the_emphasis_scales_are_uniform_and_go_together() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let draws: Vec<[f64; 5]> = (0..20_000)
            .map(|_| {
                let e = Emphasis::draw(&mut rng);
                [e.size, e.speed, e.acceleration, e.swivel, e.opening]
            })
            .collect();
        for k in 0..5 {
            let mut deciles = [0usize; 10];
            for d in &draws {
                assert!((0.0..=1.0).contains(&d[k]), "{}", d[k]);
                deciles[((d[k] * 10.0) as usize).min(9)] += 1;
            }
            // 2,000 expected per decile; ±10 % is about five standard deviations.
            assert!(
                deciles.iter().all(|n| (1_800..2_200).contains(n)),
                "{deciles:?}"
            );
        }
        // Size and speed share the emphasis (uniform variance 1/12).
        let covariance = draws
            .iter()
            .map(|d| (d[0] - 0.5) * (d[1] - 0.5))
            .sum::<f64>()
            / draws.len() as f64;
        let correlation = covariance * 12.0;
        assert!((0.5..0.9).contains(&correlation), "{correlation}");
    }

    #[test]
    fn fingers_curl_with_the_hand_opening() {
        let (rig, roles, space) = standard();
        let mut poser = Poser::new(rig.skeleton(), rig.frame(0), &roles, &space).unwrap();
        let rest = GestureSpace::new(poser.shoulders(), 1.0).rest();
        let opening = |o: f64, poser: &mut Poser| {
            let mut arms = rest;
            arms[0].opening = o;
            let mut frame = vec![0.0; poser.channels()];
            let pose = BodyPose {
                arms,
                lean_deg: 0.0,
                turn_deg: 0.0,
                nod_deg: 0.0,
            };
            poser.pose(&pose, &mut frame);
            let m = Motion::new(rig.skeleton().clone(), 1.0 / 30.0, frame).unwrap();
            params::hand_opening(&BodyTrack::new(&m, &roles, &space).left, 0, 0)
        };
        let (open, closed) = (opening(1.0, &mut poser), opening(0.0, &mut poser));
        assert!((open - 1.0).abs() < 1e-6, "{open}");
        assert!(closed < 0.7, "{closed}");
    }
}
