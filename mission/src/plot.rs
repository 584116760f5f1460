//! `plot.svg` (written by hand: it is text) and `plot.png` (rasterized with resvg/tiny-skia):
//! the world, obstacles and their inflation, planned paths, executed trajectories, formation
//! snapshots, mode switches and faults.

use std::fmt::Write as _;

use lcm_types::shoal::Path as PathMsg;

use crate::measure::analysis::PlotData;
use crate::measure::summary::Summary;
use crate::scenario::{Scenario, WorldKind};

const COLORS: [&str; 8] = [
    "#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#17becf", "#8c564b", "#e377c2",
];
const MAX_W_PX: f64 = 1100.0;
const MAX_H_PX: f64 = 800.0;
/// White outline behind labels.
const HALO: &str =
    r##"paint-order="stroke" stroke="#ffffff" stroke-width="3" stroke-linejoin="round""##;
const LEGEND_W: f64 = 330.0;

/// World to pixel mapping.
struct View {
    min: [f64; 2],
    scale: f64,
    height_px: f64,
    pad: f64,
}

impl View {
    fn x(&self, x: f64) -> f64 {
        self.pad + (x - self.min[0]) * self.scale
    }
    fn y(&self, y: f64) -> f64 {
        self.pad + self.height_px - (y - self.min[1]) * self.scale
    }
    fn len(&self, l: f64) -> f64 {
        l * self.scale
    }
}

fn esc(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}

fn polyline(v: &View, pts: impl Iterator<Item = (f64, f64)>) -> String {
    let mut s = String::new();
    for (x, y) in pts {
        let _ = write!(s, "{:.1},{:.1} ", v.x(x), v.y(y));
    }
    s
}

fn extent(s: &Scenario, d: &PlotData) -> ([f64; 2], [f64; 2]) {
    let inflation = s.inflation_m();
    let g = s.goal.position_m;
    let (mut lo, mut hi) = (g, g);
    let mut grow = |x: f64, y: f64, r: f64| {
        lo = [lo[0].min(x - r), lo[1].min(y - r)];
        hi = [hi[0].max(x + r), hi[1].max(y + r)];
    };
    for t in d.trajectories.values() {
        for &(_, x, y) in t {
            grow(x, y, s.robot.radius_m);
        }
    }
    for r in &s.robots {
        grow(r.start_m[0], r.start_m[1], s.robot.radius_m);
    }
    for o in &s.obstacles {
        grow(o.position_m[0], o.position_m[1], o.radius_m + inflation);
    }
    let m = (0.06 * (hi[0] - lo[0]).max(hi[1] - lo[1])).max(0.1);
    let (mut lo, mut hi) = ([lo[0] - m, lo[1] - m], [hi[0] + m, hi[1] + m]);
    // A tank is drawn whole; open water is cropped to what happened.
    if s.world.kind == WorldKind::Tank {
        let w = &s.world;
        let wm = 0.04 * (w.max_m[0] - w.min_m[0]).max(w.max_m[1] - w.min_m[1]);
        lo = [lo[0].min(w.min_m[0] - wm), lo[1].min(w.min_m[1] - wm)];
        hi = [hi[0].max(w.max_m[0] + wm), hi[1].max(w.max_m[1] + wm)];
    }
    (lo, hi)
}

/// The plot as SVG text.
pub fn render_svg(s: &Scenario, d: &PlotData, summary: &Summary) -> String {
    let (lo, hi) = extent(s, d);
    let scale = (MAX_W_PX / (hi[0] - lo[0])).min(MAX_H_PX / (hi[1] - lo[1]));
    let pad = 40.0;
    let v = View {
        min: lo,
        scale,
        height_px: (hi[1] - lo[1]) * scale,
        pad,
    };
    let w_px = (hi[0] - lo[0]) * scale + 2.0 * pad + LEGEND_W;
    let h_px = (v.height_px + 2.0 * pad).max(560.0);
    let r_robot = s.robot.radius_m;
    let inflation = s.inflation_m();
    let stroke = (1.5f64).max(v.len(0.01));
    let mut o = String::new();
    let _ = writeln!(
        o,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{w_px:.0}" height="{h_px:.0}" viewBox="0 0 {w_px:.0} {h_px:.0}" font-family="DejaVu Sans, sans-serif">"#
    );
    let _ = writeln!(
        o,
        r##"<rect x="0" y="0" width="{w_px:.0}" height="{h_px:.0}" fill="#ffffff"/>"##
    );
    // Water / tank (open water clipped to the view).
    let (wmin, wmax) = match s.world.kind {
        WorldKind::Tank => (s.world.min_m, s.world.max_m),
        WorldKind::OpenWater => (
            [s.world.min_m[0].max(lo[0]), s.world.min_m[1].max(lo[1])],
            [s.world.max_m[0].min(hi[0]), s.world.max_m[1].min(hi[1])],
        ),
    };
    let (x0, y1, x1, y0) = (v.x(wmin[0]), v.y(wmin[1]), v.x(wmax[0]), v.y(wmax[1]));
    match s.world.kind {
        WorldKind::Tank => {
            let _ = writeln!(
                o,
                r##"<rect x="{x0:.1}" y="{y0:.1}" width="{:.1}" height="{:.1}" fill="#eaf4fb" stroke="#333" stroke-width="4"/>"##,
                x1 - x0,
                y1 - y0
            );
        }
        WorldKind::OpenWater => {
            let _ = writeln!(
                o,
                r##"<rect x="{x0:.1}" y="{y0:.1}" width="{:.1}" height="{:.1}" fill="#eaf4fb" stroke="#7a9bb5" stroke-width="1.5" stroke-dasharray="8 6"/>"##,
                x1 - x0,
                y1 - y0
            );
        }
    }
    // Metre grid.
    let step = grid_step(hi[0] - lo[0]);
    let mut gx = (lo[0] / step).ceil() * step;
    while gx <= hi[0] {
        let _ = writeln!(
            o,
            r##"<line x1="{:.1}" y1="{:.1}" x2="{:.1}" y2="{:.1}" stroke="#d0dde8" stroke-width="0.7"/><text x="{:.1}" y="{:.1}" font-size="11" fill="#667" text-anchor="middle">{}</text>"##,
            v.x(gx),
            v.y(lo[1]),
            v.x(gx),
            v.y(hi[1]),
            v.x(gx),
            v.y(lo[1]) + 14.0,
            fmt_num(gx)
        );
        gx += step;
    }
    let mut gy = (lo[1] / step).ceil() * step;
    while gy <= hi[1] {
        let _ = writeln!(
            o,
            r##"<line x1="{:.1}" y1="{:.1}" x2="{:.1}" y2="{:.1}" stroke="#d0dde8" stroke-width="0.7"/><text x="{:.1}" y="{:.1}" font-size="11" fill="#667" text-anchor="end">{}</text>"##,
            v.x(lo[0]),
            v.y(gy),
            v.x(hi[0]),
            v.y(gy),
            v.x(lo[0]) - 4.0,
            v.y(gy) + 4.0,
            fmt_num(gy)
        );
        gy += step;
    }
    // Obstacles: body, inflation, label.
    for ob in &s.obstacles {
        let (cx, cy) = (v.x(ob.position_m[0]), v.y(ob.position_m[1]));
        let _ = writeln!(
            o,
            r##"<circle cx="{cx:.1}" cy="{cy:.1}" r="{:.1}" fill="none" stroke="#b07050" stroke-width="1.2" stroke-dasharray="5 4"/>"##,
            v.len(ob.radius_m + inflation)
        );
        let fill = if ob.appear_at_s > 0.0 {
            "#c98f6f"
        } else {
            "#7f6a5a"
        };
        let _ = writeln!(
            o,
            r##"<circle cx="{cx:.1}" cy="{cy:.1}" r="{:.1}" fill="{fill}" stroke="#4a3a30" stroke-width="1"/>"##,
            v.len(ob.radius_m)
        );
        let label = if ob.appear_at_s > 0.0 {
            format!("{} (t={:.0}s)", ob.id, ob.appear_at_s)
        } else {
            ob.id.to_string()
        };
        let _ = writeln!(
            o,
            r##"<text x="{cx:.1}" y="{:.1}" font-size="10" fill="#4a3a30" text-anchor="middle" {HALO}>{}</text>"##,
            cy - v.len(ob.radius_m) - 3.0,
            esc(&label)
        );
    }
    // Planned paths: every plan faint, the last plan of each robot (and the VL) stronger.
    let ok: Vec<_> = d
        .plans
        .iter()
        .filter(|p| p.status == PathMsg::OK && p.waypoints_m.len() >= 2)
        .collect();
    for p in &ok {
        let _ = writeln!(
            o,
            r##"<polyline points="{}" fill="none" stroke="#555" stroke-opacity="0.18" stroke-width="1"/>"##,
            polyline(&v, p.waypoints_m.iter().map(|w| (w[0], w[1])))
        );
    }
    let mut last_by_robot = std::collections::BTreeMap::new();
    for p in &ok {
        last_by_robot.insert(p.robot_id, *p);
    }
    if let Some(first) = ok.first() {
        let _ = writeln!(
            o,
            r##"<polyline points="{}" fill="none" stroke="#222" stroke-width="{:.1}" stroke-dasharray="2 5"/>"##,
            polyline(&v, first.waypoints_m.iter().map(|w| (w[0], w[1]))),
            stroke
        );
    }
    for p in last_by_robot.values() {
        let _ = writeln!(
            o,
            r##"<polyline points="{}" fill="none" stroke="#222" stroke-width="{:.1}" stroke-dasharray="9 5"/>"##,
            polyline(&v, p.waypoints_m.iter().map(|w| (w[0], w[1]))),
            stroke
        );
    }
    // Formation snapshots.
    for snap in &d.snapshots {
        if snap.robots.len() >= 2 {
            let mut pts: Vec<(f64, f64)> = snap.robots.iter().map(|r| (r.1, r.2)).collect();
            if snap.mode != lcm_types::shoal::FormationState::MODE_LINE && pts.len() >= 3 {
                pts.push(pts[0]);
            }
            let _ = writeln!(
                o,
                r##"<polyline points="{}" fill="none" stroke="#444" stroke-width="1" stroke-opacity="0.6"/>"##,
                polyline(&v, pts.into_iter())
            );
        }
        for (id, x, y) in &snap.robots {
            let c = COLORS[(*id as usize) % COLORS.len()];
            let _ = writeln!(
                o,
                r##"<circle cx="{:.1}" cy="{:.1}" r="{:.1}" fill="{c}" fill-opacity="0.12" stroke="{c}" stroke-width="1"/>"##,
                v.x(*x),
                v.y(*y),
                v.len(r_robot)
            );
        }
        if let Some((_, x, y)) = snap.robots.first() {
            let _ = writeln!(
                o,
                r##"<text x="{:.1}" y="{:.1}" font-size="10" fill="#333" {HALO}>{:.0} s</text>"##,
                v.x(*x) - 8.0,
                v.y(*y) - v.len(r_robot) - 4.0,
                snap.t_s
            );
        }
    }
    // Trajectories.
    for (id, t) in &d.trajectories {
        let c = COLORS[(*id as usize) % COLORS.len()];
        let _ = writeln!(
            o,
            r##"<polyline points="{}" fill="none" stroke="{c}" stroke-width="{:.1}" stroke-linejoin="round"/>"##,
            polyline(&v, t.iter().map(|p| (p.1, p.2))),
            stroke * 1.3
        );
        if let Some(&(_, x, y)) = t.first() {
            let _ = writeln!(
                o,
                r##"<rect x="{:.1}" y="{:.1}" width="10" height="10" fill="{c}" stroke="#000" stroke-width="0.8"/>"##,
                v.x(x) - 5.0,
                v.y(y) - 5.0
            );
        }
        if let Some(&(_, x, y)) = t.last() {
            let _ = writeln!(
                o,
                r##"<circle cx="{:.1}" cy="{:.1}" r="{:.1}" fill="{c}" fill-opacity="0.35" stroke="{c}" stroke-width="1.5"/>"##,
                v.x(x),
                v.y(y),
                v.len(r_robot)
            );
        }
    }
    // Where the leading robot was when each obstacle appeared (and was announced).
    for (t, rp, op, _) in &d.appearances {
        let (rx, ry, ox, oy) = (v.x(rp[0]), v.y(rp[1]), v.x(op[0]), v.y(op[1]));
        let _ = writeln!(
            o,
            r##"<line x1="{rx:.1}" y1="{ry:.1}" x2="{ox:.1}" y2="{oy:.1}" stroke="#8a4b2a" stroke-width="1" stroke-dasharray="1 3"/><circle cx="{rx:.1}" cy="{ry:.1}" r="3.5" fill="#8a4b2a"/><text x="{:.1}" y="{:.1}" font-size="10" fill="#8a4b2a" {HALO}>t={t:.0}s</text>"##,
            rx + 5.0,
            ry + 12.0
        );
    }
    // Goal.
    let (gx, gy) = (v.x(s.goal.position_m[0]), v.y(s.goal.position_m[1]));
    let _ = writeln!(
        o,
        r##"<circle cx="{gx:.1}" cy="{gy:.1}" r="{:.1}" fill="#ffd70055" stroke="#b8860b" stroke-width="1.5"/>"##,
        v.len(s.goal.tolerance_m)
    );
    let _ = writeln!(
        o,
        r##"<path d="M {gx:.1} {:.1} L {:.1} {:.1} L {:.1} {:.1} Z" fill="#b8860b"/>"##,
        gy - 8.0,
        gx - 7.0,
        gy + 5.0,
        gx + 7.0,
        gy + 5.0
    );
    // Mode switches, faults, collisions.
    for m in &d.mode_marks {
        let (x, y) = (v.x(m.position_m[0]), v.y(m.position_m[1]));
        let _ = writeln!(
            o,
            r##"<path d="M {x:.1} {:.1} L {:.1} {y:.1} L {x:.1} {:.1} L {:.1} {y:.1} Z" fill="#ff8c00" stroke="#000" stroke-width="0.8"/><text x="{:.1}" y="{:.1}" font-size="11" fill="#a85a00" {HALO}>{} {:.1} s</text>"##,
            y - 8.0,
            x + 8.0,
            y + 8.0,
            x - 8.0,
            x - 20.0,
            y - 14.0,
            esc(&m.label),
            m.t_s
        );
    }
    for (k, f) in d.fault_marks.iter().enumerate() {
        let (x, y) = (v.x(f.position_m[0]), v.y(f.position_m[1]));
        let _ = writeln!(
            o,
            r##"<path d="M {:.1} {:.1} L {:.1} {:.1} M {:.1} {:.1} L {:.1} {:.1}" stroke="#e00000" stroke-width="3"/><text x="{:.1}" y="{:.1}" font-size="11" fill="#c00000" {HALO}>{} {:.1} s</text>"##,
            x - 7.0,
            y - 7.0,
            x + 7.0,
            y + 7.0,
            x - 7.0,
            y + 7.0,
            x + 7.0,
            y - 7.0,
            x + 4.0,
            y + 22.0 + 14.0 * k as f64,
            esc(&f.label),
            f.t_s
        );
    }
    for c in &d.collision_marks {
        let _ = writeln!(
            o,
            r##"<circle cx="{:.1}" cy="{:.1}" r="6" fill="none" stroke="#ff0000" stroke-width="2.5"/>"##,
            v.x(c.position_m[0]),
            v.y(c.position_m[1])
        );
    }
    legend(
        &mut o,
        s,
        d,
        summary,
        (hi[0] - lo[0]) * scale + 2.0 * pad + 10.0,
    );
    o.push_str("</svg>\n");
    o
}

fn legend(o: &mut String, s: &Scenario, d: &PlotData, summary: &Summary, x: f64) {
    let mut y = 30.0;
    let mut line = |o: &mut String, text: &str, size: f64, color: &str| {
        let _ = writeln!(
            o,
            r##"<text x="{x:.1}" y="{y:.1}" font-size="{size}" fill="{color}">{}</text>"##,
            esc(text)
        );
        y += size + 5.0;
    };
    line(
        o,
        &format!("{} (seed {})", s.name, summary.seed),
        16.0,
        "#000",
    );
    line(
        o,
        &format!(
            "{}: {}",
            if summary.success { "SUCCESS" } else { "FAILED" },
            summary.end_reason
        ),
        13.0,
        if summary.success {
            "#176b17"
        } else {
            "#b00000"
        },
    );
    line(
        o,
        &format!(
            "sim {:.1} s, mission {}",
            summary.sim_time_s,
            summary
                .mission_time_s
                .map_or("-".into(), |m| format!("{m:.1} s"))
        ),
        12.0,
        "#333",
    );
    let p = &summary.path;
    if let (Some(pl), Some(op)) = (p.planned_m, p.optimal_m) {
        line(
            o,
            &format!("path planned {pl:.2} m / optimal {op:.2} m"),
            12.0,
            "#333",
        );
    }
    line(
        o,
        &format!(
            "tracking RMS {:.3} m, max {:.3} m",
            summary.tracking_error.rms_m, summary.tracking_error.max_m
        ),
        12.0,
        "#333",
    );
    line(
        o,
        &format!(
            "collisions {}, min clearance {}",
            summary.collisions.total,
            summary
                .min_obstacle_clearance_m
                .map_or("-".into(), |c| format!("{c:.3} m"))
        ),
        12.0,
        "#333",
    );
    if let Some(f) = &summary.formation {
        line(
            o,
            &format!(
                "V error RMS {:.3} m, line spacing RMS {:.3} m",
                f.v_error.rms_m, f.line_spacing_error.rms_m
            ),
            12.0,
            "#333",
        );
        for m in &f.mode_switches {
            line(
                o,
                &format!("{:.1} s: {} -> {}", m.t_s, m.from, m.to),
                11.0,
                "#a85a00",
            );
        }
        for l in &f.leader_changes {
            line(
                o,
                &format!("{:.1} s: leader {} -> {}", l.t_s, l.from, l.to),
                11.0,
                "#c00000",
            );
        }
    }
    for f in &summary.faults {
        line(
            o,
            &format!(
                "fault {} robot {} at {:.1} s, latency {}",
                f.kind,
                f.robot,
                f.injected_s,
                f.latency_s
                    .map_or("not detected".into(), |l| format!("{l:.2} s"))
            ),
            11.0,
            "#c00000",
        );
    }
    y += 6.0;
    for id in d.trajectories.keys() {
        let c = COLORS[(*id as usize) % COLORS.len()];
        let _ = writeln!(
            o,
            r##"<line x1="{x:.1}" y1="{:.1}" x2="{:.1}" y2="{:.1}" stroke="{c}" stroke-width="3"/>"##,
            y - 4.0,
            x + 24.0,
            y - 4.0
        );
        let _ = writeln!(
            o,
            r##"<text x="{:.1}" y="{y:.1}" font-size="12">robot {id} trajectory</text>"##,
            x + 30.0
        );
        y += 17.0;
    }
    let items = [
        (
            r##"stroke="#222" stroke-width="2" stroke-dasharray="2 5""##,
            "first plan",
        ),
        (
            r##"stroke="#222" stroke-width="2" stroke-dasharray="9 5""##,
            "last plan",
        ),
        (
            r##"stroke="#555" stroke-opacity="0.3" stroke-width="1""##,
            "replans",
        ),
        (
            r##"stroke="#b07050" stroke-width="1.2" stroke-dasharray="5 4""##,
            "inflated obstacle",
        ),
        (r##"stroke="#444" stroke-width="1""##, "formation snapshot"),
        (
            r##"stroke="#8a4b2a" stroke-width="1.5" stroke-dasharray="1 3""##,
            "robot when an obstacle appeared",
        ),
    ];
    for (style, label) in items {
        let _ = writeln!(
            o,
            r##"<line x1="{x:.1}" y1="{:.1}" x2="{:.1}" y2="{:.1}" {style}/>"##,
            y - 4.0,
            x + 24.0,
            y - 4.0
        );
        let _ = writeln!(
            o,
            r##"<text x="{:.1}" y="{y:.1}" font-size="12">{label}</text>"##,
            x + 30.0
        );
        y += 17.0;
    }
    let _ = writeln!(
        o,
        r##"<path d="M {:.1} {:.1} l 6 6 l -6 6 l -6 -6 Z" fill="#ff8c00"/><text x="{:.1}" y="{y:.1}" font-size="12">mode switch</text>"##,
        x + 12.0,
        y - 10.0,
        x + 30.0
    );
    y += 17.0;
    let _ = writeln!(
        o,
        r##"<path d="M {:.1} {:.1} l 12 12 M {:.1} {:.1} l 12 -12" stroke="#e00000" stroke-width="3"/><text x="{:.1}" y="{y:.1}" font-size="12">fault injected / detected</text>"##,
        x + 6.0,
        y - 10.0,
        x + 6.0,
        y + 2.0,
        x + 30.0
    );
}

fn grid_step(span: f64) -> f64 {
    match span {
        s if s <= 3.0 => 0.5,
        s if s <= 12.0 => 1.0,
        s if s <= 40.0 => 2.0,
        _ => 10.0,
    }
}

fn fmt_num(x: f64) -> String {
    let x = if x.abs() < 1e-9 { 0.0 } else { x };
    if (x - x.round()).abs() < 1e-9 {
        format!("{x:.0}")
    } else {
        format!("{x:.1}")
    }
}

/// Renders `svg` to PNG bytes with resvg (system fonts for the labels).
#[cfg(feature = "png")]
pub fn rasterize_png(svg: &str) -> crate::Result<Vec<u8>> {
    use crate::Error;
    let mut opt = resvg::usvg::Options::default();
    opt.fontdb_mut().load_system_fonts();
    let tree = resvg::usvg::Tree::from_str(svg, &opt)
        .map_err(|e| Error::Plot(format!("parsing plot.svg: {e}")))?;
    let size = tree.size().to_int_size();
    let mut pixmap = resvg::tiny_skia::Pixmap::new(size.width(), size.height())
        .ok_or_else(|| Error::Plot("plot too large to rasterize".into()))?;
    resvg::render(
        &tree,
        resvg::tiny_skia::Transform::default(),
        &mut pixmap.as_mut(),
    );
    pixmap
        .encode_png()
        .map_err(|e| Error::Plot(format!("encoding plot.png: {e}")))
}

/// Without the `png` feature there is no rasterizer: an error the callers report.
#[cfg(not(feature = "png"))]
pub fn rasterize_png(_svg: &str) -> crate::Result<Vec<u8>> {
    fail!(
        Plot,
        "plot.png not written: shoal was built without the `png` feature"
    )
}
