//! Pictures of a run: the map with the landmarks, the ground truth, the odometry alone and the
//! corrected path (metres, equal aspect ratio), and under it the position error and the pairs
//! per scan over time. Pure: values in, SVG text out; [`png_from_svg`] rasterises it.
//!
//! The statuses of `/posefix/alignment` are marked where the robust method had them: the path
//! written while the track was lost (status lost, dead reckoning) gets an orange halo on the
//! map and its time is shaded on the panels below; each relocalization is a purple diamond on
//! the map at its pose and a dashed line on the panels. Each mark has a legend entry, and only
//! marks that occur are drawn (a lecture run looks as before).
//!
//! The SVG is a function of its input only (fixed layout, fixed number formatting, no clock,
//! no randomness): the same run gives the same bytes. The PNG is too, for a given set of fonts
//! on the machine (the text is drawn with the first of DejaVu Sans, Arial, Helvetica or any
//! sans-serif font found).

use crate::core::correct::Status;
use crate::eval::{AlignmentRecord, Evaluation, TimedPose, TruthPose};
use crate::landmarks::LandmarkMap;
use std::collections::HashMap;
use std::fmt::Write as _;

/// Width of the picture, px.
const WIDTH: f64 = 1000.0;
const LEFT: f64 = 75.0;
const RIGHT: f64 = 25.0;
const PANEL_W: f64 = WIDTH - LEFT - RIGHT;
const MAP_MIN_H: f64 = 260.0;
const MAP_MAX_H: f64 = 720.0;
const ERROR_H: f64 = 190.0;
const PAIRS_H: f64 = 130.0;
const FONT: &str = "DejaVu Sans, Arial, Helvetica, sans-serif";

const TRUTH: &str = "#2ca02c";
const ODOMETRY: &str = "#d62728";
const CORRECTED: &str = "#1f77b4";
const LANDMARK: &str = "#7f7f7f";
const GRID: &str = "#e4e4e4";
/// Stretches where the track was lost (status lost): the path's halo, the time panels' spans.
const LOST: &str = "#ff7f0e";
/// Where tracking (re)started (status relocalized).
const RELOCALIZED: &str = "#9467bd";

/// Everything a plot shows.
#[derive(Debug, Clone, Copy)]
pub struct PlotData<'a> {
    pub title: &'a str,
    /// The summary figures, under the title.
    pub subtitle: &'a str,
    pub landmarks: Option<&'a LandmarkMap>,
    /// The ground truth, sorted by stamp.
    pub truth: &'a [TruthPose],
    pub odometry: Option<&'a [TimedPose]>,
    pub corrected: &'a [TimedPose],
    /// Per matched pose: stamp and position error, metres.
    pub error_corrected: &'a [(u64, f64)],
    pub error_odometry: &'a [(u64, f64)],
    pub alignments: &'a [AlignmentRecord],
}

/// The summary line of a plot: "mean error 82 mm corrected, 543 mm odometry, 268/278 scans
/// corrected".
pub fn subtitle(e: &Evaluation) -> String {
    let mut parts = Vec::new();
    if let Some(c) = e.corrected.ape {
        let mut s = format!("mean error {:.0} mm corrected", c.translation_m.mean * 1e3);
        if let Some(o) = e.odometry.as_ref().and_then(|o| o.ape) {
            let _ = write!(s, ", {:.0} mm odometry", o.translation_m.mean * 1e3);
        }
        parts.push(s);
    } else {
        parts.push("no ground truth matched".to_string());
    }
    parts.push(format!(
        "{}/{} scans corrected{}",
        e.scans.corrected,
        e.scans.aligned,
        e.scans.tracking_note()
    ));
    parts.join(", ")
}

/// A value in px, with one decimal (fixed formatting keeps the output deterministic).
fn px(v: f64) -> String {
    let s = format!("{v:.1}");
    if s == "-0.0" {
        "0.0".into()
    } else {
        s
    }
}

fn escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// A "nice" tick step (1, 2 or 5 times a power of ten) for about `target` ticks over `span`.
pub fn nice_step(span: f64, target: f64) -> f64 {
    if !(span > 0.0 && span.is_finite()) {
        return 1.0;
    }
    let raw = span / target.max(1.0);
    let mag = 10f64.powf(raw.log10().floor());
    let f = raw / mag;
    let nice = if f <= 1.0 {
        1.0
    } else if f <= 2.0 {
        2.0
    } else if f <= 5.0 {
        5.0
    } else {
        10.0
    };
    nice * mag
}

/// Tick values from `lo` to `hi` at multiples of `step`.
fn ticks(lo: f64, hi: f64, step: f64) -> Vec<f64> {
    let first = (lo / step - 1e-9).ceil() as i64;
    let last = (hi / step + 1e-9).floor() as i64;
    (first..=last).map(|k| k as f64 * step).collect()
}

/// A tick label with as many decimals as the step needs.
fn tick_label(v: f64, step: f64) -> String {
    let decimals = (-(step.log10().floor())).max(0.0) as usize;
    let s = format!("{v:.decimals$}");
    if s.starts_with('-') && s[1..].chars().all(|c| c == '0' || c == '.') {
        s[1..].to_string()
    } else {
        s
    }
}

/// A linear map from data to px on one axis.
#[derive(Debug, Clone, Copy)]
struct Axis {
    lo: f64,
    hi: f64,
    px_lo: f64,
    px_hi: f64,
}

impl Axis {
    fn at(&self, v: f64) -> f64 {
        self.px_lo + (v - self.lo) / (self.hi - self.lo) * (self.px_hi - self.px_lo)
    }
}

/// A panel: its px rectangle and data axes.
struct Panel {
    x: Axis,
    y: Axis,
    top: f64,
    height: f64,
}

impl Panel {
    fn point(&self, x: f64, y: f64) -> (f64, f64) {
        (self.x.at(x), self.y.at(y))
    }

    /// The frame, grid, ticks and axis labels.
    fn axes(&self, s: &mut String, xstep: f64, ystep: f64, xlabel: &str, ylabel: &str) {
        let (l, r) = (LEFT, LEFT + PANEL_W);
        let (t, b) = (self.top, self.top + self.height);
        let _ = writeln!(s, "<g class=\"grid\" stroke=\"{GRID}\" stroke-width=\"1\">");
        for v in ticks(self.x.lo, self.x.hi, xstep) {
            let x = px(self.x.at(v));
            let _ = writeln!(
                s,
                "<line x1=\"{x}\" y1=\"{}\" x2=\"{x}\" y2=\"{}\"/>",
                px(t),
                px(b)
            );
        }
        for v in ticks(self.y.lo, self.y.hi, ystep) {
            let y = px(self.y.at(v));
            let _ = writeln!(
                s,
                "<line x1=\"{}\" y1=\"{y}\" x2=\"{}\" y2=\"{y}\"/>",
                px(l),
                px(r)
            );
        }
        let _ = writeln!(s, "</g>");
        let _ = writeln!(
            s,
            "<rect x=\"{}\" y=\"{}\" width=\"{}\" height=\"{}\" fill=\"none\" stroke=\"#444\" stroke-width=\"1\"/>",
            px(l),
            px(t),
            px(PANEL_W),
            px(self.height)
        );
        let _ = writeln!(s, "<g class=\"ticks\" font-size=\"11\" fill=\"#333\">");
        for v in ticks(self.x.lo, self.x.hi, xstep) {
            let x = self.x.at(v);
            let _ = writeln!(
                s,
                "<line x1=\"{0}\" y1=\"{1}\" x2=\"{0}\" y2=\"{2}\" stroke=\"#444\"/><text x=\"{0}\" y=\"{3}\" text-anchor=\"middle\">{4}</text>",
                px(x),
                px(b),
                px(b + 4.0),
                px(b + 16.0),
                tick_label(v, xstep)
            );
        }
        for v in ticks(self.y.lo, self.y.hi, ystep) {
            let y = self.y.at(v);
            let _ = writeln!(
                s,
                "<line x1=\"{0}\" y1=\"{1}\" x2=\"{2}\" y2=\"{1}\" stroke=\"#444\"/><text x=\"{3}\" y=\"{4}\" text-anchor=\"end\">{5}</text>",
                px(l - 4.0),
                px(y),
                px(l),
                px(l - 7.0),
                px(y + 4.0),
                tick_label(v, ystep)
            );
        }
        let _ = writeln!(s, "</g>");
        let _ = writeln!(
            s,
            "<text x=\"{}\" y=\"{}\" font-size=\"12\" text-anchor=\"middle\">{}</text>",
            px(l + PANEL_W / 2.0),
            px(b + 32.0),
            escape(xlabel)
        );
        let (yx, yy) = (l - 52.0, t + self.height / 2.0);
        let _ = writeln!(
            s,
            "<text x=\"{0}\" y=\"{1}\" font-size=\"12\" text-anchor=\"middle\" transform=\"rotate(-90 {0} {1})\">{2}</text>",
            px(yx),
            px(yy),
            escape(ylabel)
        );
    }

    /// A polyline as one path, leaving out points closer than half a pixel to the last one.
    fn path(
        &self,
        s: &mut String,
        points: &[(f64, f64)],
        class: &str,
        stroke: &str,
        width: f64,
        extra: &str,
    ) {
        if points.is_empty() {
            return;
        }
        let mut d = String::new();
        let mut last: Option<(f64, f64)> = None;
        for (k, &(x, y)) in points.iter().enumerate() {
            let (px_x, px_y) = self.point(x, y);
            let keep = match last {
                None => true,
                Some((lx, ly)) => k + 1 == points.len() || (px_x - lx).hypot(px_y - ly) >= 0.5,
            };
            if keep {
                let _ = write!(
                    d,
                    "{}{} {}",
                    if last.is_none() { "M" } else { " L" },
                    px(px_x),
                    px(px_y)
                );
                last = Some((px_x, px_y));
            }
        }
        let _ = writeln!(
            s,
            "<path class=\"{class}\" d=\"{d}\" fill=\"none\" stroke=\"{stroke}\" stroke-width=\"{width}\" stroke-linejoin=\"round\" stroke-linecap=\"round\"{extra}/>"
        );
    }
}

/// A legend: coloured line samples with labels, in a row from (x, y).
fn legend(s: &mut String, x: f64, y: f64, items: &[(&str, &str, &str)]) {
    let mut cx = x;
    let _ = writeln!(s, "<g class=\"legend\" font-size=\"12\">");
    for (label, colour, kind) in items {
        match *kind {
            "circle" => {
                let _ = writeln!(
                    s,
                    "<circle cx=\"{}\" cy=\"{}\" r=\"5\" fill=\"#d9d9d9\" stroke=\"{colour}\" stroke-width=\"1.2\"/>",
                    px(cx + 10.0),
                    px(y)
                );
            }
            "bar" => {
                let _ = writeln!(
                    s,
                    "<rect x=\"{}\" y=\"{}\" width=\"6\" height=\"12\" fill=\"{colour}\"/>",
                    px(cx + 7.0),
                    px(y - 6.0)
                );
            }
            "span" => {
                let _ = writeln!(
                    s,
                    "<rect x=\"{}\" y=\"{}\" width=\"18\" height=\"12\" fill=\"{colour}\" fill-opacity=\"{LOST_OPACITY}\"/>",
                    px(cx + 2.0),
                    px(y - 6.0)
                );
            }
            "halo" => {
                let _ = writeln!(
                    s,
                    "<line x1=\"{}\" y1=\"{2}\" x2=\"{}\" y2=\"{2}\" stroke=\"{colour}\" stroke-width=\"{HALO_WIDTH}\" stroke-opacity=\"{HALO_OPACITY}\" stroke-linecap=\"round\"/>",
                    px(cx + 2.0),
                    px(cx + 20.0),
                    px(y)
                );
            }
            "diamond" => {
                let _ = writeln!(s, "{}", diamond(cx + 11.0, y, colour));
            }
            "vline" => {
                let _ = writeln!(
                    s,
                    "<line x1=\"{0}\" y1=\"{1}\" x2=\"{0}\" y2=\"{2}\" stroke=\"{colour}\" stroke-width=\"1.5\" stroke-dasharray=\"3 2\"/>",
                    px(cx + 11.0),
                    px(y - 7.0),
                    px(y + 7.0)
                );
            }
            dash => {
                let _ = writeln!(
                    s,
                    "<line x1=\"{}\" y1=\"{2}\" x2=\"{}\" y2=\"{2}\" stroke=\"{colour}\" stroke-width=\"2.5\"{3}/>",
                    px(cx),
                    px(cx + 22.0),
                    px(y),
                    if dash == "dash" { " stroke-dasharray=\"6 3\"" } else { "" }
                );
            }
        }
        let _ = writeln!(
            s,
            "<text x=\"{}\" y=\"{}\">{}</text>",
            px(cx + 28.0),
            px(y + 4.0),
            escape(label)
        );
        cx += 40.0 + 7.0 * label.chars().count() as f64;
    }
    let _ = writeln!(s, "</g>");
}

/// Opacity of a lost span on the time panels.
const LOST_OPACITY: &str = "0.25";
/// Width and opacity of the halo under the path where the track was lost.
const HALO_WIDTH: f64 = 7.0;
const HALO_OPACITY: &str = "0.45";

/// A relocalization's marker: a diamond centred on (x, y), px.
fn diamond(x: f64, y: f64, colour: &str) -> String {
    let r = 6.0;
    format!(
        "<path class=\"relocalized\" d=\"M{} {}L{} {}L{} {}L{} {}Z\" fill=\"{colour}\" stroke=\"#ffffff\" stroke-width=\"1\"/>",
        px(x),
        px(y - r),
        px(x + r),
        px(y),
        px(x),
        px(y + r),
        px(x - r),
        px(y)
    )
}

/// What the alignments say about tracking: the stretches where it was lost and the scans where
/// it (re)started, by stamp.
#[derive(Debug, Clone, Default, PartialEq)]
struct Tracking {
    /// From the first lost scan of a stretch to the scan after its last one (the last lost
    /// scan itself when the log ends lost).
    lost: Vec<(u64, u64)>,
    /// Stamps of the relocalized scans.
    relocalized: Vec<u64>,
    /// The status of each stamp.
    status: HashMap<u64, Status>,
}

impl Tracking {
    fn of(alignments: &[AlignmentRecord]) -> Tracking {
        let mut t = Tracking::default();
        let mut open: Option<(u64, u64)> = None;
        for a in alignments {
            let lost = a.status == Some(Status::Lost);
            match (&mut open, lost) {
                (None, true) => open = Some((a.stamp, a.stamp)),
                (Some(span), true) => span.1 = a.stamp,
                (Some((start, _)), false) => {
                    t.lost.push((*start, a.stamp));
                    open = None;
                }
                (None, false) => {}
            }
            if a.status == Some(Status::Relocalized) {
                t.relocalized.push(a.stamp);
            }
            if let Some(s) = a.status {
                t.status.insert(a.stamp, s);
            }
        }
        t.lost.extend(open);
        t
    }

    fn is_lost(&self, stamp: u64) -> bool {
        self.status.get(&stamp) == Some(&Status::Lost)
    }

    /// The legend items of the time panels' marks, for the marks there are.
    fn legend_items(&self) -> Vec<(&'static str, &'static str, &'static str)> {
        let mut items = Vec::new();
        if !self.lost.is_empty() {
            items.push(("lost", LOST, "span"));
        }
        if !self.relocalized.is_empty() {
            items.push(("relocalized", RELOCALIZED, "vline"));
        }
        items
    }

    /// The lost stretches as shaded spans and the relocalizations as dashed lines on a time
    /// panel (under its data).
    fn mark_time_panel(&self, s: &mut String, panel: &Panel, secs: impl Fn(u64) -> f64) {
        let (top, bottom) = (panel.top, panel.top + panel.height);
        if !self.lost.is_empty() {
            let _ = writeln!(
                s,
                "<g class=\"lost-spans\" fill=\"{LOST}\" fill-opacity=\"{LOST_OPACITY}\">"
            );
            for &(from, to) in &self.lost {
                let (x0, x1) = (panel.x.at(secs(from)), panel.x.at(secs(to)));
                // a single lost scan at the end still shows
                let w = (x1 - x0).max(1.5);
                let _ = writeln!(
                    s,
                    "<rect class=\"lost-span\" x=\"{}\" y=\"{}\" width=\"{}\" height=\"{}\"/>",
                    px(x0),
                    px(top),
                    px(w),
                    px(bottom - top)
                );
            }
            let _ = writeln!(s, "</g>");
        }
        if !self.relocalized.is_empty() {
            let mut d = String::new();
            for &at in &self.relocalized {
                let x = px(panel.x.at(secs(at)));
                let _ = write!(d, "M{x} {}V{}", px(top), px(bottom));
            }
            let _ = writeln!(
                s,
                "<path class=\"relocalized-time\" d=\"{d}\" fill=\"none\" stroke=\"{RELOCALIZED}\" stroke-width=\"1.5\" stroke-dasharray=\"3 2\"/>"
            );
        }
    }
}

/// Data bounds of the map: landmarks (with their radius) and all paths.
fn map_bounds(d: &PlotData<'_>) -> Option<(f64, f64, f64, f64)> {
    let mut b: Option<(f64, f64, f64, f64)> = None;
    let mut add = |x: f64, y: f64, r: f64| {
        if !(x.is_finite() && y.is_finite()) {
            return;
        }
        b = Some(match b {
            None => (x - r, y - r, x + r, y + r),
            Some((a, c, e, f)) => (a.min(x - r), c.min(y - r), e.max(x + r), f.max(y + r)),
        });
    };
    if let Some(l) = d.landmarks {
        for m in &l.landmarks {
            add(m.x, m.y, m.diameter / 2.0);
        }
    }
    for t in d.truth {
        add(t.position.x, t.position.y, 0.0);
    }
    for p in d.corrected.iter().chain(d.odometry.unwrap_or(&[])) {
        add(p.pose.translation.x, p.pose.translation.y, 0.0);
    }
    b
}

fn xy(p: &TimedPose) -> (f64, f64) {
    (p.pose.translation.x, p.pose.translation.y)
}

/// The stretches of the corrected path written while the track was lost, each from the pose
/// before it (the last one tracked) through its lost poses.
fn lost_runs(poses: &[TimedPose], tracking: &Tracking) -> Vec<Vec<(f64, f64)>> {
    let mut runs = Vec::new();
    if tracking.lost.is_empty() {
        return runs;
    }
    let mut run: Vec<(f64, f64)> = Vec::new();
    for (k, p) in poses.iter().enumerate() {
        if tracking.is_lost(p.stamp) {
            if run.is_empty() {
                if let Some(before) = k.checked_sub(1).map(|j| &poses[j]) {
                    run.push(xy(before));
                }
            }
            run.push(xy(p));
        } else if !run.is_empty() {
            runs.push(std::mem::take(&mut run));
        }
    }
    if !run.is_empty() {
        runs.push(run);
    }
    runs
}

/// Renders the plot as SVG text.
pub fn render_svg(d: &PlotData<'_>) -> String {
    let mut body = String::new();
    let mut y = 0.0;

    // title
    let _ = writeln!(
        body,
        "<text x=\"{}\" y=\"26\" font-size=\"18\" font-weight=\"bold\">{}</text>",
        px(LEFT),
        escape(d.title)
    );
    let _ = writeln!(
        body,
        "<text x=\"{}\" y=\"48\" font-size=\"14\" fill=\"#333\">{}</text>",
        px(LEFT),
        escape(d.subtitle)
    );
    y += 62.0;

    let tracking = Tracking::of(d.alignments);

    // legend of the map
    let mut items: Vec<(&str, &str, &str)> = Vec::new();
    if !d.truth.is_empty() {
        items.push(("ground truth", TRUTH, "line"));
    }
    if d.odometry.is_some() {
        items.push(("odometry alone", ODOMETRY, "dash"));
    }
    items.push(("corrected", CORRECTED, "line"));
    if d.landmarks.is_some() {
        items.push(("landmarks", LANDMARK, "circle"));
    }
    let lost_runs = lost_runs(d.corrected, &tracking);
    if !lost_runs.is_empty() {
        items.push(("lost (dead reckoning)", LOST, "halo"));
    }
    if !tracking.relocalized.is_empty() {
        items.push(("relocalized", RELOCALIZED, "diamond"));
    }
    legend(&mut body, LEFT, y + 6.0, &items);
    y += 22.0;

    // the map, equal aspect ratio
    let (x0, y0, x1, y1) = map_bounds(d).unwrap_or((0.0, 0.0, 1.0, 1.0));
    let (dx, dy) = ((x1 - x0).max(0.1), (y1 - y0).max(0.1));
    let (dx, dy) = (dx * 1.06, dy * 1.06);
    let map_h = (dy / dx * PANEL_W).clamp(MAP_MIN_H, MAP_MAX_H);
    let scale = (PANEL_W / dx).min(map_h / dy);
    let (cx, cy) = ((x0 + x1) / 2.0, (y0 + y1) / 2.0);
    let (hw, hh) = (PANEL_W / scale / 2.0, map_h / scale / 2.0);
    let map = Panel {
        x: Axis {
            lo: cx - hw,
            hi: cx + hw,
            px_lo: LEFT,
            px_hi: LEFT + PANEL_W,
        },
        y: Axis {
            lo: cy - hh,
            hi: cy + hh,
            px_lo: y + map_h,
            px_hi: y,
        },
        top: y,
        height: map_h,
    };
    let step = nice_step(2.0 * hw.max(hh), 14.0);
    map.axes(&mut body, step, step, "x [m]", "y [m]");
    let _ = writeln!(
        body,
        "<clipPath id=\"map-clip\"><rect x=\"{}\" y=\"{}\" width=\"{}\" height=\"{}\"/></clipPath>",
        px(LEFT),
        px(y),
        px(PANEL_W),
        px(map_h)
    );
    let _ = writeln!(body, "<g clip-path=\"url(#map-clip)\">");
    if let Some(l) = d.landmarks {
        let _ = writeln!(
            body,
            "<g class=\"landmarks\" font-size=\"10\" fill=\"#555\">"
        );
        for m in &l.landmarks {
            let (lx, ly) = map.point(m.x, m.y);
            let r = (m.diameter / 2.0 * scale).max(4.0);
            let _ = writeln!(
                body,
                "<circle cx=\"{}\" cy=\"{}\" r=\"{}\" fill=\"#d9d9d9\" stroke=\"{LANDMARK}\" stroke-width=\"1.2\"/><text x=\"{}\" y=\"{}\">{}</text>",
                px(lx),
                px(ly),
                px(r),
                px(lx + r + 2.0),
                px(ly - r - 1.0),
                m.id
            );
        }
        let _ = writeln!(body, "</g>");
    }
    let truth: Vec<(f64, f64)> = d
        .truth
        .iter()
        .map(|t| (t.position.x, t.position.y))
        .collect();
    map.path(&mut body, &truth, "truth", TRUTH, 2.5, "");
    if let Some(o) = d.odometry {
        let pts: Vec<(f64, f64)> = o.iter().map(xy).collect();
        map.path(
            &mut body,
            &pts,
            "odometry",
            ODOMETRY,
            1.6,
            " stroke-dasharray=\"6 3\"",
        );
    }
    // under the corrected path, a halo where it is dead reckoning
    let halo = format!(" stroke-opacity=\"{HALO_OPACITY}\"");
    for run in &lost_runs {
        map.path(&mut body, run, "corrected-lost", LOST, HALO_WIDTH, &halo);
    }
    let pts: Vec<(f64, f64)> = d.corrected.iter().map(xy).collect();
    map.path(&mut body, &pts, "corrected", CORRECTED, 1.6, "");
    if !tracking.relocalized.is_empty() {
        let _ = writeln!(body, "<g class=\"relocalizations\">");
        for p in d
            .corrected
            .iter()
            .filter(|p| tracking.status.get(&p.stamp) == Some(&Status::Relocalized))
        {
            let (rx, ry) = map.point(p.pose.translation.x, p.pose.translation.y);
            let _ = writeln!(body, "{}", diamond(rx, ry, RELOCALIZED));
        }
        let _ = writeln!(body, "</g>");
    }
    // the end of each path, where the drift shows most
    for (points, colour) in [
        (d.truth.last().map(|t| (t.position.x, t.position.y)), TRUTH),
        (d.odometry.and_then(|o| o.last()).map(xy), ODOMETRY),
        (d.corrected.last().map(xy), CORRECTED),
    ] {
        if let Some((ex, ey)) = points {
            let (ex, ey) = map.point(ex, ey);
            let _ = writeln!(
                body,
                "<circle class=\"end\" cx=\"{}\" cy=\"{}\" r=\"3.5\" fill=\"{colour}\"/>",
                px(ex),
                px(ey)
            );
        }
    }
    if let Some(first) = d.corrected.first() {
        let (sx, sy) = map.point(first.pose.translation.x, first.pose.translation.y);
        let _ = writeln!(
            body,
            "<circle class=\"start\" cx=\"{}\" cy=\"{}\" r=\"5\" fill=\"none\" stroke=\"#000\" stroke-width=\"1.5\"/><text x=\"{}\" y=\"{}\" font-size=\"11\">start</text>",
            px(sx),
            px(sy),
            px(sx + 7.0),
            px(sy + 14.0)
        );
    }
    let _ = writeln!(body, "</g>");
    y += map_h + 48.0;

    // time axis, shared by the panels below
    let t0 = d
        .corrected
        .first()
        .map(|p| p.stamp)
        .or_else(|| d.alignments.first().map(|a| a.stamp))
        .unwrap_or(0);
    let last = d
        .corrected
        .iter()
        .map(|p| p.stamp)
        .chain(d.alignments.iter().map(|a| a.stamp))
        .max()
        .unwrap_or(t0);
    let secs = |s: u64| (s as f64 - t0 as f64) * 1e-9;
    let t_hi = secs(last).max(1e-3);
    let t_step = nice_step(t_hi, 12.0);
    // a little room so that the first and last bars are not cut by the frame
    let pad = t_hi * 0.01;
    let time_axis = Axis {
        lo: -pad,
        hi: t_hi + pad,
        px_lo: LEFT,
        px_hi: LEFT + PANEL_W,
    };

    // position error over time
    if !d.error_corrected.is_empty() || !d.error_odometry.is_empty() {
        let _ = writeln!(
            body,
            "<text x=\"{}\" y=\"{}\" font-size=\"13\" font-weight=\"bold\">position error vs ground truth</text>",
            px(LEFT),
            px(y)
        );
        let mut items = vec![("corrected", CORRECTED, "line")];
        if !d.error_odometry.is_empty() {
            items.push(("odometry alone", ODOMETRY, "dash"));
        }
        items.extend(tracking.legend_items());
        legend(&mut body, LEFT + 260.0, y - 4.0, &items);
        y += 10.0;
        let e_max = d
            .error_corrected
            .iter()
            .chain(d.error_odometry)
            .map(|e| e.1)
            .fold(0.0, f64::max)
            .max(1e-3);
        let e_step = nice_step(e_max, 5.0);
        let e_hi = (e_max / e_step).ceil() * e_step;
        let panel = Panel {
            x: time_axis,
            y: Axis {
                lo: 0.0,
                hi: e_hi,
                px_lo: y + ERROR_H,
                px_hi: y,
            },
            top: y,
            height: ERROR_H,
        };
        panel.axes(&mut body, t_step, e_step, "time [s]", "error [m]");
        tracking.mark_time_panel(&mut body, &panel, secs);
        let series = |e: &[(u64, f64)]| e.iter().map(|&(s, v)| (secs(s), v)).collect::<Vec<_>>();
        panel.path(
            &mut body,
            &series(d.error_odometry),
            "error-odometry",
            ODOMETRY,
            1.4,
            " stroke-dasharray=\"6 3\"",
        );
        panel.path(
            &mut body,
            &series(d.error_corrected),
            "error-corrected",
            CORRECTED,
            1.4,
            "",
        );
        y += ERROR_H + 52.0;
    }

    // pairs per scan
    if !d.alignments.is_empty() {
        let _ = writeln!(
            body,
            "<text x=\"{}\" y=\"{}\" font-size=\"13\" font-weight=\"bold\">landmark pairs per scan</text>",
            px(LEFT),
            px(y)
        );
        let mut items = vec![
            ("corrected", CORRECTED, "bar"),
            ("no transform", ODOMETRY, "bar"),
        ];
        items.extend(tracking.legend_items());
        legend(&mut body, LEFT + 260.0, y - 4.0, &items);
        y += 10.0;
        let p_max = d
            .alignments
            .iter()
            .map(|a| a.pairs)
            .max()
            .unwrap_or(0)
            .max(1) as f64;
        let p_step = nice_step(p_max, 5.0).max(1.0);
        let p_hi = (p_max / p_step).ceil() * p_step;
        let panel = Panel {
            x: time_axis,
            y: Axis {
                lo: 0.0,
                hi: p_hi,
                px_lo: y + PAIRS_H,
                px_hi: y,
            },
            top: y,
            height: PAIRS_H,
        };
        panel.axes(&mut body, t_step, p_step, "time [s]", "pairs");
        tracking.mark_time_panel(&mut body, &panel, secs);
        let bar_w = (PANEL_W / d.alignments.len() as f64 * 0.7).clamp(0.6, 4.0);
        for (class, colour, corrected) in [
            ("pairs-corrected", CORRECTED, true),
            ("pairs-uncorrected", ODOMETRY, false),
        ] {
            let mut path = String::new();
            for a in d
                .alignments
                .iter()
                .filter(|a| a.transform.is_some() == corrected)
            {
                let x = panel.x.at(secs(a.stamp));
                let (top, bottom) = (panel.y.at(a.pairs as f64), panel.y.at(0.0));
                // a scan without a transform also gets a tick under the axis, seen at 0 pairs
                let bottom = if corrected { bottom } else { bottom + 5.0 };
                let _ = write!(path, "M{} {}V{}", px(x), px(bottom), px(top));
            }
            if !path.is_empty() {
                let _ = writeln!(
                    body,
                    "<path class=\"{class}\" d=\"{path}\" fill=\"none\" stroke=\"{colour}\" stroke-width=\"{}\"/>",
                    px(bar_w)
                );
            }
        }
        y += PAIRS_H + 42.0;
    }

    let height = y.ceil();
    let mut s = String::new();
    let _ = writeln!(
        s,
        "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{w}\" height=\"{height}\" viewBox=\"0 0 {w} {height}\" font-family=\"{FONT}\">",
        w = WIDTH
    );
    let _ = writeln!(s, "<rect width=\"100%\" height=\"100%\" fill=\"#ffffff\"/>");
    s.push_str(&body);
    s.push_str("</svg>\n");
    s
}

/// Rasterises an SVG of [`render_svg`] to PNG bytes at its own size.
pub fn png_from_svg(svg: &str) -> Result<Vec<u8>, String> {
    use resvg::{tiny_skia, usvg};
    let mut options = usvg::Options::default();
    options.fontdb_mut().load_system_fonts();
    let tree =
        usvg::Tree::from_str(svg, &options).map_err(|e| format!("SVG does not parse: {e}"))?;
    let size = tree.size().to_int_size();
    let mut pixmap = tiny_skia::Pixmap::new(size.width(), size.height())
        .ok_or_else(|| format!("cannot make a {}x{} picture", size.width(), size.height()))?;
    resvg::render(&tree, tiny_skia::Transform::default(), &mut pixmap.as_mut());
    pixmap
        .encode_png()
        .map_err(|e| format!("cannot encode PNG: {e}"))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::core::geometry::{pose, Point};

    #[test]
    fn nice_steps_and_ticks() {
        assert_eq!(nice_step(10.0, 10.0), 1.0);
        assert_eq!(nice_step(3.0, 10.0), 0.5);
        assert_eq!(nice_step(1.3, 5.0), 0.5);
        assert_eq!(nice_step(0.07, 5.0), 0.02);
        assert_eq!(ticks(-0.3, 1.1, 0.5), vec![0.0, 0.5, 1.0]);
        assert_eq!(tick_label(0.5, 0.5), "0.5");
        assert_eq!(tick_label(2.0, 1.0), "2");
        assert_eq!(tick_label(-0.0, 0.1), "0.0");
        assert_eq!(px(-0.01), "0.0");
    }

    fn data<'a>(
        poses: &'a [TimedPose],
        truth: &'a [TruthPose],
        errs: &'a [(u64, f64)],
        al: &'a [AlignmentRecord],
    ) -> PlotData<'a> {
        PlotData {
            title: "posefix: a <b> & c",
            subtitle: "mean error 1 mm corrected",
            landmarks: None,
            truth,
            odometry: Some(poses),
            corrected: poses,
            error_corrected: errs,
            error_odometry: errs,
            alignments: al,
        }
    }

    #[test]
    fn svg_has_the_parts_and_is_deterministic() {
        let poses: Vec<TimedPose> = (0..20)
            .map(|i| TimedPose {
                stamp: i * 100_000_000,
                pose: pose(0.1 * i as f64, 0.05 * i as f64, 0.0),
            })
            .collect();
        let truth: Vec<TruthPose> = poses
            .iter()
            .map(|p| TruthPose {
                stamp: p.stamp,
                position: Point::new(p.pose.translation.x, 0.0),
                yaw: None,
            })
            .collect();
        let errs: Vec<(u64, f64)> = poses
            .iter()
            .map(|p| (p.stamp, p.pose.translation.y))
            .collect();
        let al: Vec<AlignmentRecord> = poses
            .iter()
            .enumerate()
            .map(|(i, p)| AlignmentRecord {
                stamp: p.stamp,
                status: Some(Status::TooFewPairs),
                detections: 3,
                pairs: (i % 4) as u32,
                inliers: (i % 4) as u32,
                outliers: 0,
                transform: None,
                residual_rms: 0.0,
                landmarks: Vec::new(),
            })
            .collect();
        let svg = render_svg(&data(&poses, &truth, &errs, &al));
        assert!(svg.starts_with("<svg "));
        assert!(svg.ends_with("</svg>\n"));
        for part in [
            "class=\"truth\"",
            "class=\"odometry\"",
            "class=\"corrected\"",
            "class=\"error-corrected\"",
            "class=\"pairs-uncorrected\"",
            "ground truth",
            "x [m]",
            "a &lt;b&gt; &amp; c",
        ] {
            assert!(svg.contains(part), "no {part}");
        }
        assert_eq!(svg, render_svg(&data(&poses, &truth, &errs, &al)));
        // the lecture's statuses only: no tracking marks, no legend for them
        for part in ["lost", "relocalized"] {
            assert!(!svg.contains(part), "{part} in a run that was never lost");
        }
        let png = png_from_svg(&svg).unwrap();
        assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
    }

    #[test]
    fn lost_stretches_and_relocalizations_are_marked() {
        // scans 5..8 lost, 8 relocalized; 14 relocalized by a consensus; the log ends lost
        let status = |i: u64| match i {
            5..=7 | 18..=19 => Status::Lost,
            8 | 14 => Status::Relocalized,
            _ => Status::Corrected,
        };
        let poses: Vec<TimedPose> = (0..20)
            .map(|i| TimedPose {
                stamp: i * 100_000_000,
                pose: pose(0.1 * i as f64, 0.0, 0.0),
            })
            .collect();
        let errs: Vec<(u64, f64)> = poses.iter().map(|p| (p.stamp, 0.01)).collect();
        let al: Vec<AlignmentRecord> = poses
            .iter()
            .enumerate()
            .map(|(i, p)| AlignmentRecord {
                stamp: p.stamp,
                status: Some(status(i as u64)),
                detections: 3,
                pairs: 2,
                inliers: 2,
                outliers: 1,
                transform: None,
                residual_rms: 0.0,
                landmarks: Vec::new(),
            })
            .collect();
        let tracking = Tracking::of(&al);
        assert_eq!(
            tracking.lost,
            [(500_000_000, 800_000_000), (1_800_000_000, 1_900_000_000)]
        );
        assert_eq!(tracking.relocalized, [800_000_000, 1_400_000_000]);
        // the path's lost stretches start at the last tracked pose
        let runs = lost_runs(&poses, &tracking);
        assert_eq!(runs.len(), 2);
        assert_eq!(runs[0].len(), 4);
        assert!((runs[0][0].0 - 0.4).abs() < 1e-12 && (runs[0][3].0 - 0.7).abs() < 1e-12);
        assert_eq!(runs[1].len(), 3);
        let svg = render_svg(&data(&poses, &[], &errs, &al));
        let count = |needle: &str| svg.matches(needle).count();
        assert_eq!(count("class=\"corrected-lost\""), 2, "{svg}");
        // two on the map and one in its legend
        assert_eq!(count("class=\"relocalized\""), 2 + 1);
        // two spans on each time panel
        assert_eq!(count("class=\"lost-span\""), 2 * 2);
        assert_eq!(count("class=\"relocalized-time\""), 2);
        for label in [">lost (dead reckoning)<", ">lost<", ">relocalized<"] {
            assert!(svg.contains(label), "no legend {label}");
        }
        assert!(png_from_svg(&svg).is_ok());
    }

    #[test]
    fn an_empty_run_still_draws() {
        let svg = render_svg(&data(&[], &[], &[], &[]));
        assert!(svg.starts_with("<svg ") && svg.contains("corrected"));
    }
}
