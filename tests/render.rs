//! Every plot kind rendered from a tiny known CSV into a temporary folder: the PNG decodes, has
//! the expected size, is not blank, and the data drawn are the data in the CSV — checked at the
//! pixels where known points map (through the `PanelMap` each render returns).
//!
//! Colour checks allow a distance of 40 (sum over RGB) and search a radius of 3 pixels: lines
//! are 2 pixels wide and plotters rounds coordinates, so the exact pixel may sit one or two off.

use image::RgbImage;
use std::path::Path;
use stickslip::render::colormap::{ColorScale, MISSING};
use stickslip::render::{self, plot_file, style, Kind, PanelMap, PlotOptions, RenderInfo};

fn load(info: &RenderInfo) -> RgbImage {
    let img = image::open(&info.path).expect("PNG decodes").to_rgb8();
    assert_eq!(
        (img.width(), img.height()),
        (info.width, info.height),
        "size of {}",
        info.path.display()
    );
    // Not blank: a journal figure has text, axes and data: well over 2% non-white pixels.
    let ink = img.pixels().filter(|p| p.0 != [255, 255, 255]).count();
    assert!(
        ink as f64 > 0.02 * (img.width() * img.height()) as f64,
        "{} is nearly blank ({ink} pixels)",
        info.path.display()
    );
    img
}

fn dist(a: [u8; 3], b: [u8; 3]) -> i32 {
    (0..3).map(|i| (a[i] as i32 - b[i] as i32).abs()).sum()
}

/// True where a pixel within `r` of `at` has colour `c` (within 40).
fn near(img: &RgbImage, at: (i32, i32), r: i32, c: [u8; 3]) -> bool {
    for dy in -r..=r {
        for dx in -r..=r {
            let (x, y) = (at.0 + dx, at.1 + dy);
            if x >= 0
                && y >= 0
                && (x as u32) < img.width()
                && (y as u32) < img.height()
                && dist(img.get_pixel(x as u32, y as u32).0, c) <= 40
            {
                return true;
            }
        }
    }
    false
}

fn px(p: &PanelMap, x: f64, y: f64) -> (i32, i32) {
    p.to_pixel(x, y)
        .unwrap_or_else(|| panic!("({x}, {y}) outside {p:?}"))
}

fn rgb(c: plotters::style::RGBColor) -> [u8; 3] {
    [c.0, c.1, c.2]
}

fn write(dir: &Path, name: &str, text: &str) -> std::path::PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

fn plot(input: &Path, kind: &str, out: &Path, log: bool) -> RenderInfo {
    plot_file(
        input,
        Kind::parse(kind).unwrap(),
        out,
        &PlotOptions {
            log,
            title: Some(format!("test {kind}")),
            figure: Default::default(),
            at: Vec::new(),
        },
    )
    .unwrap()
}

/// A sweep.csv (contract header, nh = 2) with a point at Ω = 0.5 that did not converge and holds
/// a wild value: it must neither be drawn nor stretch the axes.
fn sweep_csv(dir: &Path) -> std::path::PathBuf {
    let mut s = String::from("omega,direction,converged,iterations,residual,d1p_max,d1p_min,d1p_mean,d2_max,d2_min,d2_mean,d2_rms,d2_rms_ac,tf_max,tf_min,stick_fraction,d2_amp_0,d2_amp_1,d2_amp_2\n");
    for (w, ok) in [
        (0.2, true),
        (0.3, true),
        (0.4, true),
        (0.5, false),
        (0.6, true),
        (0.7, true),
        (0.8, true),
    ] {
        let wild = if ok { 1.0 } else { 50.0 };
        s.push_str(&format!(
            "{w},up,{ok},5,1e-12,{},{},0.5,{},{},0.25,{},0.5,1,-1,0,0.25,{},{}\n",
            2.0 * wild,
            -wild,
            1.5 * wild,
            -wild,
            0.8 * wild,
            0.6 * wild,
            0.1 * wild,
        ));
    }
    write(dir, "sweep.csv", &s)
}

#[test]
fn kind1_velocity_band_draws_the_csv_and_leaves_a_gap_at_a_failed_point() {
    let dir = tempfile::tempdir().unwrap();
    let csv = sweep_csv(dir.path());
    let info = plot(&csv, "1", &dir.path().join("k1.png"), false);
    let img = load(&info);
    assert_eq!((info.width, info.height), style::PANEL);
    let p = &info.panels[0];
    // The unconverged 50 and -50 did not stretch the axis.
    assert!(p.y_range.1 < 5.0 && p.y_range.0 > -3.0, "{p:?}");
    let blue = rgb(style::color(1));
    // The max line between converged points 0.2 and 0.3 at d1p_max = 2, and the min at -1.
    assert!(near(&img, px(p, 0.25, 2.0), 3, blue));
    assert!(near(&img, px(p, 0.25, -1.0), 3, blue));
    // Between 0.4 and 0.6 the failed point 0.5 splits the curve: nothing joins them.
    assert!(
        !near(&img, px(p, 0.47, 2.0), 1, blue),
        "a failed point was joined to its neighbours"
    );
    // It is marked as a red × on the Ω axis instead.
    let (x, y) = px(p, 0.5, p.y_range.0);
    assert!(near(&img, (x, y - 8), 4, rgb(style::NOT_CONVERGED)));
}

#[test]
fn kind2_displacement_band_draws_max_and_min_of_d2() {
    let dir = tempfile::tempdir().unwrap();
    let csv = sweep_csv(dir.path());
    let info = plot(&csv, "displacement-band", &dir.path().join("k2.png"), false);
    let img = load(&info);
    let p = &info.panels[0];
    let c = rgb(style::color(2));
    // (0.28, ·): clear of the legend (upper right) and of the 1/4 and 1/3 guides.
    assert!(near(&img, px(p, 0.28, 1.5), 3, c));
    assert!(near(&img, px(p, 0.28, -1.0), 3, c));
    assert!(!near(&img, px(p, 0.53, 1.5), 1, c));
}

/// d2_rms with a Lorentzian peak at Ω = 1/3 on a 0.01 grid.
fn peaked_csv(dir: &Path) -> std::path::PathBuf {
    let mut s = String::from("omega,direction,converged,d2_rms,stick_fraction,d2_amp_0,d2_amp_1\n");
    for i in 0..=80 {
        let w = 0.2 + 0.01 * i as f64;
        let v = 0.5 + 1.0 / (1.0 + ((w - 1.0 / 3.0) / 0.01).powi(2));
        s.push_str(&format!("{w},down,true,{v},0.5,0.5,{v}\n"));
    }
    write(dir, "sweep.csv", &s)
}

#[test]
fn kind3_rms_draws_the_curve_and_marks_the_classified_peak() {
    let dir = tempfile::tempdir().unwrap();
    let csv = peaked_csv(dir.path());
    let info = plot(&csv, "rms", &dir.path().join("k3.png"), false);
    let img = load(&info);
    let p = &info.panels[0];
    let v = |w: f64| 0.5 + 1.0 / (1.0 + ((w - 1.0f64 / 3.0) / 0.01).powi(2));
    assert!(near(&img, px(p, 0.6, v(0.6)), 3, [0, 0, 0]));
    assert!(near(&img, px(p, 0.25, v(0.25)), 3, [0, 0, 0]));
    // The peak finder (library) finds the 1/3 super-harmonic; the plot marks it above the curve.
    let data = stickslip::results::SweepTable::from_table(
        &stickslip::results::write::Table::read(&csv).unwrap(),
        &csv,
    )
    .unwrap();
    let ann = stickslip::results::Annotations::for_sweep(&data, None, Vec::new());
    assert_eq!(ann.peaks.len(), 1, "{:?}", ann.peaks);
    assert_eq!(ann.peaks[0].kind.label(), "1/3");
    let (x, y) = px(p, ann.peaks[0].omega, ann.peaks[0].value);
    assert!(near(&img, (x, y - 14), 4, rgb(style::PEAK_RESONANT)));
    // The Ω = 1/n guides of the range are 1/2, 1/3, 1/4, 1/5 (dashed grey at 1/2).
    assert_eq!(ann.guides, vec![1, 2, 3, 4, 5]);
    // A log axis renders too, with the same data at log-mapped pixels.
    let info = plot(&csv, "rms", &dir.path().join("k3log.png"), true);
    let img = load(&info);
    assert!(info.panels[0].log_y);
    assert!(near(&img, px(&info.panels[0], 0.6, v(0.6)), 3, [0, 0, 0]));
}

#[test]
fn kind4_time_history_stacks_the_four_quantities() {
    let dir = tempfile::tempdir().unwrap();
    let w = 0.5;
    let period = std::f64::consts::TAU / w;
    let mut s = String::from("tau,method,excitation,d1p,tf,d2\n");
    for (m, amp) in [("mhbm", 1.0), ("tanh", 0.8)] {
        for k in 0..=200 {
            let t = period * k as f64 / 200.0;
            let th = w * t;
            s.push_str(&format!(
                "{t},{m},{},{},{},{}\n",
                0.5 + 1.5 * th.sin(),
                amp * th.cos(),
                (amp * th.cos() * 50.0).tanh(),
                amp * 2.0 * th.sin()
            ));
        }
    }
    let csv = write(dir.path(), "time.csv", &s);
    write(dir.path(), "time.json", "{\"omega\": 0.5}");
    let info = plot(&csv, "time", &dir.path().join("k4.png"), false);
    let img = load(&info);
    assert_eq!(info.panels.len(), 4);
    // τ/P axis: the first method (black) at a quarter period in each panel.
    let q = 0.125f64;
    let th = std::f64::consts::TAU * q;
    let values = [
        0.5 + 1.5 * th.sin(),
        th.cos(),
        (th.cos() * 50.0).tanh(),
        2.0 * th.sin(),
    ];
    // Excitation and T_f (saturated at 1 here) are the same for both methods: the dashed
    // second one may lie on the first there.
    let blue = rgb(style::color(1));
    for (k, (p, v)) in info.panels.iter().zip(values).enumerate() {
        let at = px(p, q, v);
        let black = near(&img, at, 3, [0, 0, 0]);
        assert!(
            black || (k % 2 == 0 && near(&img, at, 3, blue)),
            "panel {k} at {v}"
        );
    }
    // The second method is dashed: some of its points land on dashes.
    let c = rgb(style::color(1));
    let hits = (0..20)
        .filter(|k| {
            let q = 0.05 * *k as f64;
            let th = std::f64::consts::TAU * q;
            near(&img, px(&info.panels[3], q, 1.6 * th.sin()), 2, c)
        })
        .count();
    assert!(hits >= 8, "only {hits} of 20 dashed points found");
}

#[test]
fn kind5_spectrum_bars_are_the_fft_amplitudes() {
    let dir = tempfile::tempdir().unwrap();
    let w = 0.32;
    let period = std::f64::consts::TAU / w;
    let mut s = String::from("tau,method,excitation,d1p,tf,d2\n");
    // Two periods, uneven steps (as an adaptive integrator writes them).
    let mut t = 0.0;
    let mut k = 0;
    while t <= 2.0 * period + 1e-12 {
        let th = w * t;
        s.push_str(&format!(
            "{t},rk45,0,0,0,{}\n",
            0.5 + th.sin() + 0.3 * (3.0 * th).cos()
        ));
        t += period / 300.0 * if k % 2 == 0 { 0.7 } else { 1.3 };
        k += 1;
    }
    let csv = write(dir.path(), "time.csv", &s);
    write(dir.path(), "time.json", "{\"omega\": 0.32}");
    let data = render::TimeHistoryData::from_table(
        &stickslip::results::write::Table::read(&csv).unwrap(),
        &csv,
    )
    .unwrap();
    let ser = &data.series[0];
    let a = render::spectrum::harmonic_amplitudes(&ser.tau, &ser.d2, w, 5).unwrap();
    // Linear resampling of ~300 steps a period: amplitudes to 1e-3 (error ~ (Ωh)²/8 per harmonic).
    for (n, want) in [(0, 0.5), (1, 1.0), (2, 0.0), (3, 0.3), (4, 0.0)] {
        assert!((a[n] - want).abs() < 1e-3, "n = {n}: {} vs {want}", a[n]);
    }
    let info = plot(&csv, "5", &dir.path().join("k5.png"), false);
    let img = load(&info);
    let bars = &info.panels[1];
    let c = rgb(style::color(1));
    assert!(near(&img, px(bars, 0.95, 0.5), 1, c), "bar n = 1");
    assert!(near(&img, px(bars, 2.95, 0.15), 1, c), "bar n = 3");
    assert!(!near(&img, px(bars, 1.95, 0.15), 1, c), "n = 2 has no bar");
    assert!(
        !near(&img, px(bars, 2.95, 0.45), 1, c),
        "bar n = 3 is 0.3 high, not 0.45"
    );
}

fn harmonics_csv(dir: &Path) -> (std::path::PathBuf, Vec<(f64, bool, [f64; 3])>) {
    let mut rows = Vec::new();
    let mut s = String::from("omega,converged,d2_amp_0,d2_amp_1,d2_amp_2\n");
    for i in 0..10 {
        let w = 0.1 + 0.1 * i as f64;
        let ok = i != 6;
        let a = [0.5, 1e-3 * 10f64.powi(i % 4), 0.01 * i as f64];
        s.push_str(&format!("{w},{ok},{},{},{}\n", a[0], a[1], a[2]));
        rows.push((w, ok, a));
    }
    (write(dir, "harmonics.csv", &s), rows)
}

#[test]
fn kind6_heat_map_cells_carry_the_csv_values_in_linear_and_log_colour() {
    let dir = tempfile::tempdir().unwrap();
    let (csv, rows) = harmonics_csv(dir.path());
    for log in [false, true] {
        let info = plot(
            &csv,
            "harmonic-map",
            &dir.path().join(format!("k6_{log}.png")),
            log,
        );
        let img = load(&info);
        let p = &info.panels[0];
        let scale = ColorScale::of(rows.iter().filter(|r| r.1).flat_map(|r| r.2), log);
        for (w, ok, a) in &rows {
            for (n, v) in a.iter().enumerate() {
                let want = if *ok {
                    rgb(scale.color(*v))
                } else {
                    rgb(MISSING)
                };
                let (x, y) = px(p, *w + 0.02, n as f64 + 0.25);
                let got = img.get_pixel(x as u32, y as u32).0;
                assert!(
                    dist(got, want) <= 6,
                    "log {log}: Ω = {w}, n = {n}: {got:?} vs {want:?}"
                );
            }
        }
    }
}

#[test]
fn kind6_waterfall_draws_one_curve_per_harmonic() {
    let dir = tempfile::tempdir().unwrap();
    let csv = peaked_csv(dir.path());
    let info = plot(
        &csv,
        "harmonic-waterfall",
        &dir.path().join("k6w.png"),
        false,
    );
    let img = load(&info);
    // n = 0 is black, n = 1 palette colour 2: both curves present.
    let count = |c: [u8; 3]| img.pixels().filter(|p| dist(p.0, c) <= 30).count();
    assert!(count(rgb(style::color(2))) > 200, "the n = 1 curve");
    assert!(count([0, 0, 0]) > 200, "the n = 0 curve and the text");
}

#[test]
fn kind7_atlas_cells_colour_bar_and_boundary() {
    let dir = tempfile::tempdir().unwrap();
    let mut s = String::from("omega,tm,converged,iterations,d2_rms\n");
    let mut cells = Vec::new();
    for i in 0..6 {
        for j in 0..4 {
            let w = 0.2 + 0.15 * i as f64;
            let tm = 0.1 * j as f64;
            let ok = !(i == 2 && j == 1);
            let v = 0.1 + w * (1.0 + tm);
            s.push_str(&format!("{w},{tm},{ok},4,{v}\n"));
            cells.push((w, tm, ok, v));
        }
    }
    let csv = write(dir.path(), "atlas.csv", &s);
    let info = plot(&csv, "atlas", &dir.path().join("k7.png"), false);
    let img = load(&info);
    let p = &info.panels[0];
    let scale = ColorScale::of(cells.iter().filter(|c| c.2).map(|c| c.3), false);
    for (w, tm, ok, v) in &cells {
        let want = if *ok {
            rgb(scale.color(*v))
        } else {
            rgb(MISSING)
        };
        let (x, y) = px(p, w + 0.03, tm + 0.02);
        assert!(
            dist(img.get_pixel(x as u32, y as u32).0, want) <= 6,
            "Ω = {w}, T_m = {tm}"
        );
    }
    // With the parameters beside it (atlas.json), the stick-slip boundary is overlaid: the
    // paper's case has Ω_b ≈ 0.535 at T_m = 0.5 and moves with T_m; white dots edged black.
    let params = serde_json::to_string(&stickslip::Params::default()).unwrap();
    write(
        dir.path(),
        "atlas.json",
        &format!("{{\"params\": {params}}}"),
    );
    let info = plot(&csv, "7", &dir.path().join("k7b.png"), true);
    let img = load(&info);
    let p = &info.panels[0];
    let mut tm_ = stickslip::Params::default();
    tm_.set_tm(0.2).unwrap();
    let r = stickslip::OmegaRange::new(0.2, 0.95, 0.001).unwrap();
    let b = stickslip::analytic::stick::stick_boundary(&tm_, &r).boundaries;
    assert!(!b.is_empty());
    assert!(
        near(&img, px(p, b[b.len() - 1], 0.2), 3, [255, 255, 255]),
        "boundary at Ω = {b:?}"
    );
}

#[test]
fn kind8_den_hartog_draws_the_mhbm_and_the_closed_form_where_it_holds() {
    let dir = tempfile::tempdir().unwrap();
    let mut s = String::from("omega,direction,converged,magnification,d2_amp_0\n");
    for i in 0..=20 {
        let w = 0.7 + 0.015 * i as f64;
        s.push_str(&format!("{w},down,true,{},0\n", 0.5 + w));
    }
    let csv = write(dir.path(), "sweep.csv", &s);
    let info = plot(&csv, "den-hartog", &dir.path().join("k8.png"), false);
    let img = load(&info);
    let p = &info.panels[0];
    assert!(near(&img, px(p, 0.79, 1.29), 3, rgb(style::color(1))));
    let cf = stickslip::analytic::den_hartog::non_stop(1.25, 0.9)
        .unwrap()
        .magnification;
    assert!(
        near(&img, px(p, 0.9, cf), 2, [0, 0, 0]),
        "closed form at Ω = 0.9: {cf}"
    );
    // Where the closed form does not hold (stops, Ω = 0.72), it is not drawn.
    assert!(stickslip::analytic::den_hartog::non_stop(1.25, 0.72).is_err());
}

#[test]
fn standard_maps_write_kinds_1_3_and_6_next_to_the_csv() {
    let dir = tempfile::tempdir().unwrap();
    let csv = sweep_csv(dir.path());
    let data = stickslip::results::SweepTable::from_table(
        &stickslip::results::write::Table::read(&csv).unwrap(),
        &csv,
    )
    .unwrap();
    let params = stickslip::Params::default();
    let ann = stickslip::results::Annotations::for_sweep(&data, Some(&params), Vec::new());
    let infos =
        render::standard_maps(dir.path(), &data, &ann, &params, &Default::default()).unwrap();
    let names: Vec<String> = infos
        .iter()
        .map(|i| i.path.file_name().unwrap().to_string_lossy().into_owned())
        .collect();
    assert_eq!(names, ["velocity_band.png", "rms.png", "harmonic_map.png"]);
    for i in &infos {
        load(i);
    }
}

#[test]
fn bad_input_is_refused_with_the_field_named() {
    let e = Kind::parse("pie").unwrap_err();
    assert_eq!(e.field, "kind");
    let dir = tempfile::tempdir().unwrap();
    let csv = write(dir.path(), "x.csv", "omega,converged,d2_rms\n0.1,true,1\n");
    let out = dir.path().join("x.png");
    let err = plot_file(&csv, Kind::VelocityBand, &out, &PlotOptions::default()).unwrap_err();
    assert!(err.to_string().contains("d1p_max"), "{err}");
    // Nothing was written.
    assert!(!out.exists());
}

/// A sweep.csv row in the contract layout (nh = 2) with `stable` and `max_multiplier`, d2_rms =
/// `rms`, and an `s` cell when given (arclength).
fn stability_row(w: f64, dir: &str, rms: f64, stable: &str, s: Option<f64>) -> String {
    let mu = match stable {
        "true" => "0.9",
        "false" => "1.3",
        _ => "nan",
    };
    let mut r = format!(
        "{w},{dir},true,4,1e-12,1,-1,0,1,-1,0,{rms},{rms},1,-1,0,0.1,{rms},0.01,{stable},{mu}"
    );
    if let Some(s) = s {
        r.push_str(&format!(",{s}"));
    }
    r.push('\n');
    r
}

const STABILITY_HEADER: &str = "omega,direction,converged,iterations,residual,d1p_max,d1p_min,d1p_mean,d2_max,d2_min,d2_mean,d2_rms,d2_rms_ac,tf_max,tf_min,stick_fraction,d2_amp_0,d2_amp_1,d2_amp_2,stable,max_multiplier";

/// The fraction of pixel columns in [a, b] (in Ω) where colour `c` lies within 2 pixels of
/// the line y = f(Ω). A solid 2-pixel line covers every column; the unstable dash
/// (`UNSTABLE_DASH` = 5 on, 5 off along the line) about half of them.
fn coverage(
    img: &RgbImage,
    p: &PanelMap,
    a: f64,
    b: f64,
    f: impl Fn(f64) -> f64,
    c: [u8; 3],
) -> f64 {
    let (xa, _) = px(p, a, f(a));
    let (xb, _) = px(p, b, f(b));
    let mut hit = 0;
    for x in xa..=xb {
        // Ω of this pixel column, through the panel's linear map.
        let (l, _, r, _) = p.pixels;
        let w = p.x_range.0 + (x - l) as f64 / (r - l) as f64 * (p.x_range.1 - p.x_range.0);
        let (_, y) = px(p, w, f(w));
        if (-2..=2).any(|dy| dist(img.get_pixel(x as u32, (y + dy) as u32).0, c) <= 40) {
            hit += 1;
        }
    }
    hit as f64 / (xb - xa + 1) as f64
}

#[test]
fn unstable_stretches_are_dashed_and_bifurcations_marked() {
    // d2_rms = 2 − 0.5 Ω on Ω = 0.60..1.40: stability unknown (nan) below 0.70, unstable on
    // (0.90, 1.10), stable elsewhere; a period doubling at 0.905 and a Neimark–Sacker point at
    // 1.105 in sweep.json, where the stability changes.
    let dir = tempfile::tempdir().unwrap();
    let f = |w: f64| 2.0 - 0.5 * w;
    let mut s = format!("{STABILITY_HEADER}\n");
    for k in 0..=80 {
        let w = 0.6 + 0.01 * k as f64;
        let st = if w < 0.695 {
            "nan"
        } else if w > 0.905 && w < 1.095 {
            "false"
        } else {
            "true"
        };
        s.push_str(&stability_row(w, "up", f(w), st, None));
    }
    let csv = write(dir.path(), "sweep.csv", &s);
    write(
        dir.path(),
        "sweep.json",
        r#"{"stability": {"labels": [
            {"kind": "period-doubling", "omega": 0.905, "s": 0.0, "index": 31, "multiplier": {"re": -1.0, "im": 0.0}},
            {"kind": "neimark-sacker", "omega": 1.105, "s": 0.0, "index": 51, "multiplier": null}]}}"#,
    );
    for kind in ["rms", "displacement-band"] {
        let info = plot(&csv, kind, &dir.path().join(format!("{kind}.png")), false);
        let img = load(&info);
        let p = &info.panels[0];
        // The line drawn: d2_rms on kind 3, d2_max = 1 on kind 2 (the band's upper edge).
        let (line, c): (Box<dyn Fn(f64) -> f64>, [u8; 3]) = if kind == "rms" {
            (Box::new(f), rgb(style::color(0)))
        } else {
            (Box::new(|_| 1.0), rgb(style::color(2)))
        };
        let solid = coverage(&img, p, 0.72, 0.88, &line, c);
        let unknown = coverage(&img, p, 0.61, 0.68, &line, c);
        let dashed = coverage(&img, p, 0.93, 1.07, &line, c);
        assert!(solid > 0.97, "{kind}: stable stretch solid: {solid}");
        assert!(
            unknown > 0.97,
            "{kind}: unknown stability drawn as before: {unknown}"
        );
        // Dashes 5 on, 5 off: about half; well below solid and well above nothing.
        assert!(
            (0.3..0.8).contains(&dashed),
            "{kind}: unstable stretch dashed: {dashed}"
        );
        // Each label's symbol on the curve, at the interpolated point, and once more in the legend.
        for (w, colour) in [
            (0.905, style::PERIOD_DOUBLING),
            (1.105, style::NEIMARK_SACKER),
        ] {
            let at = px(p, w, line(w));
            assert!(near(&img, at, 4, rgb(colour)), "{kind}: symbol at Ω = {w}");
            let elsewhere = img.enumerate_pixels().any(|(x, y, q)| {
                ((x as i32 - at.0).pow(2) + (y as i32 - at.1).pow(2)) > 400
                    && dist(q.0, rgb(colour)) <= 40
            });
            assert!(elsewhere, "{kind}: legend entry for the symbol at Ω = {w}");
        }
        // No fold here, so no fold symbol anywhere.
        assert!(
            !img.pixels().any(|q| dist(q.0, rgb(style::FOLD)) <= 40),
            "{kind}: a fold symbol without a fold"
        );
    }
}

#[test]
fn arclength_curves_are_drawn_in_row_order_through_their_folds() {
    // An S-curve in row order t ∈ [0, 1]: Ω rises 0.6 → 1.2, falls back to 0.8 (unstable),
    // rises to 1.4, while d2_rms = 0.5 + 2t climbs. The `direction` column flips with dΩ/ds
    // as our arclength csv does; `s` is the arclength.
    let dir = tempfile::tempdir().unwrap();
    let omega_of = |t: f64| {
        if t <= 1.0 / 3.0 {
            0.6 + 1.8 * t
        } else if t <= 2.0 / 3.0 {
            1.2 - 1.2 * (t - 1.0 / 3.0)
        } else {
            0.8 + 1.8 * (t - 2.0 / 3.0)
        }
    };
    let mut s = format!("{STABILITY_HEADER},s\n");
    for k in 0..=90 {
        let t = k as f64 / 90.0;
        let middle = k > 30 && k < 60;
        s.push_str(&stability_row(
            omega_of(t),
            if middle { "down" } else { "up" },
            0.5 + 2.0 * t,
            if middle { "false" } else { "true" },
            Some(t),
        ));
    }
    let csv = write(dir.path(), "sweep.csv", &s);
    write(
        dir.path(),
        "sweep.json",
        r#"{"stability": {"labels": [
            {"kind": "fold", "omega": 1.2, "s": 0.333333333, "index": 30, "multiplier": null},
            {"kind": "fold", "omega": 0.8, "s": 0.666666667, "index": 60, "multiplier": null}]}}"#,
    );
    let info = plot(&csv, "rms", &dir.path().join("arc.png"), false);
    let img = load(&info);
    let p = &info.panels[0];
    let black = rgb(style::color(0));
    // At Ω = 1 the curve passes three times: t = 2/9, 1/2 (the unstable middle) and 7/9.
    for (t, r) in [(2.0 / 9.0, 3), (0.5, 6), (7.0 / 9.0, 3)] {
        assert!(
            near(&img, px(p, 1.0, 0.5 + 2.0 * t), r, black),
            "branch at t = {t}"
        );
    }
    // Between the branches nothing: sorted by Ω, consecutive rows would alternate between
    // branches and fill this column with near-vertical strokes.
    for y in [1.22, 1.78] {
        assert!(
            !near(&img, px(p, 1.0, y), 2, black),
            "a stroke between branches at y = {y}"
        );
    }
    // The middle branch is dashed, the outer ones solid (along each, as a function of Ω).
    let upper = |w: f64| 0.5 + 2.0 * (2.0 / 3.0 + (w - 0.8) / 1.8);
    let middle = |w: f64| 0.5 + 2.0 * (1.0 / 3.0 + (1.2 - w) / 1.2);
    assert!(coverage(&img, p, 0.9, 1.1, upper, black) > 0.97);
    let d = coverage(&img, p, 0.9, 1.1, middle, black);
    assert!((0.3..0.8).contains(&d), "middle branch dashed: {d}");
    // The harmonic map has one cell per Ω: it follows the curve as a slow up-sweep would —
    // the upper stable branch (rows 0..=30) to the fold at 1.2, then the lower one beyond 1.2
    // (rows 81..=90, Ω > 1.2); the unstable middle and the overlapping lower rows are left out.
    let table = stickslip::results::write::Table::read(&csv).unwrap();
    let d = stickslip::results::SweepTable::from_table(&table, &csv).unwrap();
    let m = render::harmonic_map::HarmonicMap::from_sweep(&d).unwrap();
    assert_eq!(m.omega.len(), 31 + 10, "{:?}", m.omega);
    assert!(m.omega.windows(2).all(|w| w[1] > w[0]), "{:?}", m.omega);
    // Both folds marked at their point of the curve.
    for (w, t) in [(1.2, 1.0 / 3.0), (0.8, 2.0 / 3.0)] {
        assert!(
            near(&img, px(p, w, 0.5 + 2.0 * t), 4, rgb(style::FOLD)),
            "fold symbol at Ω = {w}"
        );
    }
}
