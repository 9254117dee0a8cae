//! A trace's first rounds as a picture: one row per process, spans coloured by kind, a
//! thin line from each round's broadcast to every bid it caused.

use plotters::coord::Shift;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use rata_core::trace::timeline::{SpanKind, Timeline};
use std::path::Path;

const FONT: &str = "sans-serif";
const WIDTH: u32 = 1600;
const ROW_PX: u32 = 22;

fn fail<E: std::fmt::Debug>(e: E) -> String {
    format!("{e:?}")
}

fn colour(kind: SpanKind) -> RGBColor {
    // Okabe-Ito, colour-blind safe; the long, passive spans pale.
    match kind {
        SpanKind::Broadcast => RGBColor(0, 114, 178),
        SpanKind::Waiting => RGBColor(215, 215, 215),
        SpanKind::Award => RGBColor(213, 94, 0),
        SpanKind::BidReceived => RGBColor(0, 0, 0),
        SpanKind::Drain => RGBColor(190, 225, 245),
        SpanKind::Decode => RGBColor(230, 159, 0),
        SpanKind::Compute => RGBColor(0, 158, 115),
        SpanKind::Send => RGBColor(204, 121, 167),
    }
}

/// Inner spans (drawn over their drain or wait) are thinner.
fn half_height(kind: SpanKind) -> f64 {
    match kind {
        SpanKind::Drain | SpanKind::Waiting => 0.42,
        _ => 0.3,
    }
}

/// Writes `timeline.svg` and `timeline.png` into `dir`.
pub fn draw(dir: &Path, t: &Timeline) -> Result<(), String> {
    super::draw::register_font();
    let height = 150 + ROW_PX * t.rows.len() as u32 + 70;
    let svg = dir.join("timeline.svg");
    render(
        SVGBackend::new(&svg, (WIDTH, height)).into_drawing_area(),
        t,
    )?;
    let png = dir.join("timeline.png");
    render(
        BitMapBackend::new(&png, (WIDTH, height)).into_drawing_area(),
        t,
    )
}

fn render<DB: DrawingBackend>(root: DrawingArea<DB, Shift>, t: &Timeline) -> Result<(), String> {
    root.fill(&WHITE).map_err(fail)?;
    let (chart_area, legend_area) = root.split_vertically(root.dim_in_pixel().1 - 70);
    let n = t.rows.len();
    let ms = t.length_us >= 2000.0;
    let scale = if ms { 1e-3 } else { 1.0 };
    let length = (t.length_us * scale).max(1e-3);
    let mut chart = ChartBuilder::on(&chart_area)
        .caption(title(t), (FONT, 24))
        .margin(15)
        .x_label_area_size(45)
        .y_label_area_size(190)
        .build_cartesian_2d(0f64..length, -0.6f64..n as f64 - 0.4)
        .map_err(fail)?;
    let label = |y: &f64| {
        let i = y.round();
        if (y - i).abs() > 1e-6 || i < 0.0 {
            return String::new();
        }
        t.rows.get(n - 1 - i as usize).cloned().unwrap_or_default()
    };
    chart
        .configure_mesh()
        .disable_y_mesh()
        .y_labels(n.min(80) + 1)
        .y_label_formatter(&label)
        .x_label_formatter(&|x: &f64| format!("{}", (x * 1000.0).round() / 1000.0))
        .x_desc(if ms {
            "ms since the first round's broadcast"
        } else {
            "us since the first round's broadcast"
        })
        .x_label_style((FONT, 15))
        .y_label_style((FONT, if n > 30 { 11 } else { 14 }))
        .axis_desc_style((FONT, 17))
        .draw()
        .map_err(fail)?;
    draw_timeline(&mut chart, t, scale, length * 0.0015)?;
    legend(&legend_area)
}

fn title(t: &Timeline) -> String {
    let hidden = match t.hidden_robots {
        0 => String::new(),
        h => format!(" ({h} more not shown)"),
    };
    format!(
        "Rounds {} to {} of {}, {} robots: the auctioneer and the {} robots that bid in them{hidden}",
        t.rounds.0,
        t.rounds.1,
        t.total_rounds,
        t.robots,
        t.rows.len() - 1 + t.hidden_robots,
    )
}

/// The flows, the spans (at least `min_width` wide) and the bids' receipts, row 0 on top.
fn draw_timeline<DB: DrawingBackend>(
    chart: &mut ChartContext<'_, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>,
    t: &Timeline,
    scale: f64,
    min_width: f64,
) -> Result<(), String> {
    let n = t.rows.len();
    let y_of = |row: usize| (n - 1 - row) as f64;
    let flows = t.flows.iter().map(|f| {
        PathElement::new(
            vec![(f.from_us * scale, y_of(0)), (f.to_us * scale, y_of(f.row))],
            RGBColor(120, 120, 120).mix(0.35).stroke_width(1),
        )
    });
    chart.draw_series(flows).map_err(fail)?;
    let mut spans: Vec<_> = t
        .spans
        .iter()
        .filter(|s| s.kind != SpanKind::BidReceived)
        .collect();
    // Outer spans first, inner ones over them.
    spans.sort_by_key(|s| !matches!(s.kind, SpanKind::Drain | SpanKind::Waiting));
    let boxes = spans.into_iter().map(|s| {
        let (x0, x1) = (
            s.start_us * scale,
            (s.end_us * scale).max(s.start_us * scale + min_width),
        );
        let (y, h) = (y_of(s.row), half_height(s.kind));
        Rectangle::new([(x0, y - h), (x1, y + h)], colour(s.kind).filled())
    });
    chart.draw_series(boxes).map_err(fail)?;
    let ticks = t
        .spans
        .iter()
        .filter(|s| s.kind == SpanKind::BidReceived)
        .map(|s| {
            let (x, y) = (s.start_us * scale, y_of(s.row));
            PathElement::new(vec![(x, y - 0.45), (x, y + 0.45)], BLACK.stroke_width(2))
        });
    chart.draw_series(ticks).map_err(fail)?;
    Ok(())
}

fn legend<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>) -> Result<(), String> {
    let style = TextStyle::from((FONT, 15).into_font()).color(&BLACK);
    let mut x = 210;
    for kind in SpanKind::ALL {
        let swatch = Rectangle::new([(x, 20), (x + 18, 36)], colour(kind).filled());
        area.draw(&swatch).map_err(fail)?;
        area.draw(&Text::new(kind.label(), (x + 24, 20), style.clone()))
            .map_err(fail)?;
        x += 30 + 8 * kind.label().len() as i32;
    }
    let line = PathElement::new(
        vec![(210, 55), (240, 55)],
        RGBColor(120, 120, 120).stroke_width(1),
    );
    area.draw(&line).map_err(fail)?;
    area.draw(&Text::new(
        "a round's broadcast to each bid it caused",
        (246, 47),
        style,
    ))
    .map_err(fail)?;
    Ok(())
}
