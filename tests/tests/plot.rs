//! `hand plot` and the figures `hand sim` draws: valid PNGs of the expected size whose plot
//! area is not blank.

use std::path::Path;
use std::process::Command;

use hand_tests::{bin, root, scratch};

fn hand(args: &[&str]) -> std::process::Output {
    hand_tests::hand_output(args)
}

/// Decode a PNG; return (width, height, fraction of non-white pixels in the central 60 %).
fn inspect(path: &Path) -> (u32, u32, f64) {
    let decoder = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(path).unwrap()));
    let mut reader = decoder.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).unwrap();
    let (w, h) = (info.width, info.height);
    let channels = info.color_type.samples();
    let mut ink = 0usize;
    let mut total = 0usize;
    for y in (h / 5)..(h * 4 / 5) {
        for x in (w / 5)..(w * 4 / 5) {
            let i = (y as usize * w as usize + x as usize) * channels;
            let px = &buf[i..i + 3];
            total += 1;
            if px.iter().any(|c| *c < 200) {
                ink += 1;
            }
        }
    }
    (w, h, ink as f64 / total as f64)
}

fn short_config(dir: &Path, name: &str, duration: f64) -> String {
    let text = std::fs::read_to_string(root().join("configs").join(format!("{name}.toml")))
        .unwrap()
        .replace("duration = 10.0", &format!("duration = {duration:?}"));
    let p = dir.join(format!("{name}.toml"));
    std::fs::write(&p, text).unwrap();
    p.display().to_string()
}

/// A 2 s in-process `hand sim` of configuration `name` into `dir`/run (it must succeed).
fn sim_in_process(dir: &Path, name: &str) -> (std::path::PathBuf, std::process::Output) {
    let cfg = short_config(dir, name, 2.0);
    let out = dir.join("run");
    let o = hand(&[
        "sim",
        "--in-process",
        "--config",
        &cfg,
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    (out, o)
}

#[test]
fn sim_draws_the_run_figures() {
    let dir = scratch("plot-inproc");
    let (out, o) = sim_in_process(&dir, "index-sine-preview");
    let stdout = String::from_utf8_lossy(&o.stdout);
    for fig in ["angles", "errors", "torques"] {
        let p = out.join(format!("{fig}.png"));
        assert!(
            stdout.contains(&format!("figure {}", p.display())),
            "{stdout}"
        );
        let (w, h, ink) = inspect(&p);
        // Three joints: three panels of 300 px plus the title band.
        assert_eq!((w, h), (1200, 3 * 300 + 60), "{fig}");
        assert!(ink > 0.01, "{fig}: plot area blank ({ink})");
    }
    // In-process runs have no latency data.
    assert!(!out.join("latency.png").exists());
    // Drawing again from the directory gives the same files.
    let o = hand(&["plot", out.to_str().unwrap()]);
    assert!(o.status.success());
    let o = hand(&["plot", dir.join("nowhere").to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
}

#[test]
fn process_runs_add_latency_and_jitter() {
    let dir = scratch("plot-rt");
    let cfg = short_config(&dir, "thumb-sine-preview", 1.0);
    let out = dir.join("run");
    let prefix = format!("plot-{}", std::process::id());
    let o = hand(&[
        "sim",
        "--mode",
        "realtime",
        "--prefix",
        &prefix,
        "--config",
        &cfg,
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success());
    for (fig, height) in [("angles", 660), ("latency", 700), ("jitter", 360)] {
        let (w, h, ink) = inspect(&out.join(format!("{fig}.png")));
        assert_eq!((w, h), (1200, height), "{fig}");
        assert!(ink > 0.005, "{fig}: plot area blank ({ink})");
    }
}

/// Fraction of non-white pixels in rows `y0..y1` of a PNG.
fn ink_in_rows(path: &Path, y0: u32, y1: u32) -> f64 {
    let decoder = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(path).unwrap()));
    let mut reader = decoder.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).unwrap();
    let channels = info.color_type.samples();
    let w = info.width as usize;
    let (mut ink, mut total) = (0usize, 0usize);
    for y in y0 as usize..y1 as usize {
        for x in 0..w {
            let i = (y * w + x) * channels;
            total += 1;
            ink += buf[i..i + 3].iter().any(|c| *c < 200) as usize;
        }
    }
    ink as f64 / total as f64
}

#[test]
fn figures_have_their_text_without_any_system_font() {
    let dir = scratch("plot-nofont");
    // A fontconfig configuration with no font directory at all, and no font cache.
    let conf = dir.join("fonts.conf");
    std::fs::write(
        &conf,
        "<?xml version=\"1.0\"?>\n<fontconfig></fontconfig>\n",
    )
    .unwrap();
    let cfg = short_config(&dir, "thumb-cubic-preview", 1.0);
    let out = dir.join("run");
    let o = Command::new(bin("hand"))
        .current_dir(root())
        .env("FONTCONFIG_FILE", &conf)
        .env("XDG_DATA_HOME", &dir)
        .env("XDG_CACHE_HOME", &dir)
        .args(["sim", "--in-process", "--config", &cfg, "--out"])
        .arg(&out)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(!err.contains("could not draw"), "{err}");
    // The title band (above the first panel) holds the title's glyphs.
    let title = ink_in_rows(&out.join("angles.png"), 5, 45);
    assert!(title > 0.002, "no title text drawn ({title})");
}

#[test]
fn absurd_and_non_finite_values_are_drawn_at_the_edge_not_to_scale() {
    let dir = scratch("plot-absurd");
    let (out, _) = sim_in_process(&dir, "thumb-sine-preview");
    // A corrupted trajectory: a diverged angle every 100 rows, an infinite and a NaN rate.
    let path = out.join("trajectory.csv");
    let text = std::fs::read_to_string(&path).unwrap();
    let mut lines: Vec<String> = text.lines().map(String::from).collect();
    for (i, line) in lines.iter_mut().enumerate().skip(1) {
        let mut f: Vec<String> = line.split(',').map(String::from).collect();
        if i % 100 == 0 {
            f[2] = "1e300".into();
        }
        if i == 777 {
            f[4] = "inf".into();
            f[5] = "NaN".into();
        }
        *line = f.join(",");
    }
    std::fs::write(&path, lines.join("\n") + "\n").unwrap();
    let o = hand(&["plot", out.to_str().unwrap()]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    // Said, per panel: 20 diverged angles of joint 1, the two rates of joint 1 and 2.
    assert!(
        err.contains("angles.png: joint 1: 20 value(s) beyond ±1e9"),
        "{err}"
    );
    // The scale is the sane values': the sine still fills its panel.
    let (w, h, ink) = inspect(&out.join("angles.png"));
    assert_eq!((w, h), (1200, 2 * 300 + 60));
    assert!(ink > 0.01, "plot area blank ({ink})");
}

/// The pixels of a PNG as RGB rows: (width, height, rgb).
fn pixels(path: &Path) -> (usize, usize, Vec<[u8; 3]>) {
    let decoder = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(path).unwrap()));
    let mut reader = decoder.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).unwrap();
    let channels = info.color_type.samples();
    let rgb = buf
        .chunks(channels)
        .take(info.width as usize * info.height as usize)
        .map(|p| [p[0], p[1], p[2]])
        .collect();
    (info.width as usize, info.height as usize, rgb)
}

/// Pixels of colour `c` in the box `x0..x1` × `y0..y1`, and the distinct rows they are on.
fn colour_in(
    path: &Path,
    c: [u8; 3],
    (x0, x1): (usize, usize),
    (y0, y1): (usize, usize),
) -> (usize, usize) {
    let (w, _, px) = pixels(path);
    let (mut n, mut rows) = (0, 0);
    for y in y0..y1 {
        let here = (x0..x1).filter(|x| px[y * w + x] == c).count();
        n += here;
        rows += usize::from(here > 0);
    }
    (n, rows)
}

/// The desired angle is drawn dashed above the actual one (its blue shows where the two agree),
/// and the error figure's scale comes from t ≥ 1 s (the summary's window), the start-up in a
/// narrow panel of its own.
#[test]
fn figures_show_the_desired_trace_and_the_error_of_the_summary_window() {
    let dir = scratch("plot-pixels");
    let (out, _) = sim_in_process(&dir, "thumb-sine-preview");
    const DESIRED: [u8; 3] = [31, 119, 180];
    const ERROR: [u8; 3] = [214, 39, 40];
    // Joint 1's panel (below the 60 px title band): the thumb tracks to 0.08°, so an actual
    // line drawn over the desired one would leave only its legend sample blue.
    let (blue, _) = colour_in(&out.join("angles.png"), DESIRED, (100, 1180), (70, 350));
    assert!(blue > 400, "desired trace hidden: {blue} blue pixels");
    // The wide panel (t ≥ 1 s) of joint 1: its error trace spans the panel's height, on many
    // rows; scaled by the start-up transient it would be a flat line.
    let (_, rows) = colour_in(&out.join("errors.png"), ERROR, (400, 1180), (70, 350));
    assert!(rows > 60, "the t ≥ 1 s error spans {rows} rows only");
    // The narrow start-up panel has the transient, on its own scale.
    let (start, _) = colour_in(&out.join("errors.png"), ERROR, (90, 290), (70, 350));
    assert!(start > 50, "no start-up panel: {start}");
}
