//! Figures as a journal takes them: every format written whole and parsed back (PNG decodes,
//! SVG is well-formed XML with the curves as paths and the text as text, PDF is one page of the
//! asked size with the font embedded), and the gallery's legends clear of what they explain.

use std::path::{Path, PathBuf};
use stickslip::render::{plot_file, FigureOptions, Format, Kind, Length, PlotOptions};

/// A sweep.csv of seven points, the fourth not converged (so the rms curve is drawn as two
/// runs, cut at the failed point).
fn sweep_csv(dir: &Path) -> PathBuf {
    let mut s = String::from("omega,direction,converged,iterations,residual,d1p_max,d1p_min,d1p_mean,d2_max,d2_min,d2_mean,d2_rms,d2_rms_ac,tf_max,tf_min,stick_fraction,d2_amp_0,d2_amp_1,d2_amp_2\n");
    for (w, ok, r) in [
        (0.2, true, 0.3),
        (0.3, true, 0.5),
        (0.4, true, 0.4),
        (0.5, false, 9.0),
        (0.6, true, 0.7),
        (0.7, true, 0.6),
        (0.8, true, 0.5),
    ] {
        s.push_str(&format!(
            "{w},up,{ok},5,1e-12,2,-1,0.5,1.5,-1,0.25,{r},0.5,1,-1,0,0.25,0.6,0.1\n"
        ));
    }
    let p = dir.join("sweep.csv");
    std::fs::write(&p, s).unwrap();
    p
}

fn options(format: Format, width: Option<Length>, dpi: f64) -> PlotOptions {
    PlotOptions {
        log: false,
        title: Some("figures test".into()),
        figure: FigureOptions {
            format,
            width,
            height: None,
            dpi,
        },
        at: Vec::new(),
    }
}

#[test]
fn png_decodes_at_the_asked_pixel_size_with_its_resolution_tagged() {
    let dir = tempfile::tempdir().unwrap();
    let csv = sweep_csv(dir.path());
    let out = dir.path().join("rms.png");
    let info = plot_file(
        &csv,
        Kind::Rms,
        &out,
        &options(Format::Png, Some(Length::SINGLE_COLUMN), 300.0),
    )
    .unwrap();
    // 85 mm at 300 dpi is 1003.9 pixels; the height keeps the panel's 1200 × 750 aspect.
    assert_eq!((info.width, info.height), (1004, 628));
    let img = image::open(&info.path).unwrap().to_rgb8();
    assert_eq!(img.dimensions(), (1004, 628));
    // pHYs: 300 dpi = 11811 pixels per metre, both axes, unit metre.
    let bytes = std::fs::read(&info.path).unwrap();
    let at = bytes.windows(4).position(|w| w == b"pHYs").unwrap();
    let ppm = u32::from_be_bytes(bytes[at + 4..at + 8].try_into().unwrap());
    assert_eq!(ppm, 11811);
    assert_eq!(bytes[at + 12], 1);
}

#[test]
fn svg_is_well_formed_with_one_path_per_curve_run_and_text_as_text() {
    let dir = tempfile::tempdir().unwrap();
    let csv = sweep_csv(dir.path());
    let out = dir.path().join("rms.svg");
    let info = plot_file(&csv, Kind::Rms, &out, &options(Format::Svg, None, 300.0)).unwrap();
    assert_eq!(info.path, out);
    let text = std::fs::read_to_string(&out).unwrap();
    let doc = roxmltree::Document::parse(&text).unwrap();
    let root = doc.root_element();
    assert_eq!(root.tag_name().name(), "svg");
    // The page: 1200 × 750 pixels at 300 dpi = 101.6 mm × 63.5 mm, over a pixel view box.
    assert_eq!(root.attribute("width"), Some("101.600mm"));
    assert_eq!(root.attribute("height"), Some("63.500mm"));
    assert_eq!(root.attribute("viewBox"), Some("0 0 1200 750"));
    // The series: the MHBM curve is black, 2 pixels wide, and solid; it is drawn as one
    // polyline per run (two: the failed point at Ω = 0.5 cuts it), and nothing else in the
    // plotting area is (the legend's own line sample lies in the legend box).
    let layout = &info.panels[0].layout;
    let legend = layout.legend.unwrap();
    let runs = doc
        .descendants()
        .filter(|n| {
            let points: Vec<(i32, i32)> = n
                .attribute("points")
                .unwrap_or("")
                .split_whitespace()
                .filter_map(|p| {
                    let (x, y) = p.split_once(',')?;
                    Some((x.parse().ok()?, y.parse().ok()?))
                })
                .collect();
            n.has_tag_name("polyline")
                && n.attribute("stroke") == Some("#000000")
                && n.attribute("stroke-width") == Some("2")
                && points.len() >= 2
                && !stickslip::render::PanelLayout::boxes_meet(
                    (points[0].0, points[0].1, points[0].0, points[0].1),
                    legend,
                )
        })
        .count();
    assert_eq!(layout.curves.len(), 2);
    assert_eq!(runs, layout.curves.len());
    // Text stays text, in the bundled font's family.
    let texts: Vec<_> = doc
        .descendants()
        .filter(|n| n.has_tag_name("text"))
        .collect();
    assert!(texts
        .iter()
        .any(|t| t.text().unwrap_or("").contains("figures test")));
    assert!(texts
        .iter()
        .all(|t| t.attribute("font-family") == Some("DejaVu Sans, sans-serif")));
}

#[test]
fn pdf_is_one_page_of_the_asked_size_with_the_font_embedded() {
    let dir = tempfile::tempdir().unwrap();
    let csv = sweep_csv(dir.path());
    let out = dir.path().join("rms.pdf");
    let info = plot_file(
        &csv,
        Kind::Rms,
        &out,
        &options(Format::Pdf, Some(Length::DOUBLE_COLUMN), 300.0),
    )
    .unwrap();
    let bytes = std::fs::read(&info.path).unwrap();
    assert!(bytes.starts_with(b"%PDF-"));
    let text = String::from_utf8_lossy(&bytes);
    let pages = text.matches("/Type /Page\n").count()
        + text.matches("/Type /Page ").count()
        + text.matches("/Type /Page/").count();
    assert_eq!(pages, 1, "one page");
    // 175 mm at 300 dpi is 2067 pixels, a page of 2067/300 in = 174.98 mm = 496.08 pt.
    let at = text.find("/MediaBox [").unwrap() + "/MediaBox [".len();
    let nums: Vec<f64> = text[at..]
        .split(']')
        .next()
        .unwrap()
        .split_whitespace()
        .map(|v| v.parse().unwrap())
        .collect();
    let expect_w = 2067.0 / 300.0 * 72.0;
    let expect_h = (2067.0f64 * 750.0 / 1200.0).round() / 300.0 * 72.0;
    // f32 arithmetic in usvg/svg2pdf: a thousandth of a point is far below any visible size.
    assert!((nums[2] - nums[0] - expect_w).abs() < 1e-2, "{nums:?}");
    assert!((nums[3] - nums[1] - expect_h).abs() < 1e-2, "{nums:?}");
    // Text as text: a font embedded (TrueType, subset), named DejaVu Sans.
    assert!(text.contains("/FontFile2"));
    assert!(text.contains("DejaVuSans"));
}

#[test]
fn bad_figure_options_are_refused_with_the_field_named() {
    let e = Format::parse("jpeg").unwrap_err().to_string();
    assert!(
        e.contains("format") && e.contains("jpeg") && e.contains("png, svg or pdf"),
        "{e}"
    );
    let e = Length::parse("width", "85cm").unwrap_err().to_string();
    assert!(e.contains("width") && e.contains("85cm"), "{e}");
    let e = FigureOptions {
        dpi: 5.0,
        ..FigureOptions::default()
    }
    .validate()
    .unwrap_err()
    .to_string();
    assert!(e.contains("dpi") && e.contains("36 to 2400"), "{e}");
    assert_eq!(
        Length::parse("width", "85mm").unwrap(),
        Length::Millimetres(85.0)
    );
    assert_eq!(
        Length::parse("width", "1200").unwrap(),
        Length::Pixels(1200)
    );
}

/// The gallery, regenerated: its claims read as committed, and in every panel the legend
/// meets no curve, guide label, peak label or marker (from the geometry recorded while
/// drawing, not from pixels).
#[test]
fn gallery_regenerated_keeps_its_claims_and_its_legends_clear() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let dir = tempfile::tempdir().unwrap();
    let tanh = stickslip::reproduce::TimeDomain {
        method: stickslip::integrate::Method::Smooth,
    };
    let coulomb = stickslip::reproduce::TimeDomain {
        method: stickslip::integrate::Method::Coulomb,
    };
    let entries = stickslip::reproduce::regenerate(
        dir.path(),
        &root.join("cases"),
        &tanh,
        &[&tanh, &coulomb],
        &FigureOptions::default(),
        &mut |_, _| {},
    )
    .unwrap();
    let committed: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(root.join("outputs/paper/paper.json")).unwrap(),
    )
    .unwrap();
    let committed = committed["figures"].as_array().unwrap();
    assert_eq!(entries.len(), committed.len());
    let mut panels = 0;
    for (e, c) in entries.iter().zip(committed) {
        assert_eq!(e.id, c["id"].as_str().unwrap());
        let agrees: Vec<Option<bool>> = e.claims.iter().map(|k| k.agrees).collect();
        let was: Vec<Option<bool>> = c["claims"]
            .as_array()
            .unwrap()
            .iter()
            .map(|k| k["agrees"].as_bool())
            .collect();
        assert_eq!(agrees, was, "{}: the claims' verdicts changed", e.id);
        assert_eq!(
            e.renders.len(),
            e.images.len(),
            "{}: every image drawn",
            e.id
        );
        for r in &e.renders {
            for (k, p) in r.panels.iter().enumerate() {
                let conflicts = p.layout.legend_conflicts();
                assert!(
                    conflicts.is_empty(),
                    "{} panel {k}: the legend covers {conflicts:?}",
                    r.path.display()
                );
                panels += p.layout.legend.is_some() as usize;
            }
        }
    }
    // Most of the gallery's panels have a legend: the check is not vacuous.
    assert!(panels >= 20, "{panels} panels with a legend");
    // The atlas's heat map records its legend and boundary too, so it is among them.
    let atlas = entries
        .iter()
        .flat_map(|e| &e.renders)
        .find(|r| r.path.file_name().is_some_and(|n| n == "atlas_tm.png"))
        .expect("the gallery draws atlas_tm.png");
    let layout = &atlas.panels[0].layout;
    assert!(layout.legend.is_some() && !layout.curves.is_empty() && !layout.labels.is_empty());
}
