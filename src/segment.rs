//! Stroke intervals: from annotation files, or found automatically in wrist trajectories.

/// Which hand performs a stroke.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Hand {
    /// The left hand.
    Left,
    /// The right hand.
    Right,
    /// Both hands together.
    Both,
}

/// Wrist positions of both hands, one sample per motion frame: metres, body frame (relative to
/// the pelvis), Y up.
#[derive(Debug, Clone, PartialEq)]
pub struct WristTrack {
    /// Samples per second.
    pub fps: f64,
    /// Left wrist position per frame.
    pub left: Vec<[f64; 3]>,
    /// Right wrist position per frame.
    pub right: Vec<[f64; 3]>,
}

/// One stroke, in seconds on its recording's time base.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StrokeInterval {
    /// Start of the stroke, in seconds.
    pub start_s: f64,
    /// End of the stroke, in seconds.
    pub end_s: f64,
    /// The hand (or hands) that move.
    pub hand: Hand,
}
