//! Matching (paper §3.3): the gesture strokes whose expressive parameters best fit a slot's
//! predicted parameters, then the candidate with the most realistic transition.
//!
//! Everything here is a pure function of plain columns (one slice per quantity, as the
//! database file stores them) and a query, so it runs on a memory map in place. The rules are
//! `docs/architecture.md` §1 "Matching":
//! - **hard filters**: duration within [0.2 s, L_max], speaker, no-repeat;
//! - **rank mode**: rank_p(g) = 1 + the number of filtered gestures strictly closer to the
//!   prediction in parameter p (ties share the lower rank); score = Σ_known w_p · rank_p ·
//!   (Σ_all w / Σ_known w);
//! - **distance mode**: Σ_known w_p · |v_p − q_p|, renormalised the same way;
//! - the best [`CANDIDATES`] scores, strokes already used in the request after every unused one;
//! - the transition choice: the best-scored candidate reachable from the previous stroke's end
//!   at a wrist speed ≤ v_max, else the one needing the least speed; with a seed, a seeded draw
//!   among the reachable ones weighted toward better scores.
//!
//! Rank mode compares normalised values on a grid of [`RANK_LEVELS`] steps (1/4095 of the
//! database's 1st–99th percentile range), so that ranks come from a per-query histogram instead
//! of a sort: O(N) per query with no allocation, exactly equal to sorting on the same grid.

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// The five expressive parameters, in the order of every per-parameter array.
pub const PARAMETERS: [&str; 5] = ["velocity", "acceleration", "size", "swivel", "hand_opening"];

/// The paper's weights, in [`PARAMETERS`] order.
pub const WEIGHTS: [f64; 5] = [0.6, 0.8, 1.1, 1.3, 1.0];

/// How many candidates enter the transition choice.
pub const CANDIDATES: usize = 10;

/// Shortest stroke a slot may take, in seconds.
pub const MIN_STROKE_S: f64 = 0.2;

/// Rank mode's grid: normalised values in [0, 1] are compared as `round(v · (RANK_LEVELS − 1))`.
pub const RANK_LEVELS: usize = 4096;

/// How scores are computed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum MatchMode {
    /// Weighted ranks (the paper's default).
    #[default]
    Rank,
    /// Weighted absolute differences of normalised values.
    Distance,
}

/// The columns of the gesture table that matching reads; every slice has one entry per stroke.
#[derive(Debug, Clone, Copy)]
pub struct StrokeColumns<'a> {
    /// Normalised parameter values in [0, 1], NaN where unknown, in [`PARAMETERS`] order.
    pub normalized: [&'a [f32]; 5],
    /// Stroke durations in seconds.
    pub duration_s: &'a [f32],
    /// Speaker id of each stroke.
    pub speaker: &'a [u32],
}

impl StrokeColumns<'_> {
    /// Number of strokes.
    pub fn len(&self) -> usize {
        self.duration_s.len()
    }

    /// True for an empty table.
    pub fn is_empty(&self) -> bool {
        self.duration_s.is_empty()
    }
}

/// One slot's search.
#[derive(Debug, Clone, Copy)]
pub struct Query<'a> {
    /// Target normalised parameters (after scaling), in [`PARAMETERS`] order.
    pub target: [f64; 5],
    /// Longest stroke that fits the slot (L_max), in seconds.
    pub max_duration_s: f64,
    /// Only strokes of this speaker, when set.
    pub speaker: Option<u32>,
    /// Strokes already used in this request (`used[g]`), or empty for none.
    pub used: &'a [bool],
    /// Never reuse a stroke: used strokes are filtered out instead of ranked last.
    pub no_repeat: bool,
    /// Rank or distance scores.
    pub mode: MatchMode,
}

/// A stroke that made the candidate list.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Candidate {
    /// Row of the stroke in the table.
    pub gesture: u32,
    /// The mode's score; lower is better.
    pub score: f64,
    /// Whether the stroke was already used in this request.
    pub used: bool,
}

/// Every stroke's normalised parameters on the rank grid, computed once per table (the plan);
/// queries then only count and look up.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RankIndex {
    levels: Vec<[u16; 5]>,
}

/// Grid level of an unknown value.
const UNKNOWN: u16 = u16::MAX;

impl RankIndex {
    /// The grid levels of every stroke of `table` ([`UNKNOWN`] for NaN).
    pub fn new(table: &StrokeColumns<'_>) -> Self {
        Self {
            levels: (0..table.len())
                .map(|g| {
                    std::array::from_fn(|p| {
                        let v = table.normalized[p][g];
                        if v.is_nan() { UNKNOWN } else { level(v) }
                    })
                })
                .collect(),
        }
    }
}

/// Scratch space for searches, sized once and reused by every query.
#[derive(Debug)]
pub struct Matcher {
    histograms: [Vec<u32>; 5],
    rank_of_level: [Vec<u32>; 5],
    /// The filtered strokes of the current query.
    eligible: Vec<u32>,
}

impl Matcher {
    /// Scratch for tables of up to `strokes` rows (it grows if a larger one comes).
    pub fn new(strokes: usize) -> Self {
        Self {
            histograms: std::array::from_fn(|_| vec![0; RANK_LEVELS]),
            rank_of_level: std::array::from_fn(|_| vec![0; RANK_LEVELS]),
            eligible: Vec::with_capacity(strokes),
        }
    }

    /// The best [`CANDIDATES`] strokes for `query`, best first (used strokes after unused ones;
    /// equal scores by row), into `out`. `index` must be [`RankIndex::new`] of `table`.
    ///
    /// # Panics
    /// If `index` was built for a table of another length.
    pub fn candidates(
        &mut self,
        table: &StrokeColumns<'_>,
        index: &RankIndex,
        query: &Query<'_>,
        out: &mut Vec<Candidate>,
    ) {
        assert_eq!(
            index.levels.len(),
            table.len(),
            "the index belongs to the table"
        );
        out.clear();
        self.eligible.clear();
        let rank = query.mode == MatchMode::Rank;
        if rank {
            self.histograms.iter_mut().for_each(|h| h.fill(0));
        }
        // One pass: filter, and count the survivors per grid level.
        for g in 0..table.len() {
            let duration = f64::from(table.duration_s[g]);
            if !(duration >= MIN_STROKE_S && duration <= query.max_duration_s)
                || query.speaker.is_some_and(|s| table.speaker[g] != s)
                || (query.no_repeat && query.used.get(g).copied().unwrap_or(false))
            {
                continue;
            }
            if rank {
                for (histogram, &l) in self.histograms.iter_mut().zip(&index.levels[g]) {
                    if l != UNKNOWN {
                        histogram[usize::from(l)] += 1;
                    }
                }
            }
            self.eligible.push(g as u32);
        }
        if rank {
            for (p, &q) in query.target.iter().enumerate() {
                rank_levels(
                    &self.histograms[p],
                    target_level(q),
                    &mut self.rank_of_level[p],
                );
            }
        }
        let total_weight: f64 = WEIGHTS.iter().sum();
        for &g in &self.eligible {
            let levels = &index.levels[g as usize];
            let mut sum = 0.0;
            let mut known_weight = 0.0;
            for (p, &weight) in WEIGHTS.iter().enumerate() {
                let l = levels[p];
                if l == UNKNOWN {
                    continue;
                }
                known_weight += weight;
                sum += weight
                    * if rank {
                        f64::from(self.rank_of_level[p][usize::from(l)])
                    } else {
                        (f64::from(table.normalized[p][g as usize]) - query.target[p]).abs()
                    };
            }
            if known_weight == 0.0 {
                continue;
            }
            let candidate = Candidate {
                gesture: g,
                score: sum * (total_weight / known_weight),
                used: query.used.get(g as usize).copied().unwrap_or(false),
            };
            insert_bounded(out, candidate, CANDIDATES);
        }
    }
}

/// The grid level of a normalised value (values are clipped to [0, 1]); the same as
/// `round(v · (RANK_LEVELS − 1))`, without the libm call (v ≥ 0 after clipping).
fn level(v: f32) -> u16 {
    (f64::from(v).clamp(0.0, 1.0) * (RANK_LEVELS - 1) as f64 + 0.5) as u16
}

/// The target on the grid, unrounded: distances are `|level − target_level|`.
fn target_level(q: f64) -> f64 {
    q.clamp(0.0, 1.0) * (RANK_LEVELS - 1) as f64
}

/// Ranks of every level given how many gestures sit on each: walk outward from the target,
/// equally distant levels forming one group that shares its rank.
fn rank_levels(histogram: &[u32], target: f64, ranks: &mut [u32]) {
    let n = histogram.len() as isize;
    // `left` < target ≤ `right`: the two nearest levels on either side.
    let mut right = (target.ceil() as isize).clamp(0, n - 1);
    let mut left = right - 1;
    let mut closer: u32 = 0;
    while left >= 0 || right < n {
        let dl = if left >= 0 {
            target - left as f64
        } else {
            f64::INFINITY
        };
        let dr = if right < n {
            right as f64 - target
        } else {
            f64::INFINITY
        };
        let rank = closer + 1;
        if dl == dr {
            ranks[left as usize] = rank;
            ranks[right as usize] = rank;
            closer += histogram[left as usize] + histogram[right as usize];
            left -= 1;
            right += 1;
        } else if dl < dr {
            ranks[left as usize] = rank;
            closer += histogram[left as usize];
            left -= 1;
        } else {
            ranks[right as usize] = rank;
            closer += histogram[right as usize];
            right += 1;
        }
    }
}

/// Keeps `out` sorted by (used, score, row) and at most `k` long.
fn insert_bounded(out: &mut Vec<Candidate>, candidate: Candidate, k: usize) {
    // Scores are finite sums of finite terms, so the comparison is total here.
    let better =
        |a: &Candidate, b: &Candidate| (a.used, a.score, a.gesture) < (b.used, b.score, b.gesture);
    if out.len() == k && out.last().is_some_and(|worst| !better(&candidate, worst)) {
        return;
    }
    let at = out.partition_point(|c| better(c, &candidate));
    out.insert(at, candidate);
    out.truncate(k);
}

/// What the transition choice needs to know about one candidate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TransitionNeed {
    /// Wrist speed needed to reach the candidate's first pose in time, in m/s (the faster wrist).
    pub speed_m_s: f64,
}

/// The wrist speed needed to get from the previous pose to a candidate's start: the faster of the
/// two wrists over `available_s` (body frame, metres).
pub fn transition_speed(from: &[[f64; 3]; 2], to: &[[f64; 3]; 2], available_s: f64) -> f64 {
    let distance = |a: &[f64; 3], b: &[f64; 3]| {
        ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
    };
    let farthest = distance(&from[0], &to[0]).max(distance(&from[1], &to[1]));
    if farthest == 0.0 {
        0.0
    } else if available_s > 0.0 {
        farthest / available_s
    } else {
        f64::INFINITY
    }
}

/// The chosen candidate's index into the candidate list, and whether its transition is feasible.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Choice {
    /// Index into the candidate list.
    pub index: usize,
    /// Its transition needs no more than v_max.
    pub feasible: bool,
}

/// The transition choice over candidates (best first) with their needed speeds.
///
/// Without a seed: the best-scored feasible candidate (speed ≤ `v_max_m_s`), or — when none is —
/// the one needing the lowest speed. With a seed: a draw among the feasible candidates with
/// weight 1/(1 + position), reproducible per seed. `None` for an empty list.
pub fn choose(needs: &[TransitionNeed], v_max_m_s: f64, seed: Option<u64>) -> Option<Choice> {
    if needs.is_empty() {
        return None;
    }
    let feasible: Vec<usize> = (0..needs.len())
        .filter(|&i| needs[i].speed_m_s <= v_max_m_s)
        .collect();
    if feasible.is_empty() {
        let index = (0..needs.len())
            .min_by(|&a, &b| needs[a].speed_m_s.total_cmp(&needs[b].speed_m_s))
            .unwrap_or(0);
        return Some(Choice {
            index,
            feasible: false,
        });
    }
    let index = match seed {
        None => feasible[0],
        Some(seed) => {
            let weights: Vec<f64> = feasible.iter().map(|&i| 1.0 / (1.0 + i as f64)).collect();
            let total: f64 = weights.iter().sum();
            let mut draw = ChaCha8Rng::seed_from_u64(seed).random::<f64>() * total;
            let mut chosen = *feasible.last().unwrap_or(&0);
            for (&i, &w) in feasible.iter().zip(&weights) {
                if draw < w {
                    chosen = i;
                    break;
                }
                draw -= w;
            }
            chosen
        }
    };
    Some(Choice {
        index,
        feasible: true,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[derive(Debug)]
    struct Table {
        normalized: [Vec<f32>; 5],
        duration_s: Vec<f32>,
        speaker: Vec<u32>,
    }

    impl Table {
        fn columns(&self) -> StrokeColumns<'_> {
            StrokeColumns {
                normalized: std::array::from_fn(|p| self.normalized[p].as_slice()),
                duration_s: &self.duration_s,
                speaker: &self.speaker,
            }
        }
    }

    /// The definition, spelled out: filter, sort every parameter by distance, count strictly
    /// closer gestures, sum weighted ranks, sort the scores.
    fn brute_force(table: &Table, query: &Query<'_>) -> Vec<Candidate> {
        let n = table.duration_s.len();
        let used = |g: usize| query.used.get(g).copied().unwrap_or(false);
        let eligible: Vec<usize> = (0..n)
            .filter(|&g| {
                let d = f64::from(table.duration_s[g]);
                d >= MIN_STROKE_S
                    && d <= query.max_duration_s
                    && query.speaker.is_none_or(|s| table.speaker[g] == s)
                    && !(query.no_repeat && used(g))
            })
            .collect();
        let grid = |v: f32| (f64::from(v).clamp(0.0, 1.0) * 4095.0).round();
        let mut all: Vec<Candidate> = Vec::new();
        for &g in &eligible {
            let mut sum = 0.0;
            let mut known = 0.0;
            for (p, &weight) in WEIGHTS.iter().enumerate() {
                let v = table.normalized[p][g];
                if v.is_nan() {
                    continue;
                }
                known += weight;
                let term = match query.mode {
                    MatchMode::Rank => {
                        let q = query.target[p].clamp(0.0, 1.0) * 4095.0;
                        let mine = (grid(v) - q).abs();
                        let mut distances: Vec<f64> = eligible
                            .iter()
                            .map(|&h| table.normalized[p][h])
                            .filter(|x| !x.is_nan())
                            .map(|x| (grid(x) - q).abs())
                            .collect();
                        distances.sort_by(f64::total_cmp);
                        1.0 + distances.iter().filter(|&&d| d < mine).count() as f64
                    }
                    MatchMode::Distance => (f64::from(v) - query.target[p]).abs(),
                };
                sum += weight * term;
            }
            if known > 0.0 {
                all.push(Candidate {
                    gesture: g as u32,
                    score: sum * (WEIGHTS.iter().sum::<f64>() / known),
                    used: used(g),
                });
            }
        }
        all.sort_by(|a, b| {
            (a.used, a.score, a.gesture)
                .partial_cmp(&(b.used, b.score, b.gesture))
                .unwrap()
        });
        all.truncate(CANDIDATES);
        all
    }

    fn value() -> impl Strategy<Value = f32> {
        // Few distinct values so that ties are common; NaN for unknown parameters.
        prop_oneof![
            4 => (0u32..8).prop_map(|k| k as f32 / 7.0),
            2 => 0.0f32..=1.0,
            1 => Just(f32::NAN),
        ]
    }

    fn table(max: usize) -> impl Strategy<Value = Table> {
        (1..max).prop_flat_map(|n| {
            (
                proptest::array::uniform5(proptest::collection::vec(value(), n)),
                proptest::collection::vec(0.1f32..2.0, n),
                proptest::collection::vec(0u32..3, n),
            )
                .prop_map(|(normalized, duration_s, speaker)| Table {
                    normalized,
                    duration_s,
                    speaker,
                })
        })
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(300))]

        #[test]
        fn search_equals_brute_force(
            table in table(60),
            target in proptest::array::uniform5(0.0f64..=1.0),
            max_duration_s in 0.1f64..2.5,
            speaker in proptest::option::of(0u32..3),
            used_seed in any::<u64>(),
            no_repeat in any::<bool>(),
            distance in any::<bool>(),
        ) {
            let n = table.duration_s.len();
            let used: Vec<bool> = (0..n).map(|g| (used_seed >> (g % 64)) & 1 == 1).collect();
            let query = Query {
                target,
                max_duration_s,
                speaker,
                used: &used,
                no_repeat,
                mode: if distance { MatchMode::Distance } else { MatchMode::Rank },
            };
            let mut matcher = Matcher::new(n);
            let mut found = Vec::new();
            let index = RankIndex::new(&table.columns());
            matcher.candidates(&table.columns(), &index, &query, &mut found);
            let expected = brute_force(&table, &query);
            prop_assert_eq!(found.len(), expected.len());
            for (f, e) in found.iter().zip(&expected) {
                prop_assert_eq!(f.gesture, e.gesture);
                prop_assert!((f.score - e.score).abs() < 1e-9, "{} vs {}", f.score, e.score);
            }
        }
    }

    #[test]
    fn ties_share_the_lower_rank() {
        // Three strokes: two equally close to the target, one farther.
        let table = Table {
            normalized: [
                vec![0.4, 0.6, 0.9],
                vec![f32::NAN; 3],
                vec![f32::NAN; 3],
                vec![f32::NAN; 3],
                vec![f32::NAN; 3],
            ],
            duration_s: vec![1.0; 3],
            speaker: vec![0; 3],
        };
        let query = Query {
            target: [0.5; 5],
            max_duration_s: 2.0,
            speaker: None,
            used: &[],
            no_repeat: false,
            mode: MatchMode::Rank,
        };
        let mut out = Vec::new();
        let index = RankIndex::new(&table.columns());
        Matcher::new(3).candidates(&table.columns(), &index, &query, &mut out);
        let total: f64 = WEIGHTS.iter().sum();
        // Only velocity is known: score = 0.6 · rank · (total / 0.6) = rank · total.
        assert_eq!(out[0].gesture, 0);
        assert!((out[0].score - total).abs() < 1e-12);
        assert_eq!(out[1].gesture, 1);
        assert!((out[1].score - total).abs() < 1e-12);
        assert!((out[2].score - 3.0 * total).abs() < 1e-12);
    }

    #[test]
    fn used_strokes_rank_after_unused_ones_unless_filtered() {
        let table = Table {
            normalized: std::array::from_fn(|_| vec![0.5, 0.9]),
            duration_s: vec![1.0; 2],
            speaker: vec![0; 2],
        };
        let used = [true, false];
        let mut query = Query {
            target: [0.5; 5],
            max_duration_s: 2.0,
            speaker: None,
            used: &used,
            no_repeat: false,
            mode: MatchMode::Distance,
        };
        let mut out = Vec::new();
        let mut matcher = Matcher::new(2);
        let index = RankIndex::new(&table.columns());
        matcher.candidates(&table.columns(), &index, &query, &mut out);
        assert_eq!(
            out.iter().map(|c| c.gesture).collect::<Vec<_>>(),
            vec![1, 0]
        );
        query.no_repeat = true;
        matcher.candidates(&table.columns(), &index, &query, &mut out);
        assert_eq!(out.iter().map(|c| c.gesture).collect::<Vec<_>>(), vec![1]);
    }

    #[test]
    fn the_transition_choice_prefers_the_best_feasible_candidate() {
        let needs = [
            TransitionNeed { speed_m_s: 3.0 },
            TransitionNeed { speed_m_s: 0.8 },
            TransitionNeed { speed_m_s: 0.5 },
        ];
        assert_eq!(
            choose(&needs, 1.0, None),
            Some(Choice {
                index: 1,
                feasible: true
            })
        );
        assert_eq!(
            choose(&needs, 0.1, None),
            Some(Choice {
                index: 2,
                feasible: false
            })
        );
        assert_eq!(choose(&[], 1.0, None), None);
    }

    #[test]
    fn a_seeded_choice_is_reproducible_and_stays_feasible() {
        let needs: Vec<TransitionNeed> = (0..10)
            .map(|i| TransitionNeed {
                speed_m_s: if i % 3 == 0 { 5.0 } else { 0.5 },
            })
            .collect();
        let mut seen = std::collections::BTreeSet::new();
        for seed in 0..200u64 {
            let a = choose(&needs, 1.0, Some(seed)).unwrap();
            assert_eq!(Some(a), choose(&needs, 1.0, Some(seed)));
            assert!(a.feasible && needs[a.index].speed_m_s <= 1.0);
            seen.insert(a.index);
        }
        assert!(
            seen.len() > 2,
            "the draw should reach several candidates: {seen:?}"
        );
    }

    #[test]
    fn transition_speed_takes_the_faster_wrist() {
        let from = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]];
        let to = [[0.3, 0.4, 0.0], [1.0, 0.0, 0.1]];
        assert!((transition_speed(&from, &to, 0.5) - 1.0).abs() < 1e-12);
        assert_eq!(transition_speed(&from, &from, 0.0), 0.0);
        assert_eq!(transition_speed(&from, &to, 0.0), f64::INFINITY);
    }
}
