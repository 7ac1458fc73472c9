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
//!   (from rest for the first, beginning at 0 s) by an [`unhurried_s`] movement in the time
//!   there is; with a seed, a seeded draw among the reachable ones weighted toward better
//!   scores; a slot with no reachable candidate is dropped.
//!
//! Rank mode compares normalised values on a grid of [`RANK_LEVELS`] steps (1/1023 of the
//! database's 1st–99th percentile range), so that ranks come from per-query histograms instead
//! of a sort, exactly equal to sorting on the same grid. A [`RankIndex`], built once per table,
//! keeps the strokes in duration order with cumulative level counts every few thousand strokes:
//! a query's histograms cost a few block differences, each parameter's weighted ranks
//! (w_p · rank_p, weights × 10 so that scores are exact integers) become a table, and scoring a
//! stroke is five look-ups and a comparison with the current tenth-best score. The index also
//! holds one such part per label and per speaker, so that a label or a speaker filter sums its
//! parts' counts and scores only their strokes instead of filtering stroke by stroke (a speaker
//! and labels together, or no-repeat with strokes used, take that stroke-by-stroke path). No
//! allocation per query. Scores are ordered exactly — Σ w10_p · rank_p over Σ_known w10_p, cross-multiplied — so
//! mathematically equal scores order by row; the reported score is the f64 value of the formula.

use std::ops::Range;

use glam::DVec3;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::db::NO_LABEL;
use crate::params::WEIGHTS;
use crate::timing::{self, GestureSlot, Interval};

/// How many candidates enter the transition choice.
pub const CANDIDATES: usize = 10;

/// Shortest stroke a slot may take, in seconds.
pub const MIN_STROKE_S: f64 = 0.2;

/// Rank mode's grid: normalised values in [0, 1] are compared as `round(v · (RANK_LEVELS − 1))`.
pub const RANK_LEVELS: usize = 1024;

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

impl std::str::FromStr for MatchMode {
    type Err = ();

    /// The words of [`tuning::MATCH_MODE`](crate::tuning::MATCH_MODE).
    fn from_str(word: &str) -> Result<Self, ()> {
        match word {
            "rank" => Ok(Self::Rank),
            "distance" => Ok(Self::Distance),
            _ => Err(()),
        }
    }
}

/// The columns of the gesture table that matching reads; every slice has one entry per stroke.
#[derive(Debug, Clone, Copy)]
pub struct StrokeColumns<'a> {
    /// Normalised parameter values in [0, 1], NaN where unknown, in [`PARAMETERS`](crate::params::PARAMETERS) order.
    pub normalized: [&'a [f32]; 5],
    /// Stroke durations in seconds.
    pub duration_s: &'a [f32],
    /// Speaker id of each stroke.
    pub speaker: &'a [u32],
    /// Label id of each stroke (`db::NO_LABEL` for none).
    pub label: &'a [u32],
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
    /// Target normalised parameters (after scaling), in [`PARAMETERS`](crate::params::PARAMETERS) order.
    pub target: [f64; 5],
    /// Longest stroke that fits the slot (L_max), in seconds.
    pub max_duration_s: f64,
    /// Only strokes of this speaker, when set.
    pub speaker: Option<u32>,
    /// Only strokes whose label id `l` has `labels[l]` set, when set (a stroke without a
    /// label, or with an id past the slice, is filtered out).
    pub labels: Option<&'a [bool]>,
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

/// The weights × 10, in [`PARAMETERS`](crate::params::PARAMETERS) order: rank-mode scores are compared as exact integers
/// (`Σ_known w10_p · rank_p` over `Σ_known w10_p`, cross-multiplied), so mathematically equal
/// scores are equal and order by row.
const WEIGHTS_X10: [u32; 5] = [6, 8, 11, 13, 10];

/// Grid level of an unknown value. Its entry in every per-query table is 0: it counts nothing
/// that is read and adds nothing to a score, so no loop branches on unknown values.
const UNKNOWN_LEVEL: usize = RANK_LEVELS;

/// Bits of one level in a [`PackedStroke`] (levels 0..=1024).
const LEVEL_BITS: u32 = 11;
const LEVEL_MASK: u64 = (1 << LEVEL_BITS) - 1;
/// Where a [`PackedStroke`] keeps its known weight, after the five levels.
const KNOWN_WEIGHT_SHIFT: u32 = 5 * LEVEL_BITS;

/// Entries of a per-query table indexed by a level: every value an 11-bit field can hold, so that
/// indexing by a masked level needs no bounds check. Only `0..=UNKNOWN_LEVEL` is ever touched.
const LEVEL_SLOTS: usize = 1 << LEVEL_BITS;

/// A per-query count or weighted rank of every grid level of one parameter.
type LevelTable = [u32; LEVEL_SLOTS];

/// Known weights (`Σ_known w10_p` ≤ 48) index an array of this length without a bounds check.
const KNOWN_WEIGHT_SLOTS: usize = 64;

/// Σ_all w / Σ_known w for every set of known parameters (bit p = parameter p known).
const RENORMALISATION: [f64; 32] = {
    let mut table = [0.0; 32];
    let mut mask = 1;
    while mask < 32 {
        let (mut all, mut known, mut p) = (0.0, 0.0, 0);
        while p < 5 {
            all += WEIGHTS[p];
            if mask & (1 << p) != 0 {
                known += WEIGHTS[p];
            }
            p += 1;
        }
        table[mask] = all / known;
        mask += 1;
    }
    table
};

/// One stroke's grid levels ([`UNKNOWN_LEVEL`] where unknown) and its known weight
/// `Σ_known w10_p`, in one word: the scoring loop reads one load per stroke. Slot k holds the
/// level of parameter `RankIndex::parameters[k]`; slots past those hold [`UNKNOWN_LEVEL`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct PackedStroke(u64);

impl PackedStroke {
    fn new(levels: [usize; 5], parameters: &[usize]) -> Self {
        let mut word = 0;
        let mut known_weight = 0;
        for (k, &l) in levels.iter().enumerate() {
            debug_assert!(l <= UNKNOWN_LEVEL);
            word |= (l as u64) << (k as u32 * LEVEL_BITS);
            if l != UNKNOWN_LEVEL {
                known_weight += u64::from(WEIGHTS_X10[parameters[k]]);
            }
        }
        Self(word | known_weight << KNOWN_WEIGHT_SHIFT)
    }

    /// The level in slot `k`.
    fn level(self, k: usize) -> usize {
        ((self.0 >> (k as u32 * LEVEL_BITS)) & LEVEL_MASK) as usize
    }

    /// `Σ_known w10_p`, below [`KNOWN_WEIGHT_SLOTS`].
    fn known_weight(self) -> usize {
        (self.0 >> KNOWN_WEIGHT_SHIFT) as usize & (KNOWN_WEIGHT_SLOTS - 1)
    }
}

/// The table rearranged for rank queries, built once per table (the Engine keeps it).
///
/// Strokes are ordered by duration, so the duration filter is a range of positions found by two
/// binary searches. Every `block_len` positions the index keeps the cumulative count of each
/// parameter's grid levels, so a range's histograms cost two block differences plus a scan of at
/// most `block_len` strokes at its ends. Strokes that can never be candidates (no known
/// parameter, or a NaN duration) are left out: they count in no rank either.
#[derive(Debug, Clone, PartialEq)]
pub struct RankIndex {
    /// Rows of the table it was built for.
    table_len: usize,
    /// Duration of each position, ascending.
    durations_s: Vec<f32>,
    /// Table row of each position.
    rows: Vec<u32>,
    /// Speaker of each position.
    speakers: Vec<u32>,
    /// Label of each position.
    labels: Vec<u32>,
    /// Grid levels and known weight of each position.
    strokes: Vec<PackedStroke>,
    /// The parameters some stroke knows, ascending: the slots of a [`PackedStroke`] and of the
    /// per-query tables. A parameter the whole table lacks (hand opening, without finger
    /// capture) then costs nothing per stroke.
    parameters: Vec<usize>,
    /// Distance between two stored cumulative counts, in positions.
    block_len: usize,
    /// `prefix_counts[b * 5 + k][l]`: positions before `min(b · block_len, len)` whose slot k
    /// holds level l.
    prefix_counts: Vec<[u32; RANK_LEVELS]>,
    /// The distinct known weights of the strokes, ascending.
    known_weights: Vec<usize>,
    /// Per label id, the index of that label's strokes alone (same parameter slots and known
    /// weights as this one), so that a label-filtered query counts and scores only its labels'
    /// strokes, from stored prefixes; empty in a part, and when there are more than
    /// [`MAX_PARTS`] labels.
    by_label: Vec<RankIndex>,
    /// The same per speaker id.
    by_speaker: Vec<RankIndex>,
}

/// A table with more distinct labels (or speakers) than this gets no per-label (per-speaker)
/// parts: their filters take the stroke-by-stroke path. Each part costs at least two stored
/// boundaries (40 kB).
const MAX_PARTS: usize = 256;

/// Blocks are at least this long, so that small tables keep few cumulative counts.
const MIN_BLOCK_LEN: usize = 2048;

/// At most this many blocks (each boundary costs 5 × 1024 counts = 20 kB).
const MAX_BLOCKS: usize = 64;

impl RankIndex {
    /// The index of `table`.
    ///
    /// # Panics
    /// If the table has more strokes than rank-mode integer scores can count
    /// (`u32::MAX / 48`, about 89 million).
    pub fn new(table: &StrokeColumns<'_>) -> Self {
        Self::with_block_len(table, MIN_BLOCK_LEN.max(table.len().div_ceil(MAX_BLOCKS)))
    }

    fn with_block_len(table: &StrokeColumns<'_>, block_len: usize) -> Self {
        let mut index = Self::part(table, |_| true, None, block_len);
        let parts = |ids: &[u32]| -> Vec<u32> {
            let count = ids
                .iter()
                .filter(|&&id| id != NO_LABEL)
                .map(|&id| id as usize + 1)
                .max()
                .unwrap_or(0);
            if count <= MAX_PARTS {
                (0..count as u32).collect()
            } else {
                Vec::new()
            }
        };
        let whole = (index.parameters.clone(), index.known_weights.clone());
        let part_of =
            |keep: &dyn Fn(usize) -> bool| Self::part(table, keep, Some(&whole), block_len);
        index.by_label = parts(table.label)
            .into_iter()
            .map(|l| part_of(&|g| table.label[g] == l))
            .collect();
        index.by_speaker = parts(table.speaker)
            .into_iter()
            .map(|sp| part_of(&|g| table.speaker[g] == sp))
            .collect();
        index
    }

    /// The index of the rows `keep` accepts; a part of a whole index takes the whole's
    /// parameter slots and known weights, so that their counts add up and their strokes score
    /// against the same tables.
    fn part(
        table: &StrokeColumns<'_>,
        keep: impl Fn(usize) -> bool,
        whole: Option<&(Vec<usize>, Vec<usize>)>,
        block_len: usize,
    ) -> Self {
        let total_weight: u32 = WEIGHTS_X10.iter().sum();
        assert!(
            table.len() <= (u32::MAX / total_weight) as usize,
            "{} strokes are too many for rank-mode scores",
            table.len()
        );
        let block_len = block_len.max(1);
        let level_of = |p: usize, g: usize| {
            let v = table.normalized[p][g];
            if v.is_nan() {
                UNKNOWN_LEVEL
            } else {
                usize::from(level(v))
            }
        };
        let mut order: Vec<usize> = (0..table.len())
            .filter(|&g| {
                keep(g)
                    && !table.duration_s[g].is_nan()
                    && (0..5).any(|p| level_of(p, g) != UNKNOWN_LEVEL)
            })
            .collect();
        // Stable: equal durations keep row order (not needed for the result, which orders ties
        // by row anyway, but it keeps the index reproducible).
        order.sort_by(|&a, &b| table.duration_s[a].total_cmp(&table.duration_s[b]));
        let parameters: Vec<usize> = match whole {
            Some((parameters, _)) => parameters.clone(),
            None => (0..5)
                .filter(|&p| order.iter().any(|&g| level_of(p, g) != UNKNOWN_LEVEL))
                .collect(),
        };
        let strokes: Vec<PackedStroke> = order
            .iter()
            .map(|&g| {
                let levels = std::array::from_fn(|k| {
                    parameters.get(k).map_or(UNKNOWN_LEVEL, |&p| level_of(p, g))
                });
                PackedStroke::new(levels, &parameters)
            })
            .collect();

        let boundaries = strokes.len().div_ceil(block_len) + 1;
        let mut prefix_counts = Vec::with_capacity(boundaries * 5);
        let mut running = vec![[0u32; RANK_LEVELS + 1]; 5];
        for b in 0..boundaries {
            let start = ((b.max(1) - 1) * block_len).min(strokes.len());
            let end = (b * block_len).min(strokes.len());
            for stroke in &strokes[start..end] {
                for (p, counts) in running.iter_mut().enumerate() {
                    counts[stroke.level(p)] += 1;
                }
            }
            for counts in &running {
                prefix_counts.push(std::array::from_fn(|l| counts[l]));
            }
        }

        let known_weights = match whole {
            Some((_, known_weights)) => known_weights.clone(),
            None => {
                let mut known: Vec<usize> = strokes.iter().map(|s| s.known_weight()).collect();
                known.sort_unstable();
                known.dedup();
                known
            }
        };
        Self {
            table_len: table.len(),
            durations_s: order.iter().map(|&g| table.duration_s[g]).collect(),
            rows: order.iter().map(|&g| g as u32).collect(),
            speakers: order.iter().map(|&g| table.speaker[g]).collect(),
            labels: order.iter().map(|&g| table.label[g]).collect(),
            strokes,
            parameters,
            block_len,
            prefix_counts,
            known_weights,
            by_label: Vec::new(),
            by_speaker: Vec::new(),
        }
    }

    /// The positions whose duration d passes the filter `MIN_STROKE_S ≤ d ≤ max_duration_s`
    /// (compared as f64, like the definition; f32 → f64 is exact and monotone, so the passing
    /// positions of the sorted durations are one range).
    fn duration_range(&self, max_duration_s: f64) -> Range<usize> {
        let start = self
            .durations_s
            .partition_point(|&d| f64::from(d) < MIN_STROKE_S);
        let end = self
            .durations_s
            .partition_point(|&d| f64::from(d) <= max_duration_s);
        start..end.max(start)
    }

    /// The positions passing the duration filter with their levels, in order.
    fn scan(&self, max_duration_s: f64) -> impl Iterator<Item = (usize, PackedStroke)> + '_ {
        let range = self.duration_range(max_duration_s);
        range.clone().zip(self.strokes[range].iter().copied())
    }

    /// Sets `histograms` to the level counts of the positions in `range` (bins from
    /// [`UNKNOWN_LEVEL`] up are left as they are: nothing reads them).
    fn count_range(&self, range: Range<usize>, histograms: &mut [LevelTable; 5]) {
        for histogram in histograms.iter_mut() {
            histogram[..RANK_LEVELS].fill(0);
        }
        self.add_range(range, histograms);
    }

    /// Adds the level counts of the positions in `range` to `histograms`.
    fn add_range(&self, range: Range<usize>, histograms: &mut [LevelTable; 5]) {
        // counts(range) = prefix(end) − prefix(start); each prefix is the nearest stored
        // boundary's counts corrected by the strokes between that boundary and the position.
        // Wrapping arithmetic: the intermediate sums may go below zero, the result cannot.
        let (upper, lower) = (
            self.nearest_boundary(range.end),
            self.nearest_boundary(range.start),
        );
        for (p, histogram) in histograms.iter_mut().enumerate() {
            let plus = &self.prefix_counts[upper * 5 + p];
            let minus = &self.prefix_counts[lower * 5 + p];
            for ((h, &a), &b) in histogram.iter_mut().zip(plus).zip(minus) {
                *h = h.wrapping_add(a.wrapping_sub(b));
            }
        }
        self.count_between(self.boundary_position(upper), range.end, 1, histograms);
        self.count_between(
            self.boundary_position(lower),
            range.start,
            1u32.wrapping_neg(),
            histograms,
        );
    }

    /// Adds `delta` (1 or −1 in wrapping arithmetic) to the histograms for every position from
    /// `boundary` up to `position` — or subtracts it for every one from `position` up to
    /// `boundary` when the boundary lies above.
    fn count_between(
        &self,
        boundary: usize,
        position: usize,
        delta: u32,
        histograms: &mut [LevelTable; 5],
    ) {
        if boundary <= position {
            count_positions(&self.strokes, boundary..position, delta, histograms);
        } else {
            count_positions(
                &self.strokes,
                position..boundary,
                delta.wrapping_neg(),
                histograms,
            );
        }
    }

    /// The stored boundary closest to `position`.
    fn nearest_boundary(&self, position: usize) -> usize {
        let below = position / self.block_len;
        let above = below + 1;
        if above * 5 < self.prefix_counts.len()
            && self.boundary_position(above) - position < position - self.boundary_position(below)
        {
            above
        } else {
            below
        }
    }

    fn boundary_position(&self, boundary: usize) -> usize {
        (boundary * self.block_len).min(self.strokes.len())
    }
}

/// Adds `delta` to the level counts of every stroke in `range`.
fn count_positions(
    strokes: &[PackedStroke],
    range: Range<usize>,
    delta: u32,
    histograms: &mut [LevelTable; 5],
) {
    for &stroke in &strokes[range] {
        count_stroke(stroke, delta, histograms);
    }
}

/// Adds `delta` to the counts of one stroke's levels.
fn count_stroke(stroke: PackedStroke, delta: u32, histograms: &mut [LevelTable; 5]) {
    for (p, histogram) in histograms.iter_mut().enumerate() {
        let count = &mut histogram[stroke.level(p)];
        *count = count.wrapping_add(delta);
    }
}

/// Scratch space for searches, sized once and reused by every query.
#[derive(Debug)]
pub struct Matcher {
    /// Per slot of the index (parameter), how many filtered strokes sit on each grid level.
    histograms: Box<[LevelTable; 5]>,
    /// Per slot, `w10_p · rank_p` of each grid level (0 for [`UNKNOWN_LEVEL`]).
    weighted_ranks: Box<[LevelTable; 5]>,
    /// The filtered positions of a query that filters by more than duration.
    eligible: Vec<u32>,
    best: BestStrokes,
}

/// How often the first scoring pass samples the filtered strokes: a few well-spread good scores
/// make the admission threshold tight early, whatever order the durations put scores in.
const SAMPLE_STRIDE: usize = 64;

impl Matcher {
    /// Scratch for tables of up to `strokes` rows (it grows if a larger one comes).
    pub fn new(strokes: usize) -> Self {
        Self {
            histograms: Box::new([[0; LEVEL_SLOTS]; 5]),
            weighted_ranks: Box::new([[0; LEVEL_SLOTS]; 5]),
            eligible: Vec::with_capacity(strokes),
            best: BestStrokes::default(),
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
            index.table_len,
            table.len(),
            "the index belongs to the table"
        );
        out.clear();
        match query.mode {
            MatchMode::Rank => self.rank_candidates(index, query, out),
            MatchMode::Distance => distance_candidates(table, query, out),
        }
    }

    fn rank_candidates(&mut self, index: &RankIndex, query: &Query<'_>, out: &mut Vec<Candidate>) {
        let range = index.duration_range(query.max_duration_s);
        // No-repeat filters nothing when nothing is used.
        let repeats_filtered = query.no_repeat && !query.used.is_empty();
        let only_duration = query.speaker.is_none() && query.labels.is_none() && !repeats_filtered;
        self.best.clear();
        if let Some((parts, allowed)) = (!repeats_filtered)
            .then(|| filter_parts(index, query))
            .flatten()
        {
            // One label's or one speaker's strokes are each a part with stored prefixes: their
            // counts add up, and each part's range is scored in one sequential pass.
            let chosen = || {
                parts.iter().enumerate().filter_map(move |(id, part)| {
                    allowed
                        .is_none_or(|a| a.get(id).copied().unwrap_or(false))
                        .then_some(part)
                })
            };
            for histogram in self.histograms.iter_mut() {
                histogram[..RANK_LEVELS].fill(0);
            }
            for part in chosen() {
                part.add_range(
                    part.duration_range(query.max_duration_s),
                    &mut self.histograms,
                );
            }
            self.rank_tables(index, query);
            let max_s = query.max_duration_s;
            for part in chosen() {
                let sample = part.scan(max_s).step_by(SAMPLE_STRIDE);
                self.best
                    .offer_all(&self.weighted_ranks, part, sample, query.used);
            }
            for part in chosen() {
                self.best
                    .offer_all(&self.weighted_ranks, part, part.scan(max_s), query.used);
            }
        } else if only_duration {
            // The filtered strokes are the range: counts from the stored prefixes, one
            // sequential scoring pass.
            index.count_range(range.clone(), &mut self.histograms);
            self.rank_tables(index, query);
            let strokes = || {
                range
                    .clone()
                    .zip(index.strokes[range.clone()].iter().copied())
            };
            let sample = strokes().step_by(SAMPLE_STRIDE);
            self.best
                .offer_all(&self.weighted_ranks, index, sample, query.used);
            self.best
                .offer_all(&self.weighted_ranks, index, strokes(), query.used);
        } else {
            self.eligible.clear();
            self.eligible.extend(
                range
                    .filter(|&i| {
                        query.speaker.is_none_or(|s| index.speakers[i] == s)
                            && label_allowed(query.labels, index.labels[i])
                            && !(query.no_repeat && is_used(query.used, index.rows[i] as usize))
                    })
                    .map(|i| i as u32),
            );
            for histogram in self.histograms.iter_mut() {
                histogram[..RANK_LEVELS].fill(0);
            }
            for &i in &self.eligible {
                count_stroke(index.strokes[i as usize], 1, &mut self.histograms);
            }
            self.rank_tables(index, query);
            let positions = || {
                self.eligible
                    .iter()
                    .map(|&i| (i as usize, index.strokes[i as usize]))
            };
            self.best.offer_all(
                &self.weighted_ranks,
                index,
                positions().step_by(SAMPLE_STRIDE),
                query.used,
            );
            self.best
                .offer_all(&self.weighted_ranks, index, positions(), query.used);
        }
        out.extend(
            self.best
                .unused
                .iter()
                .chain(&self.best.used)
                .take(CANDIDATES)
                .map(|s| Candidate {
                    gesture: s.row,
                    score: self.reported_score(index, s.stroke),
                    used: is_used(query.used, s.row as usize),
                }),
        );
    }

    /// `weighted_ranks` from `histograms`; parameters no filtered stroke knows are skipped (no
    /// stroke looks them up).
    fn rank_tables(&mut self, index: &RankIndex, query: &Query<'_>) {
        let slots = self.histograms.iter().zip(self.weighted_ranks.iter_mut());
        for ((histogram, table), &p) in slots.zip(&index.parameters) {
            let histogram = &histogram[..RANK_LEVELS];
            if histogram.iter().all(|&c| c == 0) {
                continue;
            }
            let table = &mut table[..RANK_LEVELS];
            rank_levels(histogram, target_level(query.target[p]), table);
            for entry in table {
                *entry *= WEIGHTS_X10[p];
            }
        }
    }

    /// The score a candidate reports: Σ_known w_p · rank_p · (Σ_all w / Σ_known w) in f64,
    /// summed in parameter order (the exact integer score decides the order; this is its value).
    fn reported_score(&self, index: &RankIndex, stroke: PackedStroke) -> f64 {
        let mut sum = 0.0;
        let mut known = 0;
        for (k, &p) in index.parameters.iter().enumerate() {
            let l = stroke.level(k);
            if l == UNKNOWN_LEVEL {
                continue;
            }
            known |= 1 << p;
            sum += WEIGHTS[p] * f64::from(self.weighted_ranks[k][l] / WEIGHTS_X10[p]);
        }
        sum * RENORMALISATION[known]
    }
}

/// The parts of `index` that hold exactly the strokes a label or a speaker filter (not both)
/// lets through, when the index has them: the parts, and which of them the filter allows (all,
/// for a speaker's one part).
fn filter_parts<'i, 'q>(
    index: &'i RankIndex,
    query: &Query<'q>,
) -> Option<(&'i [RankIndex], Option<&'q [bool]>)> {
    match (query.speaker, query.labels) {
        (Some(speaker), None) => index
            .by_speaker
            .get(speaker as usize)
            .map(|part| (std::slice::from_ref(part), None)),
        // Label ids past the parts have no strokes.
        (None, Some(labels)) if !index.by_label.is_empty() => {
            Some((index.by_label.as_slice(), Some(labels)))
        }
        _ => None,
    }
}

/// Whether a stroke of label id `label` passes the label filter.
fn label_allowed(labels: Option<&[bool]>, label: u32) -> bool {
    labels.is_none_or(|allowed| allowed.get(label as usize).copied().unwrap_or(false))
}

fn is_used(used: &[bool], row: usize) -> bool {
    used.get(row).copied().unwrap_or(false)
}

/// A scored stroke of a rank query.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct RankedStroke {
    /// `Σ_known w10_p · rank_p`.
    weighted_rank_sum: u32,
    /// `Σ_known w10_p`: the score is proportional to `weighted_rank_sum / known_weight`.
    known_weight: u32,
    row: u32,
    /// Its levels, for the reported score.
    stroke: PackedStroke,
}

impl RankedStroke {
    /// Lower score, then lower row; scores compared exactly by cross-multiplication.
    fn better_than(&self, other: &Self) -> bool {
        let mine = u64::from(self.weighted_rank_sum) * u64::from(other.known_weight);
        let theirs = u64::from(other.weighted_rank_sum) * u64::from(self.known_weight);
        (mine, self.row) < (theirs, other.row)
    }
}

/// The best unused and the best used strokes seen so far, each sorted and at most
/// [`CANDIDATES`] long, and the admission threshold of the scoring loop.
#[derive(Debug)]
struct BestStrokes {
    unused: Vec<RankedStroke>,
    used: Vec<RankedStroke>,
    /// `admit[k]`: the largest weighted-rank sum a stroke of known weight k may have and still
    /// beat or tie the worst of a full `unused` list (u32::MAX while it is not full). Anything
    /// above is worse than ten unused strokes, so it cannot be a candidate, used or not.
    admit: [u32; KNOWN_WEIGHT_SLOTS],
}

impl Default for BestStrokes {
    fn default() -> Self {
        Self {
            unused: Vec::with_capacity(CANDIDATES + 1),
            used: Vec::with_capacity(CANDIDATES + 1),
            admit: [u32::MAX; KNOWN_WEIGHT_SLOTS],
        }
    }
}

impl BestStrokes {
    fn clear(&mut self) {
        self.unused.clear();
        self.used.clear();
        self.admit = [u32::MAX; KNOWN_WEIGHT_SLOTS];
    }

    /// Scores `strokes` (position, levels) with five table look-ups each and offers those under
    /// the threshold. A position may come twice (the sampling pass, then the full one).
    fn offer_all(
        &mut self,
        weighted_ranks: &[LevelTable; 5],
        index: &RankIndex,
        strokes: impl Iterator<Item = (usize, PackedStroke)>,
        used: &[bool],
    ) {
        // A loop per number of slots, so that unused slots cost nothing (they would add 0).
        match index.parameters.len() {
            5 => self.offer_slots::<5>(weighted_ranks, index, strokes, used),
            4 => self.offer_slots::<4>(weighted_ranks, index, strokes, used),
            3 => self.offer_slots::<3>(weighted_ranks, index, strokes, used),
            2 => self.offer_slots::<2>(weighted_ranks, index, strokes, used),
            _ => self.offer_slots::<1>(weighted_ranks, index, strokes, used),
        }
    }

    fn offer_slots<const SLOTS: usize>(
        &mut self,
        weighted_ranks: &[LevelTable; 5],
        index: &RankIndex,
        strokes: impl Iterator<Item = (usize, PackedStroke)>,
        used: &[bool],
    ) {
        for (position, stroke) in strokes {
            let sum = (0..SLOTS)
                .map(|k| weighted_ranks[k][stroke.level(k)])
                .sum::<u32>();
            let known_weight = stroke.known_weight();
            if sum <= self.admit[known_weight] {
                self.offer(
                    RankedStroke {
                        weighted_rank_sum: sum,
                        known_weight: known_weight as u32,
                        row: index.rows[position],
                        stroke,
                    },
                    used,
                    &index.known_weights,
                );
            }
        }
    }

    #[cold]
    fn offer(&mut self, stroke: RankedStroke, used: &[bool], known_weights: &[usize]) {
        let better = RankedStroke::better_than;
        if is_used(used, stroke.row as usize) {
            // Used strokes only matter while fewer than ten unused ones are known.
            if self.unused.len() < CANDIDATES {
                insert_bounded(&mut self.used, stroke, CANDIDATES, better);
            }
        } else if insert_bounded(&mut self.unused, stroke, CANDIDATES, better)
            && self.unused.len() == CANDIDATES
        {
            let worst = self.unused[CANDIDATES - 1];
            for &k in known_weights {
                // s / k ≤ worst.sum / worst.k  ⇔  s ≤ worst.sum · k / worst.k.
                let bound =
                    u64::from(worst.weighted_rank_sum) * k as u64 / u64::from(worst.known_weight);
                self.admit[k] = u32::try_from(bound).unwrap_or(u32::MAX);
            }
        }
    }
}

/// Distance mode: one pass over the table in row order, f64 scores.
fn distance_candidates(table: &StrokeColumns<'_>, query: &Query<'_>, out: &mut Vec<Candidate>) {
    let better =
        |a: &Candidate, b: &Candidate| (a.used, a.score, a.gesture) < (b.used, b.score, b.gesture);
    for g in 0..table.len() {
        let duration = f64::from(table.duration_s[g]);
        if !(duration >= MIN_STROKE_S && duration <= query.max_duration_s)
            || query.speaker.is_some_and(|s| table.speaker[g] != s)
            || !label_allowed(query.labels, table.label[g])
            || (query.no_repeat && is_used(query.used, g))
        {
            continue;
        }
        let mut sum = 0.0;
        let mut known = 0usize;
        for (p, &weight) in WEIGHTS.iter().enumerate() {
            let v = table.normalized[p][g];
            if v.is_nan() {
                continue;
            }
            known |= 1 << p;
            sum += weight * (f64::from(v) - query.target[p]).abs();
        }
        if known == 0 {
            continue;
        }
        let candidate = Candidate {
            gesture: g as u32,
            score: sum * RENORMALISATION[known],
            used: is_used(query.used, g),
        };
        insert_bounded(out, candidate, CANDIDATES, better);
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

/// Ranks of every level given how many gestures sit on each: merge the levels below the target
/// (nearest first) with those at or above it by distance, equally distant levels forming one
/// group that shares its rank. Distances are the f64 `|level − target|`, as in the definition.
fn rank_levels(histogram: &[u32], target: f64, ranks: &mut [u32]) {
    let n = histogram.len();
    let distance = |l: usize| (l as f64 - target).abs();
    // The next levels to place: `left − 1` below the target, `right` at or above it.
    let mut right = (target.ceil().max(0.0) as usize).min(n - 1);
    let mut left = right;
    let mut closer: u32 = 0;
    while left > 0 && right < n {
        let (below, above) = (distance(left - 1), distance(right));
        let rank = closer + 1;
        if below <= above {
            left -= 1;
            ranks[left] = rank;
            closer += histogram[left];
        }
        if above <= below {
            ranks[right] = rank;
            closer += histogram[right];
            right += 1;
        }
    }
    // One side is used up; the other continues in order of distance.
    for l in (0..left).rev() {
        ranks[l] = closer + 1;
        closer += histogram[l];
    }
    for l in right..n {
        ranks[l] = closer + 1;
        closer += histogram[l];
    }
}

/// Inserts `item` into `list` (sorted by `better`, at most `k` long) unless it is not better
/// than the k-th or is already there; true when it went in.
fn insert_bounded<T: Copy + PartialEq>(
    list: &mut Vec<T>,
    item: T,
    k: usize,
    better: impl Fn(&T, &T) -> bool,
) -> bool {
    if list.len() == k && list.last().is_some_and(|worst| !better(&item, worst)) {
        return false;
    }
    let at = list.partition_point(|c| better(c, &item));
    if list.get(at) == Some(&item) {
        return false;
    }
    list.insert(at, item);
    list.truncate(k);
    true
}

/// Fastest mean wrist speed of a movement between strokes (preparation, transition,
/// retraction), m/s. Synthesis moves on a cubic (Hermite) profile whose peak is 1.5 × its mean,
/// so these peak near 1.35 m/s: talking wrists stay mostly below 1.5 m/s
/// (`shared/docs/talking-gestures.md`).
pub const UNHURRIED_MEAN_M_S: f64 = 0.9;

/// Shortest movement between strokes, s.
pub const SHORTEST_MOVEMENT_S: f64 = 0.2;

/// The slowest stroke speed a movement is held to, m/s: a near-still stroke would otherwise ask
/// for seconds to cover a few centimetres.
const SLOWEST_STROKE_M_S: f64 = 0.1;

/// How long a movement of the wrists over `distance_m` takes next to a stroke of mean wrist
/// speed `stroke_m_s` (the slower of the two strokes, for a transition between them): never
/// faster on average than that stroke, nor than [`UNHURRIED_MEAN_M_S`], and at least
/// [`SHORTEST_MOVEMENT_S`]. Preparations, transitions and retractions all take this long.
pub fn unhurried_s(distance_m: f64, stroke_m_s: f64) -> f64 {
    let speed = stroke_m_s.clamp(SLOWEST_STROKE_M_S, UNHURRIED_MEAN_M_S);
    (distance_m / speed).max(SHORTEST_MOVEMENT_S)
}

/// What the per-slot planning reads of the table, beyond the search columns.
#[derive(Debug, Clone, Copy)]
pub struct Table<'a> {
    /// The search columns.
    pub columns: StrokeColumns<'a>,
    /// Rank mode's index over `columns`.
    pub rank_index: &'a RankIndex,
    /// Each stroke's wrists (left, right) at its first and at its last frame, body frame, m.
    pub wrists_m: &'a [[[[f64; 3]; 2]; 2]],
    /// The wrists in the rest pose, where the first preparation starts.
    pub rest_wrists_m: [[f64; 3]; 2],
    /// Each stroke's mean wrist speed, m/s (its raw `velocity`).
    pub speed_m_s: &'a [f32],
}

/// A request's matching settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlanSettings<'a> {
    /// Rank or distance scores.
    pub mode: MatchMode,
    /// Only strokes of this speaker, when set.
    pub speaker: Option<u32>,
    /// Only strokes whose label id is set here, when set.
    pub labels: Option<&'a [bool]>,
    /// Multipliers of the predictions before search, in [`PARAMETERS`](crate::params::PARAMETERS) order.
    pub scale: [f64; 5],
    /// Never reuse a stroke within the request.
    pub no_repeat: bool,
    /// Seed of the alternative takes; the deterministic best choice when unset.
    pub seed: Option<u64>,
}

/// A slot's chosen stroke, placed on the audio's time base.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlannedStroke {
    /// Index of the slot.
    pub slot: usize,
    /// Row of the stroke in the table.
    pub gesture: u32,
    /// Its score, lower is better.
    pub score: f64,
    /// How many candidates entered the transition choice.
    pub candidates_considered: usize,
    /// The normalised values searched for (after scaling).
    pub target: [f64; 5],
    /// Where the stroke sits: 55 % of it before the slot's peak.
    pub stroke: Interval,
}

/// A slot no stroke fits.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DroppedSlot {
    /// Index of the slot.
    pub slot: usize,
    /// Its pitch peak, s.
    pub pitch_peak_s: f64,
    /// The longest stroke there was room for (L_max), s.
    pub max_duration_s: f64,
    /// When strokes fitted but none could be reached unhurried in time: the closest one's need.
    pub closest: Option<TransitionNeed>,
}

/// The strokes of a request, in slot order, and the slots left without one.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Plan {
    /// One per slot that got a stroke, in time order.
    pub strokes: Vec<PlannedStroke>,
    /// The slots no stroke fits, in time order.
    pub dropped: Vec<DroppedSlot>,
}

/// Plans every slot in time order: its room (which depends on where the previous stroke ended),
/// the search, each candidate's transition need and the choice (`docs/architecture.md` §1
/// "Matching"). `predictions[k]` belongs to `slots[k]`.
pub fn plan(
    table: &Table<'_>,
    slots: &[GestureSlot],
    predictions: &[[f64; 5]],
    audio_duration_s: f64,
    settings: &PlanSettings<'_>,
) -> Plan {
    let duration_s = |g: u32| f64::from(table.columns.duration_s[g as usize]);
    let mut matcher = Matcher::new(table.columns.len());
    let mut used = vec![false; table.columns.len()];
    let mut candidates = Vec::with_capacity(CANDIDATES);
    let mut needs = Vec::with_capacity(CANDIDATES);
    let mut plan = Plan {
        strokes: Vec::with_capacity(slots.len()),
        dropped: Vec::new(),
    };
    for (k, (slot, prediction)) in slots.iter().zip(predictions).enumerate() {
        let previous = plan.strokes.last();
        let room = timing::stroke_room(
            slot.pitch_peak_s,
            previous.map(|c| c.stroke.end_s),
            slot.next_peak_s,
            audio_duration_s,
        );
        let max_duration_s = timing::max_stroke_s(slot.window_length_s, slot.pitch_peak_s, room);
        let target: [f64; 5] =
            std::array::from_fn(|p| (prediction[p] * settings.scale[p]).clamp(0.0, 1.0));
        let query = Query {
            target,
            max_duration_s,
            speaker: settings.speaker,
            labels: settings.labels,
            used: &used,
            no_repeat: settings.no_repeat,
            mode: settings.mode,
        };
        matcher.candidates(&table.columns, table.rank_index, &query, &mut candidates);
        let from = previous.map_or(table.rest_wrists_m, |c| {
            table.wrists_m[c.gesture as usize][1]
        });
        let speed_m_s = |g: u32| f64::from(table.speed_m_s[g as usize]);
        needs.clear();
        needs.extend(candidates.iter().map(|c| {
            let stroke = timing::place_stroke(slot.pitch_peak_s, duration_s(c.gesture));
            // The first stroke's preparation starts from rest at 0 s at the earliest, so that
            // the animation opens at rest.
            let (available_s, slower_m_s) = match previous {
                Some(p) => (
                    stroke.start_s - p.stroke.end_s,
                    speed_m_s(p.gesture).min(speed_m_s(c.gesture)),
                ),
                None => (stroke.start_s, speed_m_s(c.gesture)),
            };
            let distance_m = farthest_wrist_m(&from, &table.wrists_m[c.gesture as usize][0]);
            TransitionNeed {
                needed_s: unhurried_s(distance_m, slower_m_s),
                available_s,
            }
        }));
        // Each slot draws with its own seed, so a take does not depend on the slots before it.
        let seed = settings
            .seed
            .map(|s| s ^ (k as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15));
        let choice = match choose(&needs, seed) {
            Some(choice) if choice.feasible => choice,
            unreachable => {
                plan.dropped.push(DroppedSlot {
                    slot: k,
                    pitch_peak_s: slot.pitch_peak_s,
                    max_duration_s,
                    closest: unreachable.map(|c| needs[c.index]),
                });
                continue;
            }
        };
        let candidate = candidates[choice.index];
        used[candidate.gesture as usize] = true;
        plan.strokes.push(PlannedStroke {
            slot: k,
            gesture: candidate.gesture,
            score: candidate.score,
            candidates_considered: candidates.len(),
            target,
            stroke: timing::place_stroke(slot.pitch_peak_s, duration_s(candidate.gesture)),
        });
    }
    plan
}

/// What the transition choice needs to know about one candidate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TransitionNeed {
    /// How long an [`unhurried_s`] movement to the candidate's first pose takes, s.
    pub needed_s: f64,
    /// The time there is for it: from the previous stroke's end (0 s for the first stroke) to
    /// the candidate's start as it would be placed, s.
    pub available_s: f64,
}

impl TransitionNeed {
    fn feasible(&self) -> bool {
        self.needed_s <= self.available_s
    }

    /// How far the movement would overrun the time there is, s (≤ 0 when feasible).
    fn overrun_s(&self) -> f64 {
        self.needed_s - self.available_s
    }
}

/// The larger of the two wrists' (left, right) distances between two poses, m.
pub fn farthest_wrist_m(a: &[[f64; 3]; 2], b: &[[f64; 3]; 2]) -> f64 {
    let distance = |a: [f64; 3], b: [f64; 3]| DVec3::from(a).distance(DVec3::from(b));
    distance(a[0], b[0]).max(distance(a[1], b[1]))
}

/// The chosen candidate's index into the candidate list, and whether its transition is feasible.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Choice {
    /// Index into the candidate list.
    pub index: usize,
    /// Its movement fits the time there is.
    pub feasible: bool,
}

/// The transition choice over candidates (best first) with their needed speeds.
///
/// Without a seed: the best-scored feasible candidate (its movement fits its time), or — when
/// none is — the one that would overrun least (`feasible: false`). With a seed: a draw among
/// the feasible candidates with weight 1/(1 + position), reproducible per seed. `None` for an
/// empty list.
pub fn choose(needs: &[TransitionNeed], seed: Option<u64>) -> Option<Choice> {
    if needs.is_empty() {
        return None;
    }
    let feasible: Vec<usize> = (0..needs.len()).filter(|&i| needs[i].feasible()).collect();
    if feasible.is_empty() {
        let index = (0..needs.len())
            .min_by(|&a, &b| needs[a].overrun_s().total_cmp(&needs[b].overrun_s()))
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

    #[test]
    fn match_modes_are_the_tuning_tables_words() {
        let crate::tuning::Kind::Enum { words, default } = crate::tuning::MATCH_MODE.kind else {
            panic!("match_mode is a choice of words");
        };
        assert_eq!(default.parse(), Ok(MatchMode::default()));
        let modes: Vec<MatchMode> = words.iter().map(|w| w.parse().unwrap()).collect();
        assert_eq!(modes, [MatchMode::Rank, MatchMode::Distance]);
    }

    #[derive(Debug)]
    struct Table {
        normalized: [Vec<f32>; 5],
        duration_s: Vec<f32>,
        speaker: Vec<u32>,
        label: Vec<u32>,
    }

    impl Table {
        fn columns(&self) -> StrokeColumns<'_> {
            StrokeColumns {
                normalized: std::array::from_fn(|p| self.normalized[p].as_slice()),
                duration_s: &self.duration_s,
                speaker: &self.speaker,
                label: &self.label,
            }
        }
    }

    /// The definition, spelled out: filter, sort every parameter by distance, count strictly
    /// closer gestures, sum weighted ranks, sort the scores. Rank-mode scores are ordered by
    /// their exact value (Σ w10_p · rank_p over Σ_known w10_p, as fractions) and reported as the
    /// f64 Σ w_p · rank_p · (Σ_all w / Σ_known w), summed in parameter order.
    fn brute_force(table: &Table, query: &Query<'_>) -> Vec<Candidate> {
        let n = table.duration_s.len();
        let used = |g: usize| query.used.get(g).copied().unwrap_or(false);
        let eligible: Vec<usize> = (0..n)
            .filter(|&g| {
                let d = f64::from(table.duration_s[g]);
                d >= MIN_STROKE_S
                    && d <= query.max_duration_s
                    && query.speaker.is_none_or(|s| table.speaker[g] == s)
                    && query
                        .labels
                        .is_none_or(|l| l.get(table.label[g] as usize) == Some(&true))
                    && !(query.no_repeat && used(g))
            })
            .collect();
        let top = (RANK_LEVELS - 1) as f64;
        let grid = |v: f32| (f64::from(v).clamp(0.0, 1.0) * top).round();
        // (candidate, exact score as numerator / denominator)
        let mut all: Vec<(Candidate, u128, u128)> = Vec::new();
        for &g in &eligible {
            let mut sum = 0.0;
            let mut known = 0.0;
            let (mut exact_sum, mut exact_known) = (0u128, 0u128);
            for (p, &weight) in WEIGHTS.iter().enumerate() {
                let v = table.normalized[p][g];
                if v.is_nan() {
                    continue;
                }
                known += weight;
                let term = match query.mode {
                    MatchMode::Rank => {
                        let q = query.target[p].clamp(0.0, 1.0) * top;
                        let mine = (grid(v) - q).abs();
                        let mut distances: Vec<f64> = eligible
                            .iter()
                            .map(|&h| table.normalized[p][h])
                            .filter(|x| !x.is_nan())
                            .map(|x| (grid(x) - q).abs())
                            .collect();
                        distances.sort_by(f64::total_cmp);
                        let rank = 1 + distances.iter().filter(|&&d| d < mine).count();
                        let weight_x10 = (weight * 10.0).round() as u128;
                        exact_sum += weight_x10 * rank as u128;
                        exact_known += weight_x10;
                        rank as f64
                    }
                    MatchMode::Distance => (f64::from(v) - query.target[p]).abs(),
                };
                sum += weight * term;
            }
            if known > 0.0 {
                let candidate = Candidate {
                    gesture: g as u32,
                    score: sum * (WEIGHTS.iter().sum::<f64>() / known),
                    used: used(g),
                };
                all.push((candidate, exact_sum, exact_known));
            }
        }
        all.sort_by(
            |(a, a_sum, a_known), (b, b_sum, b_known)| match query.mode {
                MatchMode::Rank => {
                    (a.used, a_sum * b_known, a.gesture).cmp(&(b.used, b_sum * a_known, b.gesture))
                }
                MatchMode::Distance => (a.used, a.score, a.gesture)
                    .partial_cmp(&(b.used, b.score, b.gesture))
                    .unwrap(),
            },
        );
        all.into_iter()
            .take(CANDIDATES)
            .map(|(candidate, _, _)| candidate)
            .collect()
    }

    fn value() -> impl Strategy<Value = f32> {
        // Few distinct values so that ties are common; NaN for unknown parameters.
        prop_oneof![
            4 => (0u32..8).prop_map(|k| k as f32 / 7.0),
            2 => 0.0f32..=1.0,
            1 => Just(f32::NAN),
        ]
    }

    /// Durations around the filter's edges too: 0.2 s as f32 is above 0.2 as f64, its
    /// predecessor below; NaN passes no filter.
    fn duration() -> impl Strategy<Value = f32> {
        prop_oneof![
            6 => 0.1f32..2.0,
            2 => (0u32..6).prop_map(|k| 0.5 + k as f32 * 0.25),
            1 => Just(0.2f32),
            1 => Just(f32::from_bits(0.2f32.to_bits() - 1)),
            1 => Just(f32::NAN),
        ]
    }

    fn table(max: usize) -> impl Strategy<Value = Table> {
        (1..max).prop_flat_map(|n| {
            (
                proptest::array::uniform5(proptest::collection::vec(value(), n)),
                // Parameters the whole table lacks (as the shipped one lacks hand opening).
                proptest::array::uniform5(proptest::bool::weighted(0.2)),
                proptest::collection::vec(duration(), n),
                proptest::collection::vec(0u32..3, n),
                // Labels 0–2 and strokes without one.
                proptest::collection::vec(prop_oneof![3 => 0u32..3, 1 => Just(u32::MAX)], n),
            )
                .prop_map(|(mut normalized, lacking, duration_s, speaker, label)| {
                    for (column, lacking) in normalized.iter_mut().zip(lacking) {
                        if lacking {
                            column.fill(f32::NAN);
                        }
                    }
                    Table {
                        normalized,
                        duration_s,
                        speaker,
                        label,
                    }
                })
        })
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(1000))]

        #[test]
        fn search_equals_brute_force(
            table in table(90),
            target in proptest::array::uniform5(prop_oneof![
                3 => 0.0f64..=1.0,
                // On the grid or half-way between two levels: equal distances on both sides.
                1 => (0u32..=2046).prop_map(|k| f64::from(k) / 2.0 / 1023.0),
            ]),
            max_duration_s in prop_oneof![
                3 => 0.1f64..2.5,
                1 => (0u32..6).prop_map(|k| f64::from(0.5 + k as f32 * 0.25)),
                1 => Just(f64::from(0.2f32)),
            ],
            speaker in proptest::option::of(0u32..3),
            labels in proptest::option::of(proptest::collection::vec(any::<bool>(), 0..4)),
            used_seed in any::<u64>(),
            used_density in 0u32..4,
            no_repeat in any::<bool>(),
            distance in any::<bool>(),
            block_len in 1usize..12,
        ) {
            let n = table.duration_s.len();
            // None used (an empty slice), a few, or most of them.
            let used: Vec<bool> = match used_density {
                0 => Vec::new(),
                1 => (0..n).map(|g| (used_seed >> (g % 64)) & 7 == 0).collect(),
                2 => (0..n).map(|g| (used_seed >> (g % 64)) & 1 == 1).collect(),
                _ => (0..n).map(|g| (used_seed >> (g % 64)) & 7 != 0).collect(),
            };
            let query = Query {
                target,
                max_duration_s,
                speaker,
                labels: labels.as_deref(),
                used: &used,
                no_repeat,
                mode: if distance { MatchMode::Distance } else { MatchMode::Rank },
            };
            let mut matcher = Matcher::new(n);
            let mut found = Vec::new();
            let expected = brute_force(&table, &query);
            let index = RankIndex::with_block_len(&table.columns(), block_len);
            matcher.candidates(&table.columns(), &index, &query, &mut found);
            prop_assert_eq!(&found, &expected);
            // The default block length (one block here), and a reused matcher.
            let index = RankIndex::new(&table.columns());
            matcher.candidates(&table.columns(), &index, &query, &mut found);
            prop_assert_eq!(&found, &expected);
        }
    }

    /// A table of identical strokes but for the duration, in descending order of score as the
    /// duration grows: every stroke of the scan beats the ones before it.
    #[test]
    fn scores_improving_with_duration_still_give_the_best() {
        // One grid level per stroke: 1000 strokes over 1024 levels.
        let n = 1000;
        let value = |g: usize| g as f32 / (n - 1) as f32;
        let table = Table {
            normalized: std::array::from_fn(|p| {
                (0..n)
                    .map(|g| if p == 4 { f32::NAN } else { value(g) })
                    .collect()
            }),
            duration_s: (0..n).map(|g| 0.3 + g as f32 / n as f32).collect(),
            speaker: vec![0; n],
            label: vec![0; n],
        };
        let query = Query {
            target: [1.0; 5],
            max_duration_s: 2.0,
            speaker: None,
            labels: None,
            used: &[],
            no_repeat: false,
            mode: MatchMode::Rank,
        };
        let index = RankIndex::new(&table.columns());
        let mut out = Vec::new();
        Matcher::new(n).candidates(&table.columns(), &index, &query, &mut out);
        assert_eq!(out, brute_force(&table, &query));
        assert_eq!(out[0].gesture as usize, n - 1);
    }

    #[test]
    fn exact_ties_across_known_sets_order_by_row() {
        // Rows 0 and 1 both come third in their only known parameter (acceleration, velocity):
        // both scores are exactly 3 · Σw = 14.4, though the reported f64 values differ by an ulp
        // (14.4 and 14.399999999999999). Rows 2–5 share rank 1.
        let nan = f32::NAN;
        let table = Table {
            normalized: [
                vec![nan, 0.9, nan, nan, 0.5, 0.5],
                vec![0.9, nan, 0.5, 0.5, nan, nan],
                vec![nan; 6],
                vec![nan; 6],
                vec![nan; 6],
            ],
            duration_s: vec![1.0; 6],
            speaker: vec![0; 6],
            label: vec![0; 6],
        };
        let query = Query {
            target: [0.5; 5],
            max_duration_s: 2.0,
            speaker: None,
            labels: None,
            used: &[],
            no_repeat: false,
            mode: MatchMode::Rank,
        };
        let index = RankIndex::new(&table.columns());
        let mut out = Vec::new();
        Matcher::new(6).candidates(&table.columns(), &index, &query, &mut out);
        assert_eq!(
            out.iter().map(|c| c.gesture).collect::<Vec<_>>(),
            [2, 3, 4, 5, 0, 1]
        );
        assert_eq!(out[4].score, 14.4);
        assert_eq!(out[5].score, 14.399999999999999);
        assert_eq!(out, brute_force(&table, &query));
    }

    #[test]
    fn the_integer_weights_are_the_weights() {
        for (w, w10) in WEIGHTS.iter().zip(WEIGHTS_X10) {
            assert_eq!(f64::from(w10) / 10.0, *w);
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
            label: vec![0; 3],
        };
        let query = Query {
            target: [0.5; 5],
            max_duration_s: 2.0,
            speaker: None,
            labels: None,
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
            label: vec![0; 2],
        };
        let used = [true, false];
        let mut query = Query {
            target: [0.5; 5],
            max_duration_s: 2.0,
            speaker: None,
            labels: None,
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
        let need = |needed_s, available_s| TransitionNeed {
            needed_s,
            available_s,
        };
        let needs = [need(0.9, 0.3), need(0.5, 0.6), need(0.3, 0.6)];
        assert_eq!(
            choose(&needs, None),
            Some(Choice {
                index: 1,
                feasible: true
            })
        );
        let tight = [need(0.9, 0.3), need(0.5, 0.2), need(0.4, 0.2)];
        assert_eq!(
            choose(&tight, None),
            Some(Choice {
                index: 2,
                feasible: false
            })
        );
        assert_eq!(choose(&[], None), None);
    }

    #[test]
    fn a_seeded_choice_is_reproducible_and_stays_feasible() {
        let needs: Vec<TransitionNeed> = (0..10)
            .map(|i| TransitionNeed {
                needed_s: if i % 3 == 0 { 2.0 } else { 0.4 },
                available_s: 0.5,
            })
            .collect();
        let mut seen = std::collections::BTreeSet::new();
        for seed in 0..200u64 {
            let a = choose(&needs, Some(seed)).unwrap();
            assert_eq!(Some(a), choose(&needs, Some(seed)));
            assert!(a.feasible && needs[a.index].feasible());
            seen.insert(a.index);
        }
        assert!(
            seen.len() > 2,
            "the draw should reach several candidates: {seen:?}"
        );
    }

    #[test]
    fn the_farthest_wrist_sets_the_distance_and_movements_are_unhurried() {
        let from = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]];
        let to = [[0.3, 0.4, 0.0], [1.0, 0.0, 0.1]];
        assert!((farthest_wrist_m(&from, &to) - 0.5).abs() < 1e-12);
        // No faster than a slow stroke, nor than the cap next to a fast one, nor too short.
        assert!((unhurried_s(0.5, 0.25) - 2.0).abs() < 1e-12);
        assert!((unhurried_s(0.45, 3.0) - 0.45 / UNHURRIED_MEAN_M_S).abs() < 1e-12);
        assert_eq!(unhurried_s(0.0, 1.0), SHORTEST_MOVEMENT_S);
    }
}
