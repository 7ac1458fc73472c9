//! The contact sheet: the body at each stroke's middle (front and side views, stick figures of
//! every bone in the body frame) above a timeline of both wrists' pelvis-relative speed with the
//! phases shaded and each stroke's number and label written at its middle. Drawn with plotters
//! on its bitmap backend, text in the DejaVu Sans subset compiled into the binary
//! (`assets/fonts/`, so no system font library is needed), encoded as PNG.
//!
//! Views: the front view looks along −Z at a body facing +Z (the standard rig's and the Bandai
//! skeleton's facing), so the body's left hand is on the picture's right, as when facing a
//! person; the side view looks from the body's right (+Z to the picture's right). Every body is
//! drawn at one scale, so sizes compare across the sheet.

use std::sync::OnceLock;

use glam::DVec3;
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::FontStyle;

use super::{Animation, PreviewError, StrokeMark, Strokes};

/// The text face (DejaVu Sans, printable ASCII and a few symbols; Bitstream Vera licence).
const FONT: &[u8] = include_bytes!("../../assets/fonts/DejaVuSans-subset.ttf");
/// The family name the font is registered under with plotters.
const FAMILY: &str = "sans-serif";
/// The most bodies drawn; more strokes are sampled evenly (the timeline shows them all).
pub const MAX_BODIES: usize = 24;

/// Colours: the left arm, the right arm, the rest of the body.
const LEFT: RGBColor = RGBColor(30, 100, 200);
const RIGHT: RGBColor = RGBColor(210, 50, 40);
const TRUNK: RGBColor = RGBColor(70, 70, 70);
const PREPARATION: RGBColor = RGBColor(255, 200, 120);
const STROKE: RGBColor = RGBColor(120, 200, 120);
const RETRACTION: RGBColor = RGBColor(180, 180, 230);

/// The sheet's size in pixels.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SheetSize {
    /// Width, px.
    pub width: u32,
    /// Height, px.
    pub height: u32,
}

impl SheetSize {
    /// Smallest side, px (the timeline and one row of bodies need that much).
    pub const MIN: u32 = 320;
    /// Largest side, px (64 Mpx of RGB at most).
    pub const MAX: u32 = 8000;

    /// A validated size.
    ///
    /// # Errors
    /// [`PreviewError::Size`] when a side is out of range.
    pub fn new(width: u32, height: u32) -> Result<Self, PreviewError> {
        let ok = |v: u32| (Self::MIN..=Self::MAX).contains(&v);
        if ok(width) && ok(height) {
            Ok(Self { width, height })
        } else {
            Err(PreviewError::Size {
                width,
                height,
                min: Self::MIN,
                max: Self::MAX,
            })
        }
    }
}

/// Draws the sheet of `animation` with `strokes` and encodes it as an RGB PNG of `size`.
///
/// # Errors
/// [`PreviewError::Draw`] if plotters or the encoder fail (not the input's fault).
pub fn draw_png(
    animation: &Animation,
    strokes: &Strokes,
    size: SheetSize,
) -> Result<Vec<u8>, PreviewError> {
    register_font()?;
    let (w, h) = (size.width, size.height);
    let mut rgb = vec![0u8; w as usize * h as usize * 3];
    {
        let root = BitMapBackend::with_buffer(&mut rgb, (w, h)).into_drawing_area();
        root.fill(&WHITE).map_err(draw_error)?;
        let (bodies, timeline) = root.split_vertically(h * 3 / 5);
        draw_bodies(&bodies, animation, &strokes.marks)?;
        draw_timeline(&timeline, animation, &strokes.marks)?;
        root.present().map_err(draw_error)?;
    }
    let mut png = Vec::new();
    let mut encoder = png::Encoder::new(&mut png, w, h);
    encoder.set_color(png::ColorType::Rgb);
    encoder.set_depth(png::BitDepth::Eight);
    let mut writer = encoder
        .write_header()
        .map_err(|e| PreviewError::Draw(e.to_string()))?;
    writer
        .write_image_data(&rgb)
        .map_err(|e| PreviewError::Draw(e.to_string()))?;
    writer
        .finish()
        .map_err(|e| PreviewError::Draw(e.to_string()))?;
    Ok(png)
}

fn draw_error(e: impl std::fmt::Display) -> PreviewError {
    PreviewError::Draw(e.to_string())
}

/// plotters' `ab_glyph` backend draws only registered fonts; registration is process-wide.
fn register_font() -> Result<(), PreviewError> {
    static REGISTERED: OnceLock<bool> = OnceLock::new();
    let ok = *REGISTERED
        .get_or_init(|| plotters::style::register_font(FAMILY, FontStyle::Normal, FONT).is_ok());
    if ok {
        Ok(())
    } else {
        Err(PreviewError::Draw(
            "the compiled-in font did not load".into(),
        ))
    }
}

/// Which of `n` strokes get a body: all, or [`MAX_BODIES`] spread evenly.
fn drawn(n: usize) -> Vec<usize> {
    if n <= MAX_BODIES {
        (0..n).collect()
    } else {
        (0..MAX_BODIES)
            .map(|k| (k * (n - 1) + (MAX_BODIES - 1) / 2) / (MAX_BODIES - 1))
            .collect()
    }
}

/// Front view: (x, y); side view: (z, y).
fn front(p: DVec3) -> (f64, f64) {
    (p.x, p.y)
}
fn side(p: DVec3) -> (f64, f64) {
    (p.z, p.y)
}

/// The extent of a view over some poses: (min, max) horizontally and vertically.
#[derive(Debug, Clone, Copy)]
struct Extent {
    h: (f64, f64),
    v: (f64, f64),
}

impl Extent {
    fn of<'a>(poses: impl Iterator<Item = &'a [DVec3]>, view: fn(DVec3) -> (f64, f64)) -> Self {
        let mut e = Extent {
            h: (f64::INFINITY, f64::NEG_INFINITY),
            v: (f64::INFINITY, f64::NEG_INFINITY),
        };
        for p in poses.flatten() {
            let (x, y) = view(*p);
            e.h = (e.h.0.min(x), e.h.1.max(x));
            e.v = (e.v.0.min(y), e.v.1.max(y));
        }
        e
    }
    fn width(&self) -> f64 {
        (self.h.1 - self.h.0).max(1e-3)
    }
    fn height(&self) -> f64 {
        (self.v.1 - self.v.0).max(1e-3)
    }
}

fn draw_bodies<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    animation: &Animation,
    marks: &[StrokeMark],
) -> Result<(), PreviewError> {
    let (w, h) = area.dim_in_pixel();
    let picks = drawn(marks.len());
    let title_style = (FAMILY, 14).into_font().color(&BLACK);
    if picks.is_empty() {
        area.draw(&Text::new(
            "no strokes: nothing to pose (the timeline shows the wrists)".to_owned(),
            (12, 12),
            title_style,
        ))
        .map_err(draw_error)?;
        return Ok(());
    }
    let frames: Vec<usize> = picks
        .iter()
        .map(|&i| animation.frame_at(marks[i].middle_s()))
        .collect();
    let fronts = Extent::of(frames.iter().map(|&f| animation.pose(f)), front);
    let sides = Extent::of(frames.iter().map(|&f| animation.pose(f)), side);
    let body_w = fronts.width() + sides.width();
    let body_h = fronts.height().max(sides.height());
    // The grid whose cells give the bodies the largest scale.
    const TITLE_PX: f64 = 34.0;
    const PAD_PX: f64 = 8.0;
    const NAME_PX: f64 = 18.0;
    let scale_for = |cols: usize| {
        let rows = picks.len().div_ceil(cols);
        let cell_w = f64::from(w) / cols as f64 - 3.0 * PAD_PX;
        let cell_h = f64::from(h) / rows as f64 - TITLE_PX - NAME_PX - 2.0 * PAD_PX;
        (cell_w / body_w).min(cell_h / body_h)
    };
    let cols = (1..=picks.len())
        .max_by(|&a, &b| scale_for(a).total_cmp(&scale_for(b)))
        .unwrap_or(1);
    let scale = scale_for(cols).max(1.0);
    let rows = picks.len().div_ceil(cols);
    let cells = area.split_evenly((rows, cols));
    let label_style = (FAMILY, 13).into_font().color(&BLACK);
    for ((&i, &f), cell) in picks.iter().zip(&frames).zip(&cells) {
        let mark = &marks[i];
        // Index and label, then the time: two short lines fit the narrow cells of a long take.
        for (line, text) in [
            format!("{i}  {}", mark.label),
            format!("{:.2} s", mark.middle_s()),
        ]
        .into_iter()
        .enumerate()
        {
            cell.draw(&Text::new(
                text,
                (PAD_PX as i32, 2 + 16 * line as i32),
                title_style.clone(),
            ))
            .map_err(draw_error)?;
        }
        let (cw, ch) = cell.dim_in_pixel();
        let top = TITLE_PX + PAD_PX;
        let usable_w = f64::from(cw) - 3.0 * PAD_PX;
        // The two views share the cell's width in proportion to their extents.
        let front_w = usable_w * fronts.width() / body_w;
        let views = [
            (
                front as fn(DVec3) -> (f64, f64),
                fronts,
                PAD_PX,
                front_w,
                "front",
            ),
            (
                side,
                sides,
                2.0 * PAD_PX + front_w,
                usable_w - front_w,
                "side",
            ),
        ];
        for (view, extent, left_px, width_px, name) in views {
            let centre_h = 0.5 * (extent.h.0 + extent.h.1);
            let centre_v = 0.5 * (fronts.v.0.min(sides.v.0) + fronts.v.1.max(sides.v.1));
            let mid_x = left_px + 0.5 * width_px;
            let mid_y = top + 0.5 * (f64::from(ch) - top - NAME_PX - PAD_PX);
            let to_px = |p: DVec3| {
                let (x, y) = view(p);
                (
                    (mid_x + (x - centre_h) * scale).round() as i32,
                    (mid_y - (y - centre_v) * scale).round() as i32,
                )
            };
            draw_skeleton(cell, animation, animation.pose(f), to_px)?;
            // The view's name centred under the lowest point any body reaches.
            let below_px = mid_y + (centre_v - fronts.v.0.min(sides.v.0)) * scale + 4.0;
            let name_w = cell
                .estimate_text_size(name, &label_style)
                .map_or(0, |(w, _)| w as i32);
            cell.draw(&Text::new(
                name,
                (mid_x as i32 - name_w / 2, below_px as i32),
                label_style.clone(),
            ))
            .map_err(draw_error)?;
        }
    }
    Ok(())
}

fn draw_skeleton<DB: DrawingBackend>(
    cell: &DrawingArea<DB, Shift>,
    animation: &Animation,
    pose: &[DVec3],
    to_px: impl Fn(DVec3) -> (i32, i32),
) -> Result<(), PreviewError> {
    let skeleton = animation.skeleton();
    let roles = animation.roles();
    let arm_top = |arm: &crate::motion::ArmRoles| arm.clavicle.unwrap_or(arm.shoulder);
    let colour = |node: usize| {
        let in_arm = |top: usize| node == top || skeleton.is_descendant(node, top);
        if in_arm(arm_top(&roles.left)) {
            LEFT
        } else if in_arm(arm_top(&roles.right)) {
            RIGHT
        } else {
            TRUNK
        }
    };
    for (node, joint) in skeleton.joints().iter().enumerate() {
        let Some(parent) = joint.parent else { continue };
        cell.draw(&PathElement::new(
            vec![to_px(pose[parent]), to_px(pose[node])],
            colour(node).stroke_width(2),
        ))
        .map_err(draw_error)?;
    }
    for (wrist, c) in [(roles.left.wrist, LEFT), (roles.right.wrist, RIGHT)] {
        cell.draw(&Circle::new(to_px(pose[wrist]), 3, c.filled()))
            .map_err(draw_error)?;
    }
    let head = to_px(pose[animation.head_top()]);
    cell.draw(&Circle::new(head, 4, TRUNK.stroke_width(2)))
        .map_err(draw_error)?;
    Ok(())
}

fn draw_timeline<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    animation: &Animation,
    marks: &[StrokeMark],
) -> Result<(), PreviewError> {
    let roles = animation.roles();
    let fps = animation.fps();
    let speeds = |wrist: usize| -> Vec<(f64, f64)> {
        (1..animation.frames())
            .map(|f| ((f as f64 - 0.5) / fps, animation.wrist_speed_m_s(wrist, f)))
            .collect()
    };
    let (left, right) = (speeds(roles.left.wrist), speeds(roles.right.wrist));
    let top_speed = left
        .iter()
        .chain(&right)
        .map(|&(_, v)| v)
        .fold(0.5, f64::max);
    // Head room above the fastest sample for the labels.
    let y_max = top_speed * 1.3;
    let end_s = animation.duration_s().max(1.0 / fps);
    let mut chart = ChartBuilder::on(area)
        .margin(10)
        .x_label_area_size(36)
        .y_label_area_size(52)
        .build_cartesian_2d(0.0..end_s, 0.0..y_max)
        .map_err(draw_error)?;
    chart
        .configure_mesh()
        .disable_mesh()
        .x_desc("time (s)")
        .y_desc("wrist speed, pelvis-relative (m/s)")
        .label_style((FAMILY, 14))
        .axis_desc_style((FAMILY, 15))
        .draw()
        .map_err(draw_error)?;
    let band = |span: super::Span, colour: RGBColor| {
        Rectangle::new(
            [(span.start_s, 0.0), (span.end_s, y_max)],
            colour.mix(0.45).filled(),
        )
    };
    for mark in marks {
        let phases = [
            (mark.preparation, PREPARATION),
            (Some(mark.stroke), STROKE),
            (mark.retraction, RETRACTION),
        ];
        chart
            .draw_series(
                phases
                    .into_iter()
                    .filter_map(|(span, colour)| span.map(|s| band(s, colour))),
            )
            .map_err(draw_error)?;
    }
    chart
        .draw_series(LineSeries::new(left, LEFT.stroke_width(2)))
        .map_err(draw_error)?
        .label("left wrist")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], LEFT.stroke_width(2)));
    chart
        .draw_series(LineSeries::new(right, RIGHT.stroke_width(2)))
        .map_err(draw_error)?
        .label("right wrist")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], RIGHT.stroke_width(2)));
    // The phase colours in the legend: empty series that only carry a key.
    for (name, colour) in [
        ("preparation", PREPARATION),
        ("stroke", STROKE),
        ("retraction", RETRACTION),
    ] {
        chart
            .draw_series(std::iter::empty::<Rectangle<(f64, f64)>>())
            .map_err(draw_error)?
            .label(name)
            .legend(move |(x, y)| {
                Rectangle::new([(x, y - 5), (x + 20, y + 5)], colour.mix(0.45).filled())
            });
    }
    // Labels in three staggered rows so that neighbours do not overwrite each other; with more
    // strokes than bodies, only the strokes that have a body above are labelled.
    let label_style = (FAMILY, 13).into_font().color(&BLACK);
    chart
        .draw_series(drawn(marks.len()).into_iter().enumerate().map(|(k, i)| {
            let m = &marks[i];
            let row = (k % 3) as f64;
            Text::new(
                format!("{i} {}", m.label),
                (m.stroke.start_s, y_max * (0.98 - 0.07 * row)),
                label_style.clone(),
            )
        }))
        .map_err(draw_error)?;
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font((FAMILY, 14))
        .draw()
        .map_err(draw_error)?;
    Ok(())
}
