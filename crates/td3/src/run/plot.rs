//! Learning curves as PNG, like the seed's figures 6 and 7: final error and cost against
//! environment steps, for the training episodes and the evaluations on unseen structures.

use std::path::{Path, PathBuf};
use std::sync::Once;

use plotters::prelude::*;
use plotters::style::FontStyle;

use crate::log::Record;

/// A figure that could not be drawn or written.
#[derive(Debug, thiserror::Error)]
#[error("drawing {}", path.display())]
pub struct PlotError {
    /// The PNG being drawn.
    pub path: PathBuf,
    /// What plotters or the PNG encoder reported.
    #[source]
    pub source: Box<dyn std::error::Error + Send + Sync>,
}

type Drawn = Result<(), Box<dyn std::error::Error + Send + Sync>>;

fn at(path: &Path) -> impl FnOnce(Box<dyn std::error::Error + Send + Sync>) -> PlotError + '_ {
    |source| PlotError { path: path.to_owned(), source }
}

/// Draws `curves.png`-style figures from a run's records.
pub fn learning_curves(records: &[Record], title: &str, path: &Path) -> Result<(), PlotError> {
    draw_learning_curves(records, title, path).map_err(at(path))
}

/// Several runs' evaluation errors on one figure, in millimetres on a log axis labelled at every
/// half decade (0.32, 1, 3.2, 10, 32 … mm): against wall-clock minutes of training on the left and
/// against environment steps on the right (`docs/td3/placement.png`). `reference_mm` draws a
/// dashed level (the target), if given; each of `marks` a dotted vertical line at its step on the
/// right, with its label (a learning-rate drop, say), the axis reaching it.
pub fn compare_errors(
    runs: &[(String, Vec<Record>)],
    reference_mm: Option<f64>,
    marks: &[(u64, String)],
    title: &str,
    path: &Path,
) -> Result<(), PlotError> {
    draw_compare_errors(runs, reference_mm, marks, title, path).map_err(at(path))
}

/// The evaluation's episodes, sorted: final error where the task reports one, else the cost.
pub fn episode_results(report: &crate::EvalReport, title: &str, path: &Path) -> Result<(), PlotError> {
    draw_episode_results(report, title, path).map_err(at(path))
}

/// One line of a panel.
struct Series {
    label: &'static str,
    color: RGBColor,
    points: Vec<(f64, f64)>,
}

fn draw_learning_curves(records: &[Record], title: &str, path: &Path) -> Drawn {
    register_font();
    let mut train_error = Vec::new();
    let mut train_cost = Vec::new();
    let mut eval_error = Vec::new();
    let mut eval_cost = Vec::new();
    for r in records {
        match r {
            Record::Train(t) => {
                if let Some(e) = t.ep_final_error_m {
                    train_error.push((t.step as f64, e));
                }
                if let Some(ret) = t.ep_rew_mean {
                    train_cost.push((t.step as f64, -ret));
                }
            }
            Record::Eval(e) => {
                if let Some(err) = e.final_error_m {
                    eval_error.push((e.step as f64, err));
                }
                eval_cost.push((e.step as f64, e.mean_cost));
            }
        }
    }
    let blue = RGBColor(31, 119, 180);
    let orange = RGBColor(255, 127, 14);
    let has_errors = !(train_error.is_empty() && eval_error.is_empty());
    let root = BitMapBackend::new(path, (if has_errors { 1200 } else { 700 }, 480)).into_drawing_area();
    root.fill(&WHITE)?;
    let root = root.titled(title, ("sans-serif", 22))?;
    let cost = vec![
        Series { label: "training episodes (last 100)", color: blue, points: train_cost },
        Series { label: "evaluation, unseen structures", color: orange, points: eval_cost },
    ];
    if has_errors {
        let (left, right) = root.split_horizontally(600);
        let errors = vec![
            Series { label: "training episodes (last 100)", color: blue, points: train_error },
            Series { label: "evaluation, unseen structures", color: orange, points: eval_error },
        ];
        panel(&left, "final error [m] (log)", errors, true, "environment steps")?;
        panel(&right, "cost (negative return)", cost, false, "environment steps")?;
    } else {
        panel(&root, "cost (negative return)", cost, false, "environment steps")?;
    }
    Ok(root.present()?)
}

fn panel(
    area: &DrawingArea<BitMapBackend<'_>, plotters::coord::Shift>,
    y_label: &str,
    series: Vec<Series>,
    log: bool,
    x_label: &str,
) -> Drawn {
    let all: Vec<(f64, f64)> = series
        .iter()
        .flat_map(|s| s.points.iter().copied())
        .filter(|p| p.1.is_finite() && (!log || p.1 > 0.0))
        .collect();
    let x_max = all.iter().map(|p| p.0).fold(1.0, f64::max);
    let (mut y_min, mut y_max) =
        all.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| (a.min(p.1), b.max(p.1)));
    if !y_min.is_finite() {
        (y_min, y_max) = if log { (1e-3, 1.0) } else { (0.0, 1.0) };
    }
    let mut chart = ChartBuilder::on(area);
    chart.margin(14).x_label_area_size(40).y_label_area_size(70);
    if log {
        let mut c = chart.build_cartesian_2d(0.0..x_max, (y_min * 0.8..y_max * 1.25).log_scale())?;
        c.configure_mesh()
            .x_desc(x_label)
            .y_desc(y_label)
            .x_label_formatter(&|x| steps_label(*x))
            .y_label_formatter(&|y| significant(*y).to_string())
            .draw()?;
        for s in series.iter().filter(|s| !s.points.is_empty()) {
            let color = s.color;
            c.draw_series(LineSeries::new(s.points.iter().copied().filter(|p| p.1 > 0.0), color.stroke_width(2)))?
                .label(s.label)
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2)));
        }
        c.configure_series_labels().background_style(WHITE.mix(0.8)).border_style(BLACK).draw()?;
    } else {
        let pad = ((y_max - y_min) * 0.08).max(1e-6);
        let mut c = chart.build_cartesian_2d(0.0..x_max, y_min - pad..y_max + pad)?;
        c.configure_mesh().x_desc(x_label).y_desc(y_label).x_label_formatter(&|x| steps_label(*x)).draw()?;
        for s in series.iter().filter(|s| !s.points.is_empty()) {
            let color = s.color;
            c.draw_series(LineSeries::new(s.points.iter().copied(), color.stroke_width(2)))?
                .label(s.label)
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2)));
        }
        c.configure_series_labels().background_style(WHITE.mix(0.8)).border_style(BLACK).draw()?;
    }
    Ok(())
}

fn draw_compare_errors(
    runs: &[(String, Vec<Record>)],
    reference_mm: Option<f64>,
    marks: &[(u64, String)],
    title: &str,
    path: &Path,
) -> Drawn {
    register_font();
    let palette = [
        RGBColor(255, 127, 14),
        RGBColor(31, 119, 180),
        RGBColor(44, 160, 44),
        RGBColor(214, 39, 40),
        RGBColor(148, 103, 189),
        RGBColor(140, 86, 75),
        RGBColor(227, 119, 194),
        RGBColor(127, 127, 127),
    ];
    // Per run: (minutes, steps, log10 mm) of each evaluation with an error.
    type Curve = (String, RGBColor, Vec<(f64, f64, f64)>);
    let curves: Vec<Curve> = runs
        .iter()
        .zip(palette.iter().cycle())
        .map(|((label, records), color)| {
            let points = records
                .iter()
                .filter_map(|r| match r {
                    Record::Eval(e) => e
                        .final_error_m
                        .filter(|m| *m > 0.0)
                        .map(|m| (e.train_time_s.unwrap_or(0.0) / 60.0, e.step as f64, (m * 1e3).log10())),
                    Record::Train(_) => None,
                })
                .collect();
            (label.clone(), *color, points)
        })
        .collect();
    let ys = curves.iter().flat_map(|c| c.2.iter().map(|p| p.2)).chain(reference_mm.map(f64::log10));
    let (lo, hi) = ys.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), y| (a.min(y), b.max(y)));
    let (lo, hi) = if lo.is_finite() { ((lo * 2.0).floor() / 2.0, (hi * 2.0).ceil() / 2.0) } else { (0.0, 3.0) };
    let hi = if hi <= lo { lo + 0.5 } else { hi };
    let root = BitMapBackend::new(path, (1300, 520)).into_drawing_area();
    root.fill(&WHITE)?;
    let root = root.titled(title, ("sans-serif", 22))?;
    let (left, right) = root.split_horizontally(650);
    for (area, by_steps) in [(&left, false), (&right, true)] {
        let x_of = |p: &(f64, f64, f64)| if by_steps { p.1 } else { p.0 };
        let marked = marks.iter().map(|(step, _)| *step as f64).filter(|_| by_steps);
        let x_max = curves.iter().flat_map(|c| c.2.iter().map(x_of)).chain(marked).fold(1.0, f64::max) * 1.02;
        let mut chart = ChartBuilder::on(area)
            .margin(14)
            .x_label_area_size(40)
            .y_label_area_size(80)
            .build_cartesian_2d(0.0..x_max, lo..hi)?;
        let half_decades = ((hi - lo) * 2.0).round() as usize + 1;
        chart
            .configure_mesh()
            .x_desc(if by_steps { "environment steps" } else { "wall-clock minutes of training" })
            .y_desc("mean final error on the 100 unseen structures [mm]")
            .y_labels(half_decades)
            .y_label_formatter(&|y| format!("{}", significant(10f64.powf(*y))))
            .x_label_formatter(&|x| if by_steps { steps_label(*x) } else { format!("{x:.0}") })
            .draw()?;
        if let Some(mm) = reference_mm {
            let y = mm.log10();
            chart
                .draw_series(DashedLineSeries::new(vec![(0.0, y), (x_max, y)], 8, 6, BLACK.stroke_width(1)))?
                .label(format!("target {mm} mm"))
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLACK.stroke_width(1)));
        }
        for (step, label) in marks.iter().filter(|_| by_steps) {
            let (x, grey) = (*step as f64, RGBColor(90, 90, 90));
            chart
                .draw_series(DashedLineSeries::new(vec![(x, lo), (x, hi)], 3, 5, grey.stroke_width(1)))?
                .label(label.as_str())
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], grey.stroke_width(1)));
        }
        for (label, color, points) in curves.iter().filter(|c| !c.2.is_empty()) {
            let color = *color;
            let line: Vec<(f64, f64)> = points.iter().map(|p| (x_of(p), p.2)).collect();
            chart
                .draw_series(LineSeries::new(line.clone(), color.stroke_width(2)))?
                .label(label.as_str())
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2)));
            chart.draw_series(line.iter().map(|p| Circle::new(*p, 3, color.filled())))?;
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .draw()?;
    }
    Ok(root.present()?)
}

fn draw_episode_results(report: &crate::EvalReport, title: &str, path: &Path) -> Drawn {
    register_font();
    let errors: Option<Vec<f64>> = report.per_episode.iter().map(|e| e.final_error_m).collect();
    let (mut values, label, log) = match errors {
        Some(e) if !e.is_empty() => (e, "final error [m] (log), sorted", true),
        _ => (report.per_episode.iter().map(|e| -e.episode_return).collect(), "cost, sorted", false),
    };
    values.sort_by(f64::total_cmp);
    let root = BitMapBackend::new(path, (800, 480)).into_drawing_area();
    root.fill(&WHITE)?;
    let root = root.titled(title, ("sans-serif", 20))?;
    let points = values.iter().enumerate().map(|(i, v)| (i as f64, *v)).collect();
    panel(
        &root,
        label,
        vec![Series { label: "evaluation episodes", color: RGBColor(255, 127, 14), points }],
        log,
        "episode (sorted)",
    )?;
    Ok(root.present()?)
}

/// A value rounded to three significant digits (log-axis labels).
fn significant(y: f64) -> f64 {
    if y == 0.0 || !y.is_finite() {
        return y;
    }
    let scale = 10f64.powi(2 - y.abs().log10().floor() as i32);
    (y * scale).round() / scale
}

/// `12000` as `12k`, `1500000` as `1.5M`.
fn steps_label(x: f64) -> String {
    match x.abs() {
        a if a >= 1e6 => format!("{}M", (x / 1e5).round() / 10.0),
        a if a >= 1e3 => format!("{}k", (x / 1e2).round() / 10.0),
        _ => format!("{}", x.round()),
    }
}

/// Plotters draws text with fonts registered by name; DejaVu Sans is embedded so no system fonts
/// are needed.
fn register_font() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        plotters::style::register_font("sans-serif", FontStyle::Normal, dejavu::sans::regular())
            .unwrap_or_else(|_| panic!("the embedded DejaVu Sans font parses"));
    });
}
