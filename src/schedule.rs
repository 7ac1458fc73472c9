//! The Schedule: what a request produced, as the JSON of `docs/architecture.md` §5
//! (`schema: "expressgesture.schedule/2"`).
//!
//! Shaped for Unity's `JsonUtility`: objects and arrays of objects only, no maps with dynamic
//! keys, no `null`, no field named after a C# keyword — an optional object or an unknown number
//! is left out. `JsonUtility` fills an absent object with a default instance, so every phase
//! object starts with `"present": true`: an absent phase then reads as `present == false`, not
//! as a phase at 0 s. Times are seconds on the audio's time base (BVH frame k is at k / fps).

use serde::Serialize;

use crate::db::{DbError, GestureDb};
use crate::matching::{DroppedSlot, MatchMode, Plan};
use crate::motion::Hand;
use crate::params::PARAMETERS;
pub use crate::params::ParameterValues;
use crate::synth::Phases;
pub use crate::synth::PreparationFrom;
use crate::timing::{GestureSlot, Interval};

/// The schema string of every schedule.
pub const SCHEMA: &str = "expressgesture.schedule/2";

/// The whole result of one request.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Schedule {
    /// Always [`SCHEMA`].
    pub schema: &'static str,
    /// The input audio.
    pub audio: AudioInfo,
    /// Frame rate of the animation.
    pub fps: f64,
    /// The database searched.
    pub database: DatabaseInfo,
    /// The model that predicted the parameters.
    pub model: ModelInfo,
    /// The settings in force.
    pub settings: Settings,
    /// The gestures, in time order.
    pub gestures: Vec<ScheduledGesture>,
    /// Things the caller should know (dropped slots, no pitch peaks, …).
    pub warnings: Vec<Warning>,
}

/// The input audio.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct AudioInfo {
    /// Duration, s.
    pub duration_s: f64,
    /// The file's sample rate, Hz.
    pub sample_rate_hz: u32,
    /// The rate the analysis ran at, Hz.
    pub analysis_rate_hz: u32,
}

/// The database searched.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DatabaseInfo {
    /// `sha256:` of the database file.
    pub id: String,
    /// Number of strokes.
    pub gestures: usize,
    /// The parameters the database knows (others never appear in `predicted` or `match`).
    pub parameters: Vec<String>,
    /// Licence of the motion data.
    pub license: String,
}

/// The model that predicted the parameters.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ModelInfo {
    /// File name and `sha256:` of the model file.
    pub id: String,
    /// `prior` or `trained`.
    pub kind: String,
}

/// The settings in force for the request.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Settings {
    /// Rank or distance matching.
    pub match_mode: MatchMode,
    /// Minimum pitch-peak prominence, Hz.
    pub peak_prominence: f64,
    /// Minimum pitch-peak distance, s.
    pub peak_min_distance_s: f64,
    /// Whether strokes may repeat.
    pub no_repeat: bool,
    /// The speaker filter, when set.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub speaker: Option<String>,
    /// The label filter, when set.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub labels: Option<Vec<String>>,
    /// The seed, when set.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub seed: Option<u64>,
    /// The prediction multipliers, when any differs from 1.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub scale: Option<ParameterValues>,
}

/// One gesture: its slot, phases, prediction and match.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ScheduledGesture {
    /// Position in time order (dropped slots leave no gap).
    pub index: usize,
    /// The pitch peak the stroke is timed to, s.
    pub pitch_peak_s: f64,
    /// The speech whose features predicted the parameters.
    pub window: Interval,
    /// The movement into the stroke.
    pub preparation: Preparation,
    /// The matched stroke, placed 55 % before the peak.
    pub stroke: Phase,
    /// The movement back to rest, when there is time for one.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub retraction: Option<Phase>,
    /// The normalised values searched for (after scaling).
    pub predicted: ParameterValues,
    /// The stroke chosen.
    #[serde(rename = "match")]
    pub matched: Match,
}

/// Serialises as `true`: the first field of every phase object, so that a reader which fills
/// absent objects with defaults (Unity's `JsonUtility`) can tell a phase that is there.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Present;

impl Serialize for Present {
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        serializer.serialize_bool(true)
    }
}

/// A movement phase (stroke, retraction; a hold, if one is ever added): `present`, then its span.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Phase {
    /// Always `true` in the JSON.
    pub present: Present,
    /// Start, s.
    pub start_s: f64,
    /// End, s.
    pub end_s: f64,
}

impl From<Interval> for Phase {
    fn from(span: Interval) -> Self {
        Self {
            present: Present,
            start_s: span.start_s,
            end_s: span.end_s,
        }
    }
}

/// The movement into a stroke: a [`Phase`] with where it starts from.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Preparation {
    /// Always `true` in the JSON.
    pub present: Present,
    /// Start, s.
    pub start_s: f64,
    /// End (= the stroke's start), s.
    pub end_s: f64,
    /// Rest or the previous stroke.
    pub from: PreparationFrom,
}

/// The stroke a slot was given.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Match {
    /// Row of the stroke in the database.
    pub gesture_id: u32,
    /// The BVH it came from, as given to `db build`.
    pub source: String,
    /// Its speaker.
    pub speaker: String,
    /// Its label (the gesture kind), when the database gives it one.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub label: Option<String>,
    /// The active hand.
    pub hand: Hand,
    /// Its normalised parameters (`normalized`, as `db inspect --gestures` names them).
    pub normalized: ParameterValues,
    /// Its parameters in SI units (m/s, m/s², m, degrees, ratio).
    pub raw: ParameterValues,
    /// The matching score, lower is better.
    pub score: f64,
    /// How many candidates entered the transition choice.
    pub candidates_considered: usize,
}

/// A request-level note.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Warning {
    /// Stable snake_case code (`slot_dropped`, `no_pitch_peaks`, …).
    pub code: &'static str,
    /// What happened, for a person.
    pub message: String,
}

/// What a Schedule says about a request besides its gestures and warnings.
#[derive(Debug, Clone, PartialEq)]
pub struct Header {
    /// The input audio.
    pub audio: AudioInfo,
    /// Frame rate of the animation.
    pub fps: f64,
    /// The database searched.
    pub database: DatabaseInfo,
    /// The model that predicted the parameters.
    pub model: ModelInfo,
    /// The settings in force.
    pub settings: Settings,
}

impl Warning {
    /// The request's audio has no pitch peaks, so there are no slots.
    pub fn no_pitch_peaks() -> Self {
        Self {
            code: "no_pitch_peaks",
            message: "no pitch peaks were found (silence, noise or unvoiced audio): the \
                      animation is idle motion only"
                .to_owned(),
        }
    }

    /// No stroke fits a slot, or none can be reached at an unhurried speed.
    pub fn slot_dropped(dropped: &DroppedSlot) -> Self {
        let message = match dropped.closest {
            None => format!(
                "no stroke fits the slot at {:.2} s (at most {:.2} s of room)",
                dropped.pitch_peak_s, dropped.max_duration_s
            ),
            Some(need) => format!(
                "no stroke can be reached unhurried for the slot at {:.2} s: the closest needs \
                 {:.2} s to get there and {:.2} s are free",
                dropped.pitch_peak_s,
                need.needed_s,
                need.available_s.max(0.0)
            ),
        };
        Self {
            code: "slot_dropped",
            message,
        }
    }
}

/// The Schedule of a request: one gesture per planned stroke with its phases (`phases[i]`
/// belongs to `plan.strokes[i]`), the slots' windows as analysed (`windows[k]` of `slots[k]`),
/// and the warnings — those of the earlier stages, then one per dropped slot.
///
/// # Errors
/// [`DbError`] when a chosen stroke's entry cannot be read from the table.
pub fn assemble<D: AsRef<[u8]>>(
    header: Header,
    db: &GestureDb<D>,
    slots: &[GestureSlot],
    windows: &[Interval],
    plan: &Plan,
    phases: &[Phases],
    mut warnings: Vec<Warning>,
) -> Result<Schedule, DbError> {
    warnings.extend(plan.dropped.iter().map(Warning::slot_dropped));
    let known: [bool; 5] = std::array::from_fn(|p| {
        header
            .database
            .parameters
            .iter()
            .any(|n| n == PARAMETERS[p])
    });
    let gestures = plan
        .strokes
        .iter()
        .zip(phases)
        .enumerate()
        .map(|(index, (c, phase))| {
            let entry = db.gesture(c.gesture as usize)?;
            Ok(ScheduledGesture {
                index,
                pitch_peak_s: slots[c.slot].pitch_peak_s,
                window: windows[c.slot],
                preparation: Preparation {
                    present: Present,
                    start_s: phase.preparation.start_s.max(0.0),
                    end_s: phase.preparation.end_s,
                    from: phase.from,
                },
                stroke: phase.stroke.into(),
                // A last retraction may run past the audio; the animation ends with the audio.
                retraction: phase.retraction.map(|r| {
                    Phase::from(Interval {
                        end_s: r.end_s.min(header.audio.duration_s),
                        ..r
                    })
                }),
                predicted: ParameterValues::from_array(c.target, &known),
                matched: Match {
                    gesture_id: c.gesture,
                    source: entry.source,
                    speaker: entry.speaker,
                    label: entry.label,
                    hand: entry.hand,
                    normalized: entry.normalized,
                    raw: entry.raw,
                    score: c.score,
                    candidates_considered: c.candidates_considered,
                },
            })
        })
        .collect::<Result<_, DbError>>()?;
    Ok(Schedule {
        schema: SCHEMA,
        audio: header.audio,
        fps: header.fps,
        database: header.database,
        model: header.model,
        settings: header.settings,
        gestures,
        warnings,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn unknown_parameters_are_left_out_not_null() {
        let values = ParameterValues::from_array(
            [0.1, f64::NAN, 0.3, 0.4, 0.5],
            &[true, true, true, true, false],
        );
        let json = serde_json::to_string(&values).unwrap();
        assert_eq!(json, r#"{"velocity":0.1,"size":0.3,"swivel":0.4}"#);
        assert_eq!(values.names(), vec!["velocity", "size", "swivel"]);
    }

    #[test]
    fn a_gesture_without_retraction_has_no_retraction_key() {
        let gesture = ScheduledGesture {
            index: 0,
            pitch_peak_s: 1.0,
            window: Interval {
                start_s: 0.0,
                end_s: 2.0,
            },
            preparation: Preparation {
                present: Present,
                start_s: 0.4,
                end_s: 0.7,
                from: PreparationFrom::Previous,
            },
            stroke: Interval {
                start_s: 0.7,
                end_s: 1.2,
            }
            .into(),
            retraction: None,
            predicted: ParameterValues::default(),
            matched: Match {
                gesture_id: 3,
                source: "a.bvh".into(),
                speaker: "s".into(),
                label: Some("beat".into()),
                hand: Hand::Right,
                normalized: ParameterValues::default(),
                raw: ParameterValues::default(),
                score: 1.5,
                candidates_considered: 10,
            },
        };
        let json = serde_json::to_value(&gesture).unwrap();
        assert!(json.get("retraction").is_none());
        assert_eq!(json["preparation"]["from"], "previous");
        assert!(json["match"].get("params").is_none());
        let text = serde_json::to_string(&gesture).unwrap();
        assert!(
            text.contains(r#""preparation":{"present":true,"start_s":0.4,"#),
            "{text}"
        );
        assert!(
            text.contains(r#""stroke":{"present":true,"start_s":0.7,"end_s":1.2}"#),
            "{text}"
        );
        assert_eq!(json["match"]["hand"], "right");
        assert!(!serde_json::to_string(&gesture).unwrap().contains("null"));
    }
}
