//! Figures for reports, drawn with plotters: SVG (vector, for the HTML page), PNG at twice the
//! size (for slides and quick looks) and PDF (for LaTeX), all from the same drawing code.
//!
//! Text needs a font for layout even in SVG; we register DejaVu Sans (Debian's
//! `fonts-dejavu-core`, installed by `make setup`) with plotters' pure-Rust glyph backend, and
//! hand the same font to `usvg` when the SVG is converted to PDF by `svg2pdf`.
//!
//! Style rules (what a paper figure needs): the legend sits in its own strip under the title,
//! never over the data; only major grid lines, light grey; tick labels carry no needless
//! decimals (`0.5`, `1`, `20k`, `1.5M`).

use std::path::Path;
use std::sync::OnceLock;

use anyhow::{anyhow, Context, Result};
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use plotters::style::{register_font, FontStyle};

/// Size of every figure in SVG/PDF points: readable in a two-column paper at full width.
pub const FIGURE_SIZE: (u32, u32) = (720, 450);
/// The PNG is drawn at this multiple of `FIGURE_SIZE` (fonts and lines scaled with it).
pub const PNG_SCALE: u32 = 2;

const FONT_PATHS: [&str; 3] = [
    "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/TTF/DejaVuSans.ttf",
];

/// The font's bytes, registered with plotters on first use.
fn font() -> Result<&'static [u8]> {
    static FONT: OnceLock<Result<&'static [u8], String>> = OnceLock::new();
    FONT.get_or_init(|| {
        let path = std::env::var("S2V_FONT")
            .ok()
            .or_else(|| FONT_PATHS.iter().find(|p| Path::new(p).is_file()).map(|p| p.to_string()))
            .ok_or("no DejaVu Sans font found: install fonts-dejavu-core (make setup does) or set S2V_FONT")?;
        let bytes = std::fs::read(&path).map_err(|e| format!("reading font {path}: {e}"))?;
        let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
        for style in [FontStyle::Normal, FontStyle::Bold] {
            register_font("sans-serif", style, bytes).map_err(|_| format!("{path} is not a usable font"))?;
        }
        Ok(bytes)
    })
    .clone()
    .map_err(|e| anyhow!(e))
}

/// Colours per series, distinguishable in greyscale print too.
pub const PALETTE: [RGBColor; 6] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(90, 90, 90),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
    RGBColor(255, 127, 14),
];

const GRID: RGBColor = RGBColor(228, 228, 228);

/// One line of a learning-curve chart: mean and optional band (lo, hi).
pub struct Series {
    pub name: String,
    pub color: RGBColor,
    pub dashed: bool,
    pub points: Vec<(f64, f64)>,
    pub band: Vec<(f64, f64, f64)>,
}

pub struct LineChart<'a> {
    pub title: &'a str,
    pub x_label: &'a str,
    pub y_label: &'a str,
    pub series: &'a [Series],
    /// Fixed y range (e.g. 0..1 for a fraction); `None` fits the data (and includes 0).
    pub y_range: Option<(f64, f64)>,
}

/// A bar's height and optional (lo, hi) error bar.
pub type Bar = (f64, Option<(f64, f64)>);

/// One group of bars (e.g. a task or a benchmark) with a bar per method.
pub struct BarGroup {
    pub label: String,
    /// Per method, in the order of `BarChart::methods`; `None` = no such runs.
    pub bars: Vec<Option<Bar>>,
}

pub struct BarChart<'a> {
    pub title: &'a str,
    pub y_label: &'a str,
    pub methods: &'a [String],
    pub colors: &'a [RGBColor],
    pub groups: &'a [BarGroup],
}

/// One bar of the wall-clock breakdown: mean seconds per phase plus each seed's total.
pub struct StackRow {
    pub label: String,
    /// Mean seconds per phase, in the order of the chart's phases.
    pub segments: Vec<f64>,
    /// Each seed's total wall-clock (drawn as dots: the spread over seeds).
    pub seeds: Vec<f64>,
}

/// A figure, drawn identically to SVG, PNG and PDF.
pub enum Figure<'a> {
    Lines(LineChart<'a>),
    Bars(BarChart<'a>),
    Stacked {
        title: &'a str,
        phases: &'a [String],
        rows: &'a [StackRow],
    },
}

/// Sizes in the figure's own units, scaled for the backend (1 for SVG, 2 for the PNG).
#[derive(Clone, Copy)]
struct Scale(f64);

impl Scale {
    fn px(self, x: f64) -> u32 {
        (x * self.0).round() as u32
    }
    fn font(self, size: f64) -> TextStyle<'static> {
        ("sans-serif", size * self.0).into_font().color(&BLACK)
    }
}

fn draw<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    figure: &Figure,
    s: Scale,
) -> Result<()> {
    root.fill(&WHITE).map_err(|e| anyhow!("drawing: {e:?}"))?;
    match figure {
        Figure::Lines(c) => draw_lines(root, c, s),
        Figure::Bars(c) => draw_bars(root, c, s),
        Figure::Stacked {
            title,
            phases,
            rows,
        } => draw_stacked(root, title, phases, rows, s),
    }
}

/// Writes `name.svg`, `name.png` (at `PNG_SCALE`×) and `name.pdf` into `dir`.
pub fn save(dir: &Path, name: &str, figure: &Figure) -> Result<()> {
    let font = font()?;
    let svg_path = dir.join(format!("{name}.svg"));
    let png_path = dir.join(format!("{name}.png"));
    let pdf_path = dir.join(format!("{name}.pdf"));
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, FIGURE_SIZE).into_drawing_area();
        draw(&root, figure, Scale(1.0))?;
        root.present()
            .map_err(|e| anyhow!("drawing {}: {e:?}", svg_path.display()))?;
    }
    std::fs::write(&svg_path, &svg).with_context(|| format!("writing {}", svg_path.display()))?;
    {
        let size = (FIGURE_SIZE.0 * PNG_SCALE, FIGURE_SIZE.1 * PNG_SCALE);
        let root = BitMapBackend::new(&png_path, size).into_drawing_area();
        draw(&root, figure, Scale(PNG_SCALE as f64))?;
        root.present()
            .map_err(|e| anyhow!("writing {}: {e:?}", png_path.display()))?;
    }
    let pdf = svg_to_pdf(&svg, font).with_context(|| format!("converting {name}.svg to PDF"))?;
    std::fs::write(&pdf_path, pdf).with_context(|| format!("writing {}", pdf_path.display()))
}

/// Vector PDF of an SVG drawn by `save` (text embedded as a DejaVu Sans subset).
fn svg_to_pdf(svg: &str, font: &[u8]) -> Result<Vec<u8>> {
    use svg2pdf::usvg;
    let mut opt = usvg::Options {
        font_family: "DejaVu Sans".into(),
        ..Default::default()
    };
    opt.fontdb_mut().load_font_data(font.to_vec());
    opt.fontdb_mut().set_sans_serif_family("DejaVu Sans");
    let tree = usvg::Tree::from_str(svg, &opt).map_err(|e| anyhow!("parsing SVG: {e}"))?;
    svg2pdf::to_pdf(
        &tree,
        svg2pdf::ConversionOptions::default(),
        svg2pdf::PageOptions::default(),
    )
    .map_err(|e| anyhow!("{e}"))
}

/// How a legend entry is drawn.
#[derive(Clone, Copy)]
enum Mark {
    Line(RGBColor, bool),
    Block(RGBColor),
    Dot,
}

/// One legend row: (entry index, x offset) per entry.
type LegendRow = Vec<(usize, i32)>;

/// Lays legend entries out in rows (wrapping at the area's width); returns the rows of
/// (entry index, x offset) and the strip height.
fn legend_layout<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    labels: &[String],
    s: Scale,
) -> Result<(Vec<LegendRow>, u32)> {
    let width = area.dim_in_pixel().0 as i32 - s.px(40.0) as i32;
    let style = s.font(14.0);
    let mut rows: Vec<LegendRow> = vec![vec![]];
    let mut x = 0;
    for (i, label) in labels.iter().enumerate() {
        let (w, _) = area
            .estimate_text_size(label, &style)
            .map_err(|e| anyhow!("legend: {e:?}"))?;
        let entry = (s.px(30.0) + w + s.px(22.0)) as i32;
        if x > 0 && x + entry > width {
            rows.push(vec![]);
            x = 0;
        }
        rows.last_mut().unwrap().push((i, x));
        x += entry;
    }
    let height = if labels.is_empty() {
        0
    } else {
        rows.len() as u32 * s.px(22.0) + s.px(6.0)
    };
    Ok((rows, height))
}

/// Draws a legend strip (rows centred) into `area`.
fn draw_legend<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    entries: &[(String, Mark)],
    s: Scale,
) -> Result<()> {
    let err = |e: DrawingAreaErrorKind<DB::ErrorType>| anyhow!("legend: {e:?}");
    let labels: Vec<String> = entries.iter().map(|e| e.0.clone()).collect();
    let (rows, _) = legend_layout(area, &labels, s)?;
    let style = s.font(14.0).pos(Pos::new(HPos::Left, VPos::Center));
    let total_w = area.dim_in_pixel().0 as i32;
    for (r, row) in rows.iter().enumerate() {
        let Some(&(last, last_x)) = row.last() else {
            continue;
        };
        let (w, _) = area
            .estimate_text_size(&labels[last], &style)
            .map_err(err)?;
        let row_w = last_x + (s.px(30.0) + w) as i32;
        let x0 = (total_w - row_w) / 2;
        let y = (s.px(11.0) + r as u32 * s.px(22.0)) as i32;
        for &(i, dx) in row {
            let x = x0 + dx;
            let (sw, half) = (s.px(22.0) as i32, s.px(6.0) as i32);
            match entries[i].1 {
                Mark::Line(c, dashed) => {
                    let stroke = c.stroke_width(s.px(2.5));
                    if dashed {
                        let third = sw / 3;
                        area.draw(&PathElement::new(vec![(x, y), (x + third, y)], stroke))
                            .map_err(err)?;
                        area.draw(&PathElement::new(
                            vec![(x + 2 * third, y), (x + sw, y)],
                            stroke,
                        ))
                        .map_err(err)?;
                    } else {
                        area.draw(&PathElement::new(vec![(x, y), (x + sw, y)], stroke))
                            .map_err(err)?;
                    }
                }
                Mark::Block(c) => area
                    .draw(&Rectangle::new(
                        [
                            (x + s.px(3.0) as i32, y - half),
                            (x + sw - s.px(3.0) as i32, y + half),
                        ],
                        c.filled(),
                    ))
                    .map_err(err)?,
                Mark::Dot => area
                    .draw(&Circle::new((x + sw / 2, y), s.px(3.5), BLACK.filled()))
                    .map_err(err)?,
            }
            area.draw_text(&labels[i], &style, (x + s.px(28.0) as i32, y))
                .map_err(err)?;
        }
    }
    Ok(())
}

/// Title on top, legend strip below it, the rest for the chart.
fn layout<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    title: &str,
    entries: &[(String, Mark)],
    s: Scale,
) -> Result<DrawingArea<DB, Shift>> {
    let err = |e: DrawingAreaErrorKind<DB::ErrorType>| anyhow!("drawing: {e:?}");
    let style = s.font(19.0).pos(Pos::new(HPos::Center, VPos::Top));
    let (_, text_h) = root.estimate_text_size(title, &style).map_err(err)?;
    let top = s.px(10.0) as i32;
    root.draw_text(title, &style, (root.dim_in_pixel().0 as i32 / 2, top))
        .map_err(err)?;
    let (_, below) = root.split_vertically(top as u32 + text_h + s.px(8.0));
    let labels: Vec<String> = entries.iter().map(|e| e.0.clone()).collect();
    let (_, h) = legend_layout(&below, &labels, s)?;
    let (strip, chart) = below.split_vertically(h);
    draw_legend(&strip, entries, s)?;
    Ok(chart)
}

fn padded(lo: f64, hi: f64) -> (f64, f64) {
    if hi.is_nan() || lo.is_nan() || hi <= lo {
        return (lo - 1.0, hi + 1.0);
    }
    let pad = (hi - lo) * 0.05;
    (lo - pad, hi + pad)
}

fn draw_lines<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    chart: &LineChart,
    s: Scale,
) -> Result<()> {
    let err = |e: DrawingAreaErrorKind<DB::ErrorType>| anyhow!("drawing: {e:?}");
    let xs = chart
        .series
        .iter()
        .flat_map(|s| s.points.iter().map(|p| p.0));
    let (x_min, x_max) = xs.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
        (a.min(x), b.max(x))
    });
    let ys = chart.series.iter().flat_map(|s| {
        s.points
            .iter()
            .map(|p| p.1)
            .chain(s.band.iter().flat_map(|b| [b.1, b.2]))
    });
    let (y_min, y_max) = ys.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), y| {
        (a.min(y), b.max(y))
    });
    let (x_min, x_max) = if x_min.is_finite() {
        (x_min.min(0.0), x_max)
    } else {
        (0.0, 1.0)
    };
    let (y_lo, y_hi) = match chart.y_range {
        Some(r) => r,
        None if y_min.is_finite() => padded(y_min.min(0.0), y_max),
        None => (0.0, 1.0),
    };
    let entries: Vec<(String, Mark)> = chart
        .series
        .iter()
        .map(|x| (x.name.clone(), Mark::Line(x.color, x.dashed)))
        .collect();
    let area = layout(root, chart.title, &entries, s)?;
    let mut ctx = ChartBuilder::on(&area)
        .margin(s.px(8.0))
        .margin_right(s.px(22.0))
        .x_label_area_size(s.px(44.0))
        .y_label_area_size(s.px(62.0))
        .build_cartesian_2d(x_min..x_max.max(x_min + 1e-9), y_lo..y_hi)
        .map_err(err)?;
    ctx.configure_mesh()
        .x_desc(chart.x_label)
        .y_desc(chart.y_label)
        .label_style(s.font(14.0))
        .axis_desc_style(s.font(15.0))
        .x_label_formatter(&|x| short_number(*x))
        .y_label_formatter(&|y| short_number(*y))
        .x_labels(7)
        .y_labels(6)
        .max_light_lines(0)
        .bold_line_style(GRID.stroke_width(s.px(1.0)))
        .axis_style(BLACK.mix(0.7).stroke_width(s.px(1.0)))
        .draw()
        .map_err(err)?;
    for x in chart.series {
        if !x.band.is_empty() {
            let mut polygon: Vec<(f64, f64)> = x.band.iter().map(|b| (b.0, b.2)).collect();
            polygon.extend(x.band.iter().rev().map(|b| (b.0, b.1)));
            ctx.draw_series(std::iter::once(Polygon::new(polygon, x.color.mix(0.18))))
                .map_err(err)?;
        }
        let style = ShapeStyle::from(&x.color).stroke_width(s.px(2.0));
        if x.dashed {
            ctx.draw_series(DashedLineSeries::new(
                x.points.clone(),
                s.px(8.0),
                s.px(5.0),
                style,
            ))
            .map_err(err)?;
        } else {
            ctx.draw_series(LineSeries::new(x.points.clone(), style))
                .map_err(err)?;
        }
    }
    Ok(())
}

/// Grouped bars with 95% CI error bars; groups labelled under the axis.
fn draw_bars<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    chart: &BarChart,
    s: Scale,
) -> Result<()> {
    let err = |e: DrawingAreaErrorKind<DB::ErrorType>| anyhow!("drawing: {e:?}");
    let n_groups = chart.groups.len().max(1);
    let n_methods = chart.methods.len().max(1);
    let bars = || chart.groups.iter().flat_map(|g| g.bars.iter().flatten());
    let y_max = bars()
        .map(|(m, ci)| ci.map_or(*m, |c| c.1.max(*m)))
        .fold(0.0f64, f64::max);
    let y_min = bars()
        .map(|(m, ci)| ci.map_or(*m, |c| c.0.min(*m)))
        .fold(0.0f64, f64::min);
    let (y_lo, y_hi) = padded(y_min, y_max.max(1e-9));
    let color = |m: usize| {
        chart
            .colors
            .get(m)
            .copied()
            .unwrap_or(PALETTE[m % PALETTE.len()])
    };
    let entries: Vec<(String, Mark)> = chart
        .methods
        .iter()
        .enumerate()
        .map(|(m, name)| (name.clone(), Mark::Block(color(m))))
        .collect();
    let area = layout(root, chart.title, &entries, s)?;
    let mut ctx = ChartBuilder::on(&area)
        .margin(s.px(8.0))
        .margin_right(s.px(22.0))
        .x_label_area_size(s.px(34.0))
        .y_label_area_size(s.px(62.0))
        .build_cartesian_2d(0f64..n_groups as f64, y_lo.min(0.0)..y_hi)
        .map_err(err)?;
    ctx.configure_mesh()
        .disable_x_mesh()
        .x_labels(0)
        .y_desc(chart.y_label)
        .y_labels(6)
        .y_label_formatter(&|y| short_number(*y))
        .label_style(s.font(14.0))
        .axis_desc_style(s.font(15.0))
        .max_light_lines(0)
        .bold_line_style(GRID.stroke_width(s.px(1.0)))
        .axis_style(BLACK.mix(0.7).stroke_width(s.px(1.0)))
        .draw()
        .map_err(err)?;
    let width = 0.8 / n_methods as f64;
    for m in 0..chart.methods.len() {
        let mut rects = Vec::new();
        let mut whiskers = Vec::new();
        for (g, group) in chart.groups.iter().enumerate() {
            if let Some(Some((mean, ci))) = group.bars.get(m) {
                let x0 = g as f64 + 0.1 + m as f64 * width;
                if *mean != 0.0 {
                    rects.push(Rectangle::new(
                        [(x0 + width * 0.05, 0.0), (x0 + width * 0.95, *mean)],
                        color(m).filled(),
                    ));
                }
                if let Some((lo, hi)) = ci {
                    // A plain whisker with caps (plotters' ErrorBar also draws a circle).
                    // Caps about 2% of the plot's width, narrower on thin bars.
                    let cap = (width * 0.18).min(0.012 * n_groups as f64);
                    let xc = x0 + width * 0.5;
                    let style = BLACK.stroke_width(s.px(1.5));
                    whiskers.push(PathElement::new(vec![(xc, *lo), (xc, *hi)], style));
                    for y in [*lo, *hi] {
                        whiskers.push(PathElement::new(vec![(xc - cap, y), (xc + cap, y)], style));
                    }
                }
            }
        }
        ctx.draw_series(rects).map_err(err)?;
        ctx.draw_series(whiskers).map_err(err)?;
    }
    let style = s.font(14.0).pos(Pos::new(HPos::Center, VPos::Top));
    for (g, group) in chart.groups.iter().enumerate() {
        let (x, y) = ctx.backend_coord(&(g as f64 + 0.5, y_lo.min(0.0)));
        root.draw_text(&group.label, &style, (x, y + s.px(8.0) as i32))
            .map_err(err)?;
    }
    Ok(())
}

/// Horizontal stacked bars: mean seconds per phase for each row, each seed's total as a dot.
/// Phases that are zero in every row are left out.
fn draw_stacked<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    title: &str,
    phases: &[String],
    rows: &[StackRow],
    s: Scale,
) -> Result<()> {
    let err = |e: DrawingAreaErrorKind<DB::ErrorType>| anyhow!("drawing: {e:?}");
    let kept: Vec<usize> = (0..phases.len())
        .filter(|&p| {
            rows.iter()
                .any(|r| r.segments.get(p).is_some_and(|x| *x > 0.0))
        })
        .collect();
    let total = rows
        .iter()
        .flat_map(|r| {
            std::iter::once(r.segments.iter().sum::<f64>()).chain(r.seeds.iter().copied())
        })
        .fold(0.0, f64::max)
        .max(1e-9);
    let mut entries: Vec<(String, Mark)> = kept
        .iter()
        .enumerate()
        .map(|(i, &p)| (phases[p].clone(), Mark::Block(PALETTE[i % PALETTE.len()])))
        .collect();
    if rows.iter().any(|r| !r.seeds.is_empty()) {
        entries.push(("total per seed".into(), Mark::Dot));
    }
    let area = layout(root, title, &entries, s)?;
    let label_style = s.font(14.0);
    let label_w = rows
        .iter()
        .map(|r| area.estimate_text_size(&r.label, &label_style).map(|x| x.0))
        .collect::<Result<Vec<u32>, _>>()
        .map_err(err)?
        .into_iter()
        .max()
        .unwrap_or(0);
    let n = rows.len().max(1) as f64;
    let mut ctx = ChartBuilder::on(&area)
        .margin(s.px(8.0))
        .margin_right(s.px(22.0))
        .x_label_area_size(s.px(44.0))
        .y_label_area_size(label_w + s.px(14.0))
        .build_cartesian_2d(0f64..total * 1.05, 0f64..n)
        .map_err(err)?;
    ctx.configure_mesh()
        .disable_y_mesh()
        .y_labels(0)
        .x_labels(7)
        .x_desc("wall-clock (s)")
        .x_label_formatter(&|x| short_number(*x))
        .label_style(s.font(14.0))
        .axis_desc_style(s.font(15.0))
        .max_light_lines(0)
        .bold_line_style(GRID.stroke_width(s.px(1.0)))
        .axis_style(BLACK.mix(0.7).stroke_width(s.px(1.0)))
        .draw()
        .map_err(err)?;
    // Row 0 at the top.
    let y_of = |r: usize| n - 1.0 - r as f64;
    for (i, &p) in kept.iter().enumerate() {
        let color = PALETTE[i % PALETTE.len()];
        // Zero-length pieces are skipped (an empty rectangle is invalid SVG for usvg).
        let rects: Vec<_> = rows
            .iter()
            .enumerate()
            .filter(|(_, row)| row.segments.get(p).is_some_and(|x| *x > 0.0))
            .map(|(r, row)| {
                let start: f64 = kept
                    .iter()
                    .take(i)
                    .map(|&q| row.segments.get(q).copied().unwrap_or(0.0))
                    .sum();
                let len = row.segments.get(p).copied().unwrap_or(0.0);
                Rectangle::new(
                    [(start, y_of(r) + 0.2), (start + len, y_of(r) + 0.8)],
                    color.filled(),
                )
            })
            .collect();
        ctx.draw_series(rects).map_err(err)?;
    }
    for (r, row) in rows.iter().enumerate() {
        let yc = y_of(r) + 0.5;
        if row.seeds.len() > 1 {
            let lo = row.seeds.iter().copied().fold(f64::INFINITY, f64::min);
            let hi = row.seeds.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            ctx.draw_series(std::iter::once(PathElement::new(
                vec![(lo, yc), (hi, yc)],
                BLACK.stroke_width(s.px(1.5)),
            )))
            .map_err(err)?;
        }
        ctx.draw_series(
            row.seeds
                .iter()
                .map(|&t| Circle::new((t, yc), s.px(3.5), BLACK.filled())),
        )
        .map_err(err)?;
        let (x, y) = ctx.backend_coord(&(0.0, yc));
        root.draw_text(
            &row.label,
            &label_style.pos(Pos::new(HPos::Right, VPos::Center)),
            (x - s.px(8.0) as i32, y),
        )
        .map_err(err)?;
    }
    Ok(())
}

/// Tick labels without needless decimals: 1200 → "1.2k", 3000000 → "3M", 0.25 → "0.25",
/// 0.30000000000000004 → "0.3", 20 → "20".
pub fn short_number(x: f64) -> String {
    let a = x.abs();
    if a >= 1e6 {
        format!("{}M", trim(x / 1e6))
    } else if a >= 1e3 {
        format!("{}k", trim(x / 1e3))
    } else {
        trim(x)
    }
}

fn trim(x: f64) -> String {
    let s = format!("{x:.3}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    match s {
        "-0" => "0".into(),
        s => s.to_string(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tick_labels_have_no_needless_decimals() {
        let cases = [
            (0.0, "0"),
            (20.0, "20"),
            (0.5, "0.5"),
            (0.25, "0.25"),
            (0.1 + 0.2, "0.3"),
            (1200.0, "1.2k"),
            (20_000.0, "20k"),
            (1_500_000.0, "1.5M"),
            (-0.0001, "0"),
            (-50.0, "-50"),
        ];
        for (x, want) in cases {
            assert_eq!(short_number(x), want, "{x}");
        }
    }
}
