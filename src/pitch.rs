//! Praat-compatible pitch: "Sound: To Pitch (ac)" with Praat's defaults
//! (`shared/docs/audio-features-spec.md` §A) → [`PitchTrack`].

/// A pitch contour on Praat's frame grid: frame `i` is centred at
/// `first_frame_s + i · time_step_s`.
#[derive(Debug, Clone, PartialEq)]
pub struct PitchTrack {
    /// Centre of frame 0, in seconds from the start of the clip.
    pub first_frame_s: f64,
    /// Distance between frame centres, in seconds.
    pub time_step_s: f64,
    /// F0 of each frame in Hz; 0 for an unvoiced frame (as Praat's `selected_array`).
    pub f0_hz: Vec<f64>,
}

impl PitchTrack {
    /// Centre time of frame `i`, in seconds.
    pub fn frame_time_s(&self, i: usize) -> f64 {
        self.first_frame_s + i as f64 * self.time_step_s
    }

    /// Number of frames.
    pub fn len(&self) -> usize {
        self.f0_hz.len()
    }

    /// True when the clip was too short for a single frame.
    pub fn is_empty(&self) -> bool {
        self.f0_hz.is_empty()
    }
}
