//! Writes sample figures (time series, log-scale errors, top view) to the
//! directory given as first argument, or the system temp dir.

use std::path::PathBuf;

use flock_plot::{Figure, PlotError, SeriesStyle, agent_series, agent_tracking, write_svg};

fn main() -> Result<(), PlotError> {
    let dir = std::env::args_os()
        .nth(1)
        .map_or_else(std::env::temp_dir, PathBuf::from);
    let t: Vec<f64> = (0..=3000).map(|k| 0.01 * f64::from(k)).collect();
    let n = 5;

    let gamma = (0..n).map(|i| {
        let phase = f64::from(i) * 0.4;
        t.iter()
            .map(|&t| (t, 0.1 * t + (phase - 0.8) * (-0.3 * t).exp()))
            .collect()
    });
    let fig = Figure::new("Path parameters γ")
        .x_label("t [s]")
        .y_label("γ [-]")
        .extend(agent_series(gamma, SeriesStyle::Line));
    write_svg(&fig, &dir.join("gamma.svg"))?;

    let err = (0..n).map(|i| {
        let rate = 0.3 + 0.1 * f64::from(i);
        t.iter()
            .map(|&t| {
                (
                    t,
                    (1.0 + f64::from(i)) * (-rate * t).exp() * (1.2 + (2.0 * t).cos()),
                )
            })
            .collect()
    });
    let fig = Figure::new("Position error")
        .x_label("t [s]")
        .y_label("|p − p_d| [m]")
        .log_y(true)
        .extend(agent_series(err, SeriesStyle::Line));
    write_svg(&fig, &dir.join("pos_err.svg"))?;

    let pairs = (0..n).map(|i| {
        let r = 2.0 + f64::from(i);
        let desired: Vec<_> = t
            .iter()
            .map(|&t| (r * (0.2 * t).cos(), r * (0.2 * t).sin()))
            .collect();
        let actual = t
            .iter()
            .map(|&t| {
                let e = (1.5 - 0.3 * f64::from(i)) * (-0.4 * t).exp();
                ((r + e) * (0.2 * t).cos(), (r + e) * (0.2 * t).sin() - e)
            })
            .collect();
        (actual, desired)
    });
    let fig = Figure::new("Trajectories (top view)")
        .x_label("x [m]")
        .y_label("y [m]")
        .equal_aspect(true)
        .size(800, 640)
        .extend(agent_tracking(pairs));
    write_svg(&fig, &dir.join("top_view.svg"))?;
    Ok(())
}
