//! `rollcli report` on real sweeps: well-formed self-contained pages, PNGs, clear refusals.

use std::path::Path;
use std::process::Output;

use crate::support::{REPORT_STUDY as STUDY, read_csv, rollcli};

/// Sweeps `study` into `dir/s` and returns that directory.
fn sweep(dir: &Path, study: &str) -> std::path::PathBuf {
    std::fs::write(dir.join("study.toml"), study).expect("study written");
    let o = rollcli(dir, &["sweep", "study.toml", "-o", "s", "--quiet"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    dir.join("s")
}

fn report(dir: &Path, args: &[&str]) -> Output {
    let mut all = vec!["report"];
    all.extend_from_slice(args);
    rollcli(dir, &all)
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Elements named `name` (any namespace).
fn elements<'a, 'i>(doc: &'a roxmltree::Document<'i>, name: &str) -> Vec<roxmltree::Node<'a, 'i>> {
    doc.descendants()
        .filter(|n| n.is_element() && n.tag_name().name() == name)
        .collect()
}

/// All text under `node`, concatenated.
fn text_of(node: roxmltree::Node<'_, '_>) -> String {
    node.descendants()
        .filter(|n| n.is_text())
        .filter_map(|n| n.text())
        .collect()
}

/// The figure ids of a page, in order.
fn figure_ids(doc: &roxmltree::Document<'_>) -> Vec<String> {
    elements(doc, "figure")
        .iter()
        .filter_map(|f| f.attribute("id").map(str::to_owned))
        .collect()
}

/// A report page as an XML document (its SVGs are inline, its DOCTYPE is HTML's), or a
/// panic naming the parse error.
fn parse_page(text: &str) -> roxmltree::Document<'_> {
    roxmltree::Document::parse_with_options(
        text,
        roxmltree::ParsingOptions {
            allow_dtd: true,
            ..Default::default()
        },
    )
    .unwrap_or_else(|e| panic!("the report is not well-formed XML: {e}"))
}

/// The page's `<figure>` with this id, or a panic listing the ids there are.
fn figure<'a, 'i>(doc: &'a roxmltree::Document<'i>, id: &str) -> roxmltree::Node<'a, 'i> {
    elements(doc, "figure")
        .into_iter()
        .find(|f| f.attribute("id") == Some(id))
        .unwrap_or_else(|| panic!("no figure {id}: {:?}", figure_ids(doc)))
}

/// A numeric attribute of an SVG element.
fn attr(n: roxmltree::Node<'_, '_>, a: &str) -> f64 {
    n.attribute(a).and_then(|v| v.parse().ok()).expect(a)
}

#[test]
fn report_is_well_formed_self_contained_and_names_every_cell() {
    let dir = tempfile::tempdir().expect("tmp");
    // A gain set named with markup: the page must escape it.
    let marked = STUDY.replace(r#"name = "stiff""#, r#"name = "stiff & <fast>""#);
    let out = sweep(dir.path(), &marked);
    let o = report(dir.path(), &["s", "-o", "page.html", "--png", "figs"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = std::fs::read_to_string(dir.path().join("page.html")).expect("page written");
    let doc = parse_page(&text);
    assert_eq!(doc.root_element().tag_name().name(), "html");

    // Self-contained: no script, nothing loaded from anywhere.
    assert!(elements(&doc, "script").is_empty());
    for n in doc.descendants().filter(|n| n.is_element()) {
        for a in n.attributes() {
            assert!(
                !matches!(a.name(), "src" | "href" | "srcset" | "onload" | "onclick"),
                "<{} {}=…> refers outside the page",
                n.tag_name().name(),
                a.name()
            );
        }
    }
    assert!(!text.contains("url("), "CSS that loads something");

    // The figures: inline SVG drawn by plotters, with axis labels, units and colour bars.
    let ids = figure_ids(&doc);
    assert_eq!(
        ids,
        [
            "capsize-probability-map",
            "settling-time-p90-map",
            "settling-distribution",
            "saturation",
            "worst-samples"
        ]
    );
    for f in elements(&doc, "figure") {
        let svgs: Vec<_> = f
            .children()
            .filter(|n| n.tag_name().name() == "svg")
            .collect();
        assert_eq!(svgs.len(), 1, "one SVG in figure {:?}", f.attribute("id"));
        assert_eq!(
            svgs[0].tag_name().namespace(),
            Some("http://www.w3.org/2000/svg")
        );
        assert!(elements(&doc, "figcaption").len() >= 5);
    }
    let map = elements(&doc, "figure")[0];
    let map_text: String = map
        .descendants()
        .filter(|n| n.tag_name().name() == "text")
        .map(text_of)
        .collect::<Vec<_>>()
        .join("|");
    for label in [
        "wave frequency Ω (× ω0)",
        "wave moment F (plant units)",
        "capsize probability",
        "gains paper (k1 = 2, k2 = 3)",
        "gains stiff & <fast> (k1 = 4, k2 = 8)",
        "Mean over motor top speed ω_max (2 values)",
    ] {
        assert!(
            map_text.contains(label),
            "no `{label}` in the map: {map_text}"
        );
    }
    let rects = map
        .descendants()
        .filter(|n| n.tag_name().name() == "rect")
        .count();
    assert!(
        rects >= 2 * 6 + 50,
        "cells of 2 panels and a colour bar: {rects} rects"
    );

    // The study's settings are echoed.
    let page_text = text_of(doc.root_element());
    assert!(page_text.contains("config_hash"));
    assert!(
        page_text.contains("\"torque_scale\": 1000000.0"),
        "resolved config shown"
    );

    // Every cell of summary.csv is a row of the table, with its values.
    let (header, rows) = read_csv(&out.join("summary.csv"));
    let table = elements(&doc, "table")
        .into_iter()
        .find(|t| t.attribute("id") == Some("cell-table"))
        .expect("the table of cells");
    let heads: Vec<String> = table
        .descendants()
        .filter(|n| n.tag_name().name() == "th")
        .map(text_of)
        .collect();
    assert_eq!(heads, header);
    let body: Vec<_> = table
        .descendants()
        .filter(|n| n.tag_name().name() == "tr" && n.attribute("id").is_some())
        .collect();
    assert_eq!(body.len(), rows.len());
    for (tr, row) in body.iter().zip(&rows) {
        assert_eq!(
            tr.attribute("id"),
            Some(format!("cell-{}", row[0]).as_str())
        );
        let tds: Vec<String> = tr
            .children()
            .filter(|n| n.tag_name().name() == "td")
            .map(text_of)
            .collect();
        assert_eq!(tds[0], row[0]);
        assert_eq!(tds[1], row[1], "gain set name, unescaped");
        assert_eq!(tds.len(), row.len());
    }

    // The same figures as PNG.
    for id in &ids {
        let png = std::fs::read(dir.path().join("figs").join(format!("{id}.png")))
            .unwrap_or_else(|e| panic!("{id}.png: {e}"));
        assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n", "{id}.png is a PNG");
        assert!(
            png.len() > 5_000,
            "{id}.png is not blank: {} bytes",
            png.len()
        );
    }
    let leftovers: Vec<_> = std::fs::read_dir(dir.path())
        .expect("dir")
        .chain(std::fs::read_dir(dir.path().join("figs")).expect("figs"))
        .filter_map(|e| e.ok())
        .filter(|e| e.file_name().to_string_lossy().starts_with('.'))
        .collect();
    assert!(leftovers.is_empty(), "temporary files left: {leftovers:?}");
}

#[test]
fn report_goes_into_the_sweep_directory_by_default_and_fix_slices_the_maps() {
    let dir = tempfile::tempdir().expect("tmp");
    let out = sweep(dir.path(), STUDY);
    let o = report(
        dir.path(),
        &["s", "--fix", "actuator.omega_max=20", "--quiet"],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(o.stderr.is_empty(), "--quiet: {}", stderr(&o));
    let text = std::fs::read_to_string(out.join("report.html")).expect("DIR/report.html");
    assert!(
        text.contains("Motor top speed ω_max = 20"),
        "the fixed value is stated"
    );
    assert!(
        !text.contains("Mean over motor top speed"),
        "nothing averaged"
    );
    // At ω_max = 20 both gain sets capsize in every sample at (Ω, F) = (0.8, 0.2).
    let (header, rows) = read_csv(&out.join("summary.csv"));
    let col = |n: &str| header.iter().position(|h| h == n).expect("column");
    let (p, f, w, m) = (
        col("capsize_probability"),
        col("wave.amplitude"),
        col("wave.omega"),
        col("actuator.omega_max"),
    );
    let hot = rows
        .iter()
        .filter(|r| r[f] == "0.2" && r[w] == "0.8" && r[m] == "20.0")
        .map(|r| r[p].as_str())
        .collect::<Vec<_>>();
    assert_eq!(
        hot,
        ["1.0", "1.0"],
        "the study capsizes where the test expects"
    );
    let doc = parse_page(&text);
    let map = elements(&doc, "figure")[0];
    let annotations: Vec<String> = map
        .descendants()
        .filter(|n| n.tag_name().name() == "text")
        .map(|n| text_of(n).trim().to_owned())
        .collect();
    assert!(
        annotations.iter().filter(|t| *t == "1.00").count() >= 2,
        "the capsizing squares are annotated 1.00: {annotations:?}"
    );

    // A user-chosen pair of axes.
    let o = report(
        dir.path(),
        &[
            "s",
            "--x",
            "actuator.omega_max",
            "--y",
            "wave.omega",
            "-o",
            "b.html",
            "-q",
        ],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let text = std::fs::read_to_string(dir.path().join("b.html")).expect("b.html");
    assert!(
        text.contains("Mean over wave moment F (2 values)"),
        "F is averaged"
    );
    assert!(text.contains("motor top speed ω_max (rad/s)"));
}

#[test]
fn a_directory_that_is_not_a_sweep_is_refused_with_exit_2() {
    let dir = tempfile::tempdir().expect("tmp");
    std::fs::create_dir(dir.path().join("empty")).expect("dir");
    let o = report(dir.path(), &["empty"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("empty is not a sweep's output directory: it has no summary.csv"),
        "{}",
        stderr(&o)
    );
    assert!(!dir.path().join("empty/report.html").exists());

    let o = report(dir.path(), &["nowhere"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr(&o).contains("nowhere is not a directory"),
        "{}",
        stderr(&o)
    );

    std::fs::create_dir_all(dir.path().join("half/.rollcli/partial")).expect("dir");
    let o = report(dir.path(), &["half"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("unfinished sweep"), "{}", stderr(&o));
    assert!(stderr(&o).contains("--resume"), "{}", stderr(&o));

    std::fs::create_dir(dir.path().join("other")).expect("dir");
    std::fs::write(dir.path().join("other/summary.csv"), "a,b\n1,2\n").expect("csv");
    let o = report(dir.path(), &["other"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr(&o).contains("is not a rollcli summary"),
        "{}",
        stderr(&o)
    );
    assert!(!stderr(&o).contains("panicked"));
}

#[test]
fn wrong_axes_and_values_exit_2_naming_what_exists() {
    let dir = tempfile::tempdir().expect("tmp");
    sweep(dir.path(), STUDY);
    let cases: [(&[&str], &str); 4] = [
        (
            &["s", "--x", "wave.height"],
            "--x wave.height: `wave.height` is not a grid axis of this sweep (axes with more than one value: wave.amplitude, wave.omega, actuator.omega_max)",
        ),
        (
            &["s", "--fix", "actuator.omega_max=30"],
            "--fix actuator.omega_max=30: 30 is not a value of the axis actuator.omega_max (its values: 20, 50)",
        ),
        (&["s", "--fix", "wave.omega"], "expected KEY=VALUE"),
        (
            &["s", "--x", "wave.omega", "--y", "wave.omega"],
            "two different axes",
        ),
    ];
    for (args, message) in cases {
        let o = report(dir.path(), args);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {}", stderr(&o));
        assert!(stderr(&o).contains(message), "{args:?}: {}", stderr(&o));
    }
    assert!(
        !dir.path().join("s/report.html").exists(),
        "nothing written"
    );
}

#[test]
fn a_one_axis_study_gets_a_note_and_curves_instead_of_maps() {
    let dir = tempfile::tempdir().expect("tmp");
    let one_axis = STUDY
        .replace("omega = [0.8, 1.0, 1.2]", "omega = 1.0")
        .replace("omega_max = [20.0, 50.0]", "omega_max = [20.0]");
    let out = sweep(dir.path(), &one_axis);
    // Without the optional files, too: the report shows what it can.
    std::fs::remove_file(out.join("samples.csv")).expect("rm");
    std::fs::remove_file(out.join("trajectories.mcap")).expect("rm");
    let o = report(dir.path(), &["s"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let err = stderr(&o);
    assert!(
        err.contains("only one grid axis with more than one value (wave.amplitude): there are no two axes to map"),
        "{err}"
    );
    assert!(err.contains("no samples.csv"), "{err}");
    assert!(err.contains("no trajectories.mcap"), "{err}");
    let text = std::fs::read_to_string(out.join("report.html")).expect("report");
    let doc = parse_page(&text);
    assert_eq!(
        figure_ids(&doc),
        [
            "capsize-probability-curve",
            "settling-time-p90-curve",
            "settling-distribution",
            "saturation"
        ]
    );
    assert!(
        text.contains("there are no two axes to map"),
        "the note is in the page"
    );
    assert!(
        text.contains("cells whose p90 settling time"),
        "the fallback is said"
    );

    // Asking for a map of it names the one axis there is.
    let o = report(dir.path(), &["s", "--y", "actuator.omega_max"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr(&o).contains("the axis `actuator.omega_max` has only one value (20); axes with more than one value: wave.amplitude"),
        "{}",
        stderr(&o)
    );
    let o = report(dir.path(), &["s", "--y", "wave.omega"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr(&o).contains("`wave.omega` is not a grid axis of this sweep (axes with more than one value: wave.amplitude)"),
        "{}",
        stderr(&o)
    );
}

#[test]
fn a_damaged_trajectory_file_is_a_note_not_a_failure() {
    let dir = tempfile::tempdir().expect("tmp");
    let out = sweep(dir.path(), STUDY);
    let mcap = std::fs::read(out.join("trajectories.mcap")).expect("mcap");
    std::fs::write(out.join("trajectories.mcap"), &mcap[..mcap.len() / 2]).expect("cut");
    // With its run.json the cut file would be refused as not the run's (tests/reliability.rs);
    // without, the report shows what it can read.
    std::fs::remove_file(out.join("run.json")).expect("rm");
    let o = report(dir.path(), &["s"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert!(stderr(&o).contains("trajectories.mcap"), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("no time series are shown"),
        "{}",
        stderr(&o)
    );
    let text = std::fs::read_to_string(out.join("report.html")).expect("report");
    assert!(!text.contains("id=\"worst-samples\""));
    assert!(text.contains("id=\"capsize-probability-map\""));
}

#[test]
fn columns_are_read_from_the_header_so_new_statistics_are_drawn_too() {
    let dir = tempfile::tempdir().expect("tmp");
    let out = sweep(dir.path(), STUDY);
    // A summary with one more statistic, and no run.json: the axes come from the header.
    let (header, rows) = read_csv(&out.join("summary.csv"));
    let mut text = header.join(",") + ",roll_reduction\n";
    for (i, row) in rows.iter().enumerate() {
        text += &format!("{},{}\n", row.join(","), 0.1 * (i % 7) as f64);
    }
    std::fs::write(out.join("summary.csv"), text).expect("summary");
    std::fs::remove_file(out.join("run.json")).expect("rm");
    let o = report(dir.path(), &["s", "-o", "extra.html"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stderr(&o).contains("has no run.json"), "{}", stderr(&o));
    let page = std::fs::read_to_string(dir.path().join("extra.html")).expect("page");
    let doc = parse_page(&page);
    let ids = figure_ids(&doc);
    assert!(ids.contains(&"roll-reduction-map".to_owned()), "{ids:?}");
    assert!(page.contains("Mean over motor top speed ω_max (2 values)"));
    assert!(page.contains(">roll_reduction</th>"));

    // A summary with no cells at all is reported, not a panic.
    std::fs::write(out.join("summary.csv"), header.join(",") + "\n").expect("summary");
    let o = report(dir.path(), &["s", "-o", "none.html"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert!(stderr(&o).contains("has no cells"), "{}", stderr(&o));
    let o = report(dir.path(), &["s", "--x", "wave.omega"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("has no value"), "{}", stderr(&o));
}

#[test]
fn report_leads_with_the_physics_marks_partial_averages_and_the_clipped_command() {
    // The report study: F = 0.2 near resonance capsizes part of the samples with the small
    // motor, so some settling times cover only part of a cell's samples.
    let dir = tempfile::tempdir().expect("tmp");
    std::fs::write(dir.path().join("study.toml"), crate::support::REPORT_STUDY)
        .expect("study written");
    let o = rollcli(
        dir.path(),
        &[
            "sweep",
            "study.toml",
            "-o",
            "s",
            "--quiet",
            "--samples",
            "--trajectories",
        ],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let o = report(dir.path(), &["s", "-o", "page.html", "--quiet"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = std::fs::read_to_string(dir.path().join("page.html")).expect("page");
    let doc = parse_page(&text);

    // The study section: the physical settings first and in the open (not in <details>),
    // the run's metadata after them.
    let settings = elements(&doc, "table")
        .into_iter()
        .find(|t| t.attribute("id") == Some("settings"))
        .expect("a settings table");
    let s = text_of(settings);
    for needle in [
        "RK4 step dt, duration",
        "settling band",
        "capsize threshold",
        "gain set paper",
        "k1 = 2, k2 = 3",
        "drawn per sample",
        "grid [",
    ] {
        assert!(s.contains(needle), "no `{needle}` in the settings: {s}");
    }
    let (at_dt, at_hash) = (
        text.find("RK4 step dt").expect("dt"),
        text.find("config_hash").expect("hash"),
    );
    assert!(
        at_dt < at_hash,
        "the physics comes before the run's metadata"
    );

    // The p90 settling map marks squares that average over samples that did not settle.
    let settling = elements(&doc, "figure")
        .into_iter()
        .find(|f| f.attribute("id") == Some("settling-time-p90-map"))
        .expect("the settling map");
    let labels: Vec<String> = settling
        .descendants()
        .filter(|n| n.tag_name().name() == "text")
        .map(text_of)
        .collect();
    assert!(
        labels.iter().any(|l| l.trim().ends_with('*')),
        "no marked square: {labels:?}"
    );
    assert!(text_of(settling).contains("marked * is over the settled samples only"));

    // The worst samples' torque panel names the command's whole range.
    let worst = elements(&doc, "figure")
        .into_iter()
        .find(|f| f.attribute("id") == Some("worst-samples"))
        .expect("the worst samples");
    let legend = text_of(worst);
    assert!(legend.contains("commanded u_cmd (15): "), "{legend}");
}

/// The y of an SVG `<text>` whose content is `label` (a tick of the y axis), in pixels.
fn tick_y(figure: roxmltree::Node<'_, '_>, label: &str) -> f64 {
    figure
        .descendants()
        .filter(|n| n.tag_name().name() == "text" && text_of(*n).trim() == label)
        .find_map(|n| n.attribute("y")?.parse().ok())
        .unwrap_or_else(|| panic!("no tick {label}"))
}

/// A white-noise exposure study with a ship and sequential sampling, stabilizer off and
/// on at three noise levels: cells that capsize often, rarely, and not at all.
const EXPOSURE_STUDY: &str = r#"
seed = 3
samples = 128
[sim]
dt = 0.05
duration = 200.0
[plant]
beta = 0.1
[wave]
spectrum = "white_noise"
s0 = [0.001, 0.003, 0.006]
[actuator]
mass = 15.0
arm = 3.0
eccentricity = 1.0
omega_max = 50.0
torque_scale = 1.0e6
[ship]
roll_period = 10.0
[exposure]
burn_in = 20.0
[sampling]
relative_half_width = 0.3
block = 64
[[gains]]
name = "off"
k1 = 0.0
k2 = 0.0
law = "off"
[[gains]]
name = "pd"
k1 = 1.0
k2 = 1.0
law = "no_feedforward"
"#;

/// The exposure figure draws every cell's rate per hour where summary.csv has it, on a
/// logarithmic axis, with its interval, and a cell without a capsize as its one-sided
/// bound with an arrow down; the sequential figure draws each cell's samples, open where
/// a budget ran out.
#[test]
fn exposure_rates_are_drawn_on_a_log_axis_with_intervals_and_bounds() {
    let dir = tempfile::tempdir().expect("tmp");
    let out = sweep(dir.path(), EXPOSURE_STUDY);
    let o = report(dir.path(), &["s", "--quiet"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let (header, rows) = read_csv(&out.join("summary.csv"));
    let col = |k: &str| header.iter().position(|h| h == k).expect(k);
    let num = |r: &Vec<String>, k: &str| -> f64 { r[col(k)].parse().expect(k) };
    let text = std::fs::read_to_string(out.join("report.html")).expect("report");
    let doc = parse_page(&text);
    let ids = figure_ids(&doc);
    assert!(
        ids.contains(&"capsize-rate".to_owned()) && ids.contains(&"samples-used".to_owned()),
        "{ids:?}"
    );

    // The rate figure. Its y axis is logarithmic: the decade ticks are equally spaced
    // (to the pixel rounding of their positions), and every drawn estimate sits at
    // y(1e0) − log10(rate) · (one decade) within 1.5 px (two roundings to whole pixels).
    let f = figure(&doc, "capsize-rate");
    assert!(text_of(f).contains("capsize rate per hour (per h)"));
    let (y0, y1, y2) = (tick_y(f, "1e0"), tick_y(f, "1e1"), tick_y(f, "1e2"));
    let decade = y0 - y1;
    assert!(
        decade > 20.0 && ((y1 - y2) - decade).abs() <= 1.0,
        "{y0} {y1} {y2}"
    );
    let at = |v: f64| y0 - v.log10() * decade;
    let circles: Vec<(f64, f64)> = f
        .descendants()
        .filter(|n| n.tag_name().name() == "circle")
        .map(|n| (attr(n, "cx"), attr(n, "cy")))
        .collect();
    let arrows: Vec<f64> = f
        .descendants()
        .filter(|n| n.tag_name().name() == "polygon")
        .map(|n| {
            // The arrow's head starts 14 px below the bound's bar.
            let first = n
                .attribute("points")
                .expect("points")
                .split([',', ' '])
                .nth(1);
            first.and_then(|y| y.parse::<f64>().ok()).expect("y") - 14.0
        })
        .collect();
    // Vertical segments (x, y_top, y_bottom): the intervals' bars.
    let bars: Vec<(f64, f64, f64)> = f
        .descendants()
        .filter(|n| n.tag_name().name() == "polyline")
        .filter_map(|n| {
            let p: Vec<f64> = n
                .attribute("points")?
                .split([',', ' '])
                .filter_map(|v| v.parse().ok())
                .collect();
            (p.len() == 4 && p[0] == p[2] && p[1] != p[3])
                .then(|| (p[0], p[1].min(p[3]), p[1].max(p[3])))
        })
        .collect();
    let (mut seen, mut bounds) = (0, 0);
    for r in &rows {
        if num(r, "capsizes_exposed") == 0.0 {
            bounds += 1;
            let want = at(num(r, "capsize_rate_per_hour_upper_95"));
            assert!(
                arrows.iter().any(|y| (y - want).abs() <= 1.5),
                "cell {}: no bound at y {want} ({arrows:?})",
                r[col("cell")]
            );
        } else {
            seen += 1;
            let want = at(num(r, "capsize_rate_per_hour"));
            assert!(
                circles.iter().any(|c| (c.1 - want).abs() <= 1.5),
                "cell {}: no estimate at y {want} ({circles:?})",
                r[col("cell")]
            );
            let (top, bottom) = (
                at(num(r, "capsize_rate_per_hour_ci_high")),
                at(num(r, "capsize_rate_per_hour_ci_low")),
            );
            assert!(
                bars.iter()
                    .any(|b| (b.1 - top).abs() <= 1.5 && (b.2 - bottom).abs() <= 1.5),
                "cell {}: no interval bar from y {top} to {bottom} ({bars:?})",
                r[col("cell")]
            );
        }
    }
    assert!(seen >= 2 && bounds >= 1, "the study has both kinds of cell");
    // One dot per cell with a capsize, one per gain set in the legend; one arrow per
    // cell without.
    assert_eq!(circles.len(), seen + 2);
    assert_eq!(arrows.len(), bounds);

    // The samples figure: each cell's n, open (unfilled) where a budget ran out.
    let f = figure(&doc, "samples-used");
    let (y0, y1) = (tick_y(f, "1e1"), tick_y(f, "1e2"));
    let decade = y0 - y1;
    let marks: Vec<(f64, bool)> = f
        .descendants()
        .filter(|n| n.tag_name().name() == "circle")
        .map(|n| (attr(n, "cy"), n.attribute("fill") == Some("none")))
        .collect();
    let budget = rows
        .iter()
        .filter(|r| r[col("stop_reason")].ends_with("_budget"))
        .count();
    assert!(
        budget >= 1 && budget < rows.len(),
        "both stop reasons occur"
    );
    assert_eq!(marks.iter().filter(|m| m.1).count(), budget);
    for r in &rows {
        let want = y0 - (num(r, "n").log10() - 1.0) * decade;
        let open = r[col("stop_reason")].ends_with("_budget");
        assert!(
            marks
                .iter()
                .any(|m| (m.0 - want).abs() <= 1.5 && m.1 == open),
            "cell {}: n = {} ({})",
            r[col("cell")],
            r[col("n")],
            r[col("stop_reason")]
        );
    }
}

#[test]
fn a_ships_report_gives_its_plant_units_in_seconds_and_degrees() {
    // The containership's plant units: 1/ω0 = 25 s / 2π = 3.979 s, and φv the GZ
    // table's vanishing angle, 67.28° (tests/ships.rs checks it to 1e-8).
    let dir = tempfile::tempdir().expect("tmp");
    let example = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../examples/containership.toml");
    let o = rollcli(
        dir.path(),
        &[
            "sweep",
            example.to_str().expect("utf-8 path"),
            "-o",
            "s",
            "--quiet",
            "--set",
            "samples=2",
            "--set",
            "sim.duration=20.0",
            "--trajectories",
        ],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let o = report(dir.path(), &["s"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let text = std::fs::read_to_string(dir.path().join("s/report.html")).expect("report");
    for title in [
        "p90 settling time (1/ω0 = 3.979 s)",
        "roll angle α (φv = 67.28°)",
        "time t (1/ω0 = 3.979 s)",
    ] {
        assert!(text.contains(title), "no axis titled {title:?}");
    }
    assert!(
        text.contains("This study's ship (<code>[ship]</code>): φv = 67.28°, 1/ω0 = 3.979 s."),
        "the units paragraph"
    );
    // Every figure's titles and captions give the sizes (the tables' headers keep the
    // plant units: their columns in degrees and seconds sit beside them).
    let doc = parse_page(&text);
    let figures = elements(&doc, "figure");
    assert!(figures.len() >= 5, "{} figures", figures.len());
    for f in figures {
        let t = text_of(f);
        assert!(
            !t.contains("(1/ω0)") && !t.contains("(φv)"),
            "figure {:?} has a plant unit without its size",
            f.attribute("id")
        );
    }
}

/// A rare-event study (splitting) on two noise levels, stabilizer off: two cells whose
/// capsize probabilities differ by orders of magnitude.
const RARE_STUDY: &str = r#"
seed = 4
samples = 40
[sim]
dt = 0.05
duration = 120.0
[plant]
beta = 0.1
[wave]
spectrum = "white_noise"
s0 = [0.0004, 0.001]
[actuator]
mass = 15.0
arm = 3.0
eccentricity = 1.0
omega_max = 50.0
[exposure]
burn_in = 20.0
[rare]
runs = 4
block = 2
kill = 4
[[gains]]
name = "off"
k1 = 0.0
k2 = 0.0
law = "off"
"#;

/// A `[rare]` study's report draws every cell's probability on a logarithmic axis with its
/// Student-t interval (summary.csv), and the level curve: one dot per level of every run at
/// its product of conditional probabilities (levels.csv).
#[test]
fn rare_probabilities_and_the_level_curve_are_drawn_on_log_axes() {
    let dir = tempfile::tempdir().expect("tmp");
    let out = sweep(dir.path(), RARE_STUDY);
    let o = report(dir.path(), &["s", "--quiet"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let (header, rows) = read_csv(&out.join("summary.csv"));
    let col = |k: &str| header.iter().position(|h| h == k).expect(k);
    let num = |r: &Vec<String>, k: &str| -> f64 { r[col(k)].parse().expect(k) };
    let text = std::fs::read_to_string(out.join("report.html")).expect("report");
    // A rare-event study cannot have samples.csv: the report does not ask for it.
    assert!(
        !text.contains("sweep with --samples"),
        "asks for samples.csv"
    );
    let doc = parse_page(&text);
    let circles = |f: roxmltree::Node<'_, '_>| -> Vec<(f64, f64)> {
        f.descendants()
            .filter(|n| n.tag_name().name() == "circle")
            .map(|n| (attr(n, "cx"), attr(n, "cy")))
            .collect()
    };
    // The decade ticks present in a figure: y(1e0) and one decade in pixels.
    let scale = |f: roxmltree::Node<'_, '_>| -> (f64, f64) {
        let ticks: Vec<(i32, f64)> = (-12..=1)
            .filter_map(|e| {
                let label = format!("1e{e}");
                f.descendants()
                    .filter(|n| n.tag_name().name() == "text" && text_of(*n).trim() == label)
                    .find_map(|n| n.attribute("y")?.parse().ok())
                    .map(|y| (e, y))
            })
            .collect();
        assert!(ticks.len() >= 2, "decade ticks: {ticks:?}");
        let (e0, y0) = ticks[0];
        let (e1, y1) = ticks[ticks.len() - 1];
        let decade = (y0 - y1) / f64::from(e1 - e0);
        (y0 + f64::from(e0) * decade, decade)
    };

    let p: Vec<f64> = rows.iter().map(|r| num(r, "capsize_probability")).collect();
    assert!(
        p.iter().all(|&v| v > 0.0) && p[1] / p[0] > 10.0,
        "two cells decades apart: {p:?}"
    );
    let f = figure(&doc, "rare-probability");
    assert!(text_of(f).contains("adaptive multilevel splitting"));
    let (y_one, decade) = scale(f);
    let at = |v: f64| y_one - v.log10() * decade;
    let dots = circles(f);
    // One dot per cell and one in the legend.
    assert_eq!(dots.len(), rows.len() + 1, "{dots:?}");
    let bars: Vec<(f64, f64)> = f
        .descendants()
        .filter(|n| n.tag_name().name() == "polyline")
        .filter_map(|n| {
            let v: Vec<f64> = n
                .attribute("points")?
                .split([',', ' '])
                .filter_map(|v| v.parse().ok())
                .collect();
            (v.len() == 4 && v[0] == v[2] && v[1] != v[3]).then(|| (v[1].min(v[3]), v[1].max(v[3])))
        })
        .collect();
    for r in &rows {
        let want = at(num(r, "capsize_probability"));
        assert!(
            dots.iter().any(|c| (c.1 - want).abs() <= 1.5),
            "cell {}: no estimate at y {want} ({dots:?})",
            r[col("cell")]
        );
        let low = num(r, "capsize_probability_low");
        if low > 0.0 {
            let (top, bottom) = (at(num(r, "capsize_probability_high")), at(low));
            assert!(
                bars.iter()
                    .any(|b| (b.0 - top).abs() <= 1.5 && (b.1 - bottom).abs() <= 1.5),
                "cell {}: no bar from {top} to {bottom} ({bars:?})",
                r[col("cell")]
            );
        }
    }

    // The level curve: every level of levels.csv, at its run's running product.
    let (lh, levels) = read_csv(&out.join("levels.csv"));
    let lc = |k: &str| lh.iter().position(|h| h == k).expect(k);
    let mut want = Vec::new();
    let (mut key, mut product) = (None, 1.0);
    for l in &levels {
        let k = (l[lc("cell")].clone(), l[lc("run")].clone());
        if key.as_ref() != Some(&k) {
            key = Some(k);
            product = 1.0;
        }
        product *= l[lc("survival")].parse::<f64>().expect("survival");
        if !l[lc("level")].is_empty() && product > 0.0 {
            want.push(product);
        }
    }
    assert!(want.len() > 20, "{} levels", want.len());
    let f = figure(&doc, "level-curve");
    let (y_one, decade) = scale(f);
    let dots = circles(f);
    assert_eq!(
        dots.len(),
        want.len() + rows.len(),
        "a dot per level, one legend entry per cell"
    );
    let lowest = want.iter().copied().fold(1.0, f64::min);
    assert!(lowest < 1e-2, "the runs climbed: {lowest}");
    let at = |v: f64| y_one - v.log10() * decade;
    assert!(
        dots.iter().any(|c| (c.1 - at(lowest)).abs() <= 1.5),
        "no dot at the lowest product {lowest}"
    );
}
