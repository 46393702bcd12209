//! `hand identify` through the real binaries: an excitation run of a thumb whose links are not
//! the model's, recorded by `hand sim`, gives back its masses and frictions; on a plant with
//! every factor perturbed, the identified finger predicts a second excitation run's torques;
//! the identified model tracks the thesis' sine without disturbance rejection; a finger held
//! still is refused, naming what it leaves open.

use std::path::{Path, PathBuf};
use std::process::Command;

use hand_tests::{bin, root, scratch};
use shared::config::{self, Config, Disturbance, Perturbation};
use shared::model::MAX_JOINTS;

/// The thumb (model: the thesis' thumb) on an excitation, the plant perturbed by `plant`. 100
/// RK4 sub-steps a period: the plant's Coulomb friction (c/ε = 1 N m s/rad near rest) is stiff,
/// and one sub-step of 1 ms simulates it with an error the fit would read as a wrong friction.
fn excitation(dir: &Path, name: &str, seed: u64, plant: &str) -> PathBuf {
    let path = dir.join(format!("{name}.toml"));
    let text = format!(
        "name = \"{name}\"\n[finger]\npreset = \"thumb\"\n[reference]\nkind = \"excitation\"\n\
         range = [[-0.3, 0.9], [-0.2, 0.9]]\nseed = {seed}\n[run]\nduration = 10.0\n\
         plant_substeps = 100\n[plant]\n{plant}\n"
    );
    std::fs::write(&path, text).unwrap();
    path
}

/// `hand sim` of `cfg` into `out` (a prefix of its own: the tests run side by side).
fn sim(cfg: &Path, out: &Path) {
    let prefix = format!(
        "id-{}-{}",
        cfg.file_stem().unwrap().to_string_lossy(),
        std::process::id()
    );
    let o = Command::new(bin("hand"))
        .current_dir(root())
        .args(["sim", "--prefix", &prefix, "--config"])
        .arg(cfg)
        .arg("--out")
        .arg(out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}

fn identify(run: &Path, extra: &[&str]) -> std::process::Output {
    Command::new(bin("hand"))
        .arg("identify")
        .arg(run)
        .args(extra)
        .output()
        .unwrap()
}

/// (mass, inertia, friction, coulomb) of each identified link.
fn links(path: &Path) -> Vec<(f64, f64, f64, f64)> {
    let doc: toml::Table = toml::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    doc["finger"]["links"]
        .as_array()
        .unwrap()
        .iter()
        .map(|l| {
            let f = |k: &str| l[k].as_float().unwrap();
            (f("mass"), f("inertia"), f("friction"), f("coulomb"))
        })
        .collect()
}

const THUMB: [(f64, f64); 2] = [(0.043, 60.02e-7), (0.031, 43.27e-7)];

#[test]
fn an_excitation_run_gives_back_the_link_masses_and_the_frictions() {
    let dir = scratch("identify-masses");
    let plant = "mass_scale = [1.2, 0.85]\nviscous_friction = 0.001\ncoulomb_friction = 0.001";
    sim(&excitation(&dir, "exc", 1, plant), &dir.join("run"));
    let o = identify(&dir.join("run"), &[]);
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(
        o.status.success(),
        "{out}{}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(
        out.contains("condition number") && out.contains("std error"),
        "{out}"
    );
    let got = links(&dir.join("run/identified.toml"));
    for (j, ((m, _, b, c), (m0, _))) in got.iter().zip(THUMB).enumerate() {
        let want = m0 * [1.2, 0.85][j];
        assert!(
            (m - want).abs() <= 0.05 * want,
            "link {}: mass {m} vs {want}\n{out}",
            j + 1
        );
        assert!(
            (b - 0.001).abs() <= 0.2 * 0.001,
            "link {}: viscous {b}\n{out}",
            j + 1
        );
        assert!(
            (c - 0.001).abs() <= 0.2 * 0.001,
            "link {}: coulomb {c}\n{out}",
            j + 1
        );
    }
    // What it writes is a configuration `hand validate` accepts.
    let o = Command::new(bin("hand"))
        .arg("validate")
        .arg(dir.join("run/identified.toml"))
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    // And the identified model, without disturbance rejection, tracks the thesis' sine on
    // that plant within 0.1° (measured 0.079°; the nominal model: degrees). Through
    // computed torque, whose tracking is the model's inverse: `preview` holds 0.29° on this
    // heavier finger even with its exact model (its finite-horizon approximation, not the model).
    let identified = config::load(&dir.join("run/identified.toml")).unwrap();
    let nominal = config::load(&root().join("configs/thumb-sine-preview.toml")).unwrap();
    let truth: Vec<(f64, f64, f64, f64)> = THUMB
        .iter()
        .zip([1.2, 0.85])
        .map(|((m, i), s)| (m * s, i * s, 0.001, 0.001))
        .collect();
    let id_err = sine_on_truth(&identified, &nominal, &truth);
    let nominal_err = sine_on_truth(&nominal, &nominal, &truth);
    assert!(
        id_err <= 0.1,
        "identified: {id_err}° (nominal model: {nominal_err}°)"
    );
    assert!(nominal_err > 1.0, "nominal model: {nominal_err}°");
}

/// The worst joint's max error (°, t ≥ 1 s) of the thesis' sine tracked by computed torque on
/// `model`'s finger (`weights`' run), without disturbance rejection, on the plant `truth`
/// (mass, inertia, viscous, Coulomb per link; 100 RK4 sub-steps a period): in-process, the
/// process crates' step APIs.
fn sine_on_truth(model: &Config, weights: &Config, truth: &[(f64, f64, f64, f64)]) -> f64 {
    let mut cfg = weights.clone();
    cfg.finger = model.finger.clone();
    cfg.plant_substeps = 100;
    cfg.rejection.chosen = Some(Disturbance::None);
    cfg.variant = shared::sdre::Variant::ComputedTorque;
    let links = model.finger.links();
    let n = links.len();
    cfg.plant = Perturbation {
        mass: (0..n).map(|k| truth[k].0 / links[k].mass).collect(),
        length: vec![1.0; n],
        com: vec![1.0; n],
        inertia: (0..n).map(|k| truth[k].1 / links[k].inertia).collect(),
        viscous: (0..n).map(|k| truth[k].2 - links[k].friction).collect(),
        coulomb: (0..n).map(|k| truth[k].3 - links[k].coulomb).collect(),
        torque_limit: None,
        delay_periods: 0,
        angle_noise: 0.0,
        rate_noise: 0.0,
        seed: 1,
    };
    let refgen = reference_gen::RefGen::new(&cfg);
    let mut controller = controller::Controller::new(&cfg);
    let mut plant = plant_sim::PlantSim::new(&cfg);
    let mut r: Box<shared::msg::ReferenceSample> = Box::new(shared::msg::blank());
    let mut c: Box<shared::msg::CommandSample> = Box::new(shared::msg::blank());
    let mut worst = 0.0f64;
    for k in 0..=cfg.steps() as u64 {
        refgen.fill(k, 0, 0, &mut r);
        let p = plant.plant();
        let (q, qd): ([f64; MAX_JOINTS], [f64; MAX_JOINTS]) = (p.q, p.qd);
        if r.t >= 1.0 {
            for (a, z) in q.iter().zip(&r.preview[0].q).take(n) {
                worst = worst.max((a - z).abs().to_degrees());
            }
        }
        let out = controller.step(&r, &q, &qd);
        c.k = k;
        c.tau = out.tau;
        if k < cfg.steps() as u64 {
            plant.step(&c).unwrap();
        }
    }
    worst
}

#[test]
fn on_a_plant_perturbed_in_every_factor_the_identified_finger_predicts_another_run() {
    let dir = scratch("identify-predict");
    let plant = "mass_scale = [1.2, 0.85]\ncom_scale = [0.9, 1.1]\ninertia_scale = [1.3, 0.7]\n\
                 viscous_friction = [0.001, 0.0005]\ncoulomb_friction = [0.0005, 0.001]";
    sim(&excitation(&dir, "a", 1, plant), &dir.join("a"));
    sim(&excitation(&dir, "b", 2, plant), &dir.join("b"));
    let o = identify(&dir.join("a"), &[]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let percent = |model: &Path| -> f64 {
        let o = identify(&dir.join("b"), &["--predict", model.to_str().unwrap()]);
        let out = String::from_utf8_lossy(&o.stdout).into_owned();
        assert!(
            o.status.success(),
            "{out}{}",
            String::from_utf8_lossy(&o.stderr)
        );
        let at = out.find(" % of").unwrap_or_else(|| panic!("{out}"));
        let start = out[..at].rfind('(').unwrap() + 1;
        out[start..at].parse().unwrap()
    };
    let identified = percent(&dir.join("a/identified.toml"));
    let nominal = percent(&dir.join("a.toml"));
    assert!(
        identified <= 2.0,
        "identified: {identified} % (nominal: {nominal} %)"
    );
    assert!(nominal > 5.0, "nominal model: {nominal} %");
}

#[test]
fn a_finger_held_still_is_refused_naming_what_it_leaves_open() {
    let dir = scratch("identify-still");
    let cfg = dir.join("still.toml");
    std::fs::write(
        &cfg,
        "name = \"still\"\n[finger]\npreset = \"thumb\"\ninitial_angles = [0.3, 0.3]\n\
         [reference]\nkind = \"hold\"\npose = 0.3\n[run]\nduration = 2.0\n",
    )
    .unwrap();
    sim(&cfg, &dir.join("run"));
    let o = identify(&dir.join("run"), &[]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("inertia") && err.contains("friction") && err.contains("excitation"),
        "{err}"
    );
    assert!(!dir.join("run/identified.toml").exists());
}

#[test]
fn a_finger_of_the_whole_hand_is_identified_from_the_hands_run() {
    let dir = scratch("identify-hand");
    let cfg = dir.join("hexc.toml");
    std::fs::write(
        &cfg,
        "name = \"hexc\"\npreset = \"hand\"\n[reference]\nkind = \"excitation\"\nfill = 0.5\n\
         [run]\nduration = 10.0\nplant_substeps = 100\n[plant]\nmass_scale = 1.2\n\
         viscous_friction = 0.001\ncoulomb_friction = 0.001\n[servo]\nallow_clipping = true\n",
    )
    .unwrap();
    sim(&cfg, &dir.join("run"));
    // A hand's run needs the finger named.
    let o = identify(&dir.join("run"), &[]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--finger"));
    let o = identify(&dir.join("run"), &["--finger", "index"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    // The hand's configuration with the index's links identified, the others as they were.
    let out = dir.join("run/identified.toml");
    let doc: toml::Table = toml::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
    let fingers = doc["finger"].as_array().unwrap();
    assert_eq!(fingers.len(), 5);
    for f in fingers {
        let links = f["links"].as_array().unwrap();
        let mass = |i: usize| links[i]["mass"].as_float().unwrap();
        if f["name"].as_str() == Some("index") {
            for (i, m0) in [0.045, 0.025, 0.017].into_iter().enumerate() {
                let want = 1.2 * m0;
                assert!(
                    (mass(i) - want).abs() <= 0.05 * want,
                    "index link {i}: {}",
                    mass(i)
                );
                let b = links[i]["friction"].as_float().unwrap();
                assert!(
                    (b - 0.001).abs() <= 0.2 * 0.001,
                    "index link {i}: viscous {b}"
                );
            }
        } else if f["name"].as_str() == Some("thumb") {
            assert_eq!((mass(0), mass(1)), (0.043, 0.031));
        }
    }
    assert!(doc.get("plant").is_none());
    let o = Command::new(bin("hand"))
        .arg("validate")
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}
